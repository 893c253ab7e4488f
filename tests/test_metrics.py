"""Every metric formula of README "Metrics" on hand-made time series with known answers.

The scenarios are real (loaded from files, so tasks, levels and activations are what a
run has); the time series are written by hand, a few steps long, so that each expected
value is counted off the arrays in the test (no simulation, nothing from nscli but the
formula under test).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from nscli import metrics
from nscli.runner import RunResult, Series
from nscli.scenario import load_scenario

from scenario_runs import SCEN

DT = 1e-3


def series(N: int, n: int, r: int, **given) -> Series:
    """A Series of N steps (t = k dt) with zeros (regular tasks: activation 1) except ``given``."""
    z = np.zeros
    s = dict(t=np.arange(N) * DT, q=z((N, n)), v=z((N, n)), tau=z((N, n)), tau_levels=z((N, r, n)),
             tau_raw=z((N, r, n)), tau_mu=z((N, n)), gravity=z((N, n)), error=z((N, r)), potential=z((N, r)),
             kinetic=z((N, r)), gate=np.ones((N, r)), act_min=np.ones((N, r)), z=np.full((N, r), np.nan),
             leak_acc=z((N, r)), leak_force=z((N, r)), step_ns=np.ones(N, dtype=np.int64),
             points=np.full((N, r, 2, 3), np.nan), saturated=z(N, dtype=bool), distance=np.full((N, r), np.nan),
             phase_ns=z((N, 8), dtype=np.int64), top=z(N, dtype=np.int64))
    for k, v in given.items():
        s[k] = np.asarray(v, dtype=s[k].dtype).reshape(s[k].shape)
    return Series(**s)


@pytest.fixture(scope="module")
def slider():
    """slider_wall: level 1 the wall (joint_limit, start 0.5, full 0.8), level 2 `pull`; dt = 1 ms."""
    sc = load_scenario(SCEN / "slider_wall.yaml")
    assert sc.sim.dt == DT and [t.name for t in sc.tasks] == ["wall", "pull"]
    act = sc.tasks[0].activation
    assert (act.start, act.full) == pytest.approx((0.5, 0.8))
    return sc


def compute(sc, **given):
    N = len(next(iter(given.values())))
    s = series(N, sc.robot.nv, len(sc.tasks), **given)
    return metrics.compute(RunResult(sc, s))


# ------------------------------------------------------------------ settling, switches (functions)


def test_settling_time_is_below_for_good():
    t = np.arange(10) * 0.1
    e = np.array([5, 0.5, 2e-3, 5e-4, 5e-4, 2e-3, 5e-4, 5e-4, 5e-4, 5e-4])
    assert metrics.settling_time(t, e, 1e-3) == pytest.approx(0.6)  # first below: 0.3; for good: after 0.5
    assert metrics.settling_time(t, np.full(10, 1e-4), 1e-3) == 0.0
    assert metrics.settling_time(t, e[::-1], 1e-3) is None  # ends above
    assert metrics.settling_time(t, np.r_[e[:-1], 1e-3], 1e-3) is None  # at the tolerance is not below


@pytest.mark.parametrize("a, count", [
    ([0, 0.5, 1, 1, 0.3, 0, 0, 1, 0], 4),  # 0 -> 1 (through 0.5), 1 -> 0, 0 -> 1, 1 -> 0
    ([1, 1, 0.2, 0], 1),  # a single 1 -> 0
    ([0, 0.9, 0.2, 0.99, 0], 0),  # never fully active: intermediate values do not count
    ([1 - 1e-13, 0, 1], 2),  # within 1e-12 of 1 is fully active
])
def test_activation_switches_both_directions(a, count):
    assert metrics.activation_switches(np.array(a, dtype=float)) == count


# ------------------------------------------------------------------ through compute()


def test_torque_jumps_rates_violations_and_saturation(slider):
    # steps 0.5, 1.5, 0.1, 2.1 Nm in 1 ms: 500, 1500, 100, 2100 Nm/s against the limit 1000
    tau = [0.0, 0.5, 2.0, 2.1, 0.0, -3.0]
    m = compute(slider, tau=tau, saturated=[0, 1, 1, 0, 1, 0])
    assert m["steps"] == 6 and m["diverged"] is False
    assert m["torque_jump_max"] == pytest.approx(3.0)
    assert m["torque_rate_max"] == pytest.approx(3000.0)
    assert m["torque_rate_violations"] == 3  # 1500, 2100, 3000 Nm/s
    assert m["torque_max"] == 3.0  # of |tau|
    assert m["torque_saturation_steps"] == 3


def test_projected_torque_rate_and_feasibility_ratio(slider):
    # level 2 (pull): unprojected J^T F and projected N J^T F
    raw = [2.0, 4.0, 0.0, 1.0, -2.0]
    proj = [1.0, 1.0, 0.0, 0.9, -1.2]
    lv = np.zeros((5, 2, 1))
    rw = np.zeros((5, 2, 1))
    lv[:, 1, 0], rw[:, 1, 0] = proj, raw
    lv[:, 0, 0] = [5.0, -7.0, 3.0, 0.0, 9.0]  # level 1: in neither metric
    rw[:, 0, 0] = 10.0
    m = compute(slider, tau_levels=lv, tau_raw=rw)
    # |diff(proj)| = 0, 1, 0.9, 2.1 -> 2.1 Nm per 1 ms
    assert m["projected_torque_rate_max"] == pytest.approx(2100.0)
    # ratios 0.5, 0.25, (raw 0: left out), 0.9, 0.6
    assert m["feasibility_ratio_min"] == pytest.approx(0.25)
    assert m["levels"]["pull"]["feasibility_ratio_min"] == pytest.approx(0.25)
    assert "feasibility_ratio_min" not in m["levels"]["wall"]  # level 1 has nothing above it


def test_constraint_activation_contact_and_z(slider):
    dt = DT
    gate = [0, 0.5, 1, 1, 0.3, 0, 0, 1, 0]
    # z past start (0.5, increasing) = in contact: at t = 0, entries at k = 4 and 7
    z = [0.6, 0.6, 0.4, 0.45, 0.55, 0.4, 0.4, 0.9, 0.5]
    act_min = [1, 1, 1, 0.2, 1, 1, 1, 1, 1]
    leak = [9.0, 8.0, 1e-3, 2e-3, 7.0, 6.0, 5.0, 3e-3, 4.0]
    g = np.ones((9, 2))
    g[:, 0] = gate
    am = np.ones((9, 2))
    am[:, 0] = act_min
    zz = np.full((9, 2), np.nan)
    zz[:, 0] = z
    la = np.zeros((9, 2))
    la[:, 0] = leak
    m = compute(slider, gate=g, act_min=am, z=zz, leak_acc=la)
    w = m["levels"]["wall"]
    assert w["activation_switches"] == 4
    assert w["time_active"] == pytest.approx(5 * dt)  # a > 0
    assert w["time_full"] == pytest.approx(3 * dt)  # a = 1
    # fully active: gate = 1 and every direction's activation = 1 (k = 2, 7; k = 3 has a_k = 0.2)
    assert w["time_fully_active"] == pytest.approx(2 * dt)
    assert w["priority_leak_max_full"] == pytest.approx(3e-3)
    assert w["priority_leak_max_transition"] == pytest.approx(8.0)  # 0 < gate, not fully active: k = 1, 3, 4
    assert w["priority_leak_max"] == 9.0
    assert w["contact_episodes"] == 3
    assert w["time_in_contact_zone"] == pytest.approx(4 * dt)
    assert (w["z_min"], w["z_max"]) == (0.4, 0.9)


def test_contact_episodes_of_a_decreasing_activation():
    """planar3's manipulability constraint: start 0.15 > full 0.10, in contact below start."""
    sc = load_scenario(SCEN / "planar3_singularity.yaml")
    i = next(k for k, t in enumerate(sc.tasks) if t.is_constraint)
    assert sc.tasks[i].activation.start > sc.tasks[i].activation.full
    zz = np.full((6, len(sc.tasks)), np.nan)
    zz[:, i] = [0.2, 0.14, 0.16, 0.12, 0.11, 0.3]
    m = compute(sc, z=zz)
    L = m["levels"][sc.tasks[i].name]
    assert L["contact_episodes"] == 2 and L["time_in_contact_zone"] == pytest.approx(3 * DT)


def test_regular_task_errors_settling_and_final_energy(slider):
    e = np.zeros((6, 2))
    e[:, 1] = [3.0, 4.0, 2e-3, 5e-4, 2e-3, 5e-4]
    kin = np.zeros((6, 2))
    pot = np.zeros((6, 2))
    kin[:, 1] = [0, 1, 2, 3, 4, 0.25]
    pot[:, 1] = [9, 9, 9, 9, 9, 0.5]
    m = compute(slider, error=e, kinetic=kin, potential=pot)
    p = m["levels"]["pull"]
    assert p["error_final"] == 5e-4 and p["error_max"] == 4.0
    assert p["error_rms"] == pytest.approx(math.sqrt(np.mean(e[:, 1] ** 2)))
    assert p["settling_time"] == pytest.approx(5 * DT)  # below 1e-3 for good from k = 5
    assert p["energy_final"] == pytest.approx(0.75)  # S = T + V at the last step


def test_tau_mu_power_and_max():
    sc = load_scenario(SCEN / "planar4_sim1.yaml")
    tm = np.array([[1.0, -2.0, 0.0, 0.5], [0.0, 3.0, -4.0, 0.0]])
    v = np.array([[1.0, 1.0, 1.0, 1.0], [0.0, 1.0, 1.0, 0.0]])
    m = compute(sc, tau_mu=tm, v=v)
    assert m["tau_mu_max"] == 4.0
    assert m["tau_mu_power_max"] == pytest.approx(1.0)  # |-0.5|, |3 - 4|


# ------------------------------------------------------------------ per-event metrics


EVENTS = [  # windows [3, 7] ms and [12, 14] ms
    {"at": 0.003, "over": 0.004, "set": {"task": "pull", "target": [1.0]}},
    {"at": 0.012, "over": 0.002, "set": {"task": "pull", "target": [1.1]}},
]


@pytest.fixture(scope="module")
def scheduled(tmp_path_factory):
    raw = yaml.safe_load((SCEN / "slider_wall.yaml").read_text())
    raw["schedule"] = EVENTS
    f = tmp_path_factory.mktemp("ev") / "slider_events.yaml"
    f.write_text(yaml.safe_dump(raw))
    sc = load_scenario(f)
    sc.schedule.reset()
    assert sc.schedule.start == [0.003, 0.012]
    return sc


def test_per_event_metrics(scheduled):
    N = 20
    tau = np.zeros(N)
    tau[3:] += 2.5  # a 2.5 Nm step at the event's start (t = 3 ms): inside its window
    tau[6:] += 0.4  # and 0.4 Nm inside
    tau[9:] += 5.0  # 5 Nm between the windows: in neither
    tau[13:] += 1.2  # inside the second window
    leak = np.zeros((N, 2))
    leak[4, 0] = 7.0  # during event 0
    leak[8, 0] = 0.25  # after event 0, before event 1
    leak[11, 1] = 0.5
    leak[16, 0] = 0.125  # after event 1
    err = np.zeros((N, 2))
    err[:, 1] = 1e-4
    err[[8, 9], 1] = 5e-3  # above settle_tol after the first window: settles at t = 10 ms
    ev = compute(scheduled, tau=tau, leak_acc=leak, error=err)["events"]
    assert [e["kind"] for e in ev] == ["set", "set"] and ev[0]["tasks"] == ["pull"]
    assert (ev[0]["at"], ev[0]["over"], ev[1]["at"]) == (0.003, 0.004, 0.012)
    assert ev[0]["torque_jump_max"] == pytest.approx(2.5)
    assert ev[0]["torque_rate_violations"] == 1  # 2500 Nm/s; 400 Nm/s is below the limit
    assert ev[1]["torque_jump_max"] == pytest.approx(1.2) and ev[1]["torque_rate_violations"] == 1
    assert ev[0]["priority_leak_max_during"] == 7.0
    assert ev[0]["priority_leak_max_after"] == 0.5  # t in (7, 12) ms, every task
    assert ev[1]["priority_leak_max_after"] == 0.125
    assert ev[0]["settling_time_after"] == pytest.approx(0.010 - 0.007)  # from the window's end
    assert ev[1]["settling_time_after"] == 0.0
    assert ev[0]["triggered"] is False


def test_event_that_never_happened(tmp_path):
    raw = yaml.safe_load((SCEN / "slider_wall.yaml").read_text())
    raw["schedule"] = [{"when": {"task": "wall", "activation_above": 0.5}, "over": 0.01,
                        "set": {"task": "pull", "target": [1.0]}}]
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(raw))
    sc = load_scenario(f)
    sc.schedule.reset()
    ev = compute(sc, tau=np.ones(5))["events"][0]
    assert ev["at"] is None and ev["triggered"] is True
    assert ev["torque_jump_max"] == 0.0 and ev["priority_leak_max_during"] is None
    assert ev["settling_time_after"] is None
