"""Regression checks against stored baselines: ``nscli check``.

A **suite** file (``suite: 1``, e.g. ``scenarios/suite.yaml``) names which scenarios run
under which methods, with per-run tolerance overrides and absolute **expectations**
(claims a run must keep whatever its baseline says). Each (run, method) has a
**baseline**, ``<baselines>/<run>/<method>.json``: the run's ``metrics.json`` summary plus
``baseline_schema``. :func:`check` simulates every run (serially or in parallel
processes), compares the deterministic ``metrics`` with the baseline metric by metric and
evaluates the expectations; :func:`write_baselines` stores new baselines (``--update``).

Comparison of a metric with baseline value b and current value x under a tolerance
(rel, abs): it holds when ``|x - b| <= abs + rel |b|``. Beyond that it is *improved* or
*regressed* according to the metric's better direction (:data:`DIRECTIONS`); for a
two-sided metric (``either``) any change beyond the tolerance is a regression. Timing
(wall clock) is ignored unless a suite gives it a tolerance.
"""

from __future__ import annotations

import datetime as _dt
import fnmatch
import json
import math
import os
import platform
import re
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import __version__
from .errors import NscliError, did_you_mean, short
from .jobs import (
    FAILED,
    Engine,
    Job,
    Lost,
    Outcome,
    PoolEngine,
    SerialEngine,
    kernel_mode_here,
    method_override,
    run_ordered,
)
from .jobs import execute as execute_job
from .loading import peek_yaml, read_yaml
from .metrics import flatten

SUITE_SCHEMA = 1
BASELINE_SCHEMA = 1
REPORT_SCHEMA = 1

EXIT_REGRESSION = 4  # a metric regressed or an expectation is broken
EXIT_FAILED_RUN = 5  # a run could not run (invalid scenario, divergence, crash)

SUITE_KEYS = {"suite", "description", "baselines", "tolerances", "runs"}
RUN_KEYS = {"scenario", "name", "set", "methods", "expect", "tolerances"}
METHOD_KEYS = {"expect", "tolerances"}
TOLERANCE_KEYS = {"rel", "abs", "direction", "ignore"}
OPS = {"eq": "==", "ne": "!=", "lt": "<", "le": "<=", "gt": ">", "ge": ">="}
_ID = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


# --------------------------------------------------------------------------- errors


class SuiteError(NscliError):
    """A suite file is invalid; names the file and the key path like ScenarioError."""

    def __init__(self, file: str | Path, path: str, message: str) -> None:
        self.file, self.path, self.message = str(file), path, message
        super().__init__(f"{self.file}: {path}: {message}" if path else f"{self.file}: {message}")


class BaselineError(NscliError):
    """A baseline file is missing, unreadable, corrupt or of a newer schema."""

    def __init__(self, file: str | Path, message: str) -> None:
        self.file, self.message = str(file), message
        super().__init__(f"{self.file}: {message}")


# --------------------------------------------------------------------------- tolerances


@dataclass(frozen=True)
class Tolerance:
    """How one metric is compared: within ``abs + rel |baseline|`` it holds.

    Attributes:
        rel: relative part [-].
        abs: absolute part [units of the metric].
        direction: ``lower`` or ``higher`` is better, or ``either`` (two-sided: any
            change beyond the tolerance is a regression).
        ignore: not compared at all (timing, by default).
        null_worst: null means "never" (settling time: never settles), the worst value.
    """

    rel: float
    abs: float
    direction: str
    ignore: bool = False
    null_worst: bool = False

    def bound(self, base: float) -> float:
        return self.abs + self.rel * abs(base)

    def describe(self) -> str:
        if self.ignore:
            return "ignored"
        if self.rel == 0 and self.abs == 0:
            return "exact"
        parts = ([f"{self.rel:.3g} rel"] if self.rel else []) + ([f"{self.abs:.3g}"] if self.abs else [])
        return " + ".join(parts)

    def as_dict(self) -> dict[str, Any]:
        return {"rel": self.rel, "abs": self.abs, "direction": self.direction, "ignore": self.ignore}


def _tol(direction: str, rel: float, abs_: float, **kw: Any) -> Tolerance:
    return Tolerance(rel, abs_, direction, **kw)


PHYSICS_REL = 1e-6  # measured noise: a 1e-9 rad change of q0 moves these by <= 4e-7 relative
ONE_STEP = 1.5e-3  # [s] one control step at 1 kHz (with margin): quantized times
EXACT = _tol("either", 0.0, 0.0)

#: default tolerance per metric name (the last part of the key); README "Guarding your
#: controller in CI" has the same table. Absolute parts sit above round-off, where a
#: relative comparison is meaningless (a leak of 1e-13 that becomes 3e-13 is noise).
DIRECTIONS: dict[str, Tolerance] = {
    "steps": EXACT,
    "diverged": _tol("lower", 0.0, 0.0),
    "level": EXACT,
    "kind": EXACT,
    "torque_jump_max": _tol("lower", PHYSICS_REL, 1e-9),  # [Nm]
    "torque_rate_max": _tol("lower", PHYSICS_REL, 1e-6),  # [Nm/s]
    "torque_rate_violations": _tol("lower", 0.0, 0.0),  # [count]
    "torque_max": _tol("lower", PHYSICS_REL, 1e-9),  # [Nm]
    "torque_saturation_steps": _tol("lower", 0.0, 0.0),  # [count]
    "projected_torque_rate_max": _tol("lower", PHYSICS_REL, 1e-6),  # [Nm/s]
    "feasibility_ratio_min": _tol("higher", PHYSICS_REL, 1e-9),  # [-]
    "tau_mu_power_max": _tol("lower", PHYSICS_REL, 1e-6),  # [W] ~1e-7 is round-off
    "tau_mu_max": _tol("either", PHYSICS_REL, 1e-9),  # [Nm]
    "priority_leak_max": _tol("lower", PHYSICS_REL, 1e-10),  # [m/s^2 | rad/s^2]
    "priority_leak_max_full": _tol("lower", PHYSICS_REL, 1e-10),
    "priority_leak_max_transition": _tol("lower", PHYSICS_REL, 1e-10),
    "priority_leak_force_max": _tol("lower", PHYSICS_REL, 1e-9),  # [N | Nm]
    "priority_leak_force_max_full": _tol("lower", PHYSICS_REL, 1e-9),
    "time_fully_active": _tol("either", 0.0, ONE_STEP),  # [s]
    "error_final": _tol("lower", PHYSICS_REL, 1e-9),  # [m | rad]
    "error_max": _tol("lower", PHYSICS_REL, 1e-9),
    "error_rms": _tol("lower", PHYSICS_REL, 1e-9),
    "settling_time": _tol("lower", 0.0, ONE_STEP, null_worst=True),  # [s]
    "energy_final": _tol("lower", PHYSICS_REL, 1e-9),  # [J]
    "activation_switches": _tol("lower", 0.0, 0.0),  # [count]
    "time_active": _tol("either", 0.0, ONE_STEP),  # [s]
    "time_full": _tol("either", 0.0, ONE_STEP),  # [s]
    "z_min": _tol("either", PHYSICS_REL, 1e-9),  # [units of z]
    "z_max": _tol("either", PHYSICS_REL, 1e-9),
    "contact_episodes": _tol("lower", 0.0, 0.0),  # [count] entries into the activation zone
    "time_in_contact_zone": _tol("either", 0.0, ONE_STEP),  # [s]
    "min_distance": _tol("higher", PHYSICS_REL, 1e-9),  # [m] collision constraints
    "penetration_max": _tol("lower", PHYSICS_REL, 1e-9),  # [m]
    # the plant's contacts with physical obstacles (overall and obstacles.<name>.<metric>); a 1e-9
    # rad change of q0 moved them by <= 8.4e-8 relative (panda_table_physical_wrist_only)
    "contact_steps": _tol("lower", 0.0, 0.0),  # [count]
    "contact_force_max": _tol("lower", PHYSICS_REL, 1e-6),  # [N]
    "contact_impulse": _tol("lower", PHYSICS_REL, 1e-9),  # [N s]
    "contact_penetration_max": _tol("lower", PHYSICS_REL, 1e-9),  # [m]
    # per schedule event, events[<k>].<metric> (torque_jump_max, torque_rate_violations, kind: as above)
    "index": EXACT,
    "tasks": EXACT,
    "triggered": EXACT,
    "at": _tol("either", PHYSICS_REL, 1e-9),  # [s]
    "over": _tol("either", PHYSICS_REL, 1e-9),  # [s]
    "priority_leak_max_during": _tol("lower", PHYSICS_REL, 1e-10),
    "priority_leak_max_after": _tol("lower", PHYSICS_REL, 1e-10),
    "settling_time_after": _tol("lower", 0.0, ONE_STEP, null_worst=True),  # [s]
}
#: timing is wall clock (machine dependent): ignored unless a suite gives a tolerance
TIMING: dict[str, Tolerance] = {
    "step_time_us_median": _tol("lower", 0.5, 0.0, ignore=True),
    "step_time_us_p99": _tol("lower", 0.5, 0.0, ignore=True),
    "wall_time_s": _tol("lower", 0.5, 0.0, ignore=True),
    "first_step_us": _tol("lower", 0.5, 0.0, ignore=True),
    "realtime_factor": _tol("higher", 0.5, 0.0, ignore=True),
    "step_wall_us_median": _tol("lower", 0.5, 0.0, ignore=True),
    "loop_time_s": _tol("lower", 0.5, 0.0, ignore=True),
    "setup_time_s": _tol("lower", 0.5, 0.0, ignore=True),
    "realtime_factor_overall": _tol("higher", 0.5, 0.0, ignore=True),
}
UNKNOWN = _tol("either", PHYSICS_REL, 1e-12)
STRUCTURAL = {"steps", "level", "kind"}
TOP_METRICS = {"steps", "diverged", "diverged_at", "diverged_reason", "torque_jump_max", "torque_rate_max",
               "torque_rate_violations", "torque_max", "torque_saturation_steps", "projected_torque_rate_max",
               "feasibility_ratio_min", "tau_mu_power_max", "tau_mu_max"}
EVENT_METRICS = {"index", "kind", "tasks", "at", "over", "torque_jump_max", "torque_rate_violations",
                 "priority_leak_max_during", "priority_leak_max_after", "settling_time_after"}
#: the plant's contacts (scenarios with physical obstacles): overall, and obstacles.<name>.<metric>
CONTACT_METRICS = {"contact_steps", "contact_force_max", "contact_impulse", "contact_penetration_max"}
LEVEL_METRICS = (set(DIRECTIONS) - TOP_METRICS - EVENT_METRICS - CONTACT_METRICS - {"steps", "diverged"}) | \
    {"feasibility_ratio_min", "kind"}


def default_tolerance(key: str) -> Tolerance:
    """The default tolerance of a flattened metric key (``levels.tcp.settling_time``):
    by the metric's name, the last part of the key."""
    leaf = key.rsplit(".", 1)[-1]
    if key.startswith("timing."):
        return TIMING.get(leaf, _tol("either", 0.5, 0.0, ignore=True))
    if key in ("diverged_at", "diverged_reason"):
        return replace(EXACT, ignore=True)
    return DIRECTIONS.get(leaf, UNKNOWN)


#: one layer of overrides: metric key or glob -> the fields it sets
Layer = dict[str, dict[str, Any]]


def resolve_tolerance(key: str, layers: Sequence[Layer]) -> Tolerance:
    """Default for ``key``, then each layer (suite, run, method) in turn.

    Within a layer an exact key wins over globs, and a longer glob over a shorter one.
    A layer's entry replaces only the fields it gives; any entry other than
    ``ignore: true`` makes the metric compared (so a tolerance on timing enables it).
    Wall-clock ``timing.*`` keys are matched only by patterns that name ``timing.``
    themselves: a loose ``"*"`` on a chaotic run must not start comparing the machine's
    load (it did: numpy kernels made a step 3x slower and failed the run).
    """
    tol = default_tolerance(key)
    timing = key.startswith("timing.")
    for layer in layers:
        best: str | None = key if key in layer else None
        if best is None:
            hits = [p for p in layer if fnmatch.fnmatchcase(key, p) and (not timing or p.startswith("timing."))]
            best = max(hits, key=len) if hits else None
        if best is None:
            continue
        spec = layer[best]
        tol = replace(tol, ignore=bool(spec.get("ignore", False)),
                      **{k: spec[k] for k in ("rel", "abs", "direction") if k in spec})
    return tol


# --------------------------------------------------------------------------- expectations


@dataclass(frozen=True)
class Expectation:
    """An absolute claim ``metric op value`` (``levels.tcp.settling_time lt 0.5``)."""

    metric: str
    op: str  # eq ne lt le gt ge
    value: Any

    def describe(self) -> str:
        return f"{OPS[self.op]} {_fmt(self.value)}"

    def holds(self, now: Any) -> tuple[bool, str]:
        """Whether ``now`` keeps the claim, and why not."""
        if self.op in ("eq", "ne"):
            v = self.value
            same = now == v and isinstance(now, bool) == isinstance(v, bool) and (now is None) == (v is None)
            ok = same if self.op == "eq" else not same
            return ok, "" if ok else f"is {_fmt(now)}"
        if now is None:
            return False, "is null" + (" (never settles)" if self.metric.endswith("settling_time") else "")
        if isinstance(now, bool) or not isinstance(now, (int, float)):
            return False, f"is {now!r}, not a number"
        ok = {"lt": now < self.value, "le": now <= self.value, "gt": now > self.value, "ge": now >= self.value}[self.op]
        return ok, "" if ok else f"is {_fmt(now)}"


# --------------------------------------------------------------------------- suite


@dataclass(frozen=True)
class RunSpec:
    """One (run, method) of a suite; crosses into worker processes (plain data only)."""

    id: str  # baseline folder: the scenario's name, or the entry's `name`
    method: str
    scenario_file: str  # absolute
    overrides: tuple[tuple[str, Any], ...]  # the entry's `set`, in order
    layers: tuple[Layer, ...]  # tolerance overrides: suite, entry, method
    expectations: tuple[Expectation, ...]
    where: str  # key path in the suite file, for messages
    load_error: str | None = None  # the scenario did not load (checked before any run)

    @property
    def key(self) -> str:
        return f"{self.id}/{self.method}"

    def job(self) -> Job:
        """The simulation of this (run, method): the entry's `set`, then the method."""
        return Job(self.key, self.scenario_file, (*self.overrides, method_override(self.method)),
                   error=self.load_error, kernels=kernel_mode_here())


@dataclass(frozen=True)
class Suite:
    file: Path
    description: str
    baselines: Path
    runs: tuple[RunSpec, ...]

    def baseline_file(self, spec: RunSpec) -> Path:
        return self.baselines / spec.id / f"{spec.method}.json"

    def select(self, patterns: Sequence[str]) -> Suite:
        """Only the runs whose ``id/method`` or ``id`` matches one of the globs."""
        if not patterns:
            return self
        keep = tuple(s for s in self.runs if any(fnmatch.fnmatchcase(s.key, p) or fnmatch.fnmatchcase(s.id, p)
                                                 for p in patterns))
        if not keep:
            raise SuiteError(self.file, "", f"no run matches {', '.join(patterns)}; runs: "
                             + ", ".join(s.key for s in self.runs))
        return replace(self, runs=keep)


def is_suite_file(path: str | Path) -> bool:
    """Whether ``path`` is a YAML mapping with a top-level ``suite`` key."""
    raw = peek_yaml(path)
    return isinstance(raw, dict) and "suite" in raw


def load_suite(path: str | Path, baselines: str | Path | None = None) -> Suite:
    """Read and validate a suite file; every scenario is loaded (not run) to check it.

    A scenario that does not load does not make the suite invalid: its runs carry
    ``load_error`` and are reported as failed-to-run. ``baselines`` overrides the
    file's ``baselines`` folder (relative to the working directory).
    """
    from .registry import methods as registered
    from .registry import shipped_methods
    from .scenario import load_scenario

    path = Path(path)
    f = str(path)
    raw = read_yaml(path, SuiteError, "suite file")
    top = _mapping(f, raw, "", SUITE_KEYS)
    if "suite" not in top:
        raise SuiteError(f, "suite", "is required (the suite schema version, 1); is this a scenario file?")
    schema = top["suite"]
    if not isinstance(schema, int) or isinstance(schema, bool) or schema < 1:
        raise SuiteError(f, "suite", f"must be {SUITE_SCHEMA}, got {schema!r}")
    if schema > SUITE_SCHEMA:
        raise SuiteError(f, "suite", f"version {schema} is newer than this nscli understands ({SUITE_SCHEMA}); "
                         "upgrade nscli")
    base = path.parent
    bdir = Path(baselines) if baselines is not None else Path(os.path.normpath(base / str(top.get("baselines") or "baselines")))
    suite_layer = _layer(f, top.get("tolerances"), "tolerances")
    items = top.get("runs")
    if not isinstance(items, list) or not items:
        raise SuiteError(f, "runs", "must be a non-empty list of {scenario, methods, expect, tolerances}")
    specs: list[RunSpec] = []
    seen: dict[str, str] = {}
    for i, node in enumerate(items):
        p = f"runs[{i}]"
        node = _mapping(f, node, p, RUN_KEYS)
        if not isinstance(node.get("scenario"), str) or not node["scenario"]:
            raise SuiteError(f, f"{p}.scenario", "is required: a scenario file, relative to the suite file")
        sfile = (base / node["scenario"]).resolve()
        sets = node.get("set") or {}
        if not isinstance(sets, dict) or not all(isinstance(k, str) for k in sets):
            raise SuiteError(f, f"{p}.set", "must map scenario key paths (e.g. sim.duration) to values")
        overrides = tuple(sets.items())
        load_error, sc = None, None
        try:
            sc = load_scenario(sfile, dict(overrides))
        except NscliError as exc:
            load_error = str(exc)
        rid = node.get("name")
        if rid is None:
            rid = sc.name if sc is not None else sfile.stem
        if not isinstance(rid, str) or not _ID.match(rid):
            raise SuiteError(f, f"{p}.name", f"must be a folder name (letters, digits, _ . -), got {short(rid)}")
        methods = node.get("methods")
        if methods is None:
            methods = {m: None for m in shipped_methods()}
        elif isinstance(methods, list):
            if not all(isinstance(m, str) for m in methods):
                raise SuiteError(f, f"{p}.methods", f"must be a list of method names, got {short(methods)}")
            methods = {m: None for m in methods}
        if not isinstance(methods, dict) or not methods:
            raise SuiteError(f, f"{p}.methods", "must be a list of methods or a mapping method -> {expect, tolerances}")
        run_layer = _layer(f, node.get("tolerances"), f"{p}.tolerances")
        run_exp = _expectations(f, node.get("expect"), f"{p}.expect", sc)
        for m, mnode in methods.items():
            mp = f"{p}.methods.{m}"
            if m not in registered():
                raise SuiteError(f, mp, f"unknown method; {did_you_mean(str(m), list(registered()))}")
            mnode = _mapping(f, mnode or {}, mp, METHOD_KEYS)
            key = f"{rid}/{m}"
            if key in seen:
                raise SuiteError(f, mp, f"{key} is already listed at {seen[key]}; give one of the entries a `name`")
            seen[key] = mp
            exp = run_exp + _expectations(f, mnode.get("expect"), f"{mp}.expect", sc)
            layers = (suite_layer, run_layer, _layer(f, mnode.get("tolerances"), f"{mp}.tolerances"))
            specs.append(RunSpec(rid, m, str(sfile), overrides, layers, exp, mp, load_error))
    return Suite(path, " ".join(str(top.get("description") or "").split()), bdir, tuple(specs))


def _mapping(f: str, node: Any, path: str, known: set[str]) -> dict:
    if not isinstance(node, dict):
        raise SuiteError(f, path, f"must be a mapping with keys {sorted(known)}, got {type(node).__name__}")
    for k in node:
        if k not in known:
            raise SuiteError(f, f"{path}.{k}" if path else str(k), f"unknown key; {did_you_mean(str(k), sorted(known))}")
    return node


def _layer(f: str, node: Any, path: str) -> Layer:
    """``{metric or glob: {rel, abs, direction} | "ignore"}``, validated."""
    if node is None:
        return {}
    if not isinstance(node, dict):
        raise SuiteError(f, path, "must map metric keys or globs (levels.*.settling_time) to {rel, abs, direction} "
                         "or `ignore`")
    out: Layer = {}
    for pat, spec in node.items():
        p = f"{path}.{pat}"
        if spec == "ignore":
            out[str(pat)] = {"ignore": True}
            continue
        spec = _mapping(f, spec, p, TOLERANCE_KEYS)
        for k in ("rel", "abs"):
            v = spec.get(k)
            if k in spec and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0):
                raise SuiteError(f, f"{p}.{k}", f"must be a number >= 0, got {short(v)}")
        if "direction" in spec and spec["direction"] not in ("lower", "higher", "either"):
            raise SuiteError(f, f"{p}.direction", f"{spec['direction']!r}: choose lower, higher or either")
        if "ignore" in spec and not isinstance(spec["ignore"], bool):
            raise SuiteError(f, f"{p}.ignore", "must be true or false")
        out[str(pat)] = {k: (float(v) if k in ("rel", "abs") else v) for k, v in spec.items()}
    return out


def _expectations(f: str, node: Any, path: str, sc: Any) -> tuple[Expectation, ...]:
    """``{metric: {op: value, ...}}``; metric names are checked against the scenario."""
    if node is None:
        return ()
    if not isinstance(node, dict):
        raise SuiteError(f, path, "must map metric keys to claims, e.g. {torque_rate_violations: {eq: 0}}")
    out = []
    for metric, claim in node.items():
        p = f"{path}.{metric}"
        _check_metric_key(f, p, str(metric), sc)
        claim = _mapping(f, claim, p, set(OPS))
        if not claim:
            raise SuiteError(f, p, f"give at least one of {', '.join(OPS)}")
        for op, value in claim.items():
            if op in ("lt", "le", "gt", "ge") and (isinstance(value, bool) or not isinstance(value, (int, float))):
                raise SuiteError(f, f"{p}.{op}", f"must be a number, got {short(value)}")
            if isinstance(value, float) and not math.isfinite(value):
                raise SuiteError(f, f"{p}.{op}", f"must be a finite number, got {value!r} (a claim against "
                                 "nan or infinity never means anything)")
            if not (value is None or isinstance(value, (bool, int, float))):
                raise SuiteError(f, f"{p}.{op}", f"must be a number, true/false or null, got {short(value)}")
            out.append(Expectation(str(metric), op, value))
    return tuple(out)


def _check_metric_key(f: str, path: str, key: str, sc: Any) -> None:
    parts = key.split(".")
    if parts[0] == "timing":
        if len(parts) != 2 or parts[1] not in TIMING:
            raise SuiteError(f, path, f"unknown timing metric; {did_you_mean(parts[-1], sorted(TIMING))}")
        return
    ev = re.match(r"^events\[(\d+)\]\.(\w+)$", key)
    if ev:
        if ev.group(2) not in EVENT_METRICS:
            raise SuiteError(f, path, f"unknown event metric; {did_you_mean(ev.group(2), sorted(EVENT_METRICS))}")
        return
    if parts[0] == "levels":
        if len(parts) != 3:
            raise SuiteError(f, path, "level metrics are levels.<task>.<metric>")
        if sc is not None and parts[1] not in [t.name for t in sc.tasks]:
            raise SuiteError(f, path, f"no task {parts[1]!r} in {sc.name}; "
                             f"{did_you_mean(parts[1], [t.name for t in sc.tasks])}")
        if parts[2] not in LEVEL_METRICS:
            raise SuiteError(f, path, f"unknown level metric; {did_you_mean(parts[2], sorted(LEVEL_METRICS))}")
        return
    if parts[0] in CONTACT_METRICS or parts[0] == "obstacles":
        _check_contact_key(f, path, parts, sc)
        return
    if len(parts) != 1 or key not in TOP_METRICS:
        raise SuiteError(f, path, f"unknown metric; {did_you_mean(key, sorted(TOP_METRICS | CONTACT_METRICS) + ['levels.<task>.<metric>', 'obstacles.<name>.<metric>'])}")


def _check_contact_key(f: str, path: str, parts: list[str], sc: Any) -> None:
    """``contact_*`` or ``obstacles.<name>.contact_*``: only of scenarios with physical obstacles."""
    if parts[0] == "obstacles" and len(parts) != 3:
        raise SuiteError(f, path, "obstacle metrics are obstacles.<name>.<metric>")
    if parts[-1] not in CONTACT_METRICS or (parts[0] != "obstacles" and len(parts) != 1):
        raise SuiteError(f, path, f"unknown contact metric; {did_you_mean(parts[-1], sorted(CONTACT_METRICS))}")
    if sc is None:
        return
    phys = [ob.name for ob in getattr(sc, "world", []) if getattr(ob, "physical", False)]
    if not phys:
        raise SuiteError(f, path, f"{sc.name} has no physical obstacle (`physical: true` in world), so the plant "
                                  "measures no contact")
    if parts[0] == "obstacles" and parts[1] not in phys:
        raise SuiteError(f, path, f"no physical obstacle {parts[1]!r} in {sc.name}; {did_you_mean(parts[1], phys)}")


# --------------------------------------------------------------------------- running


def execute(spec: RunSpec) -> Outcome:
    """Load and simulate one run (in this process; :func:`run_all` for several)."""
    return execute_job(spec.job())


def _as_outcome(o: Outcome | Lost) -> Outcome:
    """A job the pool lost (a worker died) is a run that could not run."""
    return o if isinstance(o, Outcome) else Outcome(o.key, FAILED, f"lost: {o.reason}", 0.0, None)


def run_all(specs: Sequence[RunSpec], jobs: int = 1,
            progress: Callable[[Outcome], None] | None = None) -> list[Outcome]:
    """Execute ``specs`` in this process, or on a pool of ``jobs`` worker processes
    (:mod:`nscli.jobs`, the job runner ``nscli sweep`` uses too); the outcomes in spec
    order, identical either way."""
    engine: Engine = SerialEngine() if jobs <= 1 or len(specs) <= 1 else PoolEngine(jobs)
    tick = (lambda o: progress(_as_outcome(o))) if progress else None
    return [_as_outcome(o) for o in run_ordered([s.job() for s in specs], engine, tick)]


# --------------------------------------------------------------------------- baselines


def read_baseline(path: Path, spec: RunSpec | None = None) -> dict[str, Any]:
    """A baseline document; :class:`BaselineError` with what to do if it is unusable."""
    from .results import RESULT_SCHEMA

    fix = "create it with `nscli check --update` (and commit it)"
    if not path.exists():
        what = f" for {spec.key}" if spec else ""
        raise BaselineError(path, f"no baseline{what}; {fix}")
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise BaselineError(path, f"cannot read the baseline: {exc.strerror or exc}") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BaselineError(path, f"corrupt baseline (not JSON: {exc}); recreate it with `nscli check --update`") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("metrics"), dict):
        raise BaselineError(path, "corrupt baseline (no `metrics` mapping); recreate it with `nscli check --update`")
    schema = doc.get("baseline_schema")
    if not isinstance(schema, int) or isinstance(schema, bool) or schema < 1:
        raise BaselineError(path, f"corrupt baseline (baseline_schema {schema!r}, expected {BASELINE_SCHEMA}); "
                            "recreate it with `nscli check --update`")
    if schema > BASELINE_SCHEMA:
        raise BaselineError(path, f"written by a newer nscli ({doc.get('nscli_version', '?')}): baseline_schema "
                            f"{schema} > {BASELINE_SCHEMA}, which this nscli ({__version__}) understands; "
                            "upgrade nscli to compare against it")
    rs = doc.get("result_schema", RESULT_SCHEMA)
    if isinstance(rs, int) and rs > RESULT_SCHEMA:
        raise BaselineError(path, f"its metrics are of result_schema {rs} > {RESULT_SCHEMA}; upgrade nscli")
    for key in ("libraries", "host", "resolved_scenario", "timing"):
        if key in doc and not isinstance(doc[key], dict):
            raise BaselineError(path, f"corrupt baseline (`{key}` is {type(doc[key]).__name__}, not a mapping); "
                                "recreate it with `nscli check --update`")
    if spec is not None and doc.get("method") not in (None, spec.method):
        raise BaselineError(path, f"holds method {doc.get('method')!r}, expected {spec.method!r}; "
                            "recreate it with `nscli check --update`")
    return doc


def _value_ok(v: Any) -> bool:
    if isinstance(v, float):
        return math.isfinite(v)
    if isinstance(v, list):
        return all(isinstance(x, (str, int)) and not isinstance(x, bool) for x in v)
    return v is None or isinstance(v, (bool, int, str))


def _prefixes(key: str) -> list[str]:
    parts = key.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def corrupt_values(path: Path, base: dict[str, Any], now: dict[str, Any] | None = None, limit: int = 4) -> str | None:
    """Why the values inside a baseline cannot be compared (a number that is text, NaN, a
    list where a number belongs), or None. Such a baseline is reported by file (exit 1),
    not as a regression."""
    bv = values_of(base)
    nv = values_of(now) if now is not None else {}
    bad = []
    for k, v in bv.items():
        if not _value_ok(v):
            bad.append(f"{k} = {short(v, 30)}")
        elif k in nv and _number(nv[k]) and not (v is None or _number(v)):
            bad.append(f"{k} = {short(v, 30)} (a number belongs there)")
        elif k in nv and isinstance(nv[k], bool) and not (v is None or isinstance(v, bool)):
            bad.append(f"{k} = {short(v, 30)} (true or false belongs there)")
        elif k not in nv and any(p in nv for p in _prefixes(k)):
            bad.append(f"{next(p for p in _prefixes(k) if p in nv)} is a mapping (a value belongs there)")
    if not bad:
        return None
    more = f" (+{len(bad) - limit} more)" if len(bad) > limit else ""
    return (f"{path}: corrupt baseline: {', '.join(bad[:limit])}{more}; recreate it with `nscli check --update` "
            "(or restore it from version control)")


def baseline_document(spec: RunSpec, doc: dict[str, Any], suite_file: Path) -> dict[str, Any]:
    """The file stored for a run: its summary with the baseline schema and suite entry."""
    out = {"baseline_schema": BASELINE_SCHEMA, "run": spec.id, "suite": suite_file.name,
           "set": {k: v for k, v in spec.overrides}}
    out.update(doc)
    return out


# --------------------------------------------------------------------------- comparing


@dataclass(frozen=True)
class Row:
    """One metric of a run against its baseline."""

    metric: str
    baseline: Any
    now: Any
    change: float | None  # relative if ``relative`` else absolute
    relative: bool
    tolerance: Tolerance
    status: str  # ok | improved | regressed | new | missing
    in_baseline: bool = True  # the key exists in the baseline (its value may be null)
    in_now: bool = True


@dataclass(frozen=True)
class ExpectationResult:
    expectation: Expectation
    now: Any
    status: str  # ok | broken
    why: str


@dataclass(frozen=True)
class RunCheck:
    """The verdict on one (run, method)."""

    spec: RunSpec
    baseline_file: Path
    status: str  # ok | improved | regressed | failed-to-run | no-baseline
    rows: tuple[Row, ...] = ()
    expectations: tuple[ExpectationResult, ...] = ()
    error: str | None = None  # why it could not run
    detail: str | None = None
    baseline_problem: str | None = None
    notes: tuple[str, ...] = ()
    wall_s: float = 0.0
    written: bool = False  # --update wrote its baseline
    previous: bool = False  # a usable baseline existed before this check
    environment: tuple[str, ...] = ()  # versions etc. that differ from the baseline's (environment_differences)

    @property
    def compared(self) -> bool:
        """Whether its metrics were compared with a baseline (else they are all *new*)."""
        return self.previous

    @property
    def regressions(self) -> list[Row]:
        return [r for r in self.rows if r.status in ("regressed", "missing")]

    @property
    def broken(self) -> list[ExpectationResult]:
        return [e for e in self.expectations if e.status == "broken"]


def values_of(doc: dict[str, Any]) -> dict[str, Any]:
    """Flattened ``metrics`` and ``timing.*`` of a summary or baseline document."""
    v = flatten(doc.get("metrics") or {})
    v.update(flatten(doc.get("timing") or {}, "timing."))
    return v


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def compare_value(metric: str, base: Any, now: Any, tol: Tolerance) -> Row:
    """Compare one metric (both values present; ``None`` is a JSON null)."""
    if base is None and now is None:
        return Row(metric, base, now, None, False, tol, "ok")
    if base is None or now is None:
        if tol.null_worst:  # null = never: the worst value
            return Row(metric, base, now, None, False, tol, "improved" if base is None else "regressed")
        return Row(metric, base, now, None, False, tol, "new" if base is None else "missing")
    if isinstance(base, bool) or isinstance(now, bool) or not (_number(base) and _number(now)):
        if base == now and type(base) is type(now):
            return Row(metric, base, now, None, False, tol, "ok")
        if isinstance(base, bool) and isinstance(now, bool) and tol.direction in ("lower", "higher"):
            better = now < base if tol.direction == "lower" else now > base
            return Row(metric, base, now, None, False, tol, "improved" if better else "regressed")
        return Row(metric, base, now, None, False, tol, "regressed")
    diff = float(now) - float(base)
    rel = base != 0 and not (isinstance(base, int) and isinstance(now, int))  # counts: absolute change
    change = diff / abs(base) if rel else diff
    if abs(diff) <= tol.bound(float(base)):
        return Row(metric, base, now, change, rel, tol, "ok")
    if tol.direction == "either":
        status = "regressed"
    else:
        status = "improved" if (diff < 0) == (tol.direction == "lower") else "regressed"
    return Row(metric, base, now, change, rel, tol, status)


def compare_docs(spec: RunSpec, base: dict[str, Any] | None, now: dict[str, Any]) -> tuple[Row, ...]:
    """Every compared metric of ``now`` against ``base`` (all *new* without a baseline)."""
    nv = values_of(now)
    bv = values_of(base) if base is not None else {}
    rows = []
    for key in list(nv) + [k for k in bv if k not in nv]:
        tol = resolve_tolerance(key, spec.layers)
        if tol.ignore:
            continue
        if key not in bv:
            rows.append(Row(key, None, nv[key], None, False, tol, "new", in_baseline=False))
        elif key not in nv:
            rows.append(Row(key, bv[key], None, None, False, tol, "missing", in_now=False))
        else:
            rows.append(compare_value(key, bv[key], nv[key], tol))
    return tuple(rows)


def evaluate(spec: RunSpec, now: dict[str, Any]) -> tuple[ExpectationResult, ...]:
    nv = values_of(now)
    out = []
    for e in spec.expectations:
        if e.metric not in nv:
            out.append(ExpectationResult(e, None, "broken", "is not computed for this run"))
            continue
        ok, why = e.holds(nv[e.metric])
        out.append(ExpectationResult(e, nv[e.metric], "ok" if ok else "broken", why))
    return tuple(out)


def scenario_changes(base: dict[str, Any], now: dict[str, Any], limit: int = 6) -> list[str]:
    """``path: old -> new`` where the resolved scenarios differ (description ignored; of the
    ``projector`` section only the shared keys and the chosen method's own: every method's
    defaults are resolved into each run, so a newly shipped method is no change of this run)."""
    a = {k: v for k, v in (base.get("resolved_scenario") or {}).items() if k != "description"}
    b = {k: v for k, v in (now.get("resolved_scenario") or {}).items() if k != "description"}
    _own_projector_keys(a)
    _own_projector_keys(b)
    diffs: list[str] = []
    _diff(a, b, "", diffs)
    return diffs[:limit] + ([f"... {len(diffs) - limit} more"] if len(diffs) > limit else [])


def _own_projector_keys(resolved: dict[str, Any]) -> None:
    """Keep, in place, the shared keys of ``projector`` and those of its chosen method."""
    proj = resolved.get("projector")
    if not isinstance(proj, dict):
        return
    from . import registry
    from .scenario import PROJECTOR_KEYS

    entry = registry.methods().get(str(proj.get("method")))
    if entry is None:
        return
    keep = set(PROJECTOR_KEYS) | set(entry.cls.keys)
    resolved["projector"] = {k: v for k, v in proj.items() if k in keep}


_ABSENT = object()


def _diff(a: Any, b: Any, path: str, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(b) + [k for k in a if k not in b]:
            _diff(a.get(k, _ABSENT), b.get(k, _ABSENT), f"{path}.{k}" if path else str(k), out)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b) and any(isinstance(x, (dict, list)) for x in a):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _diff(x, y, f"{path}[{i}]", out)
    elif a != b:
        empty = (None, [], {})
        if not ((a is _ABSENT and b in empty) or (b is _ABSENT and a in empty)):  # a key added empty: no change
            out.append(f"{path}: {_short(a)} -> {_short(b)}")


def _short(v: Any) -> str:
    if v is _ABSENT:
        return "(none)"
    s = json.dumps(v) if not isinstance(v, str) else v
    return s if len(s) <= 40 else s[:37] + "..."


def environment_differences(base: dict[str, Any], now: dict[str, Any]) -> tuple[str, ...]:
    """What differs between the environment that made the baseline and this run's:
    nscli and library versions, Python, the kernel mode (``pin 4.1.0 -> 4.2.0``, baseline
    first). A change of any of them can move the metrics by more than round-off."""
    out = []
    if base.get("nscli_version") != now.get("nscli_version"):
        out.append(f"nscli {base.get('nscli_version')} -> {now.get('nscli_version')}")
    blibs = base.get("libraries") or {}
    out += [f"{k} {blibs.get(k)} -> {v}" for k, v in (now.get("libraries") or {}).items() if blibs.get(k) != v]
    bpy, npy = (base.get("host") or {}).get("python"), (now.get("host") or {}).get("python")
    if bpy and npy and bpy != npy:
        out.append(f"python {bpy} -> {npy}")
    if base.get("kernels") and now.get("kernels") and base["kernels"] != now["kernels"]:
        out.append(f"kernels {base['kernels']} -> {now['kernels']}")
    return tuple(out)


def _notes(base: dict[str, Any], now: dict[str, Any]) -> tuple[str, ...]:
    notes = []
    ch = scenario_changes(base, now)
    if ch:
        notes.append("scenario changed since the baseline: " + "; ".join(ch))
    env = environment_differences(base, now)
    if env:
        notes.append("versions differ from the baseline's (baseline -> running): " + ", ".join(env))
    bh, nh = base.get("host") or {}, now.get("host") or {}
    if (bh.get("machine"), bh.get("system")) != (nh.get("machine"), nh.get("system")):
        notes.append(f"baseline from another platform ({bh.get('system')} {bh.get('machine')})")
    return tuple(notes)


def check_run(suite: Suite, spec: RunSpec, outcome: Outcome, update: bool = False) -> RunCheck:
    """Compare one outcome with its baseline (a missing baseline is not an exception here)."""
    bfile = suite.baseline_file(spec)
    base, problem = None, None
    try:
        base = read_baseline(bfile, spec)
    except BaselineError as exc:
        problem = str(exc)
    if base is not None and outcome.doc is not None:
        problem = corrupt_values(bfile, base, outcome.doc)
        if problem is not None:
            base = None
    if outcome.error is not None or outcome.doc is None:
        return RunCheck(spec, bfile, "failed-to-run", error=outcome.error, detail=outcome.detail,
                        baseline_problem=problem, wall_s=outcome.wall_s)
    rows = compare_docs(spec, base, outcome.doc)
    exps = evaluate(spec, outcome.doc)
    notes = _notes(base, outcome.doc) if base is not None else ()
    env = environment_differences(base, outcome.doc) if base is not None else ()
    if problem is not None and not (update and "newer" not in problem):
        status = "no-baseline"
    elif (not update and any(r.status in ("regressed", "missing") for r in rows)) or any(e.status == "broken" for e in exps):
        status = "regressed"
    elif any(r.status == "improved" for r in rows) and not update:
        status = "improved"
    else:
        status = "ok"
    return RunCheck(spec, bfile, status, rows, exps, baseline_problem=problem, notes=notes, wall_s=outcome.wall_s,
                    previous=base is not None, environment=env)


# --------------------------------------------------------------------------- the report


@dataclass(frozen=True)
class CheckReport:
    suite: Suite
    runs: tuple[RunCheck, ...]
    update: bool = False
    stale: tuple[Path, ...] = ()  # baseline files of runs that are not in the suite
    wall_s: float = 0.0
    created: str = field(default_factory=lambda: _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))

    @property
    def failed(self) -> list[RunCheck]:
        return [r for r in self.runs if r.status == "failed-to-run"]

    @property
    def baseline_problems(self) -> list[RunCheck]:
        """Runs whose baseline could not be used (in --update: could not be written)."""
        if self.update:
            return [r for r in self.runs if r.baseline_problem and "newer" in r.baseline_problem]
        return [r for r in self.runs if r.baseline_problem]

    @property
    def exit_code(self) -> int:
        """5 if a run could not run, else 1 if a baseline is unusable, else 4 if a metric
        regressed or an expectation is broken, else 0."""
        if self.failed:
            return EXIT_FAILED_RUN
        if self.baseline_problems:
            return 1
        if any(r.status == "regressed" for r in self.runs):
            return EXIT_REGRESSION
        return 0

    def counts(self) -> dict[str, int]:
        c = {k: 0 for k in ("ok", "improved", "regressed", "new", "missing")}
        for r in self.runs:
            for row in r.rows:
                c[row.status] += 1
        c["expectations"] = sum(len(r.expectations) for r in self.runs)
        c["broken"] = sum(len(r.broken) for r in self.runs)
        c["runs"] = len(self.runs)
        c["failed_to_run"] = len(self.failed)
        c["baseline_problems"] = len(self.baseline_problems)
        c["written"] = sum(r.written for r in self.runs)
        return c

    def environment_of_regressions(self) -> list[str]:
        """The environment differences of the runs that regressed (each named once)."""
        return list(dict.fromkeys(d for r in self.runs if r.status == "regressed" for d in r.environment))

    def verdict(self) -> str:
        c = self.counts()
        n = c["runs"]
        if self.update:
            head = "UPDATED" if self.exit_code == 0 else "FAILED"
            parts = [f"wrote {c['written']} of {n} baselines in {self.suite.baselines}"]
            created = sum(1 for r in self.runs if r.written and not r.previous)
            changed = sum(1 for r in self.runs if r.written and r.previous and any(x.status != "ok" for x in r.rows))
            parts += [f"{created} new"] * bool(created) + [f"{changed} with changed metrics"] * bool(changed)
        else:
            head = "PASS" if self.exit_code == 0 else "FAIL"
            reg = [r for r in self.runs if r.regressions]
            parts = [f"{n} run{'s' * (n != 1)}"]
            if c["regressed"] + c["missing"]:
                parts.append(f"{c['regressed'] + c['missing']} metric(s) regressed in {len(reg)} run(s) "
                             f"({', '.join(r.spec.key for r in reg[:4])}{', ...' if len(reg) > 4 else ''})")
            else:
                parts.append(f"{c['ok'] + c['improved']} metrics within tolerance or better")
            if c["improved"]:
                parts.append(f"{c['improved']} improved (accept with `nscli check --update`)")
            env = self.environment_of_regressions()
            if env:
                parts.append("the regressed runs' baselines were made with other versions (baseline -> running: "
                             + ", ".join(env) + "; pin them with `pip install -c results/constraints.txt`)")
        if c["expectations"]:
            parts.append(f"{c['broken']} of {c['expectations']} expectations broken" if c["broken"]
                         else f"{c['expectations']} expectations hold")
        if c["failed_to_run"]:
            parts.append(f"{c['failed_to_run']} run(s) could not run ({', '.join(r.spec.key for r in self.failed[:4])})")
        if c["baseline_problems"]:
            parts.append(f"{c['baseline_problems']} baseline(s) unusable")
        return f"nscli check: {head} - " + "; ".join(parts) + f" [{self.wall_s:.1f} s, exit {self.exit_code}]"

    def to_json(self) -> dict[str, Any]:
        from . import kernels
        from .results import library_versions

        return {
            "report_schema": REPORT_SCHEMA,
            "suite": str(self.suite.file),
            "baselines": str(self.suite.baselines),
            "update": self.update,
            "created": self.created,
            "nscli_version": __version__,
            "libraries": library_versions(),
            "kernels": kernels.mode(),
            "host": {"name": platform.node(), "machine": platform.machine(), "python": platform.python_version(),
                     "system": platform.system()},
            "exit_code": self.exit_code,
            "verdict": self.verdict(),
            "counts": self.counts(),
            "wall_s": self.wall_s,
            "stale_baselines": [str(p) for p in self.stale],
            "runs": [_run_json(r) for r in self.runs],
        }

    def to_junit(self) -> bytes:
        """JUnit XML: one testcase per (run, method); regressions and broken expectations
        are failures, runs that could not run and unusable baselines errors."""
        c = self.counts()
        root = ET.Element("testsuites", name="nscli check")
        ts = ET.SubElement(root, "testsuite", {
            "name": f"nscli check {self.suite.file.name}", "tests": str(len(self.runs)),
            "failures": str(sum(1 for r in self.runs if r.status == "regressed")),
            "errors": str(c["failed_to_run"] + sum(1 for r in self.runs if r.status == "no-baseline")),
            "skipped": "0", "time": f"{self.wall_s:.3f}", "timestamp": self.created})
        for r in self.runs:
            tc = ET.SubElement(ts, "testcase", {"classname": f"nscli.check.{r.spec.id}", "name": r.spec.method,
                                                "time": f"{r.wall_s:.3f}"})
            if r.status == "failed-to-run":
                el = ET.SubElement(tc, "error", {"type": "failed-to-run", "message": r.error or ""})
                el.text = r.detail or r.error or ""
            elif r.status == "no-baseline":
                el = ET.SubElement(tc, "error", {"type": "baseline", "message": r.baseline_problem or ""})
                el.text = r.baseline_problem or ""
            elif r.status == "regressed":
                items = [f"{x.metric} {_fmt(x.baseline)} -> {_fmt(x.now)} ({x.status})" for x in r.regressions]
                items += [f"{e.expectation.metric} {e.expectation.describe()}: {e.why}" for e in r.broken]
                msg = f"{len(r.regressions)} regressed, {len(r.broken)} expectation(s) broken: " + "; ".join(items)
                if r.environment:
                    msg += "; versions differ from the baseline's (baseline -> running): " + ", ".join(r.environment)
                el = ET.SubElement(tc, "failure", {"type": "regression", "message": msg})
                el.text = "\n".join(items)
            lines = [f"{x.metric}: {_fmt(x.baseline)} -> {_fmt(x.now)} [{x.status}]" for x in r.rows if x.status != "ok"]
            lines += list(r.notes)
            if lines:
                ET.SubElement(tc, "system-out").text = "\n".join(lines)
        ET.indent(root)
        return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def _run_json(r: RunCheck) -> dict[str, Any]:
    return {
        "run": r.spec.id, "method": r.spec.method, "key": r.spec.key, "status": r.status, "entry": r.spec.where,
        "scenario_file": r.spec.scenario_file, "set": {k: v for k, v in r.spec.overrides},
        "baseline_file": str(r.baseline_file), "baseline_problem": r.baseline_problem, "error": r.error,
        "detail": r.detail, "wall_s": r.wall_s, "written": r.written, "notes": list(r.notes),
        "environment_differences": list(r.environment),
        "metrics": [{"metric": x.metric, "baseline": x.baseline, "now": x.now, "change": x.change,
                     "change_is_relative": x.relative, "tolerance": x.tolerance.as_dict(), "status": x.status,
                     "in_baseline": x.in_baseline, "in_now": x.in_now} for x in r.rows],
        "expectations": [{"metric": e.expectation.metric, "op": e.expectation.op, "value": e.expectation.value,
                          "now": e.now, "status": e.status, "why": e.why} for e in r.expectations],
    }


def stale_baselines(suite: Suite) -> tuple[Path, ...]:
    want = {suite.baseline_file(s).resolve() for s in suite.runs}
    if not suite.baselines.is_dir():
        return ()
    return tuple(sorted(p for p in suite.baselines.glob("*/*.json") if p.resolve() not in want))


def check(suite: Suite, jobs: int = 1, update: bool = False, only: Sequence[str] = (),
          progress: Callable[[Outcome], None] | None = None) -> CheckReport:
    """Run the (selected part of the) suite and compare; with ``update`` also store the
    baselines of the runs that ran (never over a baseline of a newer schema)."""
    t0 = time.perf_counter()
    sel = suite.select(only)
    outcomes = run_all(sel.runs, jobs, progress)
    checks = [check_run(sel, s, o, update) for s, o in zip(sel.runs, outcomes, strict=True)]
    if update:
        checks = [write_baseline(sel, c, o) for c, o in zip(checks, outcomes, strict=True)]
    stale = stale_baselines(suite) if not only else ()
    return CheckReport(sel, tuple(checks), update, stale, time.perf_counter() - t0)


def write_baseline(suite: Suite, c: RunCheck, outcome: Outcome) -> RunCheck:
    """Store the baseline of one run that ran (atomically); refuse a newer schema's file."""

    if c.status == "failed-to-run" or outcome.doc is None:
        return c
    if c.baseline_problem and "newer" in c.baseline_problem:
        return replace(c, baseline_problem=f"{c.baseline_problem}; not overwritten (delete it to replace it)")
    doc = baseline_document(c.spec, outcome.doc, suite.file)
    write_report(c.baseline_file, (json.dumps(doc, indent=2) + "\n").encode())
    return replace(c, written=True, baseline_problem=None)


def write_report(path: Path, data: bytes) -> None:
    """Atomically (nscli.results.atomic_write), readable like any file the user creates."""
    from .results import atomic_write

    atomic_write(path, data)  # which gives it the usual mode


def _fmt(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "0" if v == 0 else f"{v:.6g}"
    return str(v)


fmt = _fmt  # the value format of the reports (the CLI uses it too)

__all__ = [
    "BASELINE_SCHEMA", "DIRECTIONS", "EXIT_FAILED_RUN", "EXIT_REGRESSION", "BaselineError", "CheckReport",
    "Expectation", "Outcome", "Row", "RunCheck", "RunSpec", "Suite", "SuiteError", "Tolerance", "check",
    "compare_value", "default_tolerance", "execute", "is_suite_file", "load_suite", "read_baseline",
    "resolve_tolerance", "run_all",
]
