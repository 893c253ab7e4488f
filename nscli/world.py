"""World obstacles: boxes, spheres, capsules, cylinders, meshes; fixed or moving.

Obstacles are virtual by default (the papers' setup): the controller sees them through
distances, the simulated robot does not collide with them (so ``penetration_max``
measures what the controller let happen instead of what a contact solver made of it).
``physical: true`` also puts the obstacle into the plant (:mod:`nscli.plant`): PyBullet
collides the robot's URDF collision geometry with a body of the same shape at the same
pose, and the run reports the contact forces (:mod:`nscli.metrics`).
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
    physical: bool = False  # the plant collides with it (default: virtual, seen by the controller only)

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R, p, p') at time t."""
        p, v = self.position(t)
        return self.R, p, v

    @property
    def follows_trajectory(self) -> bool:
        """True when its position is a trajectory (the plant moves its body every step)."""
        return self.position.kind != "constant"


def physical(world: list[Obstacle]) -> list[Obstacle]:
    """The obstacles the plant collides with, in scenario order."""
    return [ob for ob in world if ob.physical]
