"""Running a suite and its report: the verdict, exit status, JSON and JUnit."""

from __future__ import annotations

import datetime as _dt
import json
import platform
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .. import __version__
from ..jobs import (
    FAILED,
    Engine,
    Lost,
    Outcome,
    PoolEngine,
    SerialEngine,
    run_ordered,
)
from ..jobs import execute as execute_job
from .baselines import baseline_document
from .compare import RunCheck, check_run
from .suite import EXIT_FAILED_RUN, EXIT_REGRESSION, REPORT_SCHEMA, RunSpec, Suite, _fmt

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


def unavailable_runs(specs: Sequence[RunSpec]) -> dict[str, str]:
    """``run/method -> why`` for the runs to skip: their method cannot run on this machine
    (:meth:`nscli.projectors.base.Method.unavailable`, e.g. tsid without its environment).

    A run whose scenario the method refuses (or that does not load) is not skipped: it
    fails at load without needing what is missing, as it would where the method can run.
    """
    from ..errors import NscliError
    from ..registry import methods
    from ..scenario import load_scenario

    why_by_method: dict[str, str | None] = {}
    out: dict[str, str] = {}
    for s in specs:
        if s.method not in why_by_method:
            entry = methods().get(s.method)
            why_by_method[s.method] = entry.cls.unavailable() if entry is not None else None
        why = why_by_method[s.method]
        if why is None or s.load_error is not None:
            continue
        try:
            load_scenario(s.scenario_file, dict(s.job().overrides))
        except NscliError:
            continue
        out[s.key] = why
    return out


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
    def skipped(self) -> list[RunCheck]:
        """Runs not run because their method cannot run here (with the reason)."""
        return [r for r in self.runs if r.status == "skipped"]

    def skip_reasons(self) -> dict[str, int]:
        """How many runs were skipped for each reason (in the order of the runs)."""
        out: dict[str, int] = {}
        for r in self.skipped:
            out[r.skipped or ""] = out.get(r.skipped or "", 0) + 1
        return out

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
        c["skipped"] = len(self.skipped)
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
        parts += [f"{k} run{'s' * (k != 1)} skipped: {why}" for why, k in self.skip_reasons().items()]
        if c["failed_to_run"]:
            parts.append(f"{c['failed_to_run']} run(s) could not run ({', '.join(r.spec.key for r in self.failed[:4])})")
        if c["baseline_problems"]:
            parts.append(f"{c['baseline_problems']} baseline(s) unusable")
        return f"nscli check: {head} - " + "; ".join(parts) + f" [{self.wall_s:.1f} s, exit {self.exit_code}]"

    def to_json(self) -> dict[str, Any]:
        from .. import kernels
        from ..results import library_versions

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
        are failures, runs that could not run and unusable baselines errors, runs whose
        method cannot run here skipped (with the reason)."""
        c = self.counts()
        root = ET.Element("testsuites", name="nscli check")
        ts = ET.SubElement(root, "testsuite", {
            "name": f"nscli check {self.suite.file.name}", "tests": str(len(self.runs)),
            "failures": str(sum(1 for r in self.runs if r.status == "regressed")),
            "errors": str(c["failed_to_run"] + sum(1 for r in self.runs if r.status == "no-baseline")),
            "skipped": str(c["skipped"]), "time": f"{self.wall_s:.3f}", "timestamp": self.created})
        for r in self.runs:
            tc = ET.SubElement(ts, "testcase", {"classname": f"nscli.check.{r.spec.id}", "name": r.spec.method,
                                                "time": f"{r.wall_s:.3f}"})
            if r.status == "skipped":
                ET.SubElement(tc, "skipped", {"message": r.skipped or ""})
            elif r.status == "failed-to-run":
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
        "detail": r.detail, "skipped": r.skipped, "wall_s": r.wall_s, "written": r.written, "notes": list(r.notes),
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
          progress: Callable[[Outcome], None] | None = None,
          skips: dict[str, str] | None = None) -> CheckReport:
    """Run the (selected part of the) suite and compare; with ``update`` also store the
    baselines of the runs that ran (never over a baseline of a newer schema).

    Runs whose method cannot run here (:func:`unavailable_runs`, or ``skips``: run/method ->
    why, if the caller determined them) are not run: they are reported as skipped, and
    with ``update`` their baselines are left as they are."""
    t0 = time.perf_counter()
    sel = suite.select(only)
    if skips is None:
        skips = unavailable_runs(sel.runs)
    todo = [s for s in sel.runs if s.key not in skips]
    outcomes = iter(run_all(todo, jobs, progress))
    checks = []
    for s in sel.runs:
        if s.key in skips:
            checks.append(RunCheck(s, sel.baseline_file(s), "skipped", skipped=skips[s.key]))
            continue
        o = next(outcomes)
        c = check_run(sel, s, o, update)
        checks.append(write_baseline(sel, c, o) if update else c)
    stale = stale_baselines(suite) if not only else ()
    return CheckReport(sel, tuple(checks), update, stale, time.perf_counter() - t0)


def write_baseline(suite: Suite, c: RunCheck, outcome: Outcome) -> RunCheck:
    """Store the baseline of one run that ran (atomically); refuse a newer schema's file."""

    if c.status == "failed-to-run" or outcome.doc is None:
        return c
    if c.baseline_problem and "newer" in c.baseline_problem:
        return replace(c, baseline_problem=f"{c.baseline_problem}; not overwritten (delete it to replace it)")
    doc = baseline_document(c.spec, outcome.doc, suite.file)
    write_report(c.baseline_file, (json.dumps(doc, indent=2) + "\n").encode(), root=suite.baselines)
    return replace(c, written=True, baseline_problem=None)


def write_report(path: Path, data: bytes, root: Path | None = None) -> None:
    """Atomically (nscli.results.atomic_write; ``root``: no link below it on the way to ``path``),
    readable like any file the user creates."""
    from ..results import atomic_write

    atomic_write(path, data, root=root, what="--baselines folder" if root is not None else "--out")  # the usual mode
