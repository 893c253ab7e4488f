"""World obstacles: boxes, spheres, capsules, cylinders, meshes; fixed or moving.

Obstacles are virtual by default (the papers' setup): the controller sees them through
distances, the simulated robot does not collide with them (so ``penetration_max``
measures what the controller let happen instead of what a contact solver made of it).
``physical: true`` also puts the obstacle into the plant (:mod:`nscli.plant`): PyBullet
collides the robot's URDF collision geometry with a body of the same shape at the same
pose, and the run reports the contact forces (:mod:`nscli.metrics`).

The ``world:`` section of a scenario is read here too (:func:`read_world`, the loader
:mod:`nscli.scenario` hands it the section), with the rules of ``physical``
(:func:`read_physical`, :func:`check_physical`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import geometry
from .errors import short
from .geometry import FclObject, Shape
from .trajectory import Reference

if TYPE_CHECKING:
    from .reader import Reader
    from .robot import RobotModel

#: the ``kind:`` of an obstacle of the ``world:`` section
OBSTACLE_KINDS = ("box", "sphere", "capsule", "cylinder", "mesh")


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


def read_world(rd: Reader, items: object, base: Path | None) -> list[Obstacle]:
    """The obstacles of the ``world:`` section ``items`` (a list; mesh files relative to ``base``,
    else the working directory), each checked with its key path ``world[i]``."""
    import pinocchio as pin

    if not isinstance(items, list):
        rd.fail("world", "must be a list of obstacles")
    out: list[Obstacle] = []
    for i, node in enumerate(items):
        path = f"world[{i}]"
        if not isinstance(node, dict):
            rd.fail(path, "must be a mapping with name, kind and pose")
        kind = rd.choice(node, "kind", path, list(OBSTACLE_KINDS))
        extra = {"box": {"size"}, "sphere": {"radius"}, "capsule": {"radius", "length"},
                 "cylinder": {"radius", "length"}, "mesh": {"file"}}[kind]
        rd.mapping(node, path, {"name", "kind", "position", "trajectory", "rpy", "physical"} | extra)
        name = rd.string(node, "name", path)
        if name in [o.name for o in out]:
            rd.fail(f"{path}.name", f"{name!r} is used twice; obstacle names must be unique")
        if kind == "box":
            shp = geometry.box(rd.vector(node, "size", path, 3, nonneg=True))
        elif kind == "sphere":
            shp = geometry.sphere(rd.number(node, "radius", path, positive=True))
        elif kind == "capsule":
            r_, L = rd.number(node, "radius", path, positive=True), rd.number(node, "length", path, nonneg=True)
            shp = geometry.capsule(r_, (0, 0, -L / 2), (0, 0, L / 2))
        elif kind == "cylinder":
            r_, L = rd.number(node, "radius", path, positive=True), rd.number(node, "length", path, positive=True)
            shp = geometry.Shape("cylinder", half=(r_, r_, L / 2))
        else:
            f = (base or Path.cwd()) / rd.string(node, "file", path)
            if not f.is_file():
                rd.fail(f"{path}.file", f"mesh file not found: {node['file']}")
            try:  # read now, not in the middle of the run
                verts, _ = geometry.load_mesh_hull(str(f))
            except Exception as exc:  # coal/assimp raise ValueError/RuntimeError with a C++ trace
                reason = str(exc).strip().splitlines()
                why = next((ln.split(":", 1)[1].strip() for ln in reason if ln.startswith("message:")), short(str(exc)))
                rd.fail(f"{path}.file", f"{node['file']} cannot be read as a mesh ({why}); give an STL, OBJ, DAE or PLY file")
            if len(verts) < 4:
                rd.fail(f"{path}.file", f"{node['file']}: the mesh has {len(verts)} hull points; a solid needs at least 4")
            shp = geometry.Shape("mesh", mesh=str(f))
        if ("position" in node) == ("trajectory" in node):
            rd.fail(path, "give exactly one of `position` (fixed) or `trajectory` (moving, positions over time)")
        ref = rd.reference(node, path, 3, " (x, y, z [m])") if "trajectory" in node else \
            Reference.constant(rd.vector(node, "position", path, 3))
        rpy = rd.vector(node, "rpy", path, 3, [0.0, 0.0, 0.0])
        out.append(Obstacle(name, shp, pin.rpy.rpyToMatrix(*rpy), ref, physical=read_physical(rd, node, path)))
    return out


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
