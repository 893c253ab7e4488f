"""The ``nscli`` command line: a thin click group, one module per command.

Exit codes: 0 ok; 1 error (invalid scenario, missing file); 2 usage error;
3 a run diverged;
4 `check`: a metric regressed or an expectation is broken; 5 `check`: a run could not run.
"""

from __future__ import annotations

import os
import sys

import click

from .. import __version__, loading
from ..errors import NscliError, short
from .bench import bench_cmd
from .check import check_cmd
from .compare import compare_cmd
from .init import init_cmd
from .listing import list_cmd
from .plot import plot_cmd
from .report_page import report_cmd
from .run import run_cmd
from .sweep import sweep_cmd
from .validate import validate_cmd
from .view import view_cmd

CONTEXT = {"help_option_names": ["-h", "--help"]}
ARGV = "nscli.argv"


class Group(click.Group):
    """The error boundary: every error becomes a one-paragraph message (exit 1), never a
    traceback. :class:`~nscli.errors.NscliError` (bad input) prints its message; an
    OSError names the file and the system's reason; anything else is an internal error,
    reported with the command's input files and a request for a bug report
    (``NSCLI_DEBUG=1`` shows the traceback instead)."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        ctx.meta[ARGV] = list(args)  # for the internal-error message (click consumes them)
        loading.forget_files_read()
        return super().parse_args(ctx, args)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except (click.ClickException, click.exceptions.Exit, click.Abort):
            raise
        except NscliError as exc:
            raise click.ClickException(str(exc)) from None
        except Exception as exc:
            if os.environ.get("NSCLI_DEBUG"):
                raise
            raise click.ClickException(boundary_message(exc, ctx)) from None


def boundary_message(exc: BaseException, ctx: click.Context | None = None) -> str:
    """The one paragraph for an exception that is not an NscliError."""
    if isinstance(exc, OSError) and not isinstance(exc, (BrokenPipeError,)) and exc.errno is not None:
        where = exc.filename or "the output"
        return f"{_printable(str(where))}: {exc.strerror or exc} (nothing more was written)"
    if isinstance(exc, ValueError) and "null byte" in str(exc):  # os.stat of a path with NUL (click.Path)
        return "a file or folder name given contains a NUL character, which no file system takes"
    if isinstance(exc, MemoryError):
        return (f"ran out of memory{_inputs(ctx)}; the input asks for more than this machine has "
                "(a shorter sim.duration or a coarser grid needs less)")
    return (f"internal error{_inputs(ctx)}: {type(exc).__name__}: {short(str(exc), 200)}. This is a bug in "
            f"nscli {__version__}, not a problem of your file's format: please report it with the command line "
            "and the file(s) named here (NSCLI_DEBUG=1 shows the traceback).")


def _printable(text: str) -> str:
    return text.replace("\x00", "\\0")


def _inputs(ctx: click.Context | None) -> str:
    """' while reading/running <files>' from the command line's existing files."""
    args = list(ctx.meta.get(ARGV, ())) if ctx is not None else list(sys.argv[1:])
    files = []
    for a in args:
        try:
            if "\x00" not in a and not a.startswith("-") and os.path.isfile(a):
                files.append(a)
        except (OSError, ValueError):
            pass
    files += [f for f in loading.files_read() if f not in files]
    return f" (input: {', '.join(files[:6])}{', ...' if len(files) > 6 else ''})" if files else ""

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


def entry() -> None:  # pragma: no cover - console script
    sys.exit(main())
