"""World obstacles: boxes, spheres, capsules, cylinders, meshes; fixed or moving.

Obstacles are virtual by default (the papers' setup): the controller sees them through
distances, the simulated robot does not collide with them (so ``penetration_max``
measures what the controller let happen instead of what a contact solver made of it).
``physical: true`` also puts the obstacle into the plant (:mod:`nscli.plant`): PyBullet
collides the robot's URDF collision geometry with a body of the same shape at the same
pose, and the run reports the contact forces (:mod:`nscli.metrics`). The loading rules of
``physical`` (:func:`read_physical`, :func:`check_physical`) are here too.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import short
from .geometry import FclObject, Shape
from .trajectory import Reference

if TYPE_CHECKING:
    from .reader import Reader
    from .robot import RobotModel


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



def read_physical(rd: Reader, node: dict, path: str) -> bool:
    """``physical`` of an obstacle (default false: virtual). Not filled into the resolved
    scenario when absent, so the resolved scenarios of virtual worlds stay as they were."""
    if "physical" not in node:
        return False
    v = node["physical"]
    if not isinstance(v, bool):
        rd.fail(f"{path}.physical", f"must be true (the plant collides with it) or false (virtual, the default), "
                                    f"got {short(v)}")
    if v and "." in str(node.get("name", "")):
        rd.fail(f"{path}.name", f"{node['name']!r}: a physical obstacle's name is a part of metric keys "
                                "(obstacles.<name>.contact_steps) and time-series columns (contact_force.<name>), "
                                "which a '.' would split; use '_' or '-'")
    return v


def check_physical(rd: Reader, world: list[Obstacle], robot: RobotModel, q0: np.ndarray) -> None:
    """A physical obstacle needs a robot the plant can collide: one with URDF collision geometry
    PyBullet loads, and no link that can move inside the obstacle at q0."""
    from .plant import START_OVERLAP_TOL, start_overlaps, urdf_collision_links, urdf_collision_mesh_problems

    phys = [i for i, ob in enumerate(world) if ob.physical]
    if not phys:
        return
    urdf = Path(robot.spec.urdf)
    if not urdf_collision_links(urdf):
        rd.fail(f"world[{phys[0]}].physical", f"the URDF of robot {robot.name} ({urdf.name}) has no "
                                              "<collision> geometry, so the plant cannot touch the obstacle; give "
                                              "the robot collision elements or leave the obstacle virtual")
    problems = urdf_collision_mesh_problems(urdf)
    if problems:
        more = f" (+{len(problems) - 3} more)" if len(problems) > 3 else ""
        rd.fail(f"world[{phys[0]}].physical", f"the plant cannot load the collision geometry of robot {robot.name} "
                                              f"({urdf.name}): {'; '.join(problems[:3])}{more}; give the links OBJ, "
                                              "binary STL or COLLADA collision meshes, or leave the obstacle virtual")

    inside = start_overlaps(robot, q0, tuple(world[i] for i in phys))
    if inside:
        j, link, depth = inside[0]
        rd.fail(f"world[{phys[j]}]", f"robot link {link} starts {depth * 1e3:.3g} mm inside physical obstacle "
                                     f"{world[phys[j]].name!r} at q0 (the plant's collision geometry; at most "
                                     f"{START_OVERLAP_TOL * 1e3:g} mm): the contact solver would push it out in the "
                                     "first steps with a force no method caused; move the obstacle or q0, or leave "
                                     "the obstacle virtual")
