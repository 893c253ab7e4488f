"""``nscli validate``: check scenario files without simulating."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import NscliError
from ..scenario import load_scenario
from .options import scenario_args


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
        try:
            sc = load_scenario(p)
        except NscliError as exc:
            bad += 1
            click.echo(f"invalid  {exc}", err=True)
            continue
        levels = ", ".join(f"{t.name} ({t.kind})" for t in sc.tasks)
        click.echo(f"ok       {p}: {sc.robot.name}, {sc.sim.steps} steps, {sc.method}; levels: {levels}")
    if bad:
        raise click.ClickException(f"{bad} of {len(scenarios)} file(s) invalid")
