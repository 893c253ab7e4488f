"""``nscli bench``: control-step cost against the simulator's floor."""

from __future__ import annotations

import json
from pathlib import Path

import click
from rich.table import Table

from .. import kernels
from ..bench import bench, bench_methods
from ..bench import scaling as run_scaling
from ..scenario import load_scenario
from . import report
from .options import duration_option, resolve_scenarios, scenario_file

DEFAULT = ["planar4_sim1", "panda_table"]  # names: ./scenarios/ or shipped


@click.command("bench")
@click.argument("scenarios", nargs=-1, callback=resolve_scenarios, type=click.Path(dir_okay=False, path_type=Path))
@duration_option
@click.option("--rounds", type=click.IntRange(min=1), default=3, show_default=True,
              help="Interleaved floor/full rounds per scenario.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of tables.")
@click.option("--scaling", is_flag=True,
              help="Instead of scenarios: us/step vs 1..5 levels on planar3, panda and baxter (synthetic stacks).")
@click.option("--reference", is_flag=True,
              help="Also time the numpy reference step (NSCLI_KERNELS=numpy) in the same rounds: the kernels' speed-up.")
@click.option("--methods", default=None, metavar="M1,M2,...",
              help="Time each scenario under these methods, all in the same interleaved rounds (e.g. continuous,hqp).")
def bench_cmd(scenarios: tuple[Path, ...], duration: float | None, rounds: int, as_json: bool, scaling: bool,
              reference: bool, methods: str | None) -> None:
    """Time the nscli control step against the floor loop (PyBullet step + state read +
    Pinocchio terms + gravity PD), interleaved in one process.

    Prints us/step (median, p90), realtime factor at the scenario's dt, the ratio
    full/floor and the per-phase breakdown. This is the project's benchmark: the test
    suite has no timed tests. Default scenarios: planar4_sim1, panda_table.

    \b
    Example:
      nscli bench --duration 2
      nscli bench scenarios/baxter_hands.yaml --json
      nscli bench --scaling
      nscli bench scenarios/panda_table.yaml --reference
      nscli bench scenarios/panda_table.yaml --methods continuous,hqp,weighted
    """
    if scaling:
        results = {r.scenario: r.as_dict(1e-3) for r in run_scaling(duration or 0.5, rounds, reference=reference)}
    else:
        paths = list(scenarios) or [scenario_file(Path(p)) for p in DEFAULT]
        over = {"sim.duration": duration} if duration else {}
        if methods:
            if reference:
                raise click.UsageError("--methods and --reference are not combined")
            names = [m.strip() for m in methods.split(",") if m.strip()]
            results = {}
            for p in paths:
                variants = [load_scenario(p, {**over, "projector.method": m}) for m in names]
                for r in bench_methods(variants, rounds):
                    results[r.scenario] = r.as_dict(variants[0].sim.dt)
            reference = False
        if not methods:
            loaded = [load_scenario(p, over) for p in paths]
            refs: list = [None] * len(loaded)
            if reference:
                with kernels.using("numpy"):
                    refs = [load_scenario(p, over) for p in paths]
            results = {sc.name: bench(sc, rounds, ref).as_dict(sc.sim.dt) for sc, ref in zip(loaded, refs)}
    if as_json:
        click.echo(json.dumps(results, indent=2))
        return
    con = report.console()
    t = Table(title=f"nscli bench ({rounds} interleaved rounds; us per step, medians)", title_justify="left")
    cols = ["scenario", "dof", "levels", "floor", "floor p90", "full", "full p90", "full/floor", "realtime"]
    if reference:
        cols += ["numpy", "speed-up"]
    for col in cols:
        t.add_column(col, justify="right" if col != "scenario" else "left")
    for name, r in results.items():
        row = [name, str(r["dof"]), str(r["levels"]), f"{r['floor_us']:.1f}", f"{r['floor_p90_us']:.1f}",
               f"{r['full_us']:.1f}", f"{r['full_p90_us']:.1f}", f"{r['ratio']:.2f}", f"{r['realtime_factor']:.2f}"]
        if reference:
            row += [f"{r['reference_us']:.1f}", f"{r['speedup']:.1f}"]
        t.add_row(*row)
    con.print(t)
    p = Table(title="per phase (us per step, medians)", title_justify="left")
    p.add_column("scenario")
    phases = list(next(iter(results.values()))["phases_us"])
    for ph in phases:
        p.add_column(ph, justify="right")
    for name, r in results.items():
        p.add_row(name, *[f"{r['phases_us'][ph]:.1f}" for ph in phases])
    con.print(p)
