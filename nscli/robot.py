"""Robot descriptions (``robots/*.yaml``) and the Pinocchio model built from them.

A robot description names a URDF (a file beside the YAML, or a path inside the
installed example-robot-data distribution), the controlled and locked joints, named
frames (aliases such as ``tcp``) and the default posture::

    name: planar4
    urdf: planar4.urdf              # relative to this file
    # erd: panda_description/urdf/panda.urdf   # or inside example-robot-data
    locked_joints: {}               # joint name -> fixed value [rad or m]
    frames: {tcp: tcp}              # alias -> URDF frame (link) name
    default_posture: [0, 0, 0, 0]   # controlled joints, in the order of `joints`
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import sys
import tempfile
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .bodies import Body, convex_bodies, robot_bodies
from .errors import RobotError, ScenarioError, did_you_mean, short
from .loading import read_yaml

ROBOT_DIR_ENV = "NSCLI_ROBOTS"


@functools.lru_cache(maxsize=1)
def erd_share_dir() -> Path:
    """The ``example-robot-data`` share folder of the installed distribution (looked up
    once per process: the wheel's layout first, listing the distribution's files takes ~20-40 ms)."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:
        raise RobotError("example-robot-data is not installed (pip install example-robot-data)") from exc
    known = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))  # its wheel's layout
    if (known / "package.xml").is_file() and (known / "robots").is_dir():
        return known.resolve()
    for f in dist.files or ():  # another layout: search its files (~20 ms)
        if f.name == "package.xml" and "example-robot-data" in f.parts:
            p = Path(str(dist.locate_file(f))).resolve().parent
            if (p / "robots").is_dir():
                return p
    raise RobotError("example-robot-data is installed but its robots/ folder was not found")


def robot_sources(extra: Path | None = None) -> list[tuple[str, Path]]:
    """Folders searched for ``<name>.yaml``, in order, each with where it comes from:
    ``robots/`` beside the scenario (``extra``) or one level up, each folder of
    ``NSCLI_ROBOTS`` (os.pathsep-separated), ``robots/`` of the working directory, and
    last the robots shipped with nscli (package data, :mod:`nscli._data`)."""
    from . import _data

    dirs: list[tuple[str, Path]] = []
    if extra is not None:
        dirs += [("beside the scenario", extra / "robots"), ("beside the scenario", extra.parent / "robots")]
    env = os.environ.get(ROBOT_DIR_ENV)
    if env:
        dirs += [(ROBOT_DIR_ENV, Path(p)) for p in env.split(os.pathsep) if p]
    dirs.append(("./robots", Path.cwd() / "robots"))
    try:
        dirs.append(("shipped", _data.folder("robots")))
    except FileNotFoundError:
        pass
    out: list[tuple[str, Path]] = []
    seen: dict[Path, int] = {}
    for label, d in dirs:
        d = d.resolve()
        if not d.is_dir():
            continue
        if d in seen:  # the same folder reached twice: the shipped label wins (a checkout's robots/)
            if label == "shipped":
                out[seen[d]] = (label, d)
            continue
        seen[d] = len(out)
        out.append((label, d))
    return out


def robot_dirs(extra: Path | None = None) -> list[Path]:
    """Folders searched for ``<name>.yaml``, in order (see :func:`robot_sources`)."""
    return [d for _, d in robot_sources(extra)]


def robot_origins(extra: Path | None = None) -> dict[str, list[tuple[str, Path]]]:
    """Robot name -> every (source, file) that provides it, the one used first."""
    found: dict[str, list[tuple[str, Path]]] = {}
    for label, d in robot_sources(extra):
        for f in sorted(d.glob("*.yaml")):
            found.setdefault(f.stem, []).append((label, f))
    return found


def available_robots(extra: Path | None = None) -> dict[str, Path]:
    """Robot name -> description file, first found wins."""
    return {name: files[0][1] for name, files in robot_origins(extra).items()}


@dataclass(frozen=True)
class RobotSpec:
    """A parsed robot description file."""

    name: str
    file: Path
    urdf: Path
    locked_joints: dict[str, float] = field(default_factory=dict)
    frames: dict[str, str] = field(default_factory=dict)
    default_posture: tuple[float, ...] | None = None
    description: str = ""
    srdf: Path | None = None
    srdf_state: str | None = None
    collision_from_urdf: bool = False
    collision_bodies: tuple = ()  # ((link, kind, params dict), ...) from the description
    bare: bool = False  # a bare URDF of a scenario: its collision geometry if it loads, else none


def load_robot_spec(path: Path) -> RobotSpec:
    """Read and check a robot description file."""
    raw = read_yaml(path, ScenarioError, "robot description")
    if not isinstance(raw, dict):
        raise ScenarioError(str(path), "", "a robot description must be a mapping")
    known = {"name", "urdf", "erd", "srdf", "srdf_state", "locked_joints", "frames", "default_posture",
             "description", "collision"}
    for k in raw:
        if k not in known:
            raise ScenarioError(str(path), str(k), f"unknown key; {did_you_mean(str(k), sorted(known))}")
    _check_types(path, raw)
    if ("urdf" in raw) == ("erd" in raw):
        raise ScenarioError(str(path), "urdf", "give exactly one of `urdf` (a file) or `erd` (a path in example-robot-data)")
    urdf = (path.parent / raw["urdf"]) if "urdf" in raw else erd_share_dir() / str(raw["erd"])
    urdf = urdf.resolve()
    if not urdf.is_file():
        raise ScenarioError(str(path), "urdf" if "urdf" in raw else "erd", f"URDF not found: {urdf.name}")
    posture = raw.get("default_posture")
    srdf = None
    if "srdf" in raw:
        srdf = ((path.parent / raw["srdf"]) if "urdf" in raw else erd_share_dir() / str(raw["srdf"])).resolve()
        if not srdf.is_file():
            raise ScenarioError(str(path), "srdf", f"SRDF not found: {srdf.name}")
    coll = raw.get("collision") or {}
    if not isinstance(coll, dict) or any(k not in ("from_urdf", "bodies") for k in coll):
        raise ScenarioError(str(path), "collision", "must be a mapping with keys from_urdf (bool) and bodies (list)")
    bodies = []
    for i, b in enumerate(coll.get("bodies") or []):
        kinds = [k for k in ("sphere", "capsule") if k in (b or {})]
        if not isinstance(b, dict) or "link" not in b or len(kinds) != 1:
            raise ScenarioError(str(path), f"collision.bodies[{i}]", "needs `link` and one of `sphere: {center, radius}` or `capsule: {p0, p1, radius}`")
        bodies.append((str(b["link"]), kinds[0], dict(b[kinds[0]]), str(b.get("name", f"{b['link']}_{i}"))))
    return RobotSpec(
        name=str(raw.get("name", path.stem)),
        file=path,
        urdf=urdf,
        locked_joints={str(k): float(v) for k, v in (raw.get("locked_joints") or {}).items()},
        frames={str(k): str(v) for k, v in (raw.get("frames") or {}).items()},
        default_posture=tuple(float(x) for x in posture) if posture is not None else None,
        description=str(raw.get("description", "")),
        srdf=srdf,
        srdf_state=str(raw["srdf_state"]) if "srdf_state" in raw else None,
        collision_from_urdf=bool(coll.get("from_urdf", False)),
        collision_bodies=tuple(bodies),
    )


@contextlib.contextmanager
def captured_stderr(into: list[str]):
    """What C/C++ code writes to file descriptor 2 inside the block goes into ``into``."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # no real stderr (a test runner's capture)
        fd = 2
    with tempfile.TemporaryFile() as tmp:
        try:
            saved = os.dup(fd)
        except OSError:
            yield
            return
        sys.stderr.flush()
        os.dup2(tmp.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            into.append(tmp.read(4096).decode("utf-8", "replace"))


def _check_types(path: Path, raw: dict) -> None:
    """The value types of a robot description (before any is used)."""
    def fail(key: str, what: str) -> None:
        raise ScenarioError(str(path), key, f"must be {what}, got {short(raw[key])}")

    def number(x: Any) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)

    for key in ("name", "urdf", "erd", "srdf", "srdf_state", "description"):
        if key in raw and (not isinstance(raw[key], str) or (key != "description" and not raw[key])):
            fail(key, "a non-empty string" if key != "description" else "a string")
    if "default_posture" in raw and not (isinstance(raw["default_posture"], list)
                                         and all(number(x) for x in raw["default_posture"])):
        fail("default_posture", "a list of finite numbers (one per controlled joint)")
    if "locked_joints" in raw and not (isinstance(raw["locked_joints"], dict)
                                       and all(number(v) for v in raw["locked_joints"].values())):
        fail("locked_joints", "a mapping joint name: finite number")
    if "frames" in raw and not (isinstance(raw["frames"], dict)
                                and all(isinstance(v, str) for v in raw["frames"].values())):
        fail("frames", "a mapping alias: URDF frame name")
    coll = raw.get("collision") or {}
    if isinstance(coll, dict) and "from_urdf" in coll and not isinstance(coll["from_urdf"], bool):
        raise ScenarioError(str(path), "collision.from_urdf", f"must be true or false, got {short(coll['from_urdf'])}")
    if isinstance(coll, dict) and not isinstance(coll.get("bodies") or [], list):
        raise ScenarioError(str(path), "collision.bodies", "must be a list of {link, sphere|capsule} bodies")
    for i, b in enumerate(coll.get("bodies") or [] if isinstance(coll, dict) else []):
        if not isinstance(b, dict) or not isinstance(b.get("link"), str):
            raise ScenarioError(str(path), f"collision.bodies[{i}]", "must be a mapping {link, sphere|capsule, name}")
        for kind, need, opt in (("sphere", ("radius",), ("center",)), ("capsule", ("p0", "p1", "radius"), ())):
            if not isinstance(b, dict) or kind not in b:
                continue
            prm, where = b[kind], f"collision.bodies[{i}].{kind}"
            if not isinstance(prm, dict) or any(k not in prm for k in need) or any(k not in need + opt for k in prm):
                raise ScenarioError(str(path), where, "must be a mapping " + ("{radius, center (optional)}"
                                    if kind == "sphere" else "{p0, p1, radius}"))
            for k, v in prm.items():
                ok = (number(v) and v > 0) if k == "radius" else \
                    isinstance(v, list) and len(v) == 3 and all(number(x) for x in v)
                if not ok:
                    raise ScenarioError(str(path), f"{where}.{k}", f"must be {'a number > 0' if k == 'radius' else '3 finite numbers [m]'}, got {short(v)}")


def spec_from_urdf(urdf: Path) -> RobotSpec:
    """A description for a bare URDF given in a scenario (all joints controlled)."""
    return RobotSpec(name=urdf.stem, file=urdf, urdf=urdf.resolve(), collision_from_urdf=True, bare=True)


class RobotModel:
    """The Pinocchio model of the controlled joints of a robot.

    Attributes:
        spec: the description it was built from.
        model: reduced ``pinocchio.Model`` (locked joints removed).
        joint_names: controlled joints in Pinocchio's velocity order.
        frames: every addressable frame name (aliases first) -> Pinocchio frame id.
    """

    def __init__(self, spec: RobotSpec) -> None:
        import pinocchio as pin

        self.spec = spec
        err: list[str] = []
        try:
            with captured_stderr(err):  # urdfdom prints "Error: ..." lines of its own on fd 2
                full = pin.buildModelFromUrdf(str(spec.urdf))
        except Exception as exc:  # pinocchio raises plain ValueError/RuntimeError
            said = " ".join(" ".join(err).split())[:300]
            raise RobotError(f"{spec.urdf.name}: Pinocchio cannot parse the URDF: {short(str(exc), 200)}"
                             + (f" (urdfdom: {said})" if said else "")) from exc
        geom = None
        self.collision_note = ""
        if spec.collision_from_urdf:
            dirs = [str(_package_root()), str(spec.urdf.parent), str(spec.urdf.parent.parent)]
            try:
                with captured_stderr(err):
                    geom = pin.buildGeomFromUrdf(full, str(spec.urdf), pin.COLLISION, package_dirs=dirs)
            except Exception as exc:
                if not spec.bare:
                    raise RobotError(f"{spec.urdf.name}: Pinocchio cannot load the collision geometry: "
                                     f"{short(str(exc), 200)}") from exc
                self.collision_note = f"collision geometry not loaded: {short(str(exc), 200)}"
        names = list(full.names)[1:]
        for j in spec.locked_joints:
            if j not in names:
                raise ScenarioError(str(spec.file), f"locked_joints.{j}", f"not a joint of {spec.name}; {did_you_mean(j, names)}")
        self._full = full
        self._lock: tuple | None = None
        if spec.locked_joints:
            q_lock = pin.neutral(full)
            ids = []
            for j, val in spec.locked_joints.items():
                jid = full.getJointId(j)
                jq = full.joints[jid]
                if jq.nq == 2:  # continuous joint: (cos, sin) of the angle
                    q_lock[jq.idx_q:jq.idx_q + 2] = [np.cos(val), np.sin(val)]
                else:
                    q_lock[jq.idx_q] = val
                ids.append(jid)
            self._lock = (ids, q_lock)
            if geom is not None:
                self.model, (geom,) = pin.buildReducedModel(full, [geom], ids, q_lock)
            else:
                self.model = pin.buildReducedModel(full, ids, q_lock)
        else:
            self.model = full
        m = self.model
        self.joint_names: list[str] = list(m.names)[1:]
        self.nv = m.nv
        for jid in range(1, m.njoints):
            if m.joints[jid].nv != 1 or m.joints[jid].nq not in (1, 2):
                raise RobotError(f"{spec.name}: joint {m.names[jid]!r} has {m.joints[jid].nv} DOF; only 1-DOF joints "
                                 "(revolute, prismatic, continuous) are supported (a fixed base)")
        # continuous joints: Pinocchio's configuration holds (cos, sin) of the angle; nscli's
        # q is the angle of every joint (the plant's, the tasks'): to_pin() converts
        self.continuous = np.array([m.joints[j].nq == 2 for j in range(1, m.njoints)], dtype=bool)
        self._iq = np.array([m.joints[j].idx_q for j in range(1, m.njoints)], dtype=int)
        self.nq = m.nq
        self.frames: dict[str, int] = {}
        for alias, target in spec.frames.items():
            if not m.existFrame(target):
                raise ScenarioError(str(spec.file), f"frames.{alias}", f"{target!r} is not a frame of {spec.urdf.name}; {did_you_mean(target, [f.name for f in m.frames])}")
            self.frames[alias] = m.getFrameId(target)
        for fid, f in enumerate(m.frames):
            self.frames.setdefault(f.name, fid)
        lo, hi = np.array(m.lowerPositionLimit, dtype=float), np.array(m.upperPositionLimit, dtype=float)
        self.lower = np.where(self.continuous, -np.inf, lo[self._iq])  # per joint, in angles (nv,)
        self.upper = np.where(self.continuous, np.inf, hi[self._iq])
        self.effort = np.array(m.effortLimit, dtype=float)
        self.disabled_pairs: set[frozenset[str]] = set()
        self._posture = None
        if spec.srdf is not None:
            self.disabled_pairs, self._posture = _read_srdf(spec, self.joint_names)
        self.bodies = robot_bodies(self, geom)
        self._convex: list[Body] | None = None
        if spec.default_posture is not None and len(spec.default_posture) != self.nv:
            raise ScenarioError(str(spec.file), "default_posture", f"has {len(spec.default_posture)} values; {spec.name} has {self.nv} controlled joints {self.joint_names}")

    @property
    def name(self) -> str:
        return self.spec.name

    def default_posture(self) -> np.ndarray:
        if self.spec.default_posture is not None:
            return np.array(self.spec.default_posture, dtype=float)
        if self._posture is not None:
            return self._posture.copy()
        import pinocchio as pin

        return self.from_pin(np.array(pin.neutral(self.model), dtype=float))

    def to_pin(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration (nq,) of joint angles q (nv,): q itself when nq == nv."""
        if self.nq == self.nv:
            return q
        out = np.empty(self.nq)
        for k in range(self.nv):
            i = self._iq[k]
            if self.continuous[k]:
                out[i], out[i + 1] = np.cos(q[k]), np.sin(q[k])
            else:
                out[i] = q[k]
        return out

    def from_pin(self, qp: np.ndarray) -> np.ndarray:
        """Joint angles (nv,) of a Pinocchio configuration (nq,)."""
        if self.nq == self.nv:
            return qp
        return np.array([np.arctan2(qp[i + 1], qp[i]) if c else qp[i] for i, c in zip(self._iq, self.continuous)])

    def convex_bodies(self) -> list[Body]:
        """The URDF's collision geometry as it is (a constraint's ``geometry: convex``): a mesh
        as the convex hull of its vertices, spheres, boxes, cylinders and capsules as
        themselves; loaded on first use (whatever the description's own bodies are)."""
        if self._convex is None:
            self._convex = convex_bodies(self)
        return self._convex

    def frame_id(self, name: str) -> int:
        return self.frames[name]

    def user_frames(self) -> list[str]:
        """Frame names worth showing: aliases, then links/frames of the URDF."""
        aliases = list(self.spec.frames)
        rest = [f.name for f in self.model.frames if f.name not in aliases and f.name != "universe"]
        return aliases + rest




_MODELS: dict[tuple, RobotModel] = {}


def robot_model(spec: RobotSpec) -> RobotModel:
    """``RobotModel(spec)``, built once per process per description (Pinocchio's URDF and
    geometry parsing is ~50 ms for the Panda) and rebuilt when one of its files changed.
    Nothing downstream modifies a RobotModel (each run's State copies the model)."""
    key = (repr(spec), *(_mtime(f) for f in (spec.file, spec.urdf, spec.srdf)))
    rm = _MODELS.get(key)
    if rm is None:
        rm = _MODELS[key] = RobotModel(spec)
    return rm


def _mtime(path: Path | None) -> int | None:
    try:
        return path.stat().st_mtime_ns if path is not None else None
    except OSError:
        return None


def _package_root() -> Path:
    """Folder that `package://example-robot-data/...` URIs resolve against."""
    try:
        return erd_share_dir().parent
    except RobotError:
        return Path.cwd()


def _read_srdf(spec: RobotSpec, joints: list[str]) -> tuple[set[frozenset[str]], np.ndarray | None]:
    """Disabled collision pairs and the named group state (joint names may carry a robot/ prefix)."""
    import xml.etree.ElementTree as ET

    srdf = spec.srdf
    assert srdf is not None  # the caller reads an SRDF only where the spec has one
    root = ET.parse(srdf).getroot()
    pairs = {frozenset((e.get("link1", ""), e.get("link2", ""))) for e in root.iter("disable_collisions")}
    posture = None
    want = spec.srdf_state
    for gs in root.iter("group_state"):
        if want is not None and gs.get("name") != want:
            continue
        values = {j.get("name", "").split("/")[-1]: float(j.get("value", "0")) for j in gs.iter("joint")}
        if all(j in values for j in joints):
            posture = np.array([values[j] for j in joints])
            break
    if want is not None and posture is None:
        raise ScenarioError(str(spec.file), "srdf_state", f"no group_state {want!r} covering all controlled joints in {srdf.name}")
    return pairs, posture
