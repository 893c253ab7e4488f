"""Dynamic hierarchies: schedule semantics, continuity of the transitions, shipped scenarios."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from nscli import metrics
from nscli.errors import ScenarioError
from nscli.runner import simulate
from nscli.scenario import load_dict, load_scenario
from nscli.state import State

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


def _swap_scenario(method="continuous"):
    return load_scenario(SCEN / "planar4_priority_swap.yaml", {"projector.method": method})


def test_stack_over_a_swap():
    sc = _swap_scenario()
    sch = sc.schedule
    assert sch.stack(0.5) == [(0, 1.0), (1, 1.0), (2, 1.0)]
    mid = sch.stack(1.15)  # s = 1/2 of the cubic at the middle of [1.0, 1.3]
    assert [i for i, _ in mid] == [0, 2, 1, 1, 2]
    assert [p for _, p in mid] == pytest.approx([1.0, 0.5, 0.5, 0.5, 0.5])
    u = 1.0 / 3.0  # 0.1 s into the 0.3 s window: s = 3u^2 - 2u^3
    sv = 3 * u * u - 2 * u ** 3
    early = sch.stack(1.1)
    assert [i for i, _ in early] == [0, 2, 1, 1, 2]  # B[s], A[1-s], A[s], B[1-s] as documented
    assert [p for _, p in early] == pytest.approx([1.0, sv, 1 - sv, sv, 1 - sv])
    assert sch.stack(1.5) == [(0, 1.0), (2, 1.0), (1, 1.0)]
    assert sch.stack(2.5) == [(0, 1.0), (1, 1.0), (2, 1.0)]
    d = _swap_scenario("discontinuous").schedule
    assert d.stack(0.9999) == [(0, 1.0), (1, 1.0), (2, 1.0)] and d.stack(1.0) == [(0, 1.0), (2, 1.0), (1, 1.0)]


def test_activation_starts_outside_and_progress_is_the_cubic():
    sc = load_scenario(SCEN / "panda_task_switch.yaml")
    sch = sc.schedule
    assert sch.stack(0.5) == [(0, 1.0), (2, 1.0)]
    e = sch.events[0]
    for u in (0.0, 0.25, 0.5, 0.75, 1.0):
        s, _ = sch.progress(e, e.at + u * e.over)
        assert s == pytest.approx(3 * u * u - 2 * u ** 3, abs=1e-12)
    assert sch.stack(2.0) == [(0, 1.0), (1, 1.0), (2, 1.0)]
    assert sch.stack(4.5) == [(0, 1.0), (2, 1.0)]


def test_presence_zero_equals_absent_and_projection_continuous_in_s():
    sc = _swap_scenario()
    h_tasks = sc.tasks
    from nscli.hierarchy import Hierarchy

    hier = Hierarchy(h_tasks, sc.projector.build())
    st = State(sc.robot, np.array(sc.sim.gravity))
    rng = np.random.default_rng(5)
    st.update(0.0, sc.q0 + rng.normal(size=4) * 0.1, rng.normal(size=4) * 0.1)
    ev = hier.evaluate(st)
    full = hier.compute(st, ev, [(0, 1.0), (1, 1.0), (2, 1.0)])
    ghost = hier.compute(st, ev, [(0, 1.0), (2, 0.0), (1, 1.0), (1, 0.0), (2, 1.0)])
    assert np.allclose(full.tau, ghost.tau, atol=1e-12)

    def tau(s):
        return hier.compute(st, ev, [(0, 1.0), (2, s), (1, s), (1, 1 - s), (2, 1 - s)]).tau.sum(axis=0)

    ss = np.linspace(0.0, 1.0, 201)
    T = np.array([tau(s) for s in ss])
    steps = np.abs(np.diff(T, axis=0)).max()
    T2 = np.array([tau(s) for s in np.linspace(0.0, 1.0, 401)])
    assert np.abs(np.diff(T2, axis=0)).max() < 0.6 * steps  # halving ds halves the steps: no jump
    swapped = hier.compute(st, ev, [(0, 1.0), (2, 1.0), (1, 1.0)]).tau.sum(axis=0)
    assert np.allclose(T[-1], swapped, atol=1e-12) and np.allclose(T[0], full.tau.sum(axis=0), atol=1e-12)


@pytest.mark.parametrize("edit, expect", [
    (lambda s: s.append({"at": 1.1, "over": 0.1, "swap": ["rotation", "tcp"]}), "inside the window"),
    (lambda s: s.extend([{"at": 2.4, "over": 0.1, "deactivate": "tcp"}, {"at": 2.6, "over": 0.1, "activate": "rotation"}]),
     "already in the hierarchy"),
    (lambda s: s.__setitem__(0, {"at": 1.0, "over": 0.3, "swap": ["rotation", "rotaton"]}), "did you mean 'rotation'"),
    (lambda s: s.__setitem__(0, {"at": 1.0, "over": 0.3}), "exactly one of"),
    (lambda s: s.append({"when": {"task": "rotaton", "z_below": 1.0}, "over": 0.1, "swap": ["rotation", "tcp"]}),
     "did you mean 'rotation'"),
    (lambda s: s.__setitem__(0, {"at": 1.0, "when": {"task": "tcp", "z_below": 1.0}, "over": 0.3,
                                 "swap": ["rotation", "joints13"]}), "exactly one of `at`"),
])
def test_schedule_validation(edit, expect):
    raw = yaml.safe_load((SCEN / "planar4_priority_swap.yaml").read_text())
    edit(raw["schedule"])
    with pytest.raises(ScenarioError) as exc:
        load_dict(raw, "swap.yaml", base=SCEN)
    assert expect in str(exc.value) and "schedule[" in str(exc.value)


@pytest.mark.parametrize("name", ["panda_task_switch", "planar4_priority_swap"])
def test_events_continuous_smooth_and_strict_outside_windows(name):
    res = simulate(load_scenario(SCEN / f"{name}.yaml"))
    assert not res.diverged
    m = metrics.compute(res)
    for e in m["events"]:
        assert e["torque_rate_violations"] == 0, e
        assert e["priority_leak_max_after"] < 1e-9, e  # strict hierarchy outside the windows


@pytest.mark.parametrize("name, jump", [("panda_task_switch", 5.0), ("planar4_priority_swap", 100.0)])
def test_events_discontinuous_jump(name, jump):
    res = simulate(load_scenario(SCEN / f"{name}.yaml", {"projector.method": "discontinuous"}))
    m = metrics.compute(res)
    for e in m["events"]:
        assert e["torque_jump_max"] > jump and e["torque_rate_violations"] >= 1, e


def test_events_in_recording_and_metrics_json(tmp_path):
    from click.testing import CliRunner
    from rerun.chunk import RrdReader

    from nscli.cli import main

    r = CliRunner().invoke(main, ["run", str(SCEN / "planar4_priority_swap.yaml"), "--out", str(tmp_path), "--rerun"])
    assert r.exit_code == 0, r.output
    d = tmp_path / "planar4_priority_swap" / "continuous"
    import json

    events = json.loads((d / "metrics.json").read_text())["metrics"]["events"]
    assert [e["kind"] for e in events] == ["swap", "swap"] and events[0]["at"] == 1.0
    paths = {str(ch.entity_path) for ch in RrdReader(str(d / "recording.rrd")).stream().to_chunks()}
    assert "/continuous/events" in paths


def test_triggered_event_fires_after_the_condition():
    """`when:` starts an event at the first step after the condition held (causal), and a
    later timed event waits for the triggered window to end."""
    raw = yaml.safe_load((SCEN / "panda_table.yaml").read_text())
    raw["sim"]["duration"] = 4.0
    raw["tasks"].insert(2, {"name": "tilt", "kind": "cartesian_orientation", "frame": "tcp", "stiffness": 20,
                            "damping": 1, "target": [3.14159, 0.2, 0.0]})
    raw["schedule"] = [
        {"when": {"task": "table_avoidance", "activation_above": 0.1}, "over": 0.4, "activate": "tilt"},
        {"at": 0.5, "over": 0.3, "deactivate": "tilt"},  # waits for the first window to end
    ]
    sc = load_dict(raw, "trig.yaml", base=SCEN)
    res = simulate(sc)
    m = metrics.compute(res)
    s = res.series
    first = int(np.argmax(s.gate[:, 0] > 0.1))
    assert first > 0
    e0, e1 = m["events"]
    assert e0["triggered"] and e0["at"] == pytest.approx(s.t[first + 1])
    assert e1["at"] == pytest.approx(e0["at"] + 0.4)  # after the first window, not at 0.5 s
    assert e0["torque_rate_violations"] == 0 and e1["torque_rate_violations"] == 0
    # the tilt task is present only between the two events
    k_mid = int(np.searchsorted(s.t, e0["at"] + 0.4 - 1e-9))
    assert np.abs(s.tau_levels[k_mid, 2]).max() > 0 and np.abs(s.tau_levels[first, 2]).max() == 0
    # a second run of the same scenario object starts from scratch
    res2 = simulate(sc)
    assert np.array_equal(res2.series.tau, s.tau)
