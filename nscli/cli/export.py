"""``--rerun [FILE]`` and ``--mcap [FILE]``: exporting a finished run (after the loop)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import click

from ..recording import MCAP_FILE, RERUN_FILE, RunData


def file_option(name: str, ext: str, help: str):
    """``--NAME [FILE]``: None if absent, "" if given without FILE, else FILE (must end in ``ext``)."""

    def check(ctx, param, value):
        if value is None or value == "":
            return value
        low = value.lower()
        if low.endswith((".yaml", ".yml")):
            raise click.BadParameter(
                f"{value!r} looks like a scenario file: --{name} takes an optional FILE ending in {ext}. "
                f"Put --{name} after the scenarios, or give the file as --{name}=FILE{ext}.")
        if not low.endswith(ext):
            raise click.BadParameter(f"{value!r}: the file name must end in {ext}")
        return value

    return click.option(f"--{name}", name, is_flag=False, flag_value="", default=None, metavar="[FILE]",
                        callback=check, help=help)


rerun_option = file_option("rerun", ".rrd", f"Also write a rerun recording (robot in 3D, time series) to FILE "
                                            f"(default: {RERUN_FILE} beside metrics.json).")
mcap_option = file_option("mcap", ".mcap", f"Also write an MCAP log (JSON channels, Foxglove schemas) to FILE "
                                           f"(default: {MCAP_FILE} beside metrics.json).")


def target(value: str | None, folder: Path, default: str) -> Path | None:
    """None: not wanted; "": the default file in ``folder``; else the given path."""
    if value is None:
        return None
    return Path(value) if value else folder / default


def check_single(value: str | None, name: str, runs: int) -> None:
    if value and runs > 1:
        raise click.UsageError(f"--{name} {value}: one FILE for {runs} runs; give --{name} without FILE "
                               f"(each run writes its own beside its metrics.json)")


def earlier_recordings(folder: Path, rerun: str | None, mcap: str | None) -> list[Path]:
    """The recordings in a run folder that this run does not write again (before the folder is
    replaced by the run's, nscli.writing.replace_folder, which takes them away)."""
    keep = {p.resolve() for p in (target(rerun, folder, RERUN_FILE), target(mcap, folder, MCAP_FILE)) if p is not None}
    return [p for p in (Path(folder) / RERUN_FILE, Path(folder) / MCAP_FILE) if p.is_file() and p.resolve() not in keep]


def export_run(res, doc: dict, folder: Path, rerun: str | None, mcap: str | None, prog,
               earlier: Sequence[Path] = ()) -> list[str]:
    """Write the requested exports of one run; returns 'wrote ...' lines with their times.
    ``earlier``: recordings of an earlier run that went with the old folder (reported as removed)."""
    from ..recording.artifacts import remove_stale

    lines: list[str] = []
    keep = {p for p in (target(rerun, folder, RERUN_FILE), target(mcap, folder, MCAP_FILE)) if p is not None}
    gone = list(earlier) + [p for p in remove_stale(folder, keep) if p not in earlier]
    for p in gone:  # an earlier run's recordings must not sit beside this run's metrics
        lines.append(f"removed {p} (written by an earlier run)")
    if rerun is None and mcap is None:
        return lines
    data = RunData.from_result(res, doc)
    path = target(rerun, folder, RERUN_FILE)
    if path is not None:
        from ..recording.rerun_log import write_rrd

        with prog.phase(f"writing {path.name}"):
            t0 = time.perf_counter()
            write_rrd([data], path)
            lines.append(f"wrote {path} ({time.perf_counter() - t0:.2f} s)")
    path = target(mcap, folder, MCAP_FILE)
    if path is not None:
        from ..recording.mcap_log import write_mcap

        with prog.phase(f"writing {path.name}"):
            t0 = time.perf_counter()
            write_mcap(data, path)
            lines.append(f"wrote {path} ({time.perf_counter() - t0:.2f} s)")
    return lines
