"""What Foxglove's 3D panel needs from a run: the kinematic tree, the robot model, the scene.

Builds the message structures that :mod:`nscli.recording.mcap_log` writes, in the
official ``foxglove.*`` JSON schemas (shipped verbatim in ``foxglove_schemas/``, from
the foxglove-sdk repository, MIT licence):

- the kinematic tree as it is: one ``foxglove.FrameTransform`` per link, parent link ->
  child link along the URDF joints (world -> root link), computed from the recorded q
  by Pinocchio's forward kinematics; plus world -> ``obstacle/<name>`` per obstacle
  (moving ones move);
- the robot model as ``foxglove.SceneEntity`` per link, locked to the link's frame: its
  URDF visual meshes embedded (``ModelPrimitive.data``, so no package server is needed),
  and the collision bodies the distance constraints use, the same as the rerun recording
  draws (:func:`nscli.recording.data.recorded_bodies`: spheres, capsules as a cylinder and
  two spheres, boxes; under ``geometry: convex`` the URDF's cylinders as
  ``CylinderPrimitive`` and its meshes as the triangles of coal's convex hull,
  ``TriangleListPrimitive``) as separate ``collision/<link>`` entities;
- the obstacles, each locked to its own frame, physical ones (the plant collides with
  them) in another colour and with the metadata ``physical: true``;
- the nearest-point segment of every distance constraint per step, coloured by its
  activation (green 0 -> red 1, as in the rerun recording).
"""

from __future__ import annotations

import base64
import json
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from .data import hull_in_link, obstacles_of, quaternions, recorded_bodies

WORLD_FRAME = "world"
OFFICIAL = ("foxglove.FrameTransforms", "foxglove.JointStates", "foxglove.SceneUpdate")
MEDIA_TYPES = {".dae": "model/vnd.collada+xml", ".stl": "model/stl", ".obj": "model/obj",
               ".glb": "model/gltf-binary", ".gltf": "model/gltf+json"}
ROBOT_COLOR = {"r": 0.75, "g": 0.75, "b": 0.78, "a": 1.0}
COLLISION_COLOR = {"r": 0.95, "g": 0.55, "b": 0.1, "a": 0.35}
OBSTACLE_COLOR = {"r": 0.59, "g": 0.61, "b": 0.67, "a": 0.65}  # virtual: seen by the controller only
PHYSICAL_COLOR = {"r": 0.72, "g": 0.36, "b": 0.22, "a": 0.9}  # physical: the plant collides with it
ZERO_DURATION = {"sec": 0, "nsec": 0}
#: raw bytes of URDF meshes embedded per log; past it meshes are referenced by their URDF URI
#: (``package://...``, which Foxglove's desktop app resolves through ROS_PACKAGE_PATH)
MESH_BUDGET = 16_000_000


@cache
def official_schema(name: str) -> str:
    """The official JSON schema text of ``foxglove.<Name>`` (shipped verbatim)."""
    file = name.split(".", 1)[1] + ".json"
    return (resources.files(__package__) / "foxglove_schemas" / file).read_text()


def obstacle_frame(name: str) -> str:
    return f"obstacle/{name}"


# --- the kinematic tree --------------------------------------------------------------

def link_tree(robot) -> tuple[list[str], list[int], list[int]]:
    """BODY frames of the robot's Pinocchio model: names, frame ids, parent index (-1: world).

    The parent of a link is its URDF joint's parent link (walking up past links the
    model does not have); links the URDF does not name take the nearest BODY frame up
    Pinocchio's chain of parent frames. So the tree is the URDF's, locked joints included.
    """
    import xml.etree.ElementTree as ET

    import pinocchio as pin

    m = robot.model
    fids = [k for k, f in enumerate(m.frames) if f.type == pin.FrameType.BODY]
    names = [m.frames[k].name for k in fids]
    where = {n: c for c, n in enumerate(names)}
    try:
        urdf_parent = {child.get("link"): parent.get("link")
                       for j in ET.parse(robot.spec.urdf).getroot().iter("joint")
                       if (child := j.find("child")) is not None and (parent := j.find("parent")) is not None}
    except (OSError, ET.ParseError):
        urdf_parent = {}
    parents = []
    for fid, name in zip(fids, names, strict=True):
        if name in urdf_parent:
            p = urdf_parent.get(name)
            seen = {name}
            while p is not None and p not in where and p not in seen:
                seen.add(p)
                p = urdf_parent.get(p)
            parents.append(where.get(p, -1) if p is not None else -1)
            continue
        p = m.frames[fid].parentFrame
        while p != 0 and m.frames[p].name not in where:
            p = m.frames[p].parentFrame
        parents.append(where.get(m.frames[p].name, -1) if p != 0 else -1)
    return names, fids, parents


def tree_transforms(robot, q: np.ndarray) -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
    """Parent -> child transforms of every link along q (N, n).

    Returns parent names, child names, translations (N, L, 3) [m] and quaternions
    (N, L, 4) as x, y, z, w: the child's pose in its parent link's frame.
    """
    import pinocchio as pin

    m = robot.model
    data = m.createData()
    names, fids, parents = link_tree(robot)
    N, L = len(q), len(fids)
    pos = np.zeros((N, L, 3))
    rot = np.zeros((N, L, 3, 3))
    for k in range(N):
        pin.framesForwardKinematics(m, data, robot.to_pin(q[k]))  # continuous joints: (cos, sin)
        for c, fid in enumerate(fids):
            M = data.oMf[fid]
            pos[k, c] = M.translation
            rot[k, c] = M.rotation
    rel_p = pos.copy()
    rel_R = rot.copy()
    for c, p in enumerate(parents):
        if p < 0:
            continue
        Rp = rot[:, p]
        rel_R[:, c] = np.einsum("kji,kjl->kil", Rp, rot[:, c])
        rel_p[:, c] = np.einsum("kji,kj->ki", Rp, pos[:, c] - pos[:, p])
    parent_names = [WORLD_FRAME if p < 0 else names[p] for p in parents]
    return parent_names, names, rel_p, quaternions(rel_R)


def obstacle_poses(ob, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (N, 3) and quaternions (N, 4) of an obstacle's frame over t."""
    R = getattr(ob, "R", np.eye(3))
    P = np.array([np.asarray(ob.pose(float(tk))[1], dtype=float) for tk in t]).reshape(len(t), 3)
    Q = np.tile(quaternions(np.asarray(R, dtype=float)), (len(t), 1))
    return P, Q


def is_moving(ob, t: np.ndarray) -> bool:
    """True when the obstacle's position changes over t."""
    if len(t) < 2:
        return False
    P, _ = obstacle_poses(ob, np.array([t[0], *np.linspace(t[0], t[-1], 50), t[-1]]))
    return bool(np.ptp(P, axis=0).max() > 0.0)


# --- scene entities --------------------------------------------------------------------

def pose(p=(0.0, 0.0, 0.0), q=(0.0, 0.0, 0.0, 1.0)) -> dict:
    return {"position": {a: float(v) for a, v in zip("xyz", p, strict=True)},
            "orientation": {a: float(v) for a, v in zip("xyzw", q, strict=True)}}


def _se3_pose(M) -> dict:
    return pose(np.asarray(M.translation), quaternions(np.asarray(M.rotation)))


def entity(frame: str, eid: str, stamp: dict, **prims) -> dict:
    """A foxglove.SceneEntity with every field the official schema requires."""
    out = {"timestamp": stamp, "frame_id": frame, "id": eid, "lifetime": ZERO_DURATION, "frame_locked": True,
           "metadata": []}
    for key in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        out[key] = prims.get(key, [])
    return out


def _vec(v) -> dict:
    return {a: float(x) for a, x in zip("xyz", v, strict=True)}


def shape_primitives(shape, at: dict, color: dict) -> dict:
    """Scene primitives of a :class:`nscli.geometry.Shape` (capsule: cylinder + 2 spheres)."""
    kind = getattr(shape, "kind", "")
    pm = at
    if kind == "box":
        return {"cubes": [{"pose": pm, "size": _vec(2.0 * np.asarray(shape.half)), "color": color}]}
    if kind == "cylinder":
        r, h = float(shape.half[0]), 2.0 * float(shape.half[2])
        return {"cylinders": [{"pose": pm, "size": _vec((2 * r, 2 * r, h)), "bottom_scale": 1.0, "top_scale": 1.0,
                               "color": color}]}
    if kind == "capsule":
        import pinocchio as pin

        base = pin.XYZQUATToSE3(np.array([*at["position"].values(), *at["orientation"].values()]))
        p0, p1, r = np.asarray(shape.p0, float), np.asarray(shape.p1, float), float(shape.radius)
        d = 2.0 * r
        spheres = [{"pose": _se3_pose(base * pin.SE3(np.eye(3), p)), "size": _vec((d, d, d)), "color": color}
                   for p in ((p0,) if np.allclose(p0, p1) else (p0, p1))]
        out: dict = {"spheres": spheres}
        length = float(np.linalg.norm(p1 - p0))
        if length > 0:
            z = (p1 - p0) / length
            R = _rot_z_to(z)
            out["cylinders"] = [{"pose": _se3_pose(base * pin.SE3(R, 0.5 * (p0 + p1))), "size": _vec((d, d, length)),
                                 "bottom_scale": 1.0, "top_scale": 1.0, "color": color}]
        return out
    if kind == "mesh" and getattr(shape, "mesh", None):
        model = mesh_model(Path(shape.mesh), pm, tuple(getattr(shape, "scale", (1.0, 1.0, 1.0))), color)
        return {"models": [model]} if model else {}
    return {}


def body_primitives(shape, rel, color: dict) -> dict:
    """Scene primitives of a robot body posed by ``rel`` (pinocchio.SE3) in its link's frame: a
    mesh as the triangles of the convex hull its distances use (vertices in the link's frame,
    :func:`~nscli.recording.data.hull_in_link`), any other shape by :func:`shape_primitives`."""
    if getattr(shape, "kind", "") == "mesh" and getattr(shape, "mesh", None):
        V, T = hull_in_link(shape, rel)
        return {"triangles": [{"pose": pose(), "points": [_vec(v) for v in V.tolist()], "color": color,
                               "colors": [], "indices": T.reshape(-1).tolist()}]}
    return shape_primitives(shape, _se3_pose(rel), color)


def _rot_z_to(z: np.ndarray) -> np.ndarray:
    """A rotation matrix whose third column is the unit vector z."""
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def mesh_model(path: Path, at: dict, scale, color: dict, url: str = "") -> dict | None:
    """A ModelPrimitive with the mesh file embedded, or (``url`` given) referencing ``url``.

    None if the file is unreadable or of a type Foxglove does not load."""
    media = MEDIA_TYPES.get(path.suffix.lower())
    if media is None:
        return None
    if url:
        return {"pose": at, "scale": _vec(scale), "color": color, "override_color": False, "url": url,
                "media_type": media, "data": ""}
    try:
        raw = path.read_bytes()
    except OSError:
        return None
    return {"pose": at, "scale": _vec(scale), "color": color, "override_color": False, "url": "",
            "media_type": media, "data": base64.b64encode(raw).decode()}


def _floats(text: str | None, n: int, default: float = 0.0) -> list[float]:
    vals = [float(x) for x in (text or "").split()]
    return vals if len(vals) == n else [default] * n


def _resolve(uri: str, urdf: Path) -> Path:
    """A URDF mesh filename: ``package://`` against example-robot-data's share folder, else relative to the URDF."""
    from ..robot import _package_root

    if uri.startswith("package://"):
        return _package_root() / uri[len("package://"):]
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    return (urdf.parent / uri) if not Path(uri).is_absolute() else Path(uri)


def visual_entities(robot, stamp: dict) -> list[dict]:
    """One entity per URDF link with its ``<visual>`` geometry (meshes embedded, primitives), link-locked.

    Read from the URDF itself (no mesh is parsed here: the files are embedded as they are)."""
    import xml.etree.ElementTree as ET

    import pinocchio as pin

    from .. import geometry as g

    urdf = Path(robot.spec.urdf)
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError):
        return []
    out = []
    budget = MESH_BUDGET
    for link in root.iter("link"):
        prims: dict[str, list] = {}
        for vis in link.iter("visual"):
            org = vis.find("origin")
            xyz = _floats(org.get("xyz") if org is not None else None, 3)
            rpy = _floats(org.get("rpy") if org is not None else None, 3)
            at = _se3_pose(pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz)))
            geo = vis.find("geometry")
            if geo is None or len(geo) == 0:
                continue
            shape, el = None, geo[0]
            if el.tag == "mesh":
                uri, path = el.get("filename", ""), _resolve(el.get("filename", ""), urdf)
                size = path.stat().st_size if path.is_file() else 0
                embed = size <= budget
                budget -= size if embed else 0
                model = mesh_model(path, at, _floats(el.get("scale"), 3, 1.0), ROBOT_COLOR,
                                   "" if embed else (uri if "://" in uri else path.resolve().as_uri()))
                if model is not None:
                    prims.setdefault("models", []).append(model)
                continue
            if el.tag == "box":
                shape = g.Shape("box", half=g.vec3(0.5 * v for v in _floats(el.get("size"), 3)))
            elif el.tag == "cylinder":
                r, h = float(el.get("radius", 0)), float(el.get("length", 0))
                shape = g.Shape("cylinder", half=(r, r, 0.5 * h))
            elif el.tag == "sphere":
                shape = g.sphere(float(el.get("radius", 0)))
            if shape is not None:
                for key, items in shape_primitives(shape, at, ROBOT_COLOR).items():
                    prims.setdefault(key, []).extend(items)
        if prims:
            out.append(entity(link.get("name", ""), f"robot/{link.get('name', '')}", stamp, **prims))
    return out


def robot_entities(sc, stamp: dict) -> list[dict]:
    """Visual geometry (one entity per link) and the collision bodies of the scenario's distance
    constraints (``collision/<link>``), link-locked."""
    out = visual_entities(sc.robot, stamp)
    coll: dict[str, dict] = {}
    for link, body, rel in recorded_bodies(sc):
        for key, items in body_primitives(body.shape, rel, COLLISION_COLOR).items():
            coll.setdefault(link, {}).setdefault(key, []).extend(items)
    out += [entity(link, f"collision/{link}", stamp, **prims) for link, prims in coll.items()]
    return out


def obstacle_entities(sc, stamp: dict) -> list[dict]:
    """One entity per obstacle, locked to its frame; ``physical`` (the plant collides with it)
    in its colour and its metadata, as the rerun recording has it."""
    out = []
    for ob in obstacles_of(sc):
        phys = bool(getattr(ob, "physical", False))
        e = entity(obstacle_frame(ob.name), f"obstacle/{ob.name}", stamp,
                   **shape_primitives(ob.shape, pose(), PHYSICAL_COLOR if phys else OBSTACLE_COLOR))
        e["metadata"] = [{"key": "physical", "value": "true" if phys else "false"}]
        out.append(e)
    return out


def scene_update(entities: list[dict]) -> bytes:
    return json.dumps({"deletions": [], "entities": entities}, allow_nan=False).encode()


def urdf_text(robot) -> str:
    return Path(robot.spec.urdf).read_text()
