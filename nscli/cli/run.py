"""``nscli run``: simulate scenarios and write their metrics and time series."""

from __future__ import annotations

from pathlib import Path

import click

from ..jobs import method_override
from ..results import run_dir, write_run
from ..scenario import load_scenario
from . import report
from .export import check_single, earlier_recordings, export_run, mcap_option, rerun_option
from .options import (
    accuracy_warnings,
    allow_coarse_option,
    duration_option,
    method_option,
    named_files,
    out_option,
    preflight,
    scenario_args,
)
from .progress import RunProgress

EXIT_DIVERGED = 3


def overrides(method: str | None, duration: float | None, allow_coarse: bool = False) -> dict:
    o: dict = {}
    if allow_coarse:
        o["sim.allow_coarse"] = True
    if method:
        key, value = method_override(method)
        o[key] = value
    if duration:
        o["sim.duration"] = duration
    return o


@click.command("run")
@scenario_args
@method_option
@out_option
@duration_option
@rerun_option
@mcap_option
@allow_coarse_option
def run_cmd(scenarios: tuple[Path, ...], method: str | None, out: Path, duration: float | None,
            rerun: str | None, mcap: str | None, allow_coarse: bool) -> None:
    """Simulate SCENARIO files and write metrics.json + timeseries.parquet.

    Every file is validated, and the output location checked, before the first
    simulation starts. Results go to
    OUT/<scenario>/<method>/. With --rerun, also a rerun recording (recording.rrd:
    the robot in 3D and the time series; open it with `nscli view`); with --mcap,
    an MCAP log (log.mcap, for Foxglove). Both are written after the simulation, from
    its time series. Exit status 3 if a run diverged.

    \b
    Example:
      nscli run scenarios/planar4_sim1.yaml
      nscli run scenarios/planar3_singularity.yaml --method discontinuous --duration 3
      nscli run scenarios/planar3_singularity.yaml --rerun --mcap
    """
    check_single(rerun, "rerun", len(scenarios))
    check_single(mcap, "mcap", len(scenarios))
    loaded = [load_scenario(p, overrides(method, duration, allow_coarse)) for p in scenarios]
    preflight(out, loaded)
    given = named_files(rerun=rerun, mcap=mcap)
    rerun, mcap = given["rerun"], given["mcap"]
    accuracy_warnings(loaded)
    con = report.console()
    diverged = False
    with RunProgress(con, len(loaded)) as prog:
        for sc in loaded:
            res = prog.simulate(sc)
            folder = run_dir(out, sc.name, sc.method)
            earlier = earlier_recordings(folder, rerun, mcap)
            mpath, tpath, doc = write_run(res, folder, root=out)
            extra = export_run(res, doc, folder, rerun, mcap, prog, earlier)
            con.print(report.run_table(doc))
            con.print(f"wrote {mpath} and {tpath.name}")
            for line in extra:
                con.print(line)
            con.print()
            diverged |= res.diverged
            prog.advance()
    if diverged:
        raise SystemExit(EXIT_DIVERGED)
