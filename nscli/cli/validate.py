"""``nscli validate``: check scenario files without simulating."""

from __future__ import annotations

from pathlib import Path

import click

from ..check import is_suite_file, load_suite
from ..errors import NscliError
from ..scenario import load_scenario
from .options import accuracy_warnings, scenario_args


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
        if is_suite_file(p):  # a suite of `nscli check`: its file and every scenario it names
            bad += _validate_suite(p)
            continue
        if _is_sweep_file(p):  # a sweep file: its design, its plan, each scenario with the sweep's `set`
            bad += _validate_sweep(p)
            continue
        try:
            sc = load_scenario(p)
        except NscliError as exc:
            bad += 1
            click.echo(f"invalid  {exc}", err=True)
            continue
        levels = ", ".join(f"{t.name} ({t.kind})" for t in sc.tasks)
        click.echo(f"ok       {p}: {sc.robot.name}, {sc.sim.steps} steps, {sc.method}; levels: {levels}")
        accuracy_warnings([sc])
    if bad:
        raise click.ClickException(f"{bad} of {len(scenarios)} file(s) invalid")


def _is_sweep_file(p: Path) -> bool:
    """A mapping with a `sweep:` key (nscli.sweep is imported only for such files: it pulls in pandas)."""
    from ..loading import peek_yaml

    raw = peek_yaml(p)
    return isinstance(raw, dict) and "sweep" in raw


def _validate_sweep(p: Path) -> int:
    from ..sweep import load_sweep_file, plan

    try:
        design = load_sweep_file(p)
        runs = plan(design)
        for f in design.scenarios:
            load_scenario(f, dict(design.fixed))
    except NscliError as exc:
        click.echo(f"invalid  {exc}", err=True)
        return 1
    click.echo(f"ok       {p}: sweep of {len(runs)} runs over {len(design.scenarios)} scenario(s)")
    return 0


def _validate_suite(p: Path) -> int:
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
