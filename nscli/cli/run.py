"""``nscli run``: simulate scenarios and write their metrics and time series."""

from __future__ import annotations

from pathlib import Path

import click

from ..results import run_dir, write_run
from ..runner import simulate
from ..scenario import load_scenario
from . import report
from .options import duration_option, method_option, out_option, scenario_args

EXIT_DIVERGED = 3


def overrides(method: str | None, duration: float | None) -> dict:
    o: dict = {}
    if method:
        o["projector.method"] = method
    if duration:
        o["sim.duration"] = duration
    return o


@click.command("run")
@scenario_args
@method_option
@out_option
@duration_option
def run_cmd(scenarios: tuple[Path, ...], method: str | None, out: Path, duration: float | None) -> None:
    """Simulate SCENARIO files and write metrics.json + timeseries.parquet.

    Every file is validated before the first simulation starts. Results go to
    OUT/<scenario>/<method>/. Exit status 3 if a run diverged.

    \b
    Example:
      nscli run scenarios/planar4_sim1.yaml
      nscli run scenarios/planar3_singularity.yaml --method discontinuous --duration 3
    """
    loaded = [load_scenario(p, overrides(method, duration)) for p in scenarios]
    con = report.console()
    diverged = False
    for sc in loaded:
        res = simulate(sc)
        mpath, tpath, doc = write_run(res, run_dir(out, sc.name, sc.method))
        con.print(report.run_table(doc))
        con.print(f"wrote {mpath} and {tpath.name}\n")
        diverged |= res.diverged
    if diverged:
        raise SystemExit(EXIT_DIVERGED)
