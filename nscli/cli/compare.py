"""``nscli compare``: one scenario under several methods, side by side."""

from __future__ import annotations

from pathlib import Path

import click
import pandas as pd

from ..metrics import flatten
from ..recording import COMPARE_RERUN_FILE, RunData
from ..results import atomic_write, run_dir, write_run
from ..scenario import load_scenario
from . import report
from .export import check_single, earlier_recordings, export_run, file_option, target
from .options import (
    DEFAULT_METHODS_HELP,
    accuracy_warnings,
    allow_coarse_option,
    duration_option,
    named_files,
    out_option,
    parse_methods,
    preflight,
    scenario_arg,
)
from .progress import RunProgress
from .run import EXIT_DIVERGED, overrides


@click.command("compare")
@scenario_arg
@click.option("--methods", callback=parse_methods, default=None,
              help="Comma-separated methods; the first is the reference of the ratios. "
                   f"[default: {DEFAULT_METHODS_HELP}]")
@out_option
@duration_option
@file_option("rerun", ".rrd", f"Also write one rerun recording with every method (one entity tree each) to FILE "
                             f"(default: OUT/<scenario>/{COMPARE_RERUN_FILE}).")
@file_option("mcap", ".mcap", "Also write an MCAP log into each run folder (log.mcap; no FILE: one log per run).")
@click.option("--figure/--no-figure", default=True, show_default=True,
              help="Write the comparison figure (comparison.png, .svg) next to comparison.csv.")
@allow_coarse_option
def compare_cmd(scenario: Path, methods: list[str], out: Path, duration: float | None, rerun: str | None,
                mcap: str | None, figure: bool, allow_coarse: bool) -> None:
    """Run SCENARIO under each method and print the metrics side by side.

    Writes each run like `nscli run`, and OUT/<scenario>/comparison.csv with one row
    per method and one column per metric, and the figure comparison.png/.svg (torques
    per method, bars of the headline metrics). --rerun puts all methods into one
    recording, to be scrubbed together (`nscli view OUT/<scenario>`); --mcap writes
    log.mcap into each run folder. The process is warmed up first, untimed (the
    compiled kernels, two steps of each method), so the timing rows compare the
    methods, not their order. A ratio over a reference at round-off level (at most
    the metric's noise floor, its `nscli check` default absolute tolerance) shows n/a*.

    \b
    Example:
      nscli compare scenarios/planar3_singularity.yaml --methods continuous,discontinuous,dls
      nscli compare scenarios/slider_wall.yaml --rerun --duration 2
    """
    check_single(mcap, "mcap", len(methods))
    loaded = [load_scenario(scenario, overrides(m, duration, allow_coarse)) for m in methods]
    name = loaded[0].name
    mine = ["comparison.csv"] + (["comparison.png", "comparison.svg"] if figure else []) + \
        ([] if rerun else [COMPARE_RERUN_FILE])  # written (--rerun), or removed as stale
    preflight(out, loaded, files=tuple(f"{name}/{f}" for f in mine))
    given = named_files(rerun=rerun, mcap=mcap)
    rerun, mcap = given["rerun"], given["mcap"]
    accuracy_warnings(loaded[:1])
    flat: dict[str, dict] = {}
    runs: list[RunData] = []
    diverged = False
    con = report.console()
    with RunProgress(con, len(loaded)) as prog:
        with prog.phase("warming up (untimed)"):
            from ..warmup import before_timing

            before_timing(loaded)  # the first method must not pay the process's first calls
        for sc in loaded:
            res = prog.simulate(sc)
            folder = run_dir(out, sc.name, sc.method)
            earlier = earlier_recordings(folder, None, mcap)
            _, _, doc = write_run(res, folder, root=out)
            for line in export_run(res, doc, folder, None, mcap, prog, earlier):
                con.print(line)
            f = flatten(doc["metrics"])
            f.update({f"timing.{k}": v for k, v in doc["timing"].items()})
            flat[sc.method] = f
            runs.append(RunData.from_result(res, doc))
            diverged |= res.diverged
            prog.advance()
        written: list[str] = []
        rpath = target(rerun, out / name, COMPARE_RERUN_FILE)
        if rpath is not None:
            from ..recording.rerun_log import write_rrd
            from ..writing import check_links

            if not rerun:  # OUT/<scenario>/comparison.rrd: nscli's name, again no link on the way
                check_links(out, (rpath.relative_to(out),))
            with prog.phase(f"writing {rpath.name}"):
                write_rrd(runs, rpath)
            written.append(str(rpath))
        else:
            from ..recording.artifacts import remove_stale_comparison

            written += [f"removed {p} (written by an earlier compare)" for p in remove_stale_comparison(out / name, set())]
        if figure:
            from ..plots import plot_comparison

            with prog.phase("drawing comparison figure"):
                written += [str(p) for p in plot_comparison(runs, out / name, root=out)]
    from .. import comparison

    levels = runs[0].doc["metrics"]["levels"] if runs and runs[0].doc else {}
    keys = comparison.keys([flat[m] for m in methods], levels)
    con.print(report.compare_table(name, methods, flat, keys, {k: comparison.label(k, levels) for k in keys}))
    frame = pd.DataFrame([{"method": m, **flat[m]} for m in methods])
    path = out / name / "comparison.csv"
    atomic_write(path, frame.to_csv(index=False).encode(), root=out)
    con.print(f"wrote {path}")
    for w in written:
        con.print(w if w.startswith("removed ") else f"wrote {w}")
    if diverged:
        raise SystemExit(EXIT_DIVERGED)
