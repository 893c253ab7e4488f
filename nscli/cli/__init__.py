"""The ``nscli`` command line: a thin click group, one module per command.

Exit codes: 0 ok; 1 error (invalid scenario, missing file); 2 usage error;
3 a run diverged;
4 `check`: a metric regressed or an expectation is broken; 5 `check`: a run could not run.
"""

from __future__ import annotations

import sys

import click

from .. import __version__
from ..errors import NscliError
from .bench import bench_cmd
from .check import check_cmd
from .compare import compare_cmd
from .init import init_cmd
from .listing import list_cmd
from .plot import plot_cmd
from .report_page import report_cmd
from .run import run_cmd
from .sweep import sweep_cmd
from .tsid import tsid_cmd
from .validate import validate_cmd
from .view import view_cmd

CONTEXT = {"help_option_names": ["-h", "--help"]}


class Group(click.Group):
    """Turns library errors into one-paragraph messages (exit 1), never a traceback."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except NscliError as exc:
            raise click.ClickException(str(exc)) from None

    def resolve_command(self, ctx: click.Context, args: list[str]):
        name, cmd, rest = super().resolve_command(ctx, args)
        if name in SIMULATING and not {"-h", "--help"} & set(rest):
            _compile_notice()
        return name, cmd, rest


#: commands that run simulations (the first one on a fresh install compiles the kernels)
SIMULATING = {"run", "compare", "sweep", "check", "bench"}


def _compile_notice() -> None:
    """One line on stderr before numba first compiles the kernels (the hierarchy kernel,
    used by every run, is the marker; kernels of distances, tau_mu etc. compile on their
    own first use, a few seconds each)."""
    from .. import kernels

    try:
        if kernels.compiled() and kernels.cache_is_warm() is False:
            click.echo("nscli: compiling the control-step kernels on their first use on this install "
                       "(10-30 s, cached afterwards; NSCLI_KERNELS=numpy skips them)", err=True)
    except NscliError:
        pass  # an invalid NSCLI_KERNELS is reported by the command itself


@click.group(cls=Group, context_settings=CONTEXT)
@click.version_option(__version__, prog_name="nscli")
def main() -> None:
    """Benchmark null space projection methods for torque-controlled, redundant robots.

    \b
    Example:
      nscli run scenarios/planar4_sim1.yaml
      nscli compare scenarios/planar3_singularity.yaml
    """


for cmd in (run_cmd, compare_cmd, validate_cmd, list_cmd, init_cmd, plot_cmd, view_cmd):
    main.add_command(cmd)
main.add_command(sweep_cmd)
main.add_command(check_cmd)
main.add_command(bench_cmd)
main.add_command(report_cmd)
main.add_command(tsid_cmd)


def entry() -> None:  # pragma: no cover - console script
    sys.exit(main())
