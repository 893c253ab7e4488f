"""The ``nscli`` command line: a thin click group, one module per command.

Exit codes: 0 ok; 1 error (invalid scenario, missing file); 2 usage error;
3 a run diverged;
4 `check`: a metric regressed or an expectation is broken; 5 `check`: a run could not run;
141 the output pipe was closed (`nscli ... | head -1`), quietly.
"""

from __future__ import annotations

import importlib
import os
import sys

import click

from .. import __version__, loading
from ..errors import NscliError, short

CONTEXT = {"help_option_names": ["-h", "--help"]}
ARGV = "nscli.argv"

#: command -> (module of nscli.cli, attribute, the first paragraph of its help). A command's
#: module (and the simulation stack it pulls in: Pinocchio, numba, PyBullet, pandas, ...) is
#: imported only when that command runs, so ``nscli --help`` and ``--version`` stay light;
#: tests/test_cli.py checks that the help here is the command's own.
COMMANDS = {
    "bench": ("bench", "bench_cmd", "Time the nscli control step against the floor loop (PyBullet step + state read + "
                                    "Pinocchio terms + gravity PD), interleaved in one process."),
    "check": ("check", "check_cmd", "Run a SUITE of scenarios x methods and compare their metrics with stored baselines."),
    "compare": ("compare", "compare_cmd", "Run SCENARIO under each method and print the metrics side by side."),
    "init": ("init", "init_cmd", "Start your own scenarios or suite from the shipped ones."),
    "list": ("listing", "list_cmd", "List robots (with joints and frames), scenarios, methods or task kinds "
                                   "(plugins included)."),
    "plot": ("plot", "plot_cmd", "Write paper-style figures (PNG and SVG) of RUN_DIR folders written by `nscli run`."),
    "report": ("report_page", "report_cmd", "Write one self-contained HTML page (no network needed) from "
                                            "RESULTS_DIR... ."),
    "run": ("run", "run_cmd", "Simulate SCENARIO files and write metrics.json + timeseries.parquet."),
    "sweep": ("sweep", "sweep_cmd", "Run every combination of --grid values x methods x seeds over SCENARIO files."),
    "tsid": ("tsid", "tsid_cmd", "TSID's own Python environment for `method: tsid` (TSID cannot be installed beside pin 4)."),
    "validate": ("validate", "validate_cmd", "Check SCENARIO files: keys, values, robot, frames, joints. "
                                             "Nothing is simulated."),
    "view": ("view", "view_cmd", "Open the rerun recording of RUN_DIR (or FILE, .rrd or .mcap) in the rerun viewer."),
}


def _short_help(text: str, limit: int) -> str:
    """The first sentence of ``text`` within ``limit`` characters (as click's own listing;
    click.utils.make_default_short_help is deprecated for removal in click 9)."""
    first = text.split(". ")[0].strip().rstrip(".")
    if len(first) <= limit:
        return first
    cut = first[: max(limit - 3, 1)].rsplit(" ", 1)[0]
    return cut + "..."


class Group(click.Group):
    """The error boundary: every error becomes a one-paragraph message (exit 1), never a
    traceback. :class:`~nscli.errors.NscliError` (bad input) prints its message; an
    OSError names the file and the system's reason; anything else is an internal error,
    reported with the command's input files and a request for a bug report
    (``NSCLI_DEBUG=1`` shows the traceback instead). Imports a command's module when the
    command is used (:data:`COMMANDS`)."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        ctx.meta[ARGV] = list(args)  # for the internal-error message (click consumes them)
        loading.forget_files_read()
        return super().parse_args(ctx, args)

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(self.commands) | set(COMMANDS))

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in self.commands and name in COMMANDS:
            module, attr, _ = COMMANDS[name]
            self.add_command(getattr(importlib.import_module(f"{__name__}.{module}"), attr), name)
        return self.commands.get(name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """click's listing, from :data:`COMMANDS` for the commands not imported yet."""
        names = self.list_commands(ctx)
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            cmd = self.commands.get(name)
            if cmd is not None:
                if not cmd.hidden:
                    rows.append((name, cmd.get_short_help_str(limit)))
            else:
                rows.append((name, _short_help(COMMANDS[name][2], limit)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except (click.ClickException, click.exceptions.Exit, click.Abort):
            raise
        except NscliError as exc:
            raise click.ClickException(str(exc)) from None
        except BrokenPipeError:  # the reader went away (`nscli ... | head -1`): quietly, 141
            from .streams import exit_on_broken_pipe

            exit_on_broken_pipe()
        except Exception as exc:
            if os.environ.get("NSCLI_DEBUG"):
                raise
            raise click.ClickException(boundary_message(exc, ctx)) from None

    def resolve_command(self, ctx: click.Context, args: list[str]):
        name, cmd, rest = super().resolve_command(ctx, args)
        if name in SIMULATING and not {"-h", "--help"} & set(rest):
            _compile_notice()
        return name, cmd, rest


def boundary_message(exc: BaseException, ctx: click.Context | None = None) -> str:
    """The one paragraph for an exception that is not an NscliError."""
    if isinstance(exc, OSError) and not isinstance(exc, BrokenPipeError) and exc.errno is not None:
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
    """' (input: <files>)' from the command line's existing files and the files read."""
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


def entry() -> None:  # pragma: no cover - console script
    sys.exit(main())
