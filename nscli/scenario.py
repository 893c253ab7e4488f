"""Scenario files (YAML, ``schema: 1``): loading, validation, defaults.

Everything is checked when the file is loaded, before anything runs; a bad value raises
:class:`~nscli.errors.ScenarioError` naming the file, the key path and what would be
valid. The loader returns a :class:`Scenario` whose ``resolved`` dict is the file with
every default filled in (it is stored with the results).

This module reads the top-level sections and hands the others to their owners: each task
node to its kind (:meth:`~nscli.tasks.base.Task.from_node`, then
:meth:`~nscli.tasks.base.Task.validate_in_scenario` once all are built), the ``projector:``
keys to each method (``Method.from_node``), ``world:`` to :func:`nscli.world.read_world`
and ``schedule:`` to :func:`nscli.schedule.read_schedule`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import activation as act_mod
from . import registry, sanity
from . import kernels as _kernels
from .errors import NscliError, ScenarioError, did_you_mean, short
from .loading import read_yaml
from .projectors.base import Method
from .reader import Reader
from .robot import RobotModel, available_robots, load_robot_spec, robot_model, spec_from_urdf
from .schedule import Schedule, read_schedule
from .tasks.base import COMMON_KEYS, Context, ScenarioContext, Task
from .world import Obstacle, check_physical, read_world
from .writing import folder_name_problem

SCHEMA = 1
TOP_KEYS = {"schema", "name", "description", "robot", "sim", "world", "tasks", "schedule", "projector", "controller",
            "metrics"}
#: keys of the projector section shared by every method (each method adds its own, Method.keys)
PROJECTOR_KEYS = {"method", "weighting", "shape"}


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
    """The ``projector:`` section: the chosen method with its own parameters, and the shared keys."""

    method: str  # name of the method (nscli.registry.methods())
    weighting: str  # dynamic | identity
    shape: str  # cubic | linear: default shape of activations (constraints, schedule, continuous' A_des(sigma))
    impl: Method  # the chosen method, its parameters parsed from this section

    def build(self) -> Method:
        return self.impl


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
    kernels: str = "compiled"  # kernel mode of the tasks and of every run of this scenario
    accuracy: Any = None  # nscli.accuracy.Accuracy of sim.dt, set by the loader

    @property
    def method(self) -> str:
        return self.projector.method


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None, kernels: str | None = None) -> Scenario:
    """Read, validate and build a scenario file; ``overrides`` maps key paths to values.

    ``kernels``: "compiled" | "numpy" for its tasks and runs (None: ``NSCLI_KERNELS``, default compiled).
    """
    path = Path(path)
    raw = read_yaml(path, ScenarioError, "scenario file")
    if overrides and not isinstance(raw, dict):  # before --duration/--method are applied into it
        Reader(str(path)).mapping(raw, "", TOP_KEYS)
    for key, value in (overrides or {}).items():
        raw = set_key(raw, key, value, str(path))
    return load_dict(raw, str(path), base=path.parent, kernels=kernels)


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


def load_dict(raw: Any, file: str, base: Path | None = None, kernels: str | None = None) -> Scenario:
    """Validate a scenario given as a dict (``file`` names it in errors); ``kernels`` as load_scenario."""
    mode = kernels_mode(kernels)
    rd = Reader(file)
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
        tuple(rd.vector(snode, "gravity", "sim", 3, [0.0, 0.0, -9.81]).tolist()),
        rd.number(snode, "max_joint_velocity", "sim", 100.0, positive=True),
        rd.boolean(snode, "torque_limits", "sim", True),
    )

    proj = _projector(rd, top)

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

    world = read_world(rd, rd.get(top, "world", "", []), base)
    check_physical(rd, world, robot, q0)
    tasks = _tasks(rd, top, robot, proj.shape, world, mode)
    _validate_tasks(rd, tasks, robot, q0, world)
    if controller.coriolis_compensation and sum(not t.is_constraint for t in tasks) < 2:
        rd.fail("controller.coriolis_compensation", "needs at least two regular (non-constraint) levels")
    levels = _levels(rd, top["tasks"])
    schedule = read_schedule(rd, rd.get(top, "schedule", "", []), tasks, type(proj.impl).blends_schedule,
                             proj.shape)
    if schedule is not None and len(set(levels)) < len(levels):
        rd.fail("schedule", "tasks sharing a level (`level:`) cannot be combined with a schedule yet")
    if schedule is not None and controller.coriolis_compensation:
        rd.fail("controller.coriolis_compensation", "cannot be combined with a `schedule` (2013 assumes a fixed hierarchy)")
    sc = Scenario(file, name, description, robot, q0, sim, tasks, proj, controller, metrics, raw, world, schedule,
                  levels, mode)
    sc.accuracy = sanity.check(sc, allow_coarse)  # q0 in the joint limits, step count, time step (nscli.sanity)
    refused = proj.impl.refusal(sc)  # what the chosen method cannot express (e.g. tsid: collision constraints)
    if refused is not None:
        rd.fail(*refused)
    return sc


def kernels_mode(kernels: str | None) -> str:
    """The kernel mode a scenario is loaded in: ``kernels``, else NSCLI_KERNELS (the CLI's default)."""
    if kernels is None:
        return _kernels.mode()
    if kernels not in _kernels.MODES:
        raise NscliError(f"kernels={kernels!r} is not a kernel mode; valid: {', '.join(_kernels.MODES)}")
    return kernels


def _projector(rd: Reader, top: dict) -> ProjectorSpec:
    """The ``projector:`` section: shared keys, then every method's own keys.

    Each method checks the keys it declares whichever is chosen (``compare`` runs them all on
    one file). Defaults are filled in (into ``resolved_scenario``) for the chosen method and,
    as they always were, for the shipped ones; a plugin method that is not chosen checks a
    copy, so installing a plugin does not change other runs' resolved scenarios.
    """
    methods = registry.methods()
    known = set(PROJECTOR_KEYS)
    for e in methods.values():
        known |= e.cls.keys
    pnode = rd.mapping(rd.get(top, "projector", "", {}), "projector", known)
    if "method" in pnode and pnode["method"] not in methods:
        m = pnode["method"]
        rd.fail("projector.method", f"{m!r} is not valid; {did_you_mean(str(m), list(methods))}"
                                    f"{registry.missing_hint(registry.METHOD_GROUP, str(m))}")
    method = rd.choice(pnode, "method", "projector", list(methods), "continuous")
    shape = rd.choice(pnode, "shape", "projector", list(act_mod.SHAPES), "cubic")
    weighting = rd.choice(pnode, "weighting", "projector", ["dynamic", "identity"], "dynamic")
    impl = None
    for name, e in methods.items():
        if name != method and e.origin != "nscli":  # a plugin not chosen: checks a copy; its bugs stay its own
            try:
                e.cls.from_node(copy.deepcopy(pnode), rd, "projector", shape)
            except NscliError:
                raise
            except Exception:
                pass
            continue
        m = _guarded(rd, "projector", e, lambda e=e: e.cls.from_node(pnode, rd, "projector", shape))
        if name == method:
            impl = m
    assert impl is not None
    return ProjectorSpec(method, weighting, shape, impl)


def _guarded(rd: Reader, path: str, entry: registry.Entry, build):
    """build() of a kind or method; a plugin's unexpected exception becomes a scenario error naming it."""
    if entry.origin == "nscli":
        return build()
    try:
        return build()
    except NscliError:
        raise
    except Exception as exc:
        rd.fail(path, f"{entry.origin} failed on this node: {type(exc).__name__}: {exc}")


def _levels(rd: Reader, items: list) -> list[int]:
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




def _robot(rd: Reader, top: dict, base: Path | None) -> RobotModel:
    rnode = rd.mapping(rd.get(top, "robot", ""), "robot", {"name", "urdf", "q0"})
    if ("name" in rnode) == ("urdf" in rnode):
        rd.fail("robot", "give exactly one of `name` (a robot of robots/) or `urdf` (a file)")
    try:
        if "urdf" in rnode:
            urdf = (base or Path.cwd()) / str(rnode["urdf"])
            if not urdf.is_file():
                rd.fail("robot.urdf", f"file not found: {rnode['urdf']}")
            return robot_model(spec_from_urdf(urdf))
        name = rd.string(rnode, "name", "robot")
        robots = available_robots(base)
        if name not in robots:
            rd.fail("robot.name", f"{name!r} is not a known robot; {did_you_mean(name, sorted(robots))}")
        return robot_model(load_robot_spec(robots[name]))
    except ScenarioError:
        raise
    except NscliError as exc:
        rd.fail("robot", str(exc))
    raise AssertionError  # unreachable







def _tasks(rd: Reader, top: dict, robot: RobotModel, shape: str, world: list[Obstacle], mode: str) -> list[Task]:
    """Each task node built by its kind (:meth:`Task.from_node`); kinds with ``after_others``
    (they refer to other tasks) once all the others exist."""
    items = rd.get(top, "tasks", "")
    if not isinstance(items, list) or not items:
        rd.fail("tasks", "must be a non-empty list (the first entry is the highest priority level)")
    kinds = registry.task_kinds()
    tasks: list[Task | None] = []
    names: list[str] = []
    deferred: list[tuple[int, dict, str, str, registry.Entry]] = []
    for i, node in enumerate(items):
        path = f"tasks[{i}]"
        if not isinstance(node, dict):
            rd.fail(path, "must be a mapping with at least `name` and `kind`")
        if node.get("kind") is not None and node["kind"] not in kinds:
            k = node["kind"]
            rd.fail(f"{path}.kind", f"{k!r} is not valid; {did_you_mean(str(k), list(kinds))}"
                                    f"{registry.missing_hint(registry.TASK_GROUP, str(k))}")
        entry = kinds[rd.choice(node, "kind", path, list(kinds))]
        rd.mapping(node, path, COMMON_KEYS | entry.cls.keys)
        name = rd.string(node, "name", path)
        if name in names:
            rd.fail(f"{path}.name", f"{name!r} is used by tasks[{names.index(name)}] already; names must be unique")
        names.append(name)
        if entry.cls.after_others:
            tasks.append(None)
            deferred.append((i, node, path, name, entry))
            continue
        built = {t.name: t for t in tasks if t is not None}
        ctx = Context(rd, path, name, robot, shape, world, built, mode)
        tasks.append(_guarded(rd, path, entry, lambda e=entry, n=node, c=ctx: e.cls.from_node(n, c)))
    others = {t.name: t for t in tasks if t is not None}
    for i, node, path, name, entry in deferred:
        ctx = Context(rd, path, name, robot, shape, world, others, mode)
        tasks[i] = _guarded(rd, path, entry, lambda e=entry, n=node, c=ctx: e.cls.from_node(n, c))
    return [t for t in tasks if t is not None]


def _validate_tasks(rd: Reader, tasks: list[Task], robot: RobotModel, q0: np.ndarray, world: list[Obstacle]) -> None:
    """Each task's checks against the rest of the scenario (:meth:`Task.validate_in_scenario`,
    e.g. ``joint_limit``'s end-stop bands against q0), in task order."""
    kinds = registry.task_kinds()
    others = {t.name: t for t in tasks}
    for i, task in enumerate(tasks):
        path = f"tasks[{i}]"
        ctx = ScenarioContext(rd, path, robot, q0, world, others)
        _guarded(rd, path, kinds[task.kind], lambda t=task, c=ctx: t.validate_in_scenario(c))
