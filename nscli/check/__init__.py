"""Regression checks against stored baselines: ``nscli check``.

A **suite** file (``suite: 1``, e.g. ``scenarios/suite.yaml``) names which scenarios run
under which methods, with per-run tolerance overrides and absolute **expectations**
(claims a run must keep whatever its baseline says). Each (run, method) has a
**baseline**, ``<baselines>/<run>/<method>.json``: the run's ``metrics.json`` summary plus
``baseline_schema``. :func:`check` simulates every run (serially or in parallel
processes), compares the deterministic ``metrics`` with the baseline metric by metric and
evaluates the expectations; runs whose method cannot run on this machine (tsid without
its environment: :meth:`~nscli.projectors.base.Method.unavailable`) are skipped, with the
reason; :func:`write_baseline` stores new baselines (``--update``).

Comparison of a metric with baseline value b and current value x under a tolerance
(rel, abs): it holds when ``|x - b| <= abs + rel |b|``. Beyond that it is *improved* or
*regressed* according to the metric's better direction (:data:`DIRECTIONS`); for a
two-sided metric (``either``) any change beyond the tolerance is a regression. Timing
(wall clock) is ignored unless a suite gives it a tolerance.

The package: :mod:`.tolerances` (defaults by metric, override layers), :mod:`.suite`
(suite files, expectations), :mod:`.baselines` (baseline files), :mod:`.compare` (a run
against its baseline), :mod:`.report` (running a suite, verdict, JSON and JUnit).
"""

from __future__ import annotations

from .baselines import (
    baseline_document,
    corrupt_values,
    read_baseline,
    values_of,
)
from .compare import (
    ExpectationResult,
    Row,
    RunCheck,
    check_run,
    compare_docs,
    compare_value,
    environment_differences,
    evaluate,
    scenario_changes,
)
from .report import (
    CheckReport,
    check,
    execute,
    run_all,
    stale_baselines,
    unavailable_runs,
    write_baseline,
    write_report,
)
from .suite import (
    BASELINE_SCHEMA,
    EXIT_FAILED_RUN,
    EXIT_REGRESSION,
    METHOD_KEYS,
    OPS,
    REPORT_SCHEMA,
    RUN_KEYS,
    SUITE_KEYS,
    SUITE_SCHEMA,
    TOLERANCE_KEYS,
    BaselineError,
    Expectation,
    RunSpec,
    Suite,
    SuiteError,
    fmt,
    is_suite_file,
    load_suite,
)
from .tolerances import (
    CONTACT_METRICS,
    DIRECTIONS,
    EVENT_METRICS,
    EXACT,
    LEVEL_METRICS,
    ONE_STEP,
    PHYSICS_REL,
    STRUCTURAL,
    TIMING,
    TOP_METRICS,
    UNKNOWN,
    Layer,
    Tolerance,
    default_tolerance,
    resolve_tolerance,
)

__all__ = [
    "BASELINE_SCHEMA",
    "BaselineError",
    "CONTACT_METRICS",
    "CheckReport",
    "DIRECTIONS",
    "EVENT_METRICS",
    "EXACT",
    "EXIT_FAILED_RUN",
    "EXIT_REGRESSION",
    "Expectation",
    "ExpectationResult",
    "LEVEL_METRICS",
    "Layer",
    "METHOD_KEYS",
    "ONE_STEP",
    "OPS",
    "PHYSICS_REL",
    "REPORT_SCHEMA",
    "RUN_KEYS",
    "Row",
    "RunCheck",
    "RunSpec",
    "STRUCTURAL",
    "SUITE_KEYS",
    "SUITE_SCHEMA",
    "Suite",
    "SuiteError",
    "TIMING",
    "TOLERANCE_KEYS",
    "TOP_METRICS",
    "Tolerance",
    "UNKNOWN",
    "baseline_document",
    "check",
    "check_run",
    "compare_docs",
    "compare_value",
    "corrupt_values",
    "default_tolerance",
    "environment_differences",
    "evaluate",
    "execute",
    "fmt",
    "is_suite_file",
    "load_suite",
    "read_baseline",
    "resolve_tolerance",
    "run_all",
    "scenario_changes",
    "stale_baselines",
    "unavailable_runs",
    "values_of",
    "write_baseline",
    "write_report",
]
