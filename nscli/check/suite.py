"""Suite files of ``nscli check`` (``suite: 1``): runs, methods, tolerances, expectations."""

from __future__ import annotations

import fnmatch
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..errors import NscliError, did_you_mean, short
from ..jobs import (
    Job,
    kernel_mode_here,
    method_override,
)
from ..loading import peek_yaml, read_yaml
from .tolerances import CONTACT_METRICS, EVENT_METRICS, LEVEL_METRICS, TIMING, TOP_METRICS, Layer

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
    from ..registry import default_methods
    from ..registry import methods as registered
    from ..scenario import load_scenario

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
            methods = {m: None for m in default_methods()}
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
