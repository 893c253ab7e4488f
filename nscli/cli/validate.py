"""``nscli validate``: check scenario files without simulating.

Scenarios are loaded with the numpy reference kernels (``kernels="numpy"``): loading
evaluates the model once, at q0, for the time-step estimate (:mod:`nscli.accuracy`), and
the compiled kernels would cost more to load from numba's cache (~0.65 s) than that one
evaluation; the two agree to rounding, so the same files are refused. ``nscli.check`` is
imported only for a suite file (it pulls in the runner and the recorders).
"""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import NscliError
from ..loading import peek_yaml
from ..scenario import load_scenario
from .options import accuracy_warnings, scenario_args


#: the kernel mode validate loads scenarios with (see the module doc)
KERNELS = "numpy"


@click.command("validate")
@scenario_args
def validate_cmd(scenarios: tuple[Path, ...]) -> None:
    """Check SCENARIO files: keys, values, robot, frames, joints. Nothing is simulated.

    Prints one line per file; exit status 1 if any file is invalid.

    \b
    Example:
      nscli validate scenarios/*.yaml
    """
    bad = 0
    for p in scenarios:
        raw = peek_yaml(p)
        if isinstance(raw, dict) and "suite" in raw:  # a suite of `nscli check`: its file and every scenario it names
            bad += _validate_suite(p)
            continue
        if isinstance(raw, dict) and "sweep" in raw:  # a sweep file: its design, its plan, each scenario with the sweep's `set`
            bad += _validate_sweep(p)
            continue
        try:
            sc = load_scenario(p, kernels=KERNELS)
        except NscliError as exc:
            bad += 1
            click.echo(f"invalid  {exc}", err=True)
            continue
        levels = ", ".join(f"{t.name} ({t.kind})" for t in sc.tasks)
        click.echo(f"ok       {p}: {sc.robot.name}, {sc.sim.steps} steps, {sc.method}; levels: {levels}")
        accuracy_warnings([sc])
    if bad:
        raise click.ClickException(f"{bad} of {len(scenarios)} file(s) invalid")


def _validate_sweep(p: Path) -> int:
    from ..sweep import load_sweep_file, plan

    try:
        design = load_sweep_file(p)
        runs = plan(design)
        for f in design.scenarios:
            load_scenario(f, dict(design.fixed), kernels=KERNELS)
    except NscliError as exc:
        click.echo(f"invalid  {exc}", err=True)
        return 1
    click.echo(f"ok       {p}: sweep of {len(runs)} runs over {len(design.scenarios)} scenario(s)")
    return 0


def _validate_suite(p: Path) -> int:
    from ..check import load_suite

    try:
        suite = load_suite(p)
    except NscliError as exc:
        click.echo(f"invalid  {exc}", err=True)
        return 1
    errors = list(dict.fromkeys(s.load_error for s in suite.runs if s.load_error))
    for e in errors:
        click.echo(f"invalid  {p}: {e}", err=True)
    if not errors:
        click.echo(f"ok       {p}: suite of {len(suite.runs)} runs, baselines in {suite.baselines}")
    return int(bool(errors))
