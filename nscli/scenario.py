"""Scenario files (YAML, ``schema: 1``): loading, validation, defaults.

Everything is checked when the file is loaded, before anything runs; a bad value raises
:class:`~nscli.errors.ScenarioError` naming the file, the key path and what would be
valid. The loader returns a :class:`Scenario` whose ``resolved`` dict is the file with
every default filled in (it is stored with the results).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import activation as act_mod
from . import geometry, sanity
from .activation import Activation
from .errors import NscliError, ScenarioError, did_you_mean, short
from .loading import read_yaml
from .projectors import METHODS, Continuous, DampedLeastSquares, Discontinuous, Projector
from .robot import RobotModel, available_robots, load_robot_spec, spec_from_urdf
from .schedule import Event, Schedule, ScheduleError
from .tasks import KINDS, CartesianTask, Collision, JointLimit, JointTask, Manipulability, SelfCollision, Task
from .tasks.base import Compliance
from .tasks.cartesian import AXES, ORIENTATION_AXES, POSITION_AXES
from .trajectory import Reference
from .world import Obstacle
from .writing import folder_name_problem

SCHEMA = 1
_MISSING = object()

TOP_KEYS = {"schema", "name", "description", "robot", "sim", "world", "tasks", "schedule", "projector", "controller",
            "metrics"}
OBSTACLE_KINDS = ("box", "sphere", "capsule", "cylinder", "mesh")
KIND_AXES = {
    "cartesian_position": POSITION_AXES,
    "cartesian_orientation": ORIENTATION_AXES,
    "cartesian_pose": POSITION_AXES + ORIENTATION_AXES,
}
COMMON_TASK_KEYS = {"name", "kind", "stiffness", "damping", "level"}
TASK_KEYS = {
    "cartesian_position": {"frame", "axes", "target", "trajectory"},
    "cartesian_orientation": {"frame", "axes", "target", "trajectory"},
    "cartesian_pose": {"frame", "axes", "target", "trajectory"},
    "joint": {"joints", "target", "trajectory"},
    "joint_limit": {"joint", "activation"},
    "manipulability": {"of", "activation"},
    "collision": {"links", "obstacles", "activation", "smoothing"},
    "self_collision": {"links", "other", "activation", "smoothing"},
}


@dataclass(frozen=True)
class SimSpec:
    dt: float  # [s]
    duration: float  # [s]
    gravity: tuple[float, float, float]  # [m/s^2]
    max_joint_velocity: float  # [rad/s]; faster means the run diverged
    torque_limits: bool = True  # saturate the applied torque at the URDF effort limits

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))


@dataclass(frozen=True)
class ProjectorSpec:
    method: str
    weighting: str  # dynamic | identity
    shape: str  # cubic | linear
    epsilon: float
    damping: float
    singular: Activation  # continuous: A_des(sigma)

    def build(self) -> Projector:
        if self.method == "continuous":
            return Continuous(self.singular)
        if self.method == "discontinuous":
            return Discontinuous(self.epsilon)
        return DampedLeastSquares(self.damping)


@dataclass(frozen=True)
class ControllerSpec:
    coriolis_compensation: bool
    gravity_compensation: bool


@dataclass(frozen=True)
class MetricsSpec:
    settle_tol: float
    torque_rate_limit: float  # [Nm/s]


@dataclass
class Scenario:
    """A validated scenario; ``tasks`` are built against ``robot``."""

    file: str
    name: str
    description: str
    robot: RobotModel
    q0: np.ndarray
    sim: SimSpec
    tasks: list[Task]
    projector: ProjectorSpec
    controller: ControllerSpec
    metrics: MetricsSpec
    resolved: dict[str, Any]
    world: list[Obstacle] = field(default_factory=list)
    schedule: Schedule | None = None
    levels: list[int] = field(default_factory=list)  # level of each task; equal numbers share a level
    accuracy: Any = None  # nscli.accuracy.Accuracy of sim.dt, set by the loader

    @property
    def method(self) -> str:
        return self.projector.method


class _Reader:
    """Typed access to a YAML node that fills defaults into the resolved copy."""

    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, path: str, msg: str) -> None:
        raise ScenarioError(self.file, path, msg)

    def mapping(self, node: Any, path: str, known: set[str]) -> dict:
        if not isinstance(node, dict):
            self.fail(path, f"must be a mapping with keys {sorted(known)}, got {type(node).__name__}")
        for k in node:
            if k not in known:
                self.fail(f"{path}.{k}" if path else str(k), f"unknown key; {did_you_mean(str(k), sorted(known))}")
        return node

    def get(self, node: dict, key: str, path: str, default: Any = _MISSING) -> Any:
        if key not in node or node[key] is None:
            if default is _MISSING:
                self.fail(_join(path, key), "is required")
            node[key] = copy.deepcopy(default)
        return node[key]

    def number(self, node, key, path, default=_MISSING, *, positive=False, nonneg=False) -> float:
        v = self.get(node, key, path, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(_join(path, key), f"must be a finite number, got {short(v)}")
        if positive and v <= 0:
            self.fail(_join(path, key), f"must be > 0, got {short(v)}")
        if nonneg and v < 0:
            self.fail(_join(path, key), f"must be >= 0, got {short(v)}")
        return float(v)

    def vector(self, node, key, path, length=None, default=_MISSING, *, nonneg=False, what="") -> np.ndarray:
        v = self.get(node, key, path, default)
        p = _join(path, key)
        if not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            self.fail(p, f"must be a list of numbers, got {short(v)}")
        if length is not None and len(v) != length:
            self.fail(p, f"has {len(v)} values, expected {length}{what}")
        arr = np.array(v, dtype=float)
        if not np.all(np.isfinite(arr)):
            self.fail(p, "values must be finite")
        if nonneg and np.any(arr < 0):
            self.fail(p, f"values must be >= 0, got {v}")
        return arr

    def gains(self, node, key, path, dim, default=_MISSING, what="") -> np.ndarray:
        """A scalar (same for every coordinate) or one value per coordinate, >= 0."""
        v = self.get(node, key, path, default)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if v < 0 or not math.isfinite(v):
                self.fail(_join(path, key), f"must be >= 0, got {short(v)}")
            return np.full(dim, float(v))
        return self.vector(node, key, path, dim, nonneg=True, what=what)

    def choice(self, node, key, path, choices, default=_MISSING) -> str:
        v = self.get(node, key, path, default)
        if v not in choices:
            self.fail(_join(path, key), f"{short(v)} is not valid; {did_you_mean(str(v), list(choices))}")
        return str(v)

    def boolean(self, node, key, path, default=_MISSING) -> bool:
        v = self.get(node, key, path, default)
        if not isinstance(v, bool):
            self.fail(_join(path, key), f"must be true or false, got {short(v)}")
        return v

    def string(self, node, key, path, default=_MISSING) -> str:
        v = self.get(node, key, path, default)
        if not isinstance(v, str) or not v:
            self.fail(_join(path, key), f"must be a non-empty string, got {short(v)}")
        return v


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read, validate and build a scenario file; ``overrides`` maps key paths to values."""
    path = Path(path)
    raw = read_yaml(path, ScenarioError, "scenario file")
    if overrides and not isinstance(raw, dict):  # before --duration/--method are applied into it
        _Reader(str(path)).mapping(raw, "", TOP_KEYS)
    for key, value in (overrides or {}).items():
        raw = set_key(raw, key, value, str(path))
    return load_dict(raw, str(path), base=path.parent)


def set_key(raw: Any, key: str, value: Any, file: str = "<overrides>") -> Any:
    """Set a dotted key path (``projector.method``, ``tasks.0.stiffness``, ``tasks.tcp.damping``)."""
    raw = copy.deepcopy(raw) if raw is not None else {}
    parts = key.split(".")
    node = raw
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            idx = _list_index(node, part, file, ".".join(parts[:i]))
            if last:
                node[idx] = value
            else:
                node = node[idx]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise ScenarioError(file, ".".join(parts[:i]), f"is {short(node)} (a {type(node).__name__}), not a "
                                f"mapping, so {key} cannot be set; fix the file's structure first")
    return raw


def get_key(raw: Any, key: str) -> Any:
    """The value at a dotted key path (set_key syntax); KeyError if absent."""
    node = raw
    for part in key.split("."):
        if isinstance(node, list):
            if part.lstrip("-").isdigit() and -len(node) <= int(part) < len(node):
                node = node[int(part)]
                continue
            names = [it.get("name") if isinstance(it, dict) else None for it in node]
            if part not in names:
                raise KeyError(key)
            node = node[names.index(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise KeyError(key)
    return node


def _list_index(node: list, part: str, file: str, path: str) -> int:
    if part.lstrip("-").isdigit():
        idx = int(part)
        if -len(node) <= idx < len(node):
            return idx
        raise ScenarioError(file, path, f"index {idx} out of range (0..{len(node) - 1})")
    names = [item.get("name") for item in node if isinstance(item, dict)]
    if part in names:
        return names.index(part)
    raise ScenarioError(file, path, f"no item named {part!r}; {did_you_mean(part, [str(n) for n in names])}")


def load_dict(raw: Any, file: str, base: Path | None = None) -> Scenario:
    """Validate a scenario given as a dict (``file`` names it in errors)."""
    rd = _Reader(file)
    raw = copy.deepcopy(raw)
    top = rd.mapping(raw, "", TOP_KEYS)
    schema = rd.get(top, "schema", "")
    if not isinstance(schema, int) or isinstance(schema, bool):
        rd.fail("schema", f"must be an integer, got {schema!r}")
    if schema > SCHEMA:
        rd.fail("schema", f"version {schema} is newer than this nscli understands ({SCHEMA}); upgrade nscli")
    if schema < 1:
        rd.fail("schema", f"must be {SCHEMA}")
    given = top.get("name") is not None
    name = rd.string(top, "name", "", Path(file).stem)
    bad_name = folder_name_problem(name)
    if bad_name:
        rd.fail("name", bad_name + ("" if given else " (the default, from the file name; give a `name:`)"))
    description = str(rd.get(top, "description", "", ""))

    robot = _robot(rd, top, base)
    rnode = top["robot"]
    q0 = rd.vector(rnode, "q0", "robot", robot.nv, default=robot.default_posture().tolist(),
                   what=f" (one per controlled joint of {robot.name}: {robot.joint_names})")

    snode = rd.mapping(rd.get(top, "sim", "", {}), "sim",
                       {"dt", "duration", "gravity", "max_joint_velocity", "torque_limits", "allow_coarse"})
    allow_coarse = rd.boolean(snode, "allow_coarse", "sim") if "allow_coarse" in snode else False  # not filled in
    dt = rd.number(snode, "dt", "sim", 0.001, positive=True)
    duration = rd.number(snode, "duration", "sim", 2.0, positive=True)
    if duration < dt:
        rd.fail("sim.duration", f"must be at least one step (dt = {dt})")
    sim = SimSpec(
        dt, duration,
        tuple(rd.vector(snode, "gravity", "sim", 3, [0.0, 0.0, -9.81]).tolist()),  # type: ignore[arg-type]
        rd.number(snode, "max_joint_velocity", "sim", 100.0, positive=True),
        rd.boolean(snode, "torque_limits", "sim", True),
    )

    pnode = rd.mapping(rd.get(top, "projector", "", {}), "projector",
                       {"method", "weighting", "shape", "epsilon", "damping", "singular"})
    method = rd.choice(pnode, "method", "projector", list(METHODS), "continuous")
    shape = rd.choice(pnode, "shape", "projector", list(act_mod.SHAPES), "cubic")
    sing = rd.mapping(rd.get(pnode, "singular", "projector", {}), "projector.singular", {"start", "full"})
    s0 = rd.number(sing, "start", "projector.singular", 0.0, nonneg=True)
    s1 = rd.number(sing, "full", "projector.singular", 0.01, positive=True)
    if s1 <= s0:
        rd.fail("projector.singular.full", f"must be greater than start ({s0})")
    proj = ProjectorSpec(
        method,
        rd.choice(pnode, "weighting", "projector", ["dynamic", "identity"], "dynamic"),
        shape,
        rd.number(pnode, "epsilon", "projector", 1e-4, positive=True),
        rd.number(pnode, "damping", "projector", 0.05, positive=True),
        Activation(s0, s1, shape),
    )

    cnode = rd.mapping(rd.get(top, "controller", "", {}), "controller", {"coriolis_compensation", "gravity_compensation"})
    controller = ControllerSpec(
        rd.boolean(cnode, "coriolis_compensation", "controller", False),
        rd.boolean(cnode, "gravity_compensation", "controller", True),
    )
    mnode = rd.mapping(rd.get(top, "metrics", "", {}), "metrics", {"settle_tol", "torque_rate_limit"})
    metrics = MetricsSpec(
        rd.number(mnode, "settle_tol", "metrics", 1e-3, positive=True),
        rd.number(mnode, "torque_rate_limit", "metrics", 1000.0, positive=True),
    )

    world = _world(rd, top, base)
    tasks = _tasks(rd, top, robot, shape, world)
    if controller.coriolis_compensation and sum(not t.is_constraint for t in tasks) < 2:
        rd.fail("controller.coriolis_compensation", "needs at least two regular (non-constraint) levels")
    levels = _levels(rd, top["tasks"])
    schedule = _schedule(rd, top, tasks, proj, sim)
    if schedule is not None and len(set(levels)) < len(levels):
        rd.fail("schedule", "tasks sharing a level (`level:`) cannot be combined with a schedule yet")
    if schedule is not None and controller.coriolis_compensation:
        rd.fail("controller.coriolis_compensation", "cannot be combined with a `schedule` (2013 assumes a fixed hierarchy)")
    sc = Scenario(file, name, description, robot, q0, sim, tasks, proj, controller, metrics, raw, world, schedule,
                  levels)
    sc.accuracy = sanity.check(sc, allow_coarse)  # q0 in the joint limits, step count, time step (nscli.sanity)
    return sc


def _levels(rd: _Reader, items: list) -> list[int]:
    """Level of each task: `level: N` (tasks with equal N share a level), else the next one."""
    out: list[int] = []
    for i, node in enumerate(items):
        prev = out[-1] if out else 0
        if "level" in node:
            lv = node["level"]
            if not isinstance(lv, int) or isinstance(lv, bool) or lv < max(prev, 1):
                rd.fail(f"tasks[{i}].level", f"must be an integer >= {max(prev, 1)} (tasks are listed in priority "
                                             f"order; equal numbers share a level), got {lv!r}")
            out.append(lv)
        else:
            out.append(prev + 1)
    return out


def _schedule(rd: _Reader, top: dict, tasks: list[Task], proj: ProjectorSpec, sim: SimSpec) -> Schedule | None:
    items = rd.get(top, "schedule", "", [])
    if not isinstance(items, list):
        rd.fail("schedule", "must be a list of events")
    if not items:
        return None
    names = [t.name for t in tasks]
    actions = ("activate", "deactivate", "swap", "move", "set")
    events: list[Event] = []
    for k, node in enumerate(items):
        path = f"schedule[{k}]"
        if not isinstance(node, dict):
            rd.fail(path, f"must be a mapping: at, over and one of {list(actions)}")
        rd.mapping(node, path, {"at", "when", "over", *actions})
        act = [a for a in actions if a in node]
        if len(act) != 1:
            rd.fail(path, f"give exactly one of {list(actions)}")
        kind = act[0]
        if ("at" in node) == ("when" in node):
            rd.fail(path, "give exactly one of `at` (a time [s]) or `when` (a condition, e.g. "
                          "{task: table_avoidance, activation_above: 0.5})")
        when = None
        if "when" in node:
            wp = f"{path}.when"
            conds = ("activation_above", "activation_below", "z_above", "z_below")
            w = rd.mapping(node["when"], wp, {"task", *conds})
            wname = rd.string(w, "task", wp)
            if wname not in names:
                rd.fail(f"{wp}.task", f"{wname!r} is not a task of this scenario; {did_you_mean(wname, names)}")
            given = [c for c in conds if c in w]
            if len(given) != 1:
                rd.fail(wp, f"give exactly one of {list(conds)}")
            quantity, op = given[0].split("_")
            when = (names.index(wname), quantity, op, rd.number(w, given[0], wp))
            at = float("nan")
        else:
            at = rd.number(node, "at", path, nonneg=True)
        over = rd.number(node, "over", path, 0.0, nonneg=True)
        val = node[kind]

        def task_index(name, p):
            if name not in names:
                rd.fail(p, f"{name!r} is not a task of this scenario; {did_you_mean(str(name), names)}")
            return names.index(name)

        level, changes = None, {}
        if kind in ("activate", "deactivate"):
            idx = (task_index(val, f"{path}.{kind}"),)
        elif kind == "swap":
            if not isinstance(val, list) or len(val) != 2 or val[0] == val[1]:
                rd.fail(f"{path}.swap", "must name two different tasks, e.g. [rotation, joint1]")
            idx = (task_index(val[0], f"{path}.swap[0]"), task_index(val[1], f"{path}.swap[1]"))
        elif kind == "move":
            m = rd.mapping(val, f"{path}.move", {"task", "level"})
            idx = (task_index(rd.string(m, "task", f"{path}.move"), f"{path}.move.task"),)
            lv = rd.get(m, "level", f"{path}.move")
            if not isinstance(lv, int) or isinstance(lv, bool) or lv < 1:
                rd.fail(f"{path}.move.level", f"must be a level number >= 1 (1 = highest), got {lv!r}")
            level = lv - 1
        else:
            m = rd.mapping(val, f"{path}.set", {"task", "target", "stiffness", "damping"})
            ti = task_index(rd.string(m, "task", f"{path}.set"), f"{path}.set.task")
            task = tasks[ti]
            if not isinstance(task, Compliance):
                rd.fail(f"{path}.set.task", f"{task.name!r} is a constraint; `set` changes targets and gains of regular tasks")
            idx = (ti,)
            if "target" in m:
                changes["target"] = Reference.constant(rd.vector(m, "target", f"{path}.set", task.reference.dim))
            for g in ("stiffness", "damping"):
                if g in m:
                    changes[g] = rd.gains(m, g, f"{path}.set", task.dim)
            if not changes:
                rd.fail(f"{path}.set", "give at least one of target, stiffness, damping")
        if events and when is None and events[-1].when is None and at < events[-1].end - 1e-12:
            rd.fail(f"{path}.at", f"starts at {at:g} s, inside the window of schedule[{k - 1}] (until {events[-1].end:g} s); "
                                  "events must come in time order without overlapping")
        events.append(Event(k, kind, at, over, idx, level, changes, when))
    try:
        sched = Schedule(events, len(tasks), proj.method == "continuous", proj.shape, tasks)
    except ScheduleError as exc:
        rd.fail(f"schedule[{exc.index}].{exc.key}", exc.message)
    return sched


def _robot(rd: _Reader, top: dict, base: Path | None) -> RobotModel:
    rnode = rd.mapping(rd.get(top, "robot", ""), "robot", {"name", "urdf", "q0"})
    if ("name" in rnode) == ("urdf" in rnode):
        rd.fail("robot", "give exactly one of `name` (a robot of robots/) or `urdf` (a file)")
    try:
        if "urdf" in rnode:
            urdf = (base or Path.cwd()) / str(rnode["urdf"])
            if not urdf.is_file():
                rd.fail("robot.urdf", f"file not found: {rnode['urdf']}")
            return RobotModel(spec_from_urdf(urdf))
        name = rd.string(rnode, "name", "robot")
        robots = available_robots(base)
        if name not in robots:
            rd.fail("robot.name", f"{name!r} is not a known robot; {did_you_mean(name, sorted(robots))}")
        return RobotModel(load_robot_spec(robots[name]))
    except ScenarioError:
        raise
    except NscliError as exc:
        rd.fail("robot", str(exc))
    raise AssertionError  # unreachable


def _world(rd: _Reader, top: dict, base: Path | None) -> list[Obstacle]:
    import pinocchio as pin

    items = rd.get(top, "world", "", [])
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
        rd.mapping(node, path, {"name", "kind", "position", "trajectory", "rpy"} | extra)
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
        ref = _reference(rd, node, path, 3, " (x, y, z [m])") if "trajectory" in node else \
            Reference.constant(rd.vector(node, "position", path, 3))
        rpy = rd.vector(node, "rpy", path, 3, [0.0, 0.0, 0.0])
        out.append(Obstacle(name, shp, pin.rpy.rpyToMatrix(*rpy), ref))
    return out


def _bodies_on(rd: _Reader, node: dict, key: str, path: str, robot: RobotModel):
    links = rd.get(node, key, path)
    with_bodies = sorted({b.link for b in robot.bodies})
    if not isinstance(links, list) or not links:
        rd.fail(f"{path}.{key}", f"must be a non-empty list of links; links with collision bodies: {with_bodies or ['<none>']}")
    out = []
    for j, ln in enumerate(links):
        bs = [b for b in robot.bodies if b.link == ln]
        if not bs:
            rd.fail(f"{path}.{key}[{j}]", f"{ln!r} has no collision body in {robot.name}; {did_you_mean(str(ln), with_bodies or ['<none>'])}")
        out += bs
    return out


def _collision(rd: _Reader, node: dict, path: str, kind: str, name: str, robot: RobotModel, shape: str,
               world: list[Obstacle]) -> Task:
    K = rd.number(node, "stiffness", path, nonneg=True)
    D = rd.number(node, "damping", path, nonneg=True)
    activation = _activation(rd, node, path, shape, kind)
    kappa = rd.number(node, "smoothing", path, 0.001, nonneg=True)
    bodies = _bodies_on(rd, node, "links", path, robot)
    if kind == "collision":
        names = [o.name for o in world]
        wanted = rd.get(node, "obstacles", path, list(names))
        if not isinstance(wanted, list) or not wanted:
            rd.fail(f"{path}.obstacles", f"must be a non-empty list of world obstacle names; world has {names or ['<none>']}")
        for j, w in enumerate(wanted):
            if w not in names:
                rd.fail(f"{path}.obstacles[{j}]", f"{w!r} is not in `world`; {did_you_mean(str(w), names or ['<none>'])}")
        return Collision(name, bodies, [o for o in world if o.name in wanted], activation, K, D, kappa)
    other = _bodies_on(rd, node, "other", path, robot)
    pairs = [(a, b) for a in bodies for b in other
             if a is not b and a.link != b.link and frozenset((a.link, b.link)) not in robot.disabled_pairs]
    if not pairs:
        rd.fail(f"{path}.other", "no body pair left to check (same links, or all pairs disabled in the SRDF)")
    return SelfCollision(name, pairs, activation, K, D, kappa)


def _tasks(rd: _Reader, top: dict, robot: RobotModel, shape: str, world: list[Obstacle]) -> list[Task]:
    items = rd.get(top, "tasks", "")
    if not isinstance(items, list) or not items:
        rd.fail("tasks", "must be a non-empty list (the first entry is the highest priority level)")
    tasks: list[Task | None] = []
    names: list[str] = []
    deferred: list[tuple[int, dict, str, str]] = []
    for i, node in enumerate(items):
        path = f"tasks[{i}]"
        if not isinstance(node, dict):
            rd.fail(path, "must be a mapping with at least `name` and `kind`")
        kind = rd.choice(node, "kind", path, list(KINDS))
        rd.mapping(node, path, COMMON_TASK_KEYS | TASK_KEYS[kind])
        name = rd.string(node, "name", path)
        if name in names:
            rd.fail(f"{path}.name", f"{name!r} is used by tasks[{names.index(name)}] already; names must be unique")
        names.append(name)
        if kind == "manipulability":  # refers to another task: built once all others exist
            tasks.append(None)
            deferred.append((i, node, path, name))
        elif kind in ("collision", "self_collision"):
            tasks.append(_collision(rd, node, path, kind, name, robot, shape, world))
        else:
            tasks.append(_task(rd, node, path, kind, name, robot, shape))
    cart = {t.name: t for t in tasks if isinstance(t, CartesianTask)}
    for i, node, path, name in deferred:
        K = rd.number(node, "stiffness", path, nonneg=True)
        D = rd.number(node, "damping", path, nonneg=True)
        activation = _activation(rd, node, path, shape, "manipulability")
        of = rd.string(node, "of", path)
        if of not in cart:
            rd.fail(f"{path}.of", f"{of!r} is not a Cartesian task of this scenario; {did_you_mean(of, list(cart) or ['<none>'])}")
        tasks[i] = Manipulability(name, cart[of], activation, K, D)
    return [t for t in tasks if t is not None]


def _task(rd, node, path, kind, name, robot: RobotModel, shape) -> Task:
    n = robot.nv
    if kind in KIND_AXES:
        frame = rd.string(node, "frame", path)
        if frame not in robot.frames:
            rd.fail(f"{path}.frame", f"{frame!r} is not a frame of {robot.name}; {did_you_mean(frame, robot.user_frames())}")
        allowed = KIND_AXES[kind]
        axes = rd.get(node, "axes", path, list(allowed))
        if not isinstance(axes, list) or not axes or not all(isinstance(a, str) for a in axes) \
                or len(set(axes)) != len(axes) or any(a not in allowed for a in axes):
            rd.fail(f"{path}.axes", f"must be a non-empty list of distinct axes from {list(allowed)}, got {short(axes)}")
        rows = sorted(AXES[a] for a in axes)
        npos = sum(r < 3 for r in rows)
        ref_dim = npos + (3 if any(r >= 3 for r in rows) else 0)
        parts = [f"{npos} position value(s) for {[a for a in POSITION_AXES if a in axes]} [m]"] if npos else []
        parts += ["roll, pitch, yaw [rad]"] if ref_dim > npos else []
        what = " (" + " + ".join(parts) + ")"
        ref = _reference(rd, node, path, ref_dim, what)
        K = rd.gains(node, "stiffness", path, len(rows), what=f" (one per axis {axes})")
        D = rd.gains(node, "damping", path, len(rows), what=f" (one per axis {axes})")
        return CartesianTask(name, kind, robot.frame_id(frame), rows, K, D, ref)
    if kind == "joint":
        joints = rd.get(node, "joints", path, list(robot.joint_names))
        if not isinstance(joints, list) or not joints:
            rd.fail(f"{path}.joints", "must be a non-empty list of joint names")
        for j, jn in enumerate(joints):
            if jn not in robot.joint_names:
                rd.fail(f"{path}.joints[{j}]", f"{jn!r} is not a controlled joint of {robot.name}; {did_you_mean(str(jn), robot.joint_names)}")
        idx = [robot.joint_names.index(j) for j in joints]
        ref = _reference(rd, node, path, len(idx), f" (one per joint {joints})")
        K = rd.gains(node, "stiffness", path, len(idx), what=f" (one per joint {joints})")
        D = rd.gains(node, "damping", path, len(idx), what=f" (one per joint {joints})")
        return JointTask(name, n, idx, K, D, ref)
    K = rd.number(node, "stiffness", path, nonneg=True)
    D = rd.number(node, "damping", path, nonneg=True)
    activation = _activation(rd, node, path, shape, kind)
    if kind == "joint_limit":  # the only other constraint kind built here
        jn = rd.string(node, "joint", path)
        if jn not in robot.joint_names:
            rd.fail(f"{path}.joint", f"{jn!r} is not a controlled joint of {robot.name}; {did_you_mean(jn, robot.joint_names)}")
        return JointLimit(name, n, robot.joint_names.index(jn), activation, K, D)
    raise AssertionError(kind)


def _activation(rd: _Reader, node: dict, path: str, shape: str, kind: str) -> Activation:
    p = f"{path}.activation"
    a = rd.mapping(rd.get(node, "activation", path), p,
                   {"start", "full", "n_max", "direction", "shape", "torque_rate_max", "z_rate_max", "tau_sec_max"})
    shape = rd.choice(a, "shape", p, list(act_mod.SHAPES), shape)
    has = {k for k in ("start", "full", "n_max", "torque_rate_max") if k in a}
    if has == {"start", "full"}:
        s, f = rd.number(a, "start", p), rd.number(a, "full", p)
        if s == f:
            rd.fail(f"{p}.full", "must differ from start")
        if "direction" in a:
            d = rd.choice(a, "direction", p, ["increasing", "decreasing"])
            if (d == "increasing") != (f > s):
                rd.fail(f"{p}.direction", f"{d!r} contradicts start={s} and full={f}")
        return Activation(s, f, shape)
    one = has & {"start", "full"}
    rate = has & {"n_max", "torque_rate_max"}
    if len(one) != 1 or len(rate) != 1:
        rd.fail(p, "give {start, full}, or one of start/full with n_max (N'_max), or one of start/full with "
                   "torque_rate_max, z_rate_max and tau_sec_max (2012 eq. (20))")
    default_dir = "decreasing" if kind in ("manipulability", "collision", "self_collision") else _MISSING
    direction = rd.choice(a, "direction", p, ["increasing", "decreasing"], default_dir)
    try:
        if "n_max" in rate:
            n_max = rd.number(a, "n_max", p, positive=True)
        else:
            n_max = act_mod.n_max_from_budget(
                rd.number(a, "torque_rate_max", p, positive=True),
                rd.number(a, "z_rate_max", p, positive=True),
                rd.number(a, "tau_sec_max", p, positive=True),
            )
        end = rd.number(a, next(iter(one)), p)
        return act_mod.from_n_max(
            start=end if "start" in one else None, full=end if "full" in one else None,
            n_max=n_max, increasing=direction == "increasing", shape=shape,
        )
    except act_mod.ActivationError as exc:
        rd.fail(p, str(exc))
        raise


def _reference(rd: _Reader, node: dict, path: str, dim: int, what: str) -> Reference:
    if ("target" in node) == ("trajectory" in node):
        rd.fail(path, "give exactly one of `target` (constant) or `trajectory`")
    if "target" in node:
        return Reference.constant(rd.vector(node, "target", path, dim, what=what))
    p = f"{path}.trajectory"
    tr = rd.mapping(node["trajectory"], p, {"kind", "waypoints"})
    kind = rd.choice(tr, "kind", p, ["linear", "min_jerk"], "min_jerk")
    wps = rd.get(tr, "waypoints", p)
    if not isinstance(wps, list) or len(wps) < 2:
        rd.fail(f"{p}.waypoints", "must be a list of at least two {t, value} entries")
    times, values = [], []
    for k, wp in enumerate(wps):
        wpath = f"{p}.waypoints[{k}]"
        rd.mapping(wp, wpath, {"t", "value"})
        t = rd.number(wp, "t", wpath, nonneg=True)
        if times and t <= times[-1]:
            rd.fail(f"{wpath}.t", f"times must increase strictly ({t} after {times[-1]})")
        times.append(t)
        values.append(rd.vector(wp, "value", wpath, dim, what=what))
    return Reference(kind, tuple(times), np.array(values))
