"""``nscli bench``: control-step cost against the simulator's floor."""

from __future__ import annotations

import json
from pathlib import Path

import click
from rich.table import Table

from .. import kernels
from ..bench import bench, bench_methods
from ..bench import scaling as run_scaling
from ..jobs import method_override
from ..scenario import load_scenario
from . import report
from .options import duration_option, resolve_scenarios, scenario_file

DEFAULT = ["planar4_sim1", "panda_table"]  # names: ./scenarios/ or shipped


@click.command("bench")
@click.argument("scenarios", nargs=-1, callback=resolve_scenarios, type=click.Path(path_type=Path))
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
@click.option("--sweep", "sweep", is_flag=True,
              help="Instead: time `nscli sweep SCENARIO --grid GRID --methods continuous --workers W` end to end "
                   "(default: the 10-run panda_table sweep, 1 s each), with each run's split.")
@click.option("--grid", default=None, metavar="KEY=RANGE", help="--sweep: the swept key [default: "
              "tasks.table_avoidance.stiffness=1000:3000:10].")
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True, help="--sweep: worker processes.")
def bench_cmd(scenarios: tuple[Path, ...], duration: float | None, rounds: int, as_json: bool, scaling: bool,
              reference: bool, methods: str | None, sweep: bool, grid: str | None, workers: int) -> None:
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
      nscli bench --sweep
    """
    if sweep:
        _sweep(scenarios, grid, duration, workers, as_json)
        return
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
                variants = [load_scenario(p, {**over, **dict([method_override(m)])}) for m in names]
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
    cols = ["scenario", "dof", "levels", "floor", "floor p90", "floor p99", "full", "full p90", "full p99", "full/floor",
            "realtime"]
    if reference:
        cols += ["numpy", "speed-up"]
    for col in cols:
        t.add_column(col, justify="right" if col != "scenario" else "left")
    for name, res in results.items():
        row = [name, str(res["dof"]), str(res["levels"]), f"{res['floor_us']:.1f}", f"{res['floor_p90_us']:.1f}",
               f"{res['floor_p99_us']:.1f}", f"{res['full_us']:.1f}", f"{res['full_p90_us']:.1f}",
               f"{res['full_p99_us']:.1f}", f"{res['ratio']:.2f}", f"{res['realtime_factor']:.2f}"]
        if reference:
            row += [f"{res['reference_us']:.1f}", f"{res['speedup']:.1f}"]
        t.add_row(*row)
    con.print(t)
    pt = Table(title="per phase (us per step, medians)", title_justify="left")
    pt.add_column("scenario")
    phases = list(next(iter(results.values()))["phases_us"])
    for ph in phases:
        pt.add_column(ph, justify="right")
    for name, res in results.items():
        pt.add_row(name, *[f"{res['phases_us'][ph]:.1f}" for ph in phases])
    con.print(pt)


def _sweep(scenarios: tuple[Path, ...], grid: str | None, duration: float | None, workers: int, as_json: bool) -> None:
    from ..bench_sweep import GRID, SCENARIO, SPLIT, bench_sweep

    if len(scenarios) > 1:
        raise click.UsageError("--sweep takes one scenario")
    res = bench_sweep(scenarios[0] if scenarios else scenario_file(Path(SCENARIO)), grid or GRID, duration or 1.0,
                      workers)
    if as_json:
        click.echo(json.dumps(res, indent=2))
        return
    con = report.console()
    t = Table(title=f"{res['command']}: {res['wall_s']:.2f} s end to end ({len(res['runs'])} runs; "
                    f"sum of the runs {res['run_time_sum_s']:.2f} s)", title_justify="left")
    for col in ("run", "worker", "wall [s]", "load+serialize", "setup", "first step", "steps", "wall / (N x step)"):
        t.add_column(col, justify="left" if col in ("run", "worker") else "right")
    for r in res["runs"]:
        t.add_row(r["run_id"][-12:] + (" (first)" if r["first_of_worker"] else ""), r["worker"].split(":")[-1],
                  f"{r['wall_s']:.3f}", *[f"{r[k]:.3f}" for k in SPLIT], f"{r['overhead']:.2f}")
    m = res["median"]
    t.add_row("median", "", f"{m['wall_s']:.3f}", *[f"{m[k]:.3f}" for k in SPLIT], f"{m['overhead']:.2f}")
    con.print(t)
