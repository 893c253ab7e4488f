"""``nscli view``: open a run's rerun recording (or MCAP log) in a viewer, or say how."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import click

from ..errors import NscliError
from ..recording import COMPARE_RERUN_FILE, MCAP_FILE, RERUN_FILE

HOW = """\
Open it where there is a display (copy the file there, or forward the port of --web-viewer):
  rerun {p}                 # native viewer (pip install rerun-sdk=={v})
  rerun --web-viewer {p}    # the same viewer, served to a browser{mcap}"""
MCAP_HOW = "\nMCAP logs also open in Foxglove (https://app.foxglove.dev, 'Open local file')."


def find_file(target: Path) -> Path:
    """The recording of a run folder, a scenario folder (comparison), or the file itself."""
    if target.is_file():
        if target.suffix.lower() not in (".rrd", ".mcap"):
            raise NscliError(f"{target}: not a recording (.rrd) or MCAP log (.mcap)")
        return target
    for name in (RERUN_FILE, COMPARE_RERUN_FILE, MCAP_FILE):
        if (target / name).is_file():
            return target / name
    if (target / "metrics.json").is_file():
        raise NscliError(f"{target}: this run has no {RERUN_FILE}; write it with `nscli run SCENARIO --rerun` "
                         f"(or `nscli view {target} --make` to build it from timeseries.parquet)")
    raise NscliError(f"{target}: no {RERUN_FILE}, {COMPARE_RERUN_FILE} or {MCAP_FILE} here; give a run folder "
                     "OUT/<scenario>/<method>, a scenario folder after `nscli compare --rerun`, or a file")


def viewer_command(path: Path) -> list[str] | None:
    """The command that opens the native viewer, or None when none can be started here."""
    exe = shutil.which("rerun")
    if exe is None or os.environ.get("CI"):
        return None
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return None
    return [exe, str(path)]


def _make(target: Path) -> Path:
    """Build recording.rrd of a run folder (or comparison.rrd of a scenario folder) from its files."""
    from ..recording import RunData
    from ..recording.rerun_log import write_rrd
    from .plot import expand

    if (target / "metrics.json").is_file():
        dirs, dest = [target], target / RERUN_FILE
    else:
        dirs, dest = expand((target,)), target / COMPARE_RERUN_FILE
    runs = [RunData.from_dir(d) for d in dirs]
    if len({r.name for r in runs}) != 1:
        raise NscliError(f"{target}: runs of several scenarios; a recording holds the methods of one scenario")
    robots = {str(r.scenario.robot.spec.urdf) for r in runs}
    if len(robots) != 1:  # the recording stores the robot's geometry once for all methods
        raise NscliError(f"{target}: runs of several robots ({', '.join(sorted(robots))}); "
                         "a recording holds the methods of one robot")
    write_rrd(runs, dest)
    click.echo(f"wrote {dest} from timeseries.parquet ({', '.join(r.method for r in runs)})")
    return dest


@click.command("view")
@click.argument("target", type=click.Path(exists=True, path_type=Path))
@click.option("--make", is_flag=True, help="Build the recording from timeseries.parquet first (no simulation).")
@click.option("--no-viewer", is_flag=True, help="Only print how to open the file.")
def view_cmd(target: Path, make: bool, no_viewer: bool) -> None:
    """Open the rerun recording of RUN_DIR (or FILE, .rrd or .mcap) in the rerun viewer.

    RUN_DIR is a run folder (recording.rrd) or a scenario folder after `nscli compare
    --rerun` (comparison.rrd). The viewer is started in the background when the `rerun`
    executable is on PATH and there is a display; otherwise (CI, ssh) this prints how
    to open the file and returns. Never waits for the viewer.

    \b
    Example:
      nscli run scenarios/planar3_singularity.yaml --rerun
      nscli view results/runs/planar3_singularity/continuous
    """
    path = _make(target) if make and target.is_dir() else find_file(target)
    from ..recording.artifacts import mismatch

    stale = mismatch(path)
    if stale:
        where = path.parent
        raise NscliError(f"{path}: stale recording: {stale}, so it shows another run than the metrics. "
                         f"Rebuild it from this run's time series with `nscli view {where} --make`, or run again "
                         "with --rerun/--mcap.")
    cmd = None if no_viewer else viewer_command(path)
    if cmd is not None:
        try:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL, start_new_session=True)
        except OSError as exc:
            click.echo(f"could not start the viewer ({exc})")
        else:
            click.echo(f"opened {path} in the rerun viewer (pid {proc.pid})")
            return
    elif not no_viewer:
        why = "`rerun` is not on PATH" if shutil.which("rerun") is None else "no display here"
        click.echo(f"cannot start the rerun viewer: {why}.")
    try:
        from importlib.metadata import version

        v = version("rerun-sdk")
    except Exception:
        v = "<the rerun-sdk version nscli uses>"
    click.echo(f"{path}")
    click.echo(HOW.format(p=path, v=v, mcap=MCAP_HOW if path.suffix.lower() == ".mcap" else ""))
