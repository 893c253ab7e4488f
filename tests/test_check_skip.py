"""``nscli check`` with runs of a method that cannot run here (``Method.unavailable``):
tsid without its environment is *skipped* with the reason - in the console, the verdict,
JUnit (``<skipped>``) and JSON (status ``skipped``) - and the check passes; with the
environment its runs run and are compared like any other.

The reason and the verdict's wording are the ones README states; the environment is
taken away by unsetting NSCLI_TSID_PYTHON and pointing the default folder
(``$XDG_CACHE_HOME/nscli/tsid-venv``) at an empty temporary folder.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from nscli import check as chk
from nscli import tsid_env
from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
SHORT = {"sim.duration": 0.3}
REASON = "no TSID environment (nscli tsid setup)"
OK, WHY = tsid_env.available()
needs_tsid = pytest.mark.skipif(not OK, reason=f"no TSID environment: {WHY}")
#: the scenarios tsid can express (the others have collision, self-collision or
#: manipulability tasks, or a schedule): docs/findings.md, nscli/projectors/tsid.py
TSID_RUNS = {"planar4_sim1", "planar4_sim2", "slider_wall", "panda_joint_limit", "ur5_singularity"}


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def write_suite(folder: Path, runs: list[dict]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    f = folder / "suite.yaml"
    f.write_text(yaml.safe_dump({"suite": 1, "baselines": "baselines", "runs": runs}, sort_keys=False))
    return f


def slider(methods, **set_) -> dict:
    return {"scenario": str(SCEN / "slider_wall.yaml"), "set": {**SHORT, **set_}, "methods": methods}


@pytest.fixture()
def no_tsid(monkeypatch, tmp_path):
    """No TSID environment: NSCLI_TSID_PYTHON unset, the default folder an empty one."""
    monkeypatch.delenv(tsid_env.PYTHON_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert not tsid_env.available()[0]


def test_tsid_says_when_its_environment_is_missing(no_tsid, tmp_path, monkeypatch):
    from nscli.projectors.continuous import Continuous
    from nscli.projectors.tsid import Tsid

    assert Tsid.unavailable() == REASON
    assert Continuous.unavailable() is None
    # a set-up default folder (its python and the marker setup writes) is an environment
    d = tmp_path / "cache" / "nscli" / "tsid-venv"
    (d / "bin").mkdir(parents=True)
    (d / "bin" / "python").write_text("")
    assert Tsid.unavailable() == REASON  # without the marker: not a finished setup
    (d / tsid_env.MARKER).write_text("{}")
    assert Tsid.unavailable() is None
    # NSCLI_TSID_PYTHON set: asked for, so not skipped (pointing nowhere, the run says so)
    (d / tsid_env.MARKER).unlink()
    monkeypatch.setenv(tsid_env.PYTHON_ENV, str(tmp_path / "nowhere" / "python"))
    assert Tsid.unavailable() is None


def test_check_skips_tsid_without_its_environment(no_tsid, tmp_path):
    f = write_suite(tmp_path / "s", [slider(["continuous", "tsid"])])
    up = invoke("check", f, "--update")
    assert up.exit_code == 0, up.output
    assert "1 run skipped: " + REASON in up.output
    assert (tmp_path / "s" / "baselines" / "slider_wall" / "continuous.json").is_file()
    assert not (tmp_path / "s" / "baselines" / "slider_wall" / "tsid.json").exists()  # nothing written for it

    js, xml = tmp_path / "r.json", tmp_path / "r.xml"
    r = invoke("check", f, "--json", js, "--junit", xml)
    assert r.exit_code == 0, r.output
    assert f"slider_wall/tsid: skipped - {REASON}" in r.output
    verdict = r.output.strip().splitlines()[-1]
    assert verdict.startswith("nscli check: PASS - 2 runs;") and f"; 1 run skipped: {REASON} [" in verdict
    assert "[1/1] ran slider_wall/continuous" in r.output  # only what runs is counted as running

    rep = json.loads(js.read_text())
    (t,) = [x for x in rep["runs"] if x["method"] == "tsid"]
    assert (t["status"], t["skipped"], t["metrics"], t["expectations"]) == ("skipped", REASON, [], [])
    assert rep["counts"]["skipped"] == 1 and rep["exit_code"] == 0
    assert [x["status"] for x in rep["runs"] if x["method"] == "continuous"] == ["ok"]

    ts = ET.parse(xml).getroot().find("testsuite")
    assert (ts.get("tests"), ts.get("skipped"), ts.get("failures"), ts.get("errors")) == ("2", "1", "0", "0")
    case = {c.get("name"): c for c in ts.iter("testcase")}
    sk = case["tsid"].find("skipped")
    assert sk is not None and sk.get("message") == REASON
    assert case["continuous"].find("skipped") is None


def test_several_skipped_runs_are_counted_once_by_reason(no_tsid, tmp_path):
    f = write_suite(tmp_path / "s", [slider(["tsid"]), {**slider(["tsid"]), "name": "slider_b"}])
    r = invoke("check", f, "--update")
    assert r.exit_code == 0, r.output
    assert f"2 runs skipped: {REASON}" in r.output and "wrote 0 of 2 baselines" in r.output


def test_a_refused_scenario_fails_also_without_the_environment(no_tsid, tmp_path):
    """What tsid cannot express is an error of the suite wherever it runs: not hidden as skipped."""
    f = write_suite(tmp_path / "s", [{"scenario": str(SCEN / "panda_table.yaml"), "set": SHORT,
                                      "methods": ["tsid"]}])
    r = invoke("check", f)
    assert r.exit_code == 5, r.output
    assert "panda_table/tsid: failed-to-run" in r.output and "cannot express task" in r.output
    assert "skipped" not in r.output


def test_a_misconfigured_environment_is_an_error_not_a_skip(monkeypatch, tmp_path):
    monkeypatch.setenv(tsid_env.PYTHON_ENV, str(tmp_path / "nowhere" / "python"))
    f = write_suite(tmp_path / "s", [slider(["tsid"])])
    r = invoke("check", f, "--update")
    assert r.exit_code == 5, r.output
    assert "is not a file" in r.output and "skipped" not in r.output


def test_skipping_asks_the_method_not_its_name(monkeypatch, tmp_path):
    """The check code knows no method by name: any method's ``unavailable`` skips its runs."""
    from nscli.projectors.dls import DampedLeastSquares

    monkeypatch.setattr(DampedLeastSquares, "unavailable", classmethod(lambda cls: "no dls licence here"))
    f = write_suite(tmp_path / "s", [slider(["continuous", "dls"])])
    r = invoke("check", f, "--update")
    assert r.exit_code == 0, r.output
    assert "slider_wall/dls: skipped - no dls licence here" in r.output
    assert "1 run skipped: no dls licence here" in r.output


def test_shipped_suite_without_the_environment(no_tsid):
    """The shipped suite's tsid runs are exactly the five scenarios tsid can express, and
    without the environment exactly those are skipped."""
    suite = chk.load_suite(SCEN / "suite.yaml")
    tsid = {s.id for s in suite.runs if s.method == "tsid"}
    assert tsid == TSID_RUNS
    skips = chk.unavailable_runs(suite.runs)
    assert skips == {f"{r}/tsid": REASON for r in TSID_RUNS}
    for r in TSID_RUNS:
        assert (ROOT / "results" / "baselines" / r / "tsid.json").is_file()


@needs_tsid
def test_check_runs_tsid_with_its_environment(tmp_path):
    """With the environment tsid's runs run, get baselines and compare bitwise with them."""
    f = write_suite(tmp_path / "s", [slider(["tsid"])])
    up = invoke("check", f, "--update")
    assert up.exit_code == 0, up.output
    assert "skipped" not in up.output
    js = tmp_path / "r.json"
    r = invoke("check", f, "--json", js)
    assert r.exit_code == 0, r.output
    (run,) = json.loads(js.read_text())["runs"]
    assert run["status"] == "ok" and run["skipped"] is None
    rows = [m for m in run["metrics"] if not m["metric"].startswith("timing.")]
    assert len(rows) > 20 and all(m["baseline"] == m["now"] for m in rows)  # deterministic: bitwise
    assert any(m["metric"] == "method.gains.pull.kp.x" for m in rows)  # gains compared one by one
