"""Comparing a run with its baseline: rows by metric, expectations, notes on what changed."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..jobs import (
    Outcome,
)
from .baselines import _number, corrupt_values, read_baseline, values_of
from .suite import BaselineError, Expectation, RunSpec, Suite
from .tolerances import Tolerance, resolve_tolerance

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
    status: str  # ok | improved | regressed | failed-to-run | no-baseline | skipped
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
    skipped: str | None = None  # why it did not run: its method cannot run here (Method.unavailable)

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
    from .. import registry
    from ..scenario import PROJECTOR_KEYS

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
        empty: tuple[Any, ...] = (None, [], {})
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
    # a library the baseline does not record (made before nscli recorded it, as daqp) is no
    # difference: its version then is unknown ("None" would claim it was not installed)
    out += [f"{k} {blibs[k]} -> {v}" for k, v in (now.get("libraries") or {}).items() if k in blibs and blibs[k] != v]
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
