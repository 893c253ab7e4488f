"""Parameter sweeps: grids and seeded variations of scenarios, run anywhere, kept run by run.

A :class:`SweepDesign` (:mod:`.design`; from ``nscli sweep`` options, :mod:`.options`, or
a sweep file, :mod:`.sweepfile`) names scenario files, a grid of key paths (the
:func:`nscli.scenario.set_key` syntax: ``projector.damping``, ``tasks.0.activation.n_max``,
``tasks.wall.activation.n_max``), methods, seeds, fixed overrides and random variations
of numeric keys. :func:`plan` (:mod:`.plan`) expands it into the cartesian product of
:class:`RunSpec` records, each with a **stable run id** derived from everything that
determines the run (the parsed scenario file, the overrides in the order they are
applied, the seed; values in their canonical form, :mod:`.values`): the same run has the
same id in every invocation, whatever the engine and however a number is spelled, so a
sweep that was interrupted, killed or extended skips what it finished.

Each spec becomes a :class:`nscli.jobs.Job` (pure: it reads no file and writes nothing;
it returns the ``metrics.json`` document and the ``timeseries.parquet`` bytes), run by
one of the engines of :mod:`nscli.jobs` (this process, a local process pool, any Dask
distributed worker that has nscli installed), the runner ``nscli check`` uses too. The
driver (:func:`run_sweep`, :mod:`.driver`) writes each outcome as soon as it arrives
(:mod:`.storage`): ``OUT/<sweep>/runs/<run-id>/timeseries.parquet``, ``metrics.json`` (as
:func:`nscli.results.write_run` writes them, atomically) and last ``run.json`` (the sweep
record: parameters, status ``ok | diverged | failed``, reason). A run counts as finished
once its ``run.json`` exists. A run whose overrides are invalid (``ScenarioError``) or that
raises is recorded as ``failed`` with its reason; one that diverges as ``diverged`` with
its metrics; the sweep goes on. A run lost to the infrastructure (a worker process died)
is not recorded, so the next invocation runs it.

:func:`collect` (:mod:`.table`) builds one tidy table (one row per run: parameters,
status, flattened metrics such as ``levels.wall.priority_leak_max``, ``timing.*``),
written as ``table.parquet`` and ``table.csv``; :func:`make_figures` (:mod:`.figures`)
draws metric vs. swept parameter per method (median line, min-max band over seeds) and
box plots per method.
"""

from __future__ import annotations

from ..jobs import DIVERGED, FAILED, OK, DaskEngine, Engine, EngineError, Lost, Outcome, PoolEngine, SerialEngine
from ..scenario import get_key
from .design import FIGURE_METRICS, Axis, CurveFigure, SweepDesign, SweepError, Variation, with_options
from .driver import Progress, SweepResult, execute, run_sweep
from .figures import make_figures
from .options import parse_grid_option, parse_set_option, parse_vary_option
from .plan import RunSpec, make_run_id, plan
from .storage import DEFAULT_OUT, RECORD, RECORD_SCHEMA, read_record, runs_dir, sweep_root, write_outcome
from .sweepfile import SWEEP_KEYS, SWEEP_SCHEMA, is_sweep_file, load_sweep_file
from .table import ID_COLUMNS, collect, metric_columns, write_table
from .values import canonical, expand_range, parse_value

__all__ = [
    "DEFAULT_OUT", "DIVERGED", "FAILED", "FIGURE_METRICS", "ID_COLUMNS", "OK", "RECORD", "RECORD_SCHEMA", "SWEEP_KEYS",
    "SWEEP_SCHEMA", "Axis", "CurveFigure", "DaskEngine", "Engine", "EngineError", "Lost", "Outcome", "PoolEngine",
    "Progress", "RunSpec", "SerialEngine", "SweepDesign", "SweepError", "SweepResult", "Variation", "canonical",
    "collect", "execute", "expand_range", "get_key", "is_sweep_file", "load_sweep_file", "make_figures",
    "make_run_id", "metric_columns", "parse_grid_option", "parse_set_option", "parse_value", "parse_vary_option",
    "plan", "read_record", "run_sweep", "runs_dir", "sweep_root", "with_options", "write_outcome", "write_table",
]
