"""The open arena (issue 12): kinds and methods as registered classes, plugins through entry
points, model/data apart, the kernel mode a parameter.

The example plugin distribution (examples/plugins/nscli-example, installed by the README's
setup and by .ci/run) is run through validate, run, compare, check (its own suite and
baselines) and sweep, exactly as a user's plugin would be; broken plugins are made as
real distributions (a ``*.dist-info`` folder on sys.path) in a temporary folder.
"""

from __future__ import annotations

import copy
import json
import pickle
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from nscli import registry
from nscli.cli import main
from nscli.kernels import using
from nscli.runner import Controller, simulate
from nscli.scenario import load_dict, load_scenario
from nscli.state import State
from nscli.tasks.base import Task, UnilateralConstraint

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
PLUGIN = ROOT / "examples" / "plugins" / "nscli-example"
FLOOR = PLUGIN / "scenarios" / "planar4_floor.yaml"

needs_plugin = pytest.mark.skipif(
    "threshold" not in registry.methods() or "plane_limit" not in registry.task_kinds(),
    reason="the example plugin is not installed: pip install -e examples/plugins/nscli-example (README, Setup)")


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


# ------------------------------------------------------------------ shipped kinds and methods


def test_every_kind_and_method_declares_its_story():
    kinds, methods = registry.task_kinds(), registry.methods()
    # found without a list to register them in (a new shipped kind or method is its file and its test)
    assert {"cartesian_position", "cartesian_orientation", "cartesian_pose", "collision", "self_collision",
            "joint", "joint_limit", "manipulability"} <= set(kinds)
    shipped = registry.shipped_methods()
    assert {"continuous", "discontinuous", "dls", "hqp", "tsid", "weighted"} <= set(shipped)
    assert all(methods[m].cls.__module__.startswith("nscli.") for m in shipped)
    for k, e in kinds.items():
        assert e.cls.kind == k and e.cls.description and e.cls.__module__.split(".")[-1] != "base"
        assert "activation" in e.cls.keys or not issubclass(e.cls, UnilateralConstraint)
    for m, e in methods.items():
        assert e.cls.name == m and e.cls.description


def test_a_shipped_kind_or_method_is_its_file(tmp_path, monkeypatch):
    """Adding a shipped kind or method is one source file in nscli/tasks/ or nscli/projectors/,
    no list to register it in: the example plugin's sources, renamed and dropped into the
    two packages' folders (a temporary folder on their __path__), are found as shipped
    (origin nscli), in `nscli list` and the default method set, and run a scenario."""
    import nscli.projectors
    import nscli.tasks

    src = PLUGIN / "nscli_example"
    (tmp_path / "tasks").mkdir()
    (tmp_path / "projectors").mkdir()
    (tmp_path / "tasks" / "zz_plane_demo.py").write_text(
        (src / "plane.py").read_text().replace('kind = "plane_limit"', 'kind = "plane_demo"'))
    (tmp_path / "projectors" / "zz_threshold_demo.py").write_text(
        (src / "threshold.py").read_text().replace('name = "threshold"', 'name = "threshold_demo"'))
    monkeypatch.setattr(nscli.tasks, "__path__", [*nscli.tasks.__path__, str(tmp_path / "tasks")])
    monkeypatch.setattr(nscli.projectors, "__path__", [*nscli.projectors.__path__, str(tmp_path / "projectors")])
    for mod in ("nscli.tasks.zz_plane_demo", "nscli.projectors.zz_threshold_demo"):
        monkeypatch.delitem(sys.modules, mod, raising=False)
    registry.reload()
    try:
        assert registry.task_kinds()["plane_demo"].origin == "nscli"
        assert registry.methods()["threshold_demo"].origin == "nscli"
        assert "threshold_demo" in registry.shipped_methods()
        assert "threshold_demo" in registry.default_methods()  # shipped: in the default set (a plugin is not)
        out = invoke("list", "tasks").output
        assert "plane_demo" in out
        assert "threshold_demo" in invoke("list", "methods").output
        raw = yaml.safe_load(FLOOR.read_text())
        raw["tasks"][0]["kind"] = "plane_demo"
        raw["projector"]["method"] = "threshold_demo"
        raw["sim"]["duration"] = 0.3
        res = simulate(load_dict(raw, str(tmp_path / "floor.yaml")))
        assert not res.diverged and np.isfinite(res.series.tau).all()
    finally:
        registry.reload()


def test_unknown_kind_and_method_name_the_valid_ones():
    raw = {"schema": 1, "robot": {"name": "slider"}, "tasks": [{"name": "a", "kind": "jiont", "target": [0]}]}
    with pytest.raises(Exception, match=r"tasks\[0\]\.kind: 'jiont' is not valid; did you mean 'joint'"):
        load_dict(raw, "x.yaml")
    raw = {"schema": 1, "robot": {"name": "slider"}, "projector": {"method": "dsl"},
           "tasks": [{"name": "a", "kind": "joint", "stiffness": 1, "damping": 1, "target": [0]}]}
    with pytest.raises(Exception, match=r"projector\.method: 'dsl' is not valid; did you mean 'dls'"):
        load_dict(raw, "x.yaml")


def test_method_keys_checked_whichever_is_chosen():
    """compare runs every method on one file, so each method checks its keys (here dls'
    damping while continuous is chosen), with the key path."""
    raw = {"schema": 1, "robot": {"name": "slider"}, "projector": {"method": "continuous", "damping": -1},
           "tasks": [{"name": "a", "kind": "joint", "stiffness": 1, "damping": 1, "target": [0]}]}
    with pytest.raises(Exception, match=r"projector\.damping: must be > 0"):
        load_dict(raw, "x.yaml")


# ------------------------------------------------------------------ kernel mode, model and data


def test_a_run_takes_the_mode_of_its_scenario_whatever_the_environment(monkeypatch):
    """Loaded under numpy, run under compiled: every object of the run is numpy (no mixing)."""
    monkeypatch.setenv("NSCLI_KERNELS", "numpy")
    sc = load_scenario(SCEN / "planar4_sim1.yaml", {"sim.duration": 0.01})
    monkeypatch.setenv("NSCLI_KERNELS", "compiled")
    ctl = Controller(sc)
    assert sc.kernels == ctl.kernels == "numpy" and not ctl.resolver.compiled
    assert not any(t.compiled for t in sc.tasks)
    assert simulate(sc).info["kernels"] == "numpy"
    assert load_scenario(SCEN / "planar4_sim1.yaml", kernels="numpy").kernels == "numpy"  # or given explicitly
    with pytest.raises(Exception, match="not a kernel mode"):
        load_scenario(SCEN / "planar4_sim1.yaml", kernels="fortran")


@pytest.mark.parametrize("mode", ["compiled", "numpy"])
def test_tasks_pickle_and_evaluate_on_several_states(mode):
    """Tasks are parameters only: a pickled scenario's tasks give bitwise the same evaluations
    on fresh States, and one task evaluates on two States without mixing their data."""
    with using(mode):
        sc = load_scenario(SCEN / "panda_table.yaml")
    clone = pickle.loads(pickle.dumps(sc.tasks))
    rng = np.random.default_rng(3)
    a, b = State(sc.robot, np.array(sc.sim.gravity), kernels=mode), State(sc.robot, np.array(sc.sim.gravity), kernels=mode)
    for _ in range(5):
        qa, qb = sc.q0 + rng.normal(size=7) * 0.3, sc.q0 + rng.normal(size=7) * 0.3
        va, vb = rng.normal(size=7), rng.normal(size=7)
        a.update(1.0, qa, va)
        b.update(2.0, qb, vb)
        for t, c in zip(sc.tasks, clone):
            ea, eb = t.evaluate(a), t.evaluate(b)
            fresh = State(sc.robot, np.array(sc.sim.gravity), kernels=mode)
            fresh.update(2.0, qb, vb)
            ec = c.evaluate(fresh)
            assert np.array_equal(eb.J, ec.J) and np.array_equal(eb.F, ec.F), t.name
            again = t.evaluate(a)  # a's data were not disturbed by evaluating on b
            assert np.array_equal(again.J, ea.J) and np.array_equal(again.F, ea.F), t.name
    assert copy.deepcopy(sc.tasks[0]).kernels == mode


def test_drift_by_finite_differences_matches_the_acceleration():
    """Task.drift (J' q') against the task acceleration at zero q'': x(t) along q(t) = q + v t,
    second difference of the position of the frame (independent of the Jacobians)."""
    sc = load_scenario(SCEN / "planar4_sim1.yaml")
    tcp = sc.tasks[0]
    st = State(sc.robot, np.array(sc.sim.gravity))
    rng = np.random.default_rng(5)
    q, v = sc.q0 + rng.normal(size=4) * 0.2, rng.normal(size=4)
    st.update(0.0, q, v)
    drift = tcp.drift(st)
    h = 1e-4
    pos = []
    for s in (-h, 0.0, h):
        st.update(0.0, q + s * v, v)
        pos.append(st.frame_position(tcp.frame_id)[tcp.lin].copy())
    acc = (pos[2] - 2 * pos[1] + pos[0]) / h**2
    assert np.abs(drift - acc).max() < 1e-4 * max(1.0, np.abs(acc).max())
    assert np.array_equal(sc.tasks[2].drift(st), np.zeros(1))  # joint task: J constant


def test_state_nonlinear_effects_are_pinocchio_rnea():
    import pinocchio as pin

    sc = load_scenario(SCEN / "panda_table.yaml")
    st = State(sc.robot, np.array(sc.sim.gravity))
    q, v = sc.q0 + 0.1, np.linspace(-1, 1, 7)
    st.update(0.0, q, v)
    m = sc.robot.model.copy()
    m.gravity.linear = np.array(sc.sim.gravity)
    assert np.allclose(st.h, pin.rnea(m, m.createData(), q, v, np.zeros(7)), atol=1e-12)


# ------------------------------------------------------------------ the example plugin


@needs_plugin
def test_plugin_listed_and_validated():
    r = invoke("list", "methods")
    assert r.exit_code == 0 and "threshold" in r.output and "nscli-example-plugin" in r.output
    r = invoke("list", "tasks")
    assert "plane_limit" in r.output
    r = invoke("validate", FLOOR)
    assert r.exit_code == 0, r.output
    bad = yaml_with(FLOOR, {"tasks.floor.normal": [0, 0, 0]})
    with pytest.raises(Exception, match=r"tasks\[0\]\.normal: must not be the zero vector"):
        load_dict(bad, "floor.yaml", base=FLOOR.parent)
    bad = yaml_with(FLOOR, {"projector.threshold": 2})
    with pytest.raises(Exception, match=r"projector\.threshold: must be an activation in \(0, 1\]"):
        load_dict(bad, "floor.yaml", base=FLOOR.parent)


def yaml_with(path, sets):
    import yaml

    from nscli.scenario import set_key

    raw = yaml.safe_load(path.read_text())
    for k, v in sets.items():
        raw = set_key(raw, k, v)
    return raw


@needs_plugin
def test_a_kind_checks_itself_against_the_whole_scenario(monkeypatch):
    """Task.validate_in_scenario: the loader asks every task, once all are built, with its key
    path, q0 and the other tasks (no kind name in the loader); a kind's refusal names its key
    path, a plugin's unexpected exception names the plugin."""
    from nscli.errors import ScenarioError

    kind = registry.task_kinds()["plane_limit"].cls
    seen = []

    def record(self, ctx):
        seen.append((self.name, ctx.path, ctx.q0.tolist(), sorted(ctx.tasks)))

    monkeypatch.setattr(Task, "validate_in_scenario", record)  # what the three kinds inherit
    load_scenario(FLOOR)
    q0, names = [0.400, -0.509, -1.658, 0.397], ["floor", "joint1", "tcp"]  # from the file
    assert seen == [("floor", "tasks[0]", q0, names), ("tcp", "tasks[1]", q0, names),
                    ("joint1", "tasks[2]", q0, names)]
    monkeypatch.setattr(kind, "validate_in_scenario", lambda self, ctx: ctx.rd.fail(f"{ctx.path}.point", "too low"))
    with pytest.raises(ScenarioError, match=r"planar4_floor\.yaml.*tasks\[0\]\.point: too low"):
        load_scenario(FLOOR)
    monkeypatch.setattr(kind, "validate_in_scenario", lambda self, ctx: 1 / 0)
    with pytest.raises(ScenarioError,
                       match=r"tasks\[0\]: plugin 'plane_limit' .* failed on this node: ZeroDivisionError"):
        load_scenario(FLOOR)


@needs_plugin
def test_plane_limit_jacobian_by_finite_differences():
    sc = load_scenario(FLOOR)
    task = sc.tasks[0]
    st = State(sc.robot, np.array(sc.sim.gravity))
    q = sc.q0 + 0.1
    st.update(0.0, q, np.zeros(4))
    J = task.jacobian(st)
    fd = np.zeros_like(J)
    for k in range(4):
        dq = np.zeros(4)
        dq[k] = 1e-6
        st.update(0.0, q + dq, np.zeros(4))
        zp = task.evaluate(st).z
        st.update(0.0, q - dq, np.zeros(4))
        fd[0, k] = (zp - task.evaluate(st).z) / 2e-6
    assert np.abs(J - fd).max() < 1e-8


@needs_plugin
def test_plugin_run_and_compare(tmp_path):
    r = invoke("run", FLOOR, "--method", "soft_sum", "--out", tmp_path, "--duration", "0.5")
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "planar4_floor" / "soft_sum" / "metrics.json").read_text())
    lv = doc["metrics"]["levels"]
    # soft_sum defines leaks but no activations: those metrics are null, not 0
    assert lv["floor"]["activation_switches"] is None and lv["floor"]["time_fully_active"] is None
    assert lv["tcp"]["priority_leak_max"] > 0 and doc["metrics"]["method"]["weight_min"] == pytest.approx(0.01)
    ts = pd.read_parquet(tmp_path / "planar4_floor" / "soft_sum" / "timeseries.parquet")
    assert ts["activation.floor"].isna().all() and np.isfinite(ts["leak.tcp"]).all()
    r = invoke("compare", FLOOR, "--methods", "continuous,threshold,soft_sum", "--out", tmp_path, "--duration", "0.5",
               "--no-figure")
    assert r.exit_code == 0, r.output
    table = pd.read_csv(tmp_path / "planar4_floor" / "comparison.csv")
    assert list(table["method"]) == ["continuous", "threshold", "soft_sum"]


@needs_plugin
def test_plugin_check_against_its_own_baselines():
    r = invoke("check", PLUGIN / "suite.yaml", "--brief")
    assert r.exit_code == 0, r.output
    assert "3 runs" in r.output and "PASS" in r.output


@needs_plugin
def test_plugin_sweep(tmp_path):
    r = invoke("sweep", FLOOR, "--grid", "projector.threshold=0.25,0.75", "--methods", "threshold",
               "--workers", 1, "--out", tmp_path, "--duration", "0.6", "--no-figures")
    assert r.exit_code == 0, r.output
    t = pd.read_csv(tmp_path / "planar4_floor" / "table.csv")
    assert len(t) == 2 and set(t["status"]) == {"ok"}
    assert sorted(t["projector.threshold"]) == [0.25, 0.75]


# ------------------------------------------------------------------ broken plugins


def fake_distribution(root: Path, name: str, group: str, entries: dict[str, str], module: str, source: str) -> None:
    """A real installed distribution: <name>-0.1.dist-info with entry points, and its module."""
    info = root / f"{name}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in entries.items()))
    (root / f"{module}.py").write_text(source)


@pytest.fixture
def broken(tmp_path, monkeypatch):
    fake_distribution(tmp_path, "broken-plugin", registry.METHOD_GROUP, {"qp": "broken_mod:QP"}, "broken_mod",
                      "import not_a_module_anywhere\n")
    fake_distribution(tmp_path, "clashing-plugin", registry.TASK_GROUP, {"joint": "clash_mod:Joint2"}, "clash_mod",
                      "from nscli.tasks.joint import JointTask\n\nclass Joint2(JointTask):\n    kind = 'joint'\n")
    fake_distribution(tmp_path, "buggy-plugin", registry.METHOD_GROUP, {"buggy": "buggy_mod:Buggy"}, "buggy_mod",
                      "from nscli.projectors.discontinuous import Discontinuous\n\n"
                      "class Buggy(Discontinuous):\n    name = 'buggy'\n    keys = frozenset()\n\n"
                      "    @classmethod\n    def from_node(cls, node, rd, path, shape):\n        return 1 / 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    registry.reload()
    yield
    for m in ("broken_mod", "clash_mod", "buggy_mod"):
        sys.modules.pop(m, None)
    registry.reload()


def test_broken_and_clashing_plugins_are_left_out_with_a_clear_message(broken, capsys):
    problems = {p.name: str(p) for p in registry.problems()}
    assert "broken-plugin 0.1" in problems["qp"] and "fails to import" in problems["qp"]
    assert "ModuleNotFoundError" in problems["qp"]
    assert "clashing-plugin 0.1" in problems["joint"] and "already taken by nscli" in problems["joint"]
    assert registry.task_kinds()["joint"].origin == "nscli"  # the shipped kind stays
    r = invoke("validate", SCEN / "planar4_sim1.yaml")  # everything else works
    assert r.exit_code == 0, r.output
    r = invoke("list", "methods")
    assert r.exit_code == 0 and "left out: plugin 'qp'" in r.output
    raw = {"schema": 1, "robot": {"name": "slider"}, "projector": {"method": "qp"},
           "tasks": [{"name": "a", "kind": "joint", "stiffness": 1, "damping": 1, "target": [0]}]}
    with pytest.raises(Exception, match=r"projector\.method: 'qp' is not valid.*broken-plugin 0\.1.*fails to import"):
        load_dict(raw, "x.yaml")
    r = invoke("run", SCEN / "slider_wall.yaml", "--method", "qp", "--duration", "0.01")
    assert r.exit_code == 2 and "broken-plugin" in r.output


def test_a_buggy_plugin_method_breaks_only_its_own_runs(broken):
    """A plugin method whose parser raises (a bug, not a ScenarioError) does not stop other
    scenarios from loading; choosing it is a scenario error naming the plugin."""
    assert load_scenario(SCEN / "planar4_sim1.yaml").method == "continuous"
    with pytest.raises(Exception, match=r"projector: plugin 'buggy'.*buggy-plugin 0\.1.*ZeroDivisionError"):
        load_scenario(SCEN / "planar4_sim1.yaml", {"projector.method": "buggy"})
