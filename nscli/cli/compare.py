"""``nscli compare``: one scenario under several methods, side by side."""

from __future__ import annotations

from pathlib import Path

import click
import pandas as pd

from ..results import atomic_write, run_dir, write_run
from ..runner import simulate
from ..scenario import load_scenario
from . import report
from .options import duration_option, out_option, parse_methods
from .run import EXIT_DIVERGED, overrides

KEYS = ["torque_jump_max", "torque_rate_max", "torque_rate_violations", "projected_torque_rate_max",
        "feasibility_ratio_min", "tau_mu_power_max"]
LEVEL_KEYS = ["priority_leak_max", "priority_leak_max_full", "priority_leak_force_max_full", "error_final",
              "error_rms", "settling_time", "activation_switches", "time_full", "z_min"]


@click.command("compare")
@click.argument("scenario", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--methods", callback=parse_methods, default=None,
              help="Comma-separated methods; the first is the reference of the ratios. [default: all]")
@out_option
@duration_option
def compare_cmd(scenario: Path, methods: list[str], out: Path, duration: float | None) -> None:
    """Run SCENARIO under each method and print the metrics side by side.

    Writes each run like `nscli run`, and OUT/<scenario>/comparison.csv with one row
    per method and one column per metric.

    \b
    Example:
      nscli compare scenarios/planar3_singularity.yaml --methods continuous,discontinuous,dls
    """
    loaded = [load_scenario(scenario, overrides(m, duration)) for m in methods]
    flat: dict[str, dict] = {}
    diverged = False
    for sc in loaded:
        res = simulate(sc)
        _, _, doc = write_run(res, run_dir(out, sc.name, sc.method))
        f = report.flatten(doc["metrics"])
        f.update({f"timing.{k}": v for k, v in doc["timing"].items()})
        flat[sc.method] = f
        diverged |= res.diverged
    name = loaded[0].name
    keys = [k for k in KEYS if any(k in flat[m] for m in methods)]
    for task in loaded[0].tasks:
        keys += [f"levels.{task.name}.{k}" for k in LEVEL_KEYS if any(f"levels.{task.name}.{k}" in flat[m] for m in methods)]
    keys += ["timing.step_time_us_median", "timing.realtime_factor"]
    con = report.console()
    con.print(report.compare_table(name, methods, flat, keys))
    frame = pd.DataFrame([{"method": m, **flat[m]} for m in methods])
    path = out / name / "comparison.csv"
    atomic_write(path, frame.to_csv(index=False).encode())
    con.print(f"wrote {path}")
    if diverged:
        raise SystemExit(EXIT_DIVERGED)
