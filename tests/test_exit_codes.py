"""Every documented exit status of every command (README "Commands", "Exit status of
nscli check", "Sweeps"), the precedence in `check` (5 > 1 > 4), `--update` with broken
expectations, and `--help` of every command.

Runs are the slider scenario shortened to a fraction of a second.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from nscli.cli import main

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
SLIDER = SCEN / "slider_wall.yaml"
SHORT = ("--duration", "0.3")


def invoke(*args):
    r = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)
    assert "Traceback" not in r.output, r.output
    return r


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("exit")
    raw = yaml.safe_load(SLIDER.read_text())
    bad = dict(raw, sim={**raw["sim"], "dtt": 0.1})
    (d / "invalid.yaml").write_text(yaml.safe_dump(bad))
    div = yaml.safe_load(SLIDER.read_text())
    div["tasks"][1]["stiffness"] = 1e8  # explicit integration at 1 ms is unstable
    div["sim"]["allow_coarse"] = True  # else refused at load as numerically unstable (nscli.accuracy)
    div["sim"]["torque_limits"] = False
    (d / "diverges.yaml").write_text(yaml.safe_dump(div))
    return d


def test_help_of_every_command():
    names = set(main.list_commands(None))  # the commands are imported when used (nscli.cli.COMMANDS)
    assert {"run", "compare", "validate", "list", "plot", "view", "check", "sweep", "bench"} <= names
    for cmd in sorted(names) + [None]:
        r = invoke(*([cmd] if cmd else []), "--help")
        assert r.exit_code == 0 and "Example" in r.output and "Usage" in r.output, cmd


def test_run(files, tmp_path):
    assert invoke("run", SLIDER, *SHORT, "--out", tmp_path).exit_code == 0
    r = invoke("run", files / "invalid.yaml", "--out", tmp_path)
    assert r.exit_code == 1 and "sim.dtt" in r.output
    assert invoke("run", tmp_path / "missing.yaml", "--out", tmp_path).exit_code in (1, 2)
    assert invoke("run", SLIDER, "--method", "svd", "--out", tmp_path).exit_code == 2
    assert invoke("run", files / "diverges.yaml", *SHORT, "--out", tmp_path).exit_code == 3


def test_compare(files, tmp_path):
    ms = ("--methods", "continuous,discontinuous", "--no-figure")
    assert invoke("compare", SLIDER, *SHORT, *ms, "--out", tmp_path).exit_code == 0
    assert invoke("compare", files / "invalid.yaml", *ms, "--out", tmp_path).exit_code == 1
    assert invoke("compare", SLIDER, "--methods", "svd", "--out", tmp_path).exit_code == 2
    assert invoke("compare", files / "diverges.yaml", *SHORT, *ms, "--out", tmp_path).exit_code == 3


def test_validate_list(files):
    assert invoke("validate", SLIDER).exit_code == 0
    r = invoke("validate", SLIDER, files / "invalid.yaml")
    assert r.exit_code == 1 and "invalid.yaml" in r.output
    assert invoke("validate").exit_code == 2
    assert invoke("list", "robots").exit_code == 0
    assert invoke("list", "nothing").exit_code == 2


def test_plot_view(tmp_path):
    assert invoke("run", SLIDER, *SHORT, "--out", tmp_path).exit_code == 0
    run = tmp_path / "slider_wall" / "continuous"
    assert invoke("plot", run, "--only", "torques").exit_code == 0
    assert invoke("plot", tmp_path / "nope").exit_code == 2  # not an existing folder (click)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert invoke("plot", empty).exit_code == 1  # no run in it: a message, not a traceback
    assert invoke("view", run, "--no-viewer").exit_code == 1  # no recording.rrd yet
    assert invoke("view", run, "--make", "--no-viewer").exit_code == 0
    assert invoke("view", tmp_path / "nope").exit_code == 2


def test_bench(files):
    assert invoke("bench", files / "invalid.yaml", "--duration", "0.05", "--rounds", "1").exit_code == 1
    assert invoke("bench", "--rounds", "0").exit_code == 2


def test_sweep_exit_codes(files, tmp_path):
    base = ("--methods", "continuous", "--workers", "1", "--no-figures", *SHORT)
    r = invoke("sweep", SLIDER, "--grid", "tasks.pull.stiffness=10,20", *base, "--out", tmp_path / "ok")
    assert r.exit_code == 0, r.output
    r = invoke("sweep", SLIDER, "--grid", "tasks.pull.stiffness=20,1e8", "--set", "sim.torque_limits=false", "--set", "sim.allow_coarse=true",
               *base, "--out", tmp_path / "div")
    assert r.exit_code == 3, r.output  # one run diverged, the other is kept
    table = (tmp_path / "div").rglob("table.csv")
    assert sum(1 for _ in table) == 1
    r = invoke("sweep", SLIDER, "--grid", "sim.dtt=0.1,0.2", *base, "--out", tmp_path / "fail")
    assert r.exit_code == 1, r.output
    # ok, diverged and failed (a stiffness that is not a number) in one sweep: 1 wins
    r = invoke("sweep", SLIDER, "--grid", "tasks.pull.stiffness=20,1e8,soft", "--set", "sim.torque_limits=false", "--set", "sim.allow_coarse=true",
               *base, "--out", tmp_path / "both")
    assert r.exit_code == 1, r.output
    # a malformed --grid is reported as an error (1) with its option named, before any run
    r = invoke("sweep", SLIDER, "--grid", "no-equals-sign", *base, "--out", tmp_path / "u")
    assert r.exit_code == 1 and "--grid" in r.output and not (tmp_path / "u").exists(), r.output


# ------------------------------------------------------------------ check


def write_suite(folder: Path, runs: list[dict]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    f = folder / "suite.yaml"
    f.write_text(yaml.safe_dump({"suite": 1, "baselines": "baselines", "runs": runs}, sort_keys=False))
    return f


def two_runs(**extra):
    return [{"scenario": str(SLIDER), "set": {"sim.duration": 0.3}, "methods": ["continuous"], **extra},
            {"scenario": str(SLIDER), "name": "other", "set": {"sim.duration": 0.3}, "methods": ["discontinuous"]}]


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    d = tmp_path_factory.mktemp("check")
    f = write_suite(d, two_runs())
    r = invoke("check", f, "--update")
    assert r.exit_code == 0, r.output
    return d


@pytest.fixture()
def suite(stored, tmp_path):
    d = tmp_path / "s"
    shutil.copytree(stored, d)
    return d


def regress(d: Path) -> None:
    """Make the continuous run's stored torque_jump_max smaller: now it regressed."""
    p = d / "baselines" / "slider_wall" / "continuous.json"
    doc = json.loads(p.read_text())
    doc["metrics"]["torque_jump_max"] *= 0.5
    p.write_text(json.dumps(doc))


def test_check_0_and_4(suite):
    assert invoke("check", suite / "suite.yaml").exit_code == 0
    regress(suite)
    assert invoke("check", suite / "suite.yaml").exit_code == 4


def test_check_1_over_4(suite):
    regress(suite)
    (suite / "baselines" / "other" / "discontinuous.json").unlink()
    r = invoke("check", suite / "suite.yaml")
    assert r.exit_code == 1 and "discontinuous.json" in r.output, r.output


def test_check_5_over_1_and_4(suite):
    regress(suite)
    (suite / "baselines" / "other" / "discontinuous.json").unlink()
    runs = two_runs()
    runs[1]["set"]["sim.dtt"] = 0.1  # `other` cannot run
    write_suite(suite, runs)
    assert invoke("check", suite / "suite.yaml").exit_code == 5
    runs = two_runs()
    runs.append({"scenario": str(SLIDER), "name": "third", "set": {"sim.dtt": 0.1}, "methods": ["continuous"]})
    write_suite(suite, runs)
    regress(suite)
    assert invoke("check", suite / "suite.yaml").exit_code == 5


def test_check_update_accepts_regressions_but_not_broken_expectations(suite):
    regress(suite)
    r = invoke("check", suite / "suite.yaml", "--update")
    assert r.exit_code == 0, r.output
    runs = two_runs(expect={"torque_jump_max": {"lt": 1e-9}})  # cannot hold
    write_suite(suite, runs)
    r = invoke("check", suite / "suite.yaml", "--update")
    assert r.exit_code == 4 and "broken" in r.output, r.output
    assert invoke("check", suite / "suite.yaml").exit_code == 4


def test_check_usage_and_bad_suite(suite, tmp_path):
    assert invoke("check", suite / "suite.yaml", "--only", "nothing/*").exit_code == 2
    bad = tmp_path / "bad.yaml"
    bad.write_text("suite: 1\nruns: 3\n")
    assert invoke("check", bad).exit_code == 1
