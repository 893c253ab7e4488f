"""Issue 15: bad input, bounded reading, meaningless runs, atomic writes, the error boundary.

One test (or a few) per numbered item of the issue; the fuzz test is tests/test_fuzz.py.
Expected values come from outside the code under test: closed-form eigenvalues of a
mass-spring-damper, the stability limit of semi-implicit Euler, the URDF's joint limits.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from nscli import accuracy, loading, writing
from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
SLIDER = (SCEN / "slider_wall.yaml").read_text()


def invoke(*args, cwd: Path | None = None):
    old = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        return CliRunner().invoke(main, [str(a) for a in args])
    finally:
        os.chdir(old)


def clean(r) -> None:
    """No traceback anywhere, and no exception escaped the CLI boundary."""
    assert "Traceback" not in r.output, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)


def scenario(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    """A scenario beside a copy of robots/ (found relative to the scenario)."""
    f = tmp_path / "scenarios" / name
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(text) if isinstance(text, str) else f.write_bytes(text)
    return f


def slider(**sim) -> str:
    raw = yaml.safe_load(SLIDER)
    raw["sim"].update(sim)
    return yaml.safe_dump(raw)


def files_under(p: Path) -> set[str]:
    return {str(x.relative_to(p)) for x in p.rglob("*")} if p.exists() else set()


# --------------------------------------------------------------------------- 1. names


@pytest.mark.parametrize("name", ["/tmp/nscli-escape", "../../x", "a/b/c", ".", "..", ".hidden", "x\x00y"])
@pytest.mark.parametrize("cmd", ["run", "compare", "validate"])
def test_name_must_be_a_folder_name(tmp_path, name, cmd):
    raw = yaml.safe_load(SLIDER)
    raw["name"] = name
    f = scenario(tmp_path, yaml.safe_dump(raw))
    out = tmp_path / "out"
    args = [cmd, f] + ([] if cmd == "validate" else ["--out", out, "--duration", "0.01"])
    before = files_under(tmp_path)
    r = invoke(*args)
    clean(r)
    assert r.exit_code == 1, r.output
    assert "name: must be a folder name" in r.output
    assert files_under(tmp_path) == before  # nothing written anywhere
    assert not Path("/tmp/nscli-escape").exists()


def test_same_name_twice_in_one_run_is_refused(tmp_path):
    a = scenario(tmp_path, SLIDER, "a.yaml")
    b = scenario(tmp_path, SLIDER, "b.yaml")
    out = tmp_path / "out"
    r = invoke("run", a, b, "--out", out, "--duration", "0.01")
    clean(r)
    assert r.exit_code == 1 and "also the name of" in r.output and "a.yaml" in r.output, r.output
    assert not out.exists()


# --------------------------------------------------------------------------- 2. bounded input


def test_alias_bomb_is_refused_quickly(tmp_path):
    bomb = "a0: &a0 [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 10))
    for where in ("description", "tasks[0].target"):
        raw = yaml.safe_load(SLIDER)
        text = bomb + yaml.safe_dump(raw)
        if where == "description":
            text = text.replace("description: ", "description: *a9\nx_description: ", 1)
        else:
            text = text.replace("target:\n  - 1.2", "target: *a9")
        f = scenario(tmp_path, text)
        t0 = time.perf_counter()
        r = invoke("validate", f)
        clean(r)
        assert r.exit_code == 1 and f"more than {loading.MAX_NODES} values" in r.output, r.output
        assert time.perf_counter() - t0 < 20  # seconds, not minutes; not a timing claim, a hang guard
        assert len(r.output) < 600


def test_file_size_and_special_files(tmp_path):
    big = scenario(tmp_path, "# " + "x" * loading.MAX_FILE_BYTES + "\n" + SLIDER)
    r = invoke("validate", big)
    clean(r)
    assert r.exit_code == 1 and f"at most {loading.MAX_FILE_BYTES} bytes" in r.output
    r = invoke("validate", "/dev/zero")
    clean(r)
    assert r.exit_code == 1 and "is a device" in r.output
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    r = invoke("validate", fifo)  # would block forever if it were opened
    clean(r)
    assert r.exit_code == 1 and "is a FIFO" in r.output


def test_lists_and_nesting_are_bounded(tmp_path):
    f = scenario(tmp_path, "x: [" + ", ".join(["1"] * (loading.MAX_LIST + 1)) + "]\n")
    r = invoke("validate", f)
    assert r.exit_code == 1 and f"at most {loading.MAX_LIST}" in r.output
    f = scenario(tmp_path, "x: " + "[" * 2000 + "]" * 2000 + "\n")
    r = invoke("validate", f)
    clean(r)
    assert r.exit_code == 1 and f"deeper than {loading.MAX_DEPTH}" in r.output


def test_messages_quote_a_short_prefix(tmp_path):
    raw = yaml.safe_load(SLIDER)
    raw["sim"]["dt"] = "y" * 100_000
    r = invoke("validate", scenario(tmp_path, yaml.safe_dump(raw)))
    clean(r)
    assert r.exit_code == 1 and "sim.dt" in r.output and len(r.output) < 400, len(r.output)


def test_sweep_grid_is_bounded_before_planning(tmp_path):
    f = scenario(tmp_path, SLIDER)
    t0 = time.perf_counter()
    r = invoke("sweep", f, "--grid", "tasks.wall.activation.n_max=0:1:100000000", "--out", tmp_path / "sw")
    clean(r)
    assert r.exit_code in (1, 2) and "at most" in r.output, r.output
    assert time.perf_counter() - t0 < 20
    r = invoke("sweep", f, "--grid", "tasks.wall.stiffness=1:2:9000", "--grid", "tasks.pull.stiffness=1:2:9000",
               "--out", tmp_path / "sw")
    clean(r)
    assert r.exit_code in (1, 2) and "at most" in r.output, r.output
    assert not (tmp_path / "sw").exists()


# --------------------------------------------------------------------------- 3. meaningless runs


def test_accuracy_estimate_against_the_closed_form():
    # 1-DOF mass-spring-damper: lambda = (-d +- sqrt(d^2 - 4 m k)) / (2 m)
    for m, k, d in ((1.0, 220.0, 28.0), (2.0, 50.0, 0.0), (0.5, 10.0, 40.0)):
        lam = np.roots([m, d, k])
        est = accuracy.estimate(np.array([[m]]), np.array([[k]]), np.array([[d]]), 1e-3)
        assert est.fastest_mode == pytest.approx(float(np.max(np.abs(lam))), rel=1e-12)
        assert est.h == pytest.approx(est.fastest_mode * 1e-3)
    # semi-implicit Euler on an undamped oscillator is stable exactly for omega dt < 2
    w = 100.0
    below = accuracy.estimate(np.eye(1), np.array([[w * w]]), np.zeros((1, 1)), 1.99 / w)
    above = accuracy.estimate(np.eye(1), np.array([[w * w]]), np.zeros((1, 1)), 2.01 / w)
    assert below.rho == pytest.approx(1.0, abs=1e-9) and below.status == "coarse"
    assert above.rho > 1 and above.status == "unstable"
    fine = accuracy.estimate(np.eye(1), np.array([[w * w]]), np.zeros((1, 1)), 0.4 / w)
    assert fine.status == "ok"
    assert above.rho == pytest.approx(float(np.max(np.abs(np.roots([1, -(2 - 2.01 ** 2), 1])))), rel=1e-9)  # closed form
    # a direction with neither stiffness nor damping (a Jordan block at 1) is not "unstable"
    M = np.diag([1.0, 0.01])
    free = accuracy.estimate(M, np.diag([w * w * 0.2, 0.0]), np.diag([0.0, 0.0]), 0.4 / w)
    assert free.status == "ok" and free.rho < 1 + accuracy.RHO_TOL


def test_coarse_dt_is_refused_unless_allowed(tmp_path):
    f = scenario(tmp_path, slider(dt=0.1))
    out = tmp_path / "out"
    r = invoke("run", f, "--out", out)
    clean(r)
    assert r.exit_code == 1 and "sim.dt" in r.output and "numerically unstable" in r.output, r.output
    assert "--allow-coarse" in r.output and not out.exists()
    assert invoke("validate", f).exit_code == 1
    r = invoke("run", f, "--out", out, "--allow-coarse")
    clean(r)
    assert r.exit_code in (0, 3), r.output
    assert "warning" in r.output
    doc = json.loads((out / "slider_wall" / "continuous" / "metrics.json").read_text())
    assert doc["accuracy"]["status"] == "unstable" and doc["accuracy"]["h"] > 1
    ok = invoke("run", scenario(tmp_path, SLIDER, "ok.yaml"), "--out", out, "--duration", "0.05")
    assert ok.exit_code == 0 and "warning" not in ok.output


def test_q0_outside_the_joint_limits_is_refused(tmp_path):
    raw = yaml.safe_load((SCEN / "panda_table.yaml").read_text())
    raw["robot"]["q0"] = [0.0, 0.0, 0.0, 1.0, 0.0, 1.5, 0.8]  # joint 4 of the Panda: [-3.0718, -0.0698]
    r = invoke("validate", scenario(tmp_path, yaml.safe_dump(raw)))
    clean(r)
    assert r.exit_code == 1 and "robot.q0[3]" in r.output and "-3.0718" in r.output, r.output


def test_divergence_by_task_error_growth(tmp_path):
    # unstable step (refused without --allow-coarse), velocity check and torque limits out of the way
    # and the slider's end stops (PyBullet keeps URDF limits as hard stops) far away
    urdf = (ROOT / "robots" / "slider.urdf").read_text().replace('lower="-10" upper="10"', 'lower="-1e9" upper="1e9"')
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "wide.urdf").write_text(urdf)
    raw = yaml.safe_load(slider(dt=0.05, duration=20.0, max_joint_velocity=1e300, torque_limits=False))
    raw["robot"] = {"urdf": "wide.urdf", "q0": [0.0]}
    raw["tasks"] = raw["tasks"][1:]  # the joint task alone (the wall would lock it: one DOF)
    raw["tasks"][0]["stiffness"] = 1e4  # omega dt = 5
    f = scenario(tmp_path, yaml.safe_dump(raw))
    out = tmp_path / "out"
    r = invoke("run", f, "--out", out, "--allow-coarse")
    clean(r)
    assert r.exit_code == 3, r.output
    doc = json.loads((out / "slider_wall" / "continuous" / "metrics.json").read_text())
    assert doc["metrics"]["diverged"] is True
    assert "the error of pull grew" in doc["metrics"]["diverged_reason"], doc["metrics"]["diverged_reason"]
    assert doc["accuracy"]["status"] == "unstable"


def test_too_many_steps_said_before_allocating(tmp_path):
    for sim in ({"dt": 1e-300}, {"duration": 1e12}):
        r = invoke("validate", scenario(tmp_path, slider(**sim)))
        clean(r)
        assert r.exit_code == 1 and "steps" in r.output and "at most" in r.output, r.output


# --------------------------------------------------------------------------- 4. writes


def test_run_folder_is_replaced_as_a_whole(tmp_path, monkeypatch):
    folder = tmp_path / "scn" / "continuous"
    writing.replace_folder(folder, {"metrics.json": b"old-m", "timeseries.parquet": b"old-t", "recording.rrd": b"r"})
    writing.replace_folder(folder, {"metrics.json": b"new-m", "timeseries.parquet": b"new-t"})
    assert sorted(os.listdir(folder)) == ["metrics.json", "timeseries.parquet"]  # the old recording went with it
    assert (folder / "metrics.json").read_bytes() == b"new-m"
    real_open = open
    calls = []

    def failing_open(p, *a, **k):  # the second file of the next write fails (disk full)
        calls.append(p)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(p))
        return real_open(p, *a, **k)

    monkeypatch.setattr("builtins.open", failing_open)
    with pytest.raises(OSError):
        writing.replace_folder(folder, {"metrics.json": b"x", "timeseries.parquet": b"y"})
    monkeypatch.undo()
    assert (folder / "metrics.json").read_bytes() == b"new-m"  # the old pair, untouched
    assert (folder / "timeseries.parquet").read_bytes() == b"new-t"
    assert sorted(os.listdir(folder.parent)) == ["continuous"]  # no temporary left


def test_stale_temporaries_are_cleaned(tmp_path):
    folder = tmp_path / "scn" / "continuous"
    folder.mkdir(parents=True)
    dead = 2 ** 22 + 12345  # above the default pid_max of 4194304: no such process
    (folder.parent / f".continuous.{dead}.abc.partial").mkdir()
    (folder.parent / f".continuous.{os.getpid()}.abc.partial").mkdir()  # ours, alive: kept
    (tmp_path / f".report.json.{dead}.x.tmp").write_text("x")
    writing.replace_folder(folder, {"metrics.json": b"m"})
    writing.atomic_write(tmp_path / "report.json", b"{}")
    left = sorted(os.listdir(folder.parent))
    assert left == [f".continuous.{os.getpid()}.abc.partial", "continuous"], left
    assert sorted(os.listdir(tmp_path)) == ["report.json", "scn"]


def test_output_location_checked_before_simulating(tmp_path, monkeypatch):
    f = scenario(tmp_path, SLIDER)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out, says in ((blocker / "below", "which is a file"), (tmp_path / ("n" * 300), "at most 255"),
                      (str(tmp_path / "a\x00b"), "NUL")):
        r = invoke("run", f, "--out", out)
        clean(r)
        assert r.exit_code in (1, 2) and says in r.output, r.output
    (tmp_path / "o" / "slider_wall").mkdir(parents=True)
    (tmp_path / "o" / "slider_wall" / "continuous").write_text("a file where the run folder goes")
    r = invoke("run", f, "--out", tmp_path / "o")
    assert r.exit_code == 1 and "is a file where a results folder goes" in r.output
    monkeypatch.setattr(writing.shutil, "disk_usage", lambda p: type("U", (), {"free": 1000})())
    t0 = time.perf_counter()
    r = invoke("run", f, "--out", tmp_path / "roomless")
    assert r.exit_code == 1 and "MB free" in r.output, r.output
    assert not (tmp_path / "roomless").exists()  # the probe left nothing behind
    assert time.perf_counter() - t0 < 20  # refused before the 3 s simulation (a hang guard, not a timing claim)


# --------------------------------------------------------------------------- 5. no tracebacks


def test_internal_errors_name_the_input_and_ask_for_a_report(tmp_path, monkeypatch):
    f = scenario(tmp_path, SLIDER)

    def boom(*a, **k):
        raise RuntimeError("something nscli did not expect")

    monkeypatch.setattr("nscli.cli.progress.RunProgress.simulate", boom)
    r = invoke("run", f, "--out", tmp_path / "o", "--duration", "0.01")
    clean(r)
    assert r.exit_code == 1
    assert "internal error" in r.output and str(f) in r.output and "please report it" in r.output


@pytest.mark.parametrize("content, says", [
    ("caf\u00e9: 1\n".encode("latin-1"), "not UTF-8"),
    ("schema: 1\n".encode("utf-16"), "UTF-16"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "NUL bytes"),
    ("schema: " + "7" * 400 + "\n", "400 digits"),
    ("a: &a [*a]\n", "recursive alias"),
    ("a: " + "{b: " * 300 + "1" + "}" * 300 + "\n", "deeper than"),
    ("s: !!set {a, b}\n", "set value"),
])
def test_unreadable_files_are_one_paragraph(tmp_path, content, says):
    r = invoke("validate", scenario(tmp_path, content))
    clean(r)
    assert r.exit_code == 1 and says in r.output, r.output


@pytest.mark.parametrize("activation, says", [
    ({"full": 0.8, "n_max": 1e17, "direction": "increasing"}, "too narrow"),
    ({"full": 0.8, "n_max": 1e300, "direction": "increasing"}, "too narrow"),
    ({"full": 0.8, "torque_rate_max": 1e-320, "z_rate_max": 1e300, "tau_sec_max": 1e300,
      "direction": "increasing"}, "not a positive finite slope"),
])
def test_activation_parameters_that_cannot_be_resolved(tmp_path, activation, says):
    raw = yaml.safe_load(SLIDER)
    raw["tasks"][0]["activation"] = activation
    r = invoke("validate", scenario(tmp_path, yaml.safe_dump(raw)))
    clean(r)
    assert r.exit_code == 1 and "tasks[0].activation" in r.output and says in r.output, r.output


def test_non_mesh_file_as_mesh_obstacle(tmp_path):
    raw = yaml.safe_load((SCEN / "panda_table.yaml").read_text())
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "table.stl").write_text("not a mesh\n")
    raw["world"][0] = {"name": raw["world"][0]["name"], "kind": "mesh", "file": "table.stl",
                       "position": [0.5, 0.0, 0.0]}
    r = invoke("validate", scenario(tmp_path, yaml.safe_dump(raw)))
    clean(r)
    assert r.exit_code == 1 and "world[0].file" in r.output and "cannot be read as a mesh" in r.output, r.output


@pytest.mark.parametrize("edit, key", [
    (lambda r: r.update(default_posture="upright"), "default_posture"),
    (lambda r: r.update(frames=["tcp", "base"]), "frames"),
    (lambda r: r.update(urdf=5), "urdf"),
    (lambda r: r.update(locked_joints={"j1": "x"}), "locked_joints"),
])
def test_robot_description_types(tmp_path, edit, key):
    robots = tmp_path / "robots"
    robots.mkdir()
    raw = yaml.safe_load((ROOT / "robots" / "planar3.yaml").read_text())
    edit(raw)
    (robots / "planar3.yaml").write_text(yaml.safe_dump(raw))
    (robots / "planar3.urdf").write_text((ROOT / "robots" / "planar3.urdf").read_text())
    r = invoke("validate", scenario(tmp_path, (SCEN / "planar3_singularity.yaml").read_text()))
    clean(r)
    assert r.exit_code == 1 and f"planar3.yaml: {key}" in r.output, r.output


def test_urdfdom_lines_go_into_the_message(tmp_path, capfd):
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "bad.urdf").write_text(
        '<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
        '<child link="b"/></joint></robot>')
    f = scenario(tmp_path, "schema: 1\nrobot: {urdf: bad.urdf}\n"
                           "tasks: [{name: j, kind: joint, stiffness: 1, damping: 1, target: [0]}]\n")
    r = invoke("validate", f)
    assert r.exit_code == 1 and "urdfdom: Error" in r.output
    assert "Error:" not in capfd.readouterr().err  # nothing printed around nscli's message


def test_unwritable_check_targets(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for opt in ("--json", "--junit"):
        t0 = time.perf_counter()
        r = invoke("check", SCEN / "suite.yaml", opt, blocker / "report", "--only", "slider_wall/dls")
        clean(r)
        assert r.exit_code == 1 and "is a file, not a folder" in r.output and opt in r.output, r.output
        assert time.perf_counter() - t0 < 30  # before the suite runs (a hang guard, not a timing claim)
    r = invoke("check", SCEN / "suite.yaml", "--update", "--baselines", blocker / "b", "--only", "slider_wall/dls")
    assert r.exit_code == 1 and "which is a file" in r.output, r.output


# --------------------------------------------------------------------------- 6. validate = run


@pytest.mark.parametrize("edit", [
    lambda r: r["sim"].update(dt=1e-300),
    lambda r: r["sim"].update(duration=1e12),
    lambda r: r["tasks"][0]["activation"].update(n_max=1e300),
    lambda r: r.update(name="/abs/name"),
    lambda r: r["sim"].update(dt=0.1),
])
def test_validate_refuses_what_run_refuses(tmp_path, edit):
    raw = yaml.safe_load(SLIDER)
    edit(raw)
    f = scenario(tmp_path, yaml.safe_dump(raw))
    v = invoke("validate", f)
    r = invoke("run", f, "--out", tmp_path / "o")
    clean(v)
    clean(r)
    assert v.exit_code == r.exit_code == 1
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- 7. duplicates, base 60


def test_duplicate_keys_at_every_level(tmp_path):
    top = SLIDER + "tasks: []\n"
    nested = SLIDER.replace("  dt: 0.001\n", "  dt: 0.001\n  dt: 0.002\n")
    flow = SLIDER.replace("{full: 0.8, n_max: 5, direction: increasing}", "{full: 0.8, n_max: 5, full: 0.9}")
    for text, key in ((top, "tasks"), (nested, "dt"), (flow, "full")):
        r = invoke("validate", scenario(tmp_path, text))
        clean(r)
        assert r.exit_code == 1 and f"duplicate key '{key}'" in r.output, r.output
        lines = [i + 1 for i, ln in enumerate(text.splitlines()) if f"{key}:" in ln]
        if key != "full":
            assert f"lines {lines[0]} and {lines[-1]}" in r.output, (lines, r.output)
    # an own key may override one from a merge key
    assert loading.parse_yaml("a: &b {x: 1, y: 2}\nc:\n  <<: *b\n  x: 3\n") == {"a": {"x": 1, "y": 2}, "c": {"x": 3, "y": 2}}


def test_sexagesimal_is_text(tmp_path):
    assert loading.parse_yaml("d: 1:30") == {"d": "1:30"}
    assert loading.parse_yaml("d: 1e-3") == {"d": 0.001}
    assert loading.parse_yaml("d: 2024-01-01") == {"d": "2024-01-01"}
    r = invoke("validate", scenario(tmp_path, SLIDER.replace("duration: 3.0", "duration: 1:30")))
    assert r.exit_code == 1 and "sim.duration" in r.output and "'1:30'" in r.output


# --------------------------------------------------------------------------- 8. corrupt baselines


@pytest.fixture(scope="module")
def small_suite(tmp_path_factory):
    d = tmp_path_factory.mktemp("suite")
    (d / "slider.yaml").write_text(SLIDER)
    (d / "suite.yaml").write_text("suite: 1\nruns:\n  - scenario: slider.yaml\n    set: {sim.duration: 0.2}\n"
                                  "    methods: [continuous]\n")
    r = invoke("check", d / "suite.yaml", "--update")
    assert r.exit_code == 0, r.output
    return d


@pytest.mark.parametrize("value", ["big", float("nan"), [1.0, 2.0], {"x": 1}])
def test_corrupt_baseline_values_are_reported_by_file(small_suite, value):
    b = small_suite / "baselines" / "slider_wall" / "continuous.json"
    good = b.read_text()
    try:
        doc = json.loads(good)
        doc["metrics"]["torque_jump_max"] = value
        b.write_text(json.dumps(doc))
        r = invoke("check", small_suite / "suite.yaml")
        clean(r)
        assert r.exit_code == 1, r.output
        assert "continuous.json" in r.output and "corrupt baseline" in r.output and "torque_jump_max" in r.output
    finally:
        b.write_text(good)


def test_nan_expectation_is_refused(tmp_path):
    (tmp_path / "slider.yaml").write_text(SLIDER)
    (tmp_path / "suite.yaml").write_text("suite: 1\nruns:\n  - scenario: slider.yaml\n"
                                         "    expect: {torque_jump_max: {lt: .nan}}\n")
    r = invoke("validate", tmp_path / "suite.yaml")
    clean(r)
    assert r.exit_code == 1 and "expect.torque_jump_max.lt" in r.output and "finite" in r.output, r.output


# --------------------------------------------------------------------------- 10. messages


def test_overrides_on_a_file_of_the_wrong_shape(tmp_path):
    r = invoke("run", scenario(tmp_path, "- projector\n- sim\n"), "--duration", "1", "--method", "dls",
               "--out", tmp_path / "o")
    clean(r)
    assert r.exit_code == 1 and "must be a mapping" in r.output and "valid: 'None'" not in r.output, r.output
    r = invoke("run", scenario(tmp_path, SLIDER.replace("sim:\n  dt: 0.001\n  duration: 3.0\n  gravity: [0, 0, 0]\n",
                                                       "sim: 5\n")), "--duration", "1", "--out", tmp_path / "o")
    clean(r)
    assert r.exit_code == 1 and "sim: is 5" in r.output and "not a mapping" in r.output, r.output


def test_directory_as_scenario_and_empty_choices(tmp_path):
    r = invoke("validate", tmp_path)
    clean(r)
    assert r.exit_code in (1, 2) and "directory" in r.output and "not found" not in r.output
    from nscli.errors import did_you_mean

    assert "valid: " not in did_you_mean("x", [])


def test_list_scenarios_outside_a_project(tmp_path):
    r = invoke("list", "scenarios", cwd=tmp_path)  # the shipped ones, said so (not "no scenario files")
    clean(r)
    assert r.exit_code == 0 and "shipped with nscli" in r.output and "no scenario files" not in r.output, r.output


def test_short_quotes_a_prefix():
    from nscli.errors import short

    assert len(short("x" * 10 ** 6)) < 80
    assert len(short(list(range(10 ** 5)))) < 80
    assert math.isfinite(len(short({"a": [1] * 1000})))


def test_readme_states_the_limits_of_the_code():
    from nscli import sanity
    from nscli.sweep import values as sweep

    text = (ROOT / "README.md").read_text()
    for value in (loading.MAX_FILE_BYTES, loading.MAX_NODES, loading.MAX_EXPANDED_CHARS, sanity.MAX_STEPS):
        assert f"| {value} " in text, value
    assert f"| {loading.MAX_DEPTH} levels |" in text and f"| {loading.MAX_LIST} |" in text
    assert f"| {loading.MAX_INT_DIGITS} |" in text and f"| {sweep.MAX_RANGE} / {sweep.MAX_RUNS} |" in text
    assert f"h > {accuracy.H_COARSE}" in text
    from nscli.runner import ERROR_BOUND

    assert f"exceeds {ERROR_BOUND:g} (1 + its initial error" in text


def test_shipped_scenarios_are_accurate_at_their_step():
    from nscli.scenario import load_scenario

    for f in sorted(SCEN.glob("*.yaml")):
        if f.name == "suite.yaml":
            continue
        est = load_scenario(f).accuracy
        assert est.status == "ok" and est.rho < 1, (f.name, est)


# --------------------------------------------------------------------------- 11. symbolic links
# The rule (README "Output files"): a path the user names (--out, --json FILE, -o FILE,
# --rerun FILE, --dir, a RUN_DIR) is taken as given, links included; nothing nscli adds below
# it may be a symbolic link. Each case plants a link to a folder (or file) outside, and the
# command must be refused before it simulates (the simulation is replaced by a trap), with
# exit 1, a message naming the link and where it points, and nothing written at the target.


@pytest.fixture
def trap(monkeypatch):
    """Replace what each command would do after its output checks by a recorder."""
    called: list[str] = []

    def make(name):
        def boom(*a, **k):
            called.append(name)
            raise RuntimeError(f"{name} ran although the output should have been refused")
        return boom

    for target in ("nscli.cli.progress.RunProgress.simulate", "nscli.sweep.run_sweep", "nscli.check.check",
                   "nscli.plots.plot_runs", "nscli.report_page.collect"):
        monkeypatch.setattr(target, make(target.rsplit(".", 1)[-1]))
    return called


def refused(r, link: Path, called: list[str], outside: Path) -> None:
    clean(r)
    assert r.exit_code == 1, r.output
    assert not called, f"{called} ran before the refusal: {r.output}"
    msg = " ".join(r.output.split())
    assert f"{link}: is a symbolic link (to {os.readlink(link)}" in msg, r.output
    assert "remove the link" in msg, r.output
    assert files_under(outside) == set(), files_under(outside)  # nothing written where it points


@pytest.fixture
def outside(tmp_path):
    d = tmp_path / "elsewhere"
    d.mkdir()
    return d


@pytest.mark.parametrize("where", ["slider_wall", "slider_wall/continuous"])
def test_run_refuses_a_link_below_out(tmp_path, outside, trap, where):
    f = scenario(tmp_path, SLIDER)
    out = tmp_path / "out"
    link = out / where
    link.parent.mkdir(parents=True)
    link.symlink_to(outside, target_is_directory=True)
    r = invoke("run", f, "--out", out, "--duration", "0.01")
    refused(r, link, trap, outside)
    assert link.is_symlink() and os.readlink(link) == str(outside)  # left as it was


def test_compare_refuses_a_link_where_its_files_go(tmp_path, outside, trap):
    f = scenario(tmp_path, SLIDER)
    out = tmp_path / "out"
    (out / "slider_wall").mkdir(parents=True)
    for name in ("comparison.csv", "comparison.png", "comparison.rrd"):
        link = out / "slider_wall" / name
        link.symlink_to(outside / name)
        r = invoke("compare", f, "--methods", "continuous,dls", "--out", out, "--duration", "0.01")
        refused(r, link, trap, outside)
        link.unlink()
    # comparison.png is not written with --no-figure, comparison.rrd not with --rerun FILE: no refusal for them
    (out / "slider_wall" / "comparison.png").symlink_to(outside / "x.png")
    (out / "slider_wall" / "comparison.rrd").symlink_to(outside / "x.rrd")
    r = invoke("compare", f, "--methods", "continuous", "--out", out, "--duration", "0.01", "--no-figure",
               "--rerun", tmp_path / "c.rrd")
    assert trap == ["simulate"], r.output


@pytest.mark.parametrize("where", ["sw", "sw/runs", "sw/runs/some-run", "sw/figures", "sw/table.csv"])
def test_sweep_refuses_a_link_below_out(tmp_path, outside, trap, where):
    f = scenario(tmp_path, SLIDER)
    out = tmp_path / "out"
    link = out / where
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(outside, target_is_directory=True)
    r = invoke("sweep", f, "--name", "sw", "--out", out, "--duration", "0.01", "--workers", "1")
    refused(r, link, trap, outside)


def test_check_update_refuses_a_link_in_the_baselines(tmp_path, outside, trap):
    b = tmp_path / "b"
    for link in (b / "slider_wall", b / "slider_wall" / "dls.json"):
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(outside / "x")
        r = invoke("check", SCEN / "suite.yaml", "--update", "--baselines", b, "--only", "slider_wall/dls")
        refused(r, link, trap, outside)
        link.unlink()
    # a baseline below a link is not written either when it goes there during the run
    (b / "slider_wall").rmdir()
    (b / "slider_wall").symlink_to(outside, target_is_directory=True)
    with pytest.raises(writing.OutputError, match="is a symbolic link"):
        from nscli.check.report import write_report

        write_report(b / "slider_wall" / "dls.json", b"{}", root=b)
    assert files_under(outside) == set()


@pytest.fixture(scope="module")
def one_run(tmp_path_factory):
    """OUT/slider_wall/dls of a 0.01 s run (copied by each test that changes it)."""
    d = tmp_path_factory.mktemp("one_run")
    r = invoke("run", scenario(d, SLIDER), "--out", d / "out", "--duration", "0.01", "--method", "dls")
    assert r.exit_code == 0, r.output
    return d / "out"


def test_plot_refuses_a_link_where_the_figures_go(tmp_path, outside, trap, one_run):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(one_run, out)
    run = out / "slider_wall" / "dls"
    link = run / "figures"
    link.symlink_to(outside, target_is_directory=True)
    for args in ((run,), (out,), (out / "slider_wall",)):  # a run folder, found below OUT, below OUT/<scenario>
        r = invoke("plot", *args, "--only", "torques")
        refused(r, link, trap, outside)
    link.unlink()
    (run / "figures").mkdir()
    link = run / "figures" / "torques.svg"
    link.symlink_to(outside / "t.svg")
    r = invoke("plot", run, "--only", "torques")
    refused(r, link, trap, outside)
    # below OUT (nscli plot OUT), the scenario folder is one plot found, not one the user typed
    link.unlink()
    (run / "figures").rmdir()
    moved = tmp_path / "moved"
    (out / "slider_wall").rename(moved)
    (out / "slider_wall").symlink_to(moved, target_is_directory=True)
    r = invoke("plot", out, "--only", "torques")
    refused(r, out / "slider_wall", trap, outside)
    assert not (moved / "dls" / "figures").exists()


def test_init_refuses_a_link_below_dir(tmp_path, outside):
    # arm4c_circle.yaml is copied with its robots/arm4c.urdf (written after it)
    for i, where in enumerate(("scenarios", "scenarios/arm4c_circle.yaml", "robots", "robots/arm4c.urdf")):
        dest = tmp_path / f"proj{i}"
        link = dest / where
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(outside / "x") if "." in where else link.symlink_to(outside, target_is_directory=True)
        r = invoke("init", "arm4c_circle", "--dir", dest)
        refused(r, link, [], outside)
        assert files_under(dest) == {where, where.split("/")[0]}  # nothing written


def test_links_the_user_names_are_followed(tmp_path, outside):
    """--out, --dir and -o FILE may be links: what they point to is written, the link kept."""
    f = scenario(tmp_path, SLIDER)
    (tmp_path / "out").symlink_to(outside, target_is_directory=True)
    r = invoke("run", f, "--out", tmp_path / "out", "--duration", "0.01", "--method", "dls")
    assert r.exit_code == 0, r.output
    assert (outside / "slider_wall" / "dls" / "metrics.json").is_file()
    page = outside / "page.html"
    page.write_text("old")
    (tmp_path / "report.html").symlink_to(page)
    r = invoke("report", outside / "slider_wall", "-o", tmp_path / "report.html")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "report.html").is_symlink() and page.read_text().startswith("<!DOCTYPE html>")
    (tmp_path / "proj").symlink_to(outside, target_is_directory=True)
    r = invoke("init", "slider_wall", "--dir", tmp_path / "proj")
    assert r.exit_code == 0, r.output
    assert (outside / "scenarios" / "slider_wall.yaml").is_file()


def test_a_link_the_user_names_to_nothing_is_refused(tmp_path, outside, trap):
    f = scenario(tmp_path, SLIDER)
    gone = tmp_path / "gone.rrd"
    gone.symlink_to(outside / "missing" / "x.rrd")
    for args in (("run", f, "--out", tmp_path / "o", "--duration", "0.01", "--rerun", gone),
                 ("check", SCEN / "suite.yaml", "--only", "slider_wall/dls", "--json", gone),
                 ("report", tmp_path, "-o", gone)):
        r = invoke(*args)
        clean(r)
        assert r.exit_code == 1 and f"{gone}: is a symbolic link to {outside / 'missing' / 'x.rrd'}, which does not " \
            "exist" in " ".join(r.output.split()), r.output
        assert not trap and files_under(outside) == set() and not (tmp_path / "o").exists(), r.output


def test_writers_check_again_when_they_write(tmp_path, outside):
    """A link planted while a run simulates: the write is refused, nothing lands outside."""
    root = tmp_path / "out"
    (root / "s").mkdir(parents=True)
    (root / "s" / "m").symlink_to(outside, target_is_directory=True)
    with pytest.raises(writing.OutputError, match=r"s/m: is a symbolic link"):
        writing.replace_folder(root / "s" / "m", {"metrics.json": b"x"})  # root not given: the folder itself
    (root / "t").symlink_to(outside, target_is_directory=True)
    with pytest.raises(writing.OutputError, match=r"out/t: is a symbolic link"):
        writing.replace_folder(root / "t" / "m", {"metrics.json": b"x"}, root=root)
    with pytest.raises(writing.OutputError, match=r"out/t: is a symbolic link"):
        writing.atomic_write(root / "t" / "comparison.csv", b"x", root=root)
    (root / "s" / "c.csv").symlink_to(outside / "c.csv")
    with pytest.raises(writing.OutputError, match=r"c.csv: is a symbolic link"):
        writing.atomic_write(root / "s" / "c.csv", b"x", root=root)
    assert files_under(outside) == set()
    from nscli.sweep.storage import write_outcome

    (root / "sw" / "runs").mkdir(parents=True)
    spec = type("Spec", (), {"run_id": "r1"})()
    (root / "sw" / "runs" / "r1").symlink_to(outside, target_is_directory=True)
    (outside / "run.json").write_text("kept")
    with pytest.raises(writing.OutputError, match=r"runs/r1: is a symbolic link"):
        write_outcome(root / "sw", "sw", spec, None, "serial")
    assert (outside / "run.json").read_text() == "kept"  # not removed through the link


@pytest.mark.parametrize("cmd", ["run", "validate", "compare", "bench", "sweep", "check"])
def test_a_folder_as_input_is_refused_by_the_loader(tmp_path, cmd):
    r = invoke(cmd, ".", cwd=tmp_path)
    clean(r)
    assert r.exit_code == 1, r.output
    what = "suite file" if cmd == "check" else "scenario file"
    assert f".: is a directory, not a {what}; give" in r.output, r.output
    assert files_under(tmp_path) == set()


def test_recordings_never_write_through_a_link_at_their_temporary_name(tmp_path, outside, one_run):
    """write_rrd / write_mcap wrote through ``.<name>.<pid>.tmp`` opened by name: a link planted
    there (OUT/<scenario>/ persists between runs, the pid is guessable) got the recording, and the
    rename left OUT/<scenario>/comparison.rrd a link to it (review of the symlink rule)."""
    from nscli.recording import RunData
    from nscli.recording.mcap_log import write_mcap
    from nscli.recording.rerun_log import write_rrd

    run = RunData.from_dir(one_run / "slider_wall" / "dls")
    folder = tmp_path / "out" / "slider_wall"
    folder.mkdir(parents=True)
    for name, write in (("comparison.rrd", lambda p: write_rrd([run], p)), ("log.mcap", lambda p: write_mcap(run, p))):
        (folder / f".{name}.{os.getpid()}.tmp").symlink_to(outside / name)  # the name the writers used
        write(folder / name)
        assert (folder / name).is_file() and not (folder / name).is_symlink(), name
        assert oct((folder / name).stat().st_mode & 0o777) == oct(0o666 & ~writing._umask()), name
    assert files_under(outside) == set()
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp") and not p.is_symlink()]  # no temporary left


@pytest.mark.parametrize("name", [".", ".."])
def test_a_sweep_named_dot_or_dotdot_is_refused(tmp_path, trap, name):
    """`--name .` wrote the sweep into --out itself (runs/, sweep.json, table.* beside the other
    sweeps' folders) while the link checks looked at OUT/<the folder's own name>/; `--name ..`
    failed with 'lies outside --out'. Both are refused as names, before anything runs."""
    f = scenario(tmp_path, SLIDER)
    out = tmp_path / "out" / "sweeps"
    sweepfile = tmp_path / "sw.yaml"
    sweepfile.write_text(yaml.safe_dump({"sweep": 1, "name": name, "scenarios": [f.name], "methods": ["continuous"],
                                         "grid": {"sim.duration": [0.01]}}))
    for args, where in (((f, "--name", name), "--name"), ((sweepfile,), f"{sweepfile}: name")):
        r = invoke("sweep", *args, "--out", out, "--workers", "1", "--no-figures")
        clean(r)
        assert r.exit_code == 1, r.output
        assert f"{where}: the sweep's name {name!r} gives no folder below --out" in " ".join(r.output.split()), r.output
        assert not trap and not (tmp_path / "out").exists(), r.output
