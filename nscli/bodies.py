"""Collision bodies of a robot: primitives attached to links, in their parent joint's frame.

:func:`robot_bodies` builds a robot's own bodies (spheres, capsules, boxes of the URDF's
collision elements, capsules fitted to its meshes, the description's hand-written
bodies); :func:`convex_bodies` the URDF's collision geometry as it is, meshes as their
convex hulls (a distance constraint's ``geometry: convex``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .errors import RobotError, ScenarioError, did_you_mean, short

if TYPE_CHECKING:
    from .robot import RobotModel


class Body:
    """A collision primitive attached to a link: shape in the parent joint frame."""

    def __init__(self, name: str, link: str, joint: int, placement, shape, fitted: bool = False) -> None:
        self.name = name
        self.fitted = fitted  # a capsule fitted to a URDF mesh (geometry.fit_capsule)
        self.link = link
        self.joint = joint  # Pinocchio joint id that carries it
        self.R = np.array(placement.rotation)
        self.t = np.array(placement.translation)
        self.shape = shape

    def __repr__(self) -> str:
        return f"Body({self.name!r} on {self.link!r}: {self.shape.kind})"


def _collision_geometry(rm: RobotModel):
    """Pinocchio's collision GeometryModel of the URDF, reduced like the model (locked joints)."""
    import pinocchio as pin

    from .robot import _package_root, captured_stderr

    spec = rm.spec
    err: list[str] = []
    dirs = [str(_package_root()), str(spec.urdf.parent), str(spec.urdf.parent.parent)]
    try:
        with captured_stderr(err):
            geom = pin.buildGeomFromUrdf(rm._full, str(spec.urdf), pin.COLLISION, package_dirs=dirs)
    except Exception as exc:
        raise RobotError(f"{spec.urdf.name}: Pinocchio cannot load the collision geometry: {short(str(exc), 200)}") from exc
    if rm._lock is not None:
        ids, q_lock = rm._lock
        _, (geom,) = pin.buildReducedModel(rm._full, [geom], ids, q_lock)
    return geom


def convex_bodies(rm: RobotModel) -> list[Body]:
    """The URDF's collision geometry of the (reduced) model as bodies: meshes as convex hulls."""
    import coal

    from . import geometry as g

    m = rm.model
    out: list[Body] = []
    for go in _collision_geometry(rm).geometryObjects:
        gm = go.geometry
        link = m.frames[go.parentFrame].name
        if isinstance(gm, coal.Sphere):
            shape = g.sphere(gm.radius)
        elif isinstance(gm, coal.Capsule):
            shape = g.capsule(gm.radius, (0, 0, -gm.halfLength), (0, 0, gm.halfLength))
        elif isinstance(gm, coal.Cylinder):
            shape = g.Shape("cylinder", half=(float(gm.radius), float(gm.radius), float(gm.halfLength)))
        elif isinstance(gm, coal.Box):
            shape = g.Shape("box", half=g.vec3(gm.halfSide))
        elif go.meshPath and hasattr(gm, "vertices") and gm.num_vertices > 0:
            # its hull is built (and a mesh without one refused) for the links a constraint names
            shape = g.Shape("mesh", mesh=str(go.meshPath), scale=g.vec3(go.meshScale))
        else:
            continue
        out.append(Body(go.name, link, go.parentJoint, go.placement, shape))
    return out


def robot_bodies(rm: RobotModel, geom) -> list[Body]:
    """The robot's own bodies: URDF primitives and capsules fitted to meshes (``geom``: the
    collision GeometryModel, None without ``from_urdf``), then the description's bodies."""
    import pinocchio as pin

    from . import geometry as g

    m = rm.model
    out: list[Body] = []
    if geom is not None:
        import coal

        for go in geom.geometryObjects:
            gm = go.geometry
            link = m.frames[go.parentFrame].name
            if isinstance(gm, coal.Sphere):
                shape = g.sphere(gm.radius)
            elif isinstance(gm, (coal.Cylinder, coal.Capsule)):
                h = gm.halfLength
                shape = g.capsule(gm.radius, (0, 0, -h), (0, 0, h))
            elif isinstance(gm, coal.Box):
                shape = g.Shape("box", half=g.vec3(gm.halfSide))
            elif hasattr(gm, "vertices") and gm.num_vertices > 0:  # a mesh: the capsule fitted to its vertices
                shape = g.fit_capsule(np.array(gm.vertices()))
                out.append(Body(go.name, link, go.parentJoint, go.placement, shape, fitted=True))
                continue
            else:
                continue
            out.append(Body(go.name, link, go.parentJoint, go.placement, shape))
    for link, kind, prm, name in rm.spec.collision_bodies:
        if not m.existFrame(link):
            raise ScenarioError(str(rm.spec.file), "collision.bodies", f"{link!r} is not a link of {rm.name}; {did_you_mean(link, [f.name for f in m.frames])}")
        fr = m.frames[m.getFrameId(link)]
        if kind == "sphere":
            shape = g.sphere(float(prm["radius"]), prm.get("center", (0, 0, 0)))
        else:
            shape = g.capsule(float(prm["radius"]), prm["p0"], prm["p1"])
        out.append(Body(name, link, fr.parentJoint, fr.placement, shape))
    _ = pin
    return out
