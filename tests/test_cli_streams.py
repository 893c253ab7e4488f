"""The CLI's streams: a reader that goes away (`nscli ... | head -1`) ends the command
quietly with 141 (128 + SIGPIPE, as a shell reports `yes | head -1`); off a terminal the
output honours COLUMNS and is not wrapped otherwise."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SLIDER = ROOT / "scenarios" / "slider_wall.yaml"
NSCLI = [sys.executable, "-c", "import sys; from nscli.cli import main; sys.exit(main())"]


def test_conventional_status_is_that_of_sigpipe():
    assert 128 + signal.SIGPIPE == 141  # POSIX shells: 128 + the signal number


def test_closed_pipe_before_any_output_exits_141_quietly():
    proc = subprocess.Popen([*NSCLI, "list", "methods"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the first line is written
    err = proc.stderr.read().decode()
    assert proc.wait(60) == 141, err
    assert err == ""


def test_sweep_piped_into_head_exits_141_after_its_runs(tmp_path):
    cmd = [*NSCLI, "sweep", str(SLIDER), "--methods", "dls", "--grid", "tasks.wall.activation.n_max=2,5",
           "--duration", "0.05", "--workers", "1", "--no-figures", "--out", str(tmp_path)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline().decode()  # head -1
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(120) == 141, err
    assert first.startswith("sweep slider_wall: 2 runs") and "Traceback" not in err and "Error" not in err
    assert len(list((tmp_path / "slider_wall" / "runs").glob("*/run.json"))) == 2  # the runs were not cut short


def _run(tmp_path: Path, out: Path, env: dict) -> list[str]:
    r = CliRunner().invoke(main, ["run", str(SLIDER), "--method", "dls", "--duration", "0.05", "--out", str(out)],
                           env=env, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return r.output.splitlines()


def test_columns_is_honoured_off_a_terminal(tmp_path):
    lines = _run(tmp_path, tmp_path / "o", {"COLUMNS": "50"})
    assert max(map(len, lines)) <= 50 and any(len(x) > 40 for x in lines)
    wide = _run(tmp_path, tmp_path / "o", {"COLUMNS": "200"})
    assert max(map(len, wide)) > 50  # the same table, no longer squeezed


def test_no_wrapping_off_a_terminal_without_columns(tmp_path):
    out = tmp_path / ("a_long_folder_name_" * 9)  # a path of more than 180 characters
    lines = _run(tmp_path, out, {"COLUMNS": None})
    path = str(out / "slider_wall" / "dls" / "metrics.json")
    assert len(path) > 140
    assert any(path in line for line in lines), lines  # on one line, not split at 140 columns
