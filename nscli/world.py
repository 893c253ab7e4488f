"""World obstacles: boxes, spheres, capsules, cylinders, meshes; fixed or moving.

Obstacles are virtual: the controller sees them through distances, the simulated robot
does not collide with them (so ``penetration_max`` measures what the controller let
happen instead of what a contact solver made of it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import FclObject, Shape
from .trajectory import Reference


@dataclass
class Obstacle:
    name: str
    shape: Shape
    R: np.ndarray  # (3, 3) orientation (fixed)
    position: Reference  # world position of the shape frame over time
    fcl: FclObject | None = None

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R, p, p') at time t."""
        p, v = self.position(t)
        return self.R, p, v
