"""``nscli check``: suites, baselines, tolerances, expectations, reports, exit codes.

Small temporary suites of the shipped slider scenario, shortened to 0.5 s, keep this
fast; the shipped suite itself is only loaded (its full check runs in .ci/run).
"""

from __future__ import annotations

import json
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from nscli import check as chk
from nscli import metrics
from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
SLIDER = str(SCEN / "slider_wall.yaml")
SHORT = {"sim.duration": 0.5}


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def write_suite(folder: Path, runs: list[dict], **top) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    f = folder / "suite.yaml"
    f.write_text(yaml.safe_dump({"suite": 1, "baselines": "baselines", "runs": runs, **top}, sort_keys=False))
    return f


def slider_run(**kw) -> dict:
    run = {"scenario": SLIDER, "set": dict(SHORT), "methods": ["continuous", "discontinuous"]}
    run.update(kw)
    return run


@pytest.fixture(scope="module")
def stored(tmp_path_factory) -> Path:
    """A suite of two short slider runs with baselines written by --update, once."""
    d = tmp_path_factory.mktemp("stored")
    f = write_suite(d, [slider_run()])
    r = invoke("check", f, "--update")
    assert r.exit_code == 0, r.output
    return d


@pytest.fixture()
def suite_dir(stored: Path, tmp_path: Path) -> Path:
    """A private copy of ``stored`` to perturb."""
    d = tmp_path / "s"
    shutil.copytree(stored, d)
    return d


def edit_baseline(d: Path, method: str, edit) -> None:
    p = d / "baselines" / "slider_wall" / f"{method}.json"
    doc = json.loads(p.read_text())
    edit(doc)
    p.write_text(json.dumps(doc))


def report(path: Path) -> dict:
    return json.loads(path.read_text())


def rows(rep: dict, key: str) -> dict[str, dict]:
    run = next(r for r in rep["runs"] if r["key"] == key)
    return {m["metric"]: m for m in run["metrics"]}


# ----------------------------------------------------------------- tolerances (no simulation)


def test_default_tolerances_by_metric_type():
    t = chk.default_tolerance("levels.tcp.priority_leak_max")
    assert (t.direction, t.rel) == ("lower", chk.PHYSICS_REL) and t.abs > 0
    assert chk.default_tolerance("feasibility_ratio_min").direction == "higher"
    assert chk.default_tolerance("levels.x.feasibility_ratio_min").direction == "higher"
    for key in ("torque_rate_violations", "levels.w.activation_switches"):
        t = chk.default_tolerance(key)
        assert (t.direction, t.rel, t.abs) == ("lower", 0.0, 0.0)
    assert chk.default_tolerance("levels.tcp.settling_time").null_worst
    assert all(chk.default_tolerance(f"timing.{k}").ignore for k in chk.TIMING)
    assert chk.default_tolerance("levels.w.z_min").direction == "either"


def test_every_metric_has_a_direction():
    """Each metric nscli.metrics writes is in the table (add new metrics to DIRECTIONS)."""
    src = (ROOT / "nscli" / "metrics.py").read_text()
    keys = set(re.findall(r'(?:out|L)\["(\w+)"\]', src)) | set(re.findall(r'"(\w+)":', src))
    unknown = keys - set(chk.DIRECTIONS) - set(chk.TIMING) - {"diverged_at", "diverged_reason", "levels", "events", "method", "obstacles"}
    assert not unknown, f"add to nscli.check.DIRECTIONS: {sorted(unknown)}"
    fake = SimpleNamespace(series=SimpleNamespace(step_ns=np.array([1000, 2000]), t=np.zeros(2),
                                                  phase_ns=np.ones((2, 8), dtype=np.int64)),
                           scenario=SimpleNamespace(sim=SimpleNamespace(dt=0.001)), wall_s=1.0)
    assert set(metrics.timing(fake)) == set(chk.TIMING)


@pytest.mark.parametrize("base, now, status", [
    (10.0, 10.0, "ok"),
    (10.0, 10.0 + 5e-6, "ok"),  # within 1e-6 rel
    (10.0, 10.1, "regressed"),  # a larger torque jump
    (10.0, 9.0, "improved"),  # a smaller one
    (1e-13, 3e-13, "ok"),  # round-off below the absolute part
    (None, None, "ok"),
    (3.0, None, "missing"),
    (None, 3.0, "new"),
])
def test_compare_torque_jump(base, now, status):
    tol = chk.default_tolerance("torque_jump_max")
    assert chk.compare_value("torque_jump_max", base, now, tol).status == status


def test_compare_directions_and_nulls():
    feas = chk.default_tolerance("feasibility_ratio_min")
    assert chk.compare_value("f", 0.5, 0.6, feas).status == "improved"
    assert chk.compare_value("f", 0.5, 0.4, feas).status == "regressed"
    st = chk.default_tolerance("levels.tcp.settling_time")
    assert chk.compare_value("s", 0.367, 0.368, st).status == "ok"  # one step
    assert chk.compare_value("s", 0.367, 0.4, st).status == "regressed"
    assert chk.compare_value("s", 0.367, None, st).status == "regressed"  # never settles now
    assert chk.compare_value("s", None, 0.4, st).status == "improved"
    z = chk.default_tolerance("levels.w.z_min")
    assert chk.compare_value("z", 0.12, 0.13, z).status == "regressed"  # two-sided
    assert chk.compare_value("k", "joint", "joint_limit", chk.default_tolerance("levels.w.kind")).status == "regressed"
    sw = chk.default_tolerance("levels.w.activation_switches")
    assert chk.compare_value("a", 3, 4, sw).status == "regressed" and chk.compare_value("a", 3, 2, sw).status == "improved"


def test_tolerance_layers():
    layers = (
        {"levels.*.settling_time": {"abs": 0.01}, "*": {"rel": 0.1}},
        {"levels.tcp.settling_time": {"rel": 0.5}},
        {"timing.realtime_factor": {"rel": 0.3}, "levels.w.z_max": {"ignore": True}},
    )
    t = chk.resolve_tolerance("levels.tcp.settling_time", layers)
    assert (t.abs, t.rel, t.direction) == (0.01, 0.5, "lower")  # longest glob, then the run layer
    assert chk.resolve_tolerance("torque_jump_max", layers).rel == 0.1
    rt = chk.resolve_tolerance("timing.realtime_factor", layers)
    assert not rt.ignore and rt.rel == 0.3 and rt.direction == "higher"  # a tolerance enables timing
    # a glob that does not name timing leaves the wall clock alone; one that does enables it
    loose = [{"*": {"rel": 1.0, "abs": 1.0}}]
    assert chk.resolve_tolerance("timing.step_time_us_median", loose).ignore
    assert not chk.resolve_tolerance("torque_jump_max", loose).ignore
    assert chk.resolve_tolerance("torque_jump_max", loose).rel == 1.0
    on = [{"timing.*": {"rel": 2.0}}]
    assert not chk.resolve_tolerance("timing.step_time_us_median", on).ignore
    assert chk.resolve_tolerance("levels.w.z_max", layers).ignore


@pytest.mark.parametrize("op, value, now, ok", [
    ("eq", 0, 0, True), ("eq", 0, 1, False), ("eq", False, 0, False), ("eq", None, None, True),
    ("lt", 0.5, 0.4, True), ("lt", 0.5, 0.5, False), ("lt", 0.5, None, False), ("le", 0.5, 0.5, True),
    ("gt", 10, 25.2, True), ("ge", 10, 9.9, False), ("ne", 0, 3, True),
])
def test_expectations(op, value, now, ok):
    assert chk.Expectation("m", op, value).holds(now)[0] is ok


# ----------------------------------------------------------------- the shipped suite (loaded, not run)


def test_shipped_suite_and_baselines():
    suite = chk.load_suite(SCEN / "suite.yaml")
    scenarios = {Path(s.scenario_file).name for s in suite.runs}
    assert {"slider_wall.yaml", "planar3_singularity.yaml", "planar4_sim1.yaml", "planar4_sim2.yaml"} <= scenarios
    assert not [s.key for s in suite.runs if s.load_error]
    assert suite.baselines.resolve() == (ROOT / "results" / "baselines").resolve()
    for s in suite.runs:
        doc = chk.read_baseline(suite.baseline_file(s), s)  # committed, readable, this schema
        assert doc["method"] == s.method and doc["baseline_schema"] == chk.BASELINE_SCHEMA
        for e in s.expectations:  # the papers' claims hold on the stored metrics
            now = chk.values_of(doc).get(e.metric)
            assert e.holds(now)[0], (s.key, e, now)
    assert sum(len(s.expectations) for s in suite.runs) >= 40


def test_validate_accepts_the_suite():
    r = invoke("validate", SCEN / "suite.yaml")
    assert r.exit_code == 0 and "suite of" in r.output, r.output


# ----------------------------------------------------------------- end to end


def test_update_round_trip(stored: Path, tmp_path: Path):
    files = sorted((stored / "baselines").rglob("*.json"))
    assert [p.relative_to(stored / "baselines").as_posix() for p in files] == [
        "slider_wall/continuous.json", "slider_wall/discontinuous.json"]
    doc = json.loads(files[0].read_text())
    for key in ("baseline_schema", "nscli_version", "libraries", "host", "created", "git_revision", "metrics"):
        assert key in doc, key
    assert doc["resolved_scenario"]["sim"]["duration"] == 0.5
    before = {p: p.read_bytes() for p in files}
    out = tmp_path / "r.json"
    r = invoke("check", stored / "suite.yaml", "--json", out)
    assert r.exit_code == 0, r.output
    assert "PASS" in r.output and "ok" in r.output
    assert {p: p.read_bytes() for p in files} == before  # a plain check never writes baselines
    rep = report(out)
    statuses = {m["status"] for run in rep["runs"] for m in run["metrics"]}
    assert statuses == {"ok"} and rep["exit_code"] == 0
    assert all(m["change"] in (0, None) for run in rep["runs"] for m in run["metrics"])
    assert not list((stored / "baselines").rglob("*.tmp"))


def test_worse_scenario_parameter_regresses(suite_dir: Path):
    """A stiffer pull: larger torque jumps than the baseline, beyond tolerance."""
    f = write_suite(suite_dir, [slider_run(set={**SHORT, "tasks.pull.stiffness": 30})])
    out, xml = suite_dir / "r.json", suite_dir / "r.xml"
    r = invoke("check", f, "--json", out, "--junit", xml)
    assert r.exit_code == chk.EXIT_REGRESSION, r.output
    assert "FAIL" in r.output and "regressed" in r.output
    assert "scenario changed since the baseline: tasks[1].stiffness: 20" in r.output
    rep = report(out)
    jump = rows(rep, "slider_wall/discontinuous")["torque_jump_max"]
    assert jump["status"] == "regressed" and jump["now"] > jump["baseline"]
    cases = ET.parse(xml).getroot().findall("./testsuite/testcase")
    assert [c.get("name") for c in cases] == ["continuous", "discontinuous"]
    fail = cases[1].find("failure")
    assert fail is not None and "torque_jump_max" in fail.get("message")


def test_within_tolerance_passes(suite_dir: Path):
    """q0 moved by 1e-12 m and a baseline value off by 1e-9 relative: noise, not a regression."""
    edit_baseline(suite_dir, "continuous", lambda d: d["metrics"].update(
        torque_jump_max=d["metrics"]["torque_jump_max"] * (1 + 1e-9)))
    f = write_suite(suite_dir, [slider_run(set={**SHORT, "robot.q0": [1e-12]})])
    r = invoke("check", f, "--json", suite_dir / "r.json")
    assert r.exit_code == 0, r.output
    jump = rows(report(suite_dir / "r.json"), "slider_wall/continuous")["torque_jump_max"]
    assert jump["status"] == "ok" and jump["now"] != jump["baseline"]


def test_improvement_is_reported(suite_dir: Path):
    edit_baseline(suite_dir, "discontinuous", lambda d: d["metrics"].update(
        torque_jump_max=d["metrics"]["torque_jump_max"] * 1.5))
    r = invoke("check", suite_dir / "suite.yaml", "--json", suite_dir / "r.json")
    assert r.exit_code == 0, r.output
    assert "improved" in r.output and "nscli check --update" in r.output
    row = rows(report(suite_dir / "r.json"), "slider_wall/discontinuous")["torque_jump_max"]
    assert row["status"] == "improved" and row["change"] == pytest.approx(-1 / 3)


def test_perturbed_baseline_regresses_and_update_accepts(suite_dir: Path):
    edit_baseline(suite_dir, "continuous", lambda d: d["metrics"]["levels"]["pull"].update(error_rms=0.1))
    r = invoke("check", suite_dir / "suite.yaml", "--only", "*/continuous")
    assert r.exit_code == chk.EXIT_REGRESSION and "levels.pull.error_rms" in r.output
    r = invoke("check", suite_dir / "suite.yaml", "--update", "--only", "*/continuous")
    assert r.exit_code == 0 and "with changed metrics" in r.output, r.output
    r = invoke("check", suite_dir / "suite.yaml")
    assert r.exit_code == 0, r.output


def test_expectations_broken_and_kept(suite_dir: Path):
    f = write_suite(suite_dir, [slider_run(methods={
        "continuous": {"expect": {"torque_rate_violations": {"eq": 0}, "levels.pull.settling_time": {"lt": 0.5}}},
        "discontinuous": {"expect": {"levels.wall.activation_switches": {"ge": 1}}},
    })])
    out = suite_dir / "r.json"
    r = invoke("check", f, "--json", out)
    assert r.exit_code == chk.EXIT_REGRESSION, r.output
    assert "broken" in r.output and "never settles" in r.output
    exps = {(run["key"], e["metric"]): e["status"] for run in report(out)["runs"] for e in run["expectations"]}
    assert exps == {("slider_wall/continuous", "torque_rate_violations"): "ok",
                    ("slider_wall/continuous", "levels.pull.settling_time"): "broken",
                    ("slider_wall/discontinuous", "levels.wall.activation_switches"): "ok"}


def test_missing_baseline(suite_dir: Path):
    (suite_dir / "baselines" / "slider_wall" / "discontinuous.json").unlink()
    xml = suite_dir / "r.xml"
    r = invoke("check", suite_dir / "suite.yaml", "--junit", xml)
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "discontinuous.json" in r.output and "nscli check --update" in r.output
    assert not (suite_dir / "baselines" / "slider_wall" / "discontinuous.json").exists()  # not created
    err = ET.parse(xml).getroot().find("./testsuite/testcase[@name='discontinuous']/error")
    assert err is not None and err.get("type") == "baseline"


@pytest.mark.parametrize("content, expect", [
    ("{not json", "corrupt baseline"),
    ('{"baseline_schema": 1}', "no `metrics`"),
    ('{"baseline_schema": 99, "nscli_version": "9.0", "metrics": {}}', "newer nscli"),
])
def test_unusable_baseline(suite_dir: Path, content: str, expect: str):
    p = suite_dir / "baselines" / "slider_wall" / "continuous.json"
    p.write_text(content)
    r = invoke("check", suite_dir / "suite.yaml", "--only", "*/continuous")
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    assert expect in r.output and "continuous.json" in r.output
    r = invoke("check", suite_dir / "suite.yaml", "--only", "*/continuous", "--update")
    if "newer" in expect:  # never downgrade a newer baseline
        assert r.exit_code == 1 and "not overwritten" in r.output and p.read_text() == content
    else:  # --update repairs it
        assert r.exit_code == 0, r.output
        assert chk.read_baseline(p)["method"] == "continuous"


def test_failed_runs(suite_dir: Path):
    f = write_suite(suite_dir, [
        slider_run(methods=["continuous"]),
        slider_run(name="fast", set={**SHORT, "sim.max_joint_velocity": 0.01}, methods=["continuous"]),
        slider_run(name="typo", set={**SHORT, "sim.dtt": 0.1}, methods=["continuous"]),
    ])
    out, xml = suite_dir / "r.json", suite_dir / "r.xml"
    r = invoke("check", f, "--json", out, "--junit", xml)
    assert r.exit_code == chk.EXIT_FAILED_RUN, r.output
    assert "diverged" in r.output and "sim.dtt" in r.output and "Traceback" not in r.output
    status = {run["key"]: run["status"] for run in report(out)["runs"]}
    assert status == {"slider_wall/continuous": "ok", "fast/continuous": "failed-to-run",
                      "typo/continuous": "failed-to-run"}
    errors = ET.parse(xml).getroot().findall("./testsuite/testcase/error")
    assert len(errors) == 2 and all(e.get("type") == "failed-to-run" for e in errors)


def test_jobs_equal_serial(stored: Path, tmp_path: Path):
    a, b = tmp_path / "serial.json", tmp_path / "parallel.json"
    assert invoke("check", stored / "suite.yaml", "--json", a).exit_code == 0
    r = invoke("check", stored / "suite.yaml", "--json", b, "--jobs", "2")
    assert r.exit_code == 0, r.output

    def values(p):
        return [(run["key"], [(m["metric"], m["now"], m["status"]) for m in run["metrics"]]) for run in report(p)["runs"]]

    assert values(a) == values(b)


@pytest.mark.parametrize("edit, expect", [
    (lambda s: s.update(suite=2), ["suite", "newer"]),
    (lambda s: s.update(run=[]), ["unknown key", "did you mean 'runs'"]),
    (lambda s: s["runs"][0].update(methods=["continous"]), ["runs[0].methods.continous", "did you mean 'continuous'"]),
    (lambda s: s["runs"][0].update(expect={"levels.pul.error_final": {"lt": 1}}), ["no task 'pul'", "did you mean 'pull'"]),
    (lambda s: s["runs"][0].update(expect={"torque_jump": {"lt": 1}}), ["unknown metric", "torque_jump_max"]),
    (lambda s: s["runs"][0].update(expect={"torque_jump_max": {"below": 1}}), ["unknown key", "lt"]),
    (lambda s: s["runs"][0].update(tolerances={"torque_jump_max": {"rel": -1}}), ["tolerances.torque_jump_max.rel", ">= 0"]),
    (lambda s: s["runs"].append(dict(s["runs"][0])), ["slider_wall/continuous is already listed", "name"]),
])
def test_bad_suite_clear_error(tmp_path: Path, edit, expect):
    raw = {"suite": 1, "runs": [slider_run()]}
    edit(raw)
    f = tmp_path / "suite.yaml"
    f.write_text(yaml.safe_dump(raw))
    r = invoke("check", f)
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    for e in expect:
        assert e in r.output, (e, r.output)
    assert not (tmp_path / "baselines").exists()


def test_usage_errors(stored: Path, tmp_path: Path, monkeypatch):
    r = invoke("check", stored / "suite.yaml", "--only", "nothing*")
    assert r.exit_code == 2 and "no run matches" in r.output
    monkeypatch.chdir(tmp_path)  # no suite here: the shipped one is checked, read-only (test_distribution.py)
    r = invoke("check", "--update")
    assert r.exit_code == 1 and "scenarios/suite.yaml" in r.output and "nscli init" in r.output
    r = invoke("check", "--help")
    assert r.exit_code == 0 and "Example" in r.output


@pytest.mark.parametrize("key", ["libraries", "host", "resolved_scenario"])
def test_baseline_sections_of_the_wrong_type_are_corrupt(tmp_path, key):
    """A baseline whose `libraries`/`host`/`resolved_scenario` is not a mapping is reported
    by file as corrupt (exit 1), not as an internal error."""
    import json as _json

    from nscli.check import BaselineError, read_baseline

    doc = {"baseline_schema": 1, "metrics": {"steps": 1}, key: "x"}
    f = tmp_path / "b.json"
    f.write_text(_json.dumps(doc))
    with pytest.raises(BaselineError, match=f"`{key}` is str, not a mapping"):
        read_baseline(f)
