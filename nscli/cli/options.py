"""Options shared by several commands."""

from __future__ import annotations

from pathlib import Path

import click

from ..projectors import METHODS

DEFAULT_OUT = Path("results") / "runs"

scenario_args = click.argument("scenarios", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
out_option = click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=DEFAULT_OUT,
                          show_default=True, help="Root folder of the results: OUT/<scenario>/<method>/.")
duration_option = click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
                               help="Override sim.duration [s].")
method_option = click.option("--method", type=click.Choice(list(METHODS)), default=None,
                             help="Override projector.method.")


def parse_methods(ctx, param, value: str | None):
    if value is None:
        return list(METHODS)
    methods = [m.strip() for m in value.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        raise click.BadParameter(f"{', '.join(bad) or value!r}: choose from {', '.join(METHODS)}")
    return methods
