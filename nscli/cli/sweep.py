"""``nscli sweep``: parameter grids and seeded variations over scenarios and methods.

The logic is in :mod:`nscli.sweep` (and :mod:`nscli.jobs`, the engines); this module
parses options, picks the engine and shows progress. It imports :mod:`nscli.sweep`
(pandas, the scenario loader) only after it has started the local pool's forkserver,
whose own imports then run alongside (:func:`nscli.jobs.start_forkserver`).
"""

from __future__ import annotations

import atexit
import gc
import os
import signal
from collections import Counter
from pathlib import Path

import click

from .options import DEFAULT_METHODS_HELP

#: ``nscli.sweep.DEFAULT_OUT`` (not imported here: it pulls in pandas; tests/test_sweep.py checks they agree)
DEFAULT_OUT = Path("results") / "sweeps"


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _methods(ctx, param, value: str | None):
    if value is None:
        return None
    methods = [m.strip() for m in value.split(",") if m.strip()]
    if not methods:
        raise click.BadParameter(f"{value!r}: give comma-separated method names")
    return methods


def _check_methods(methods: list[str] | None) -> None:
    from .. import registry

    bad = [m for m in methods or () if m not in registry.methods()]
    if bad:
        raise click.BadParameter(f"{', '.join(bad)}: choose from {', '.join(registry.methods())}",
                                 param_hint="'--methods'")


@click.command("sweep")
@click.argument("inputs", nargs=-1, required=True, metavar="SCENARIO... | SWEEP_FILE",
                type=click.Path(path_type=Path))
@click.option("--grid", "grids", multiple=True, metavar="KEY=V1,V2,...",
              help="Swept key path (set_key syntax: tasks.wall.activation.n_max) and its values, YAML scalars or "
                   "lists, or a range start:stop:num[:log]. Repeat for a cartesian product.")
@click.option("--set", "fixed", multiple=True, metavar="KEY=VALUE", help="Fixed override of every run (repeatable).")
@click.option("--vary", "vary", multiple=True, metavar="KEY=uniform:LO:HI|gaussian:STD",
              help="Seeded random offset of a numeric key (or of each value of a list), one draw per seed.")
@click.option("--methods", callback=_methods, default=None,
              help=f"Comma-separated methods. [default: the sweep file's, else {DEFAULT_METHODS_HELP}]")
@click.option("--seeds", type=click.IntRange(min=1), default=None, help="Seeds 0..N-1 of the variations.")
@click.option("--seed", "base_seed", type=click.IntRange(min=0), default=None, help="Base seed of the variations.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Local worker processes; 1 runs in this process. [default: all cores]")
@click.option("--scheduler", metavar="ADDRESS", default=None,
              help="Run on an existing Dask distributed cluster (tcp://host:8786); needs nscli[sweep].")
@click.option("--worker-timeout", type=click.FloatRange(min=0, min_open=True), default=60.0, show_default=True,
              metavar="S", help="With --scheduler: stop (keeping the finished runs) when no Dask worker has been "
                                "connected for S seconds.")
@click.option("--name", default=None, help="Sweep name: OUT/<name>/. [default: the sweep file's, else the scenarios']")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=DEFAULT_OUT, show_default=True,
              help="Root folder: OUT/<sweep>/runs/<run-id>/, table.parquet, table.csv, figures/.")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Override sim.duration [s] (same as --set sim.duration=S).")
@click.option("--retry-failed", is_flag=True, help="Run again the runs recorded as failed (finished ones are skipped).")
@click.option("--no-figures", is_flag=True, help="Write the table only.")
def sweep_cmd(inputs, grids, fixed, vary, methods, seeds, base_seed, workers, scheduler, worker_timeout, name, out,
              duration, retry_failed, no_figures) -> None:
    """Run every combination of --grid values x methods x seeds over SCENARIO files.

    Each run is written to OUT/<sweep>/runs/<run-id>/ as soon as it finishes (run.json
    last); the run id is derived from the parameters, so running the same command again
    skips what is finished: an interrupted sweep resumes, an extended grid runs only the
    new points. Failed (invalid override) and diverged runs are recorded with their
    reason and the sweep goes on. At the end: table.parquet / table.csv (one row per run,
    parameters x metrics) and figures/. A SWEEP_FILE (YAML with `sweep: 1`) holds larger
    designs; options add to it. Exit status 1 if a run failed or was lost, 3 if one diverged.

    \b
    Example:
      nscli sweep scenarios/slider_wall.yaml --grid tasks.wall.activation.n_max=2,5,20 \\
          --methods continuous,discontinuous --duration 1
      nscli sweep scenarios/planar3_singularity.yaml --grid projector.damping=0.001:1:7:log --methods dls
      nscli sweep scenarios/sweeps/slider_nmax.yaml --workers 2
      nscli sweep scenarios/sweeps/slider_nmax.yaml --scheduler tcp://scheduler-host:8786
    """
    if workers and scheduler:
        raise click.UsageError("give --workers (local pool) or --scheduler (Dask cluster), not both")
    # when the process exits: the interpreter's last garbage collections walk every object of
    # pandas, matplotlib, numba and the runs (~0.5 s after the figures); frozen, they are
    # skipped (objects are still freed by reference counting; atexit clean-ups run before)
    atexit.register(gc.freeze)
    n = workers or _cores()
    if not scheduler and n > 1:
        from ..jobs import start_forkserver

        start_forkserver()  # its imports (~0.8 s) run while this process imports what follows
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from .. import sweep as sw
    from . import progress, report, streams
    from .run import EXIT_DIVERGED

    _check_methods(methods)
    files = [p for p in inputs if sw.is_sweep_file(p)]
    if files and len(inputs) > 1:
        raise click.UsageError(f"{files[0]} is a sweep file: give it alone (its `scenarios:` lists the scenarios)")
    if files:
        design = sw.load_sweep_file(files[0])
    else:
        stem = "+".join(dict.fromkeys(p.stem for p in inputs))
        design = sw.SweepDesign(name=stem, scenarios=tuple(inputs))
    extra_set = [sw.parse_set_option(s) for s in fixed] + ([("sim.duration", duration)] if duration else [])
    design = sw.with_options(
        design, grid=[sw.parse_grid_option(g) for g in grids], fixed=extra_set,
        variations=[sw.parse_vary_option(v) for v in vary], methods=methods, seeds=seeds, base_seed=base_seed,
        name=name,
    )
    if scheduler:
        engine: sw.Engine = sw.DaskEngine(scheduler, worker_timeout=worker_timeout)
        where = f"on the Dask scheduler {scheduler}"
    else:
        engine = sw.SerialEngine() if n == 1 else sw.PoolEngine(n)
        where = "in this process" if n == 1 else f"on {n} local worker processes"

    con = report.console()
    err = streams.console(stderr=True)
    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("[green]{task.fields[ok]} ok[/] [yellow]{task.fields[diverged]} diverged[/] "
                              "[red]{task.fields[failed]} failed[/]"),
                   TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(),
                   console=err, disable=not progress.enabled(err), transient=False)
    task = None

    def on_start(p: sw.Progress) -> None:
        nonlocal task
        con.print(f"sweep {design.name}: {p.planned} runs, {p.skipped} finished before, {p.todo} to run {where}")
        task = bar.add_task(design.name, total=p.todo, ok=0, diverged=0, failed=0)

    def on_result(p: sw.Progress, spec: sw.RunSpec, outcome) -> None:
        assert task is not None  # on_start came first
        bar.update(task, completed=p.done + p.lost, ok=p.ok, diverged=p.diverged, failed=p.failed + p.lost)

    previous = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    from ..sweep.values import slug

    if slug(design.name) in (".", ".."):  # OUT/. is OUT itself, OUT/.. outside it: no folder of its own
        where = "--name" if name else (f"{files[0]}: name" if files else "the scenario file names")
        raise sw.SweepError(where, "", f"the sweep's name {design.name!r} gives no folder below --out "
                                       f"(OUT/<name>/); give a name with a letter or digit, e.g. --name my_sweep")
    root = sw.sweep_root(out, design)
    from ..writing import check_output

    mine = root.name  # OUT/<sweep>/: writable, not below a file, no link below --out: before anything runs
    check_output(out, children=(mine, f"{mine}/runs") + ((f"{mine}/figures",) if not no_figures else ()),
                 files=tuple(f"{mine}/{f}" for f in ("sweep.json", "table.parquet", "table.csv")),
                 owned=(f"{mine}/runs",) + ((f"{mine}/figures",) if not no_figures else ()))
    try:
        signal.signal(signal.SIGTERM, on_term)
        with bar:
            res = sw.run_sweep(design, out, engine, retry_failed=retry_failed, figures=not no_figures,
                               on_start=on_start, on_result=on_result)
    except KeyboardInterrupt:
        con.print(f"interrupted: every finished run is kept in {root / 'runs'}; run the same command again to resume")
        raise SystemExit(130) from None
    except sw.EngineError as exc:
        raise click.ClickException(f"{exc}; every finished run is kept in {root / 'runs'}; run the same command "
                                   "again to resume") from None
    finally:
        signal.signal(signal.SIGTERM, previous)
    p = res.progress
    con.print(f"ran {p.done} in {res.wall_s:.1f} s: {p.ok} ok, {p.diverged} diverged, {p.failed} failed"
              + (f", {p.lost} lost" if p.lost else "") + f"; skipped {p.skipped} finished before")
    status = Counter(res.table["status"]) if len(res.table) else Counter()
    bad = res.table[res.table["status"] != sw.OK] if len(res.table) else res.table
    for (st, reason), n in Counter(zip(bad.get("status", []), bad.get("reason", []), strict=True)).most_common(5):
        con.print(f"  {n} {st}: {reason}")
    for w in res.warnings:
        con.print(f"  warning: {w}")
    con.print(f"table: {len(res.table)} runs ({', '.join(f'{v} {k}' for k, v in sorted(status.items()))})")
    for f in res.files:
        con.print(f"wrote {f}")
    if p.lost:
        raise click.ClickException(f"{p.lost} run(s) did not finish ({p.lost_reasons[0]}); run again to resume")
    if status.get(sw.FAILED):
        raise SystemExit(1)
    if status.get(sw.DIVERGED):
        raise SystemExit(EXIT_DIVERGED)
