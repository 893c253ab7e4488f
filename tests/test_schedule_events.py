"""Every schedule event kind and trigger, end to end (simulate + metrics).

Kinds (planar4_priority_swap's three levels, one event at 0.5 s over 0.2 s, after the
tasks have settled): under ``continuous`` the event variable runs through the cubic, so
the torque may change by at most max s' dt = 1.5 dt / over of the full change per step
(the full change is what the discontinuous projector applies in one step at ``at``);
the test allows twice that plus the largest step of the settled run before the event.
Under ``discontinuous`` the whole change comes in the one step at ``at``.

Triggers (slider_wall, whose wall constraint has z = position and an activation): each
event's start is recomputed here from the recorded z and activation by the README's
rule (the first step after the previous window's end where the condition held at the
previous step).
"""

from __future__ import annotations

import numpy as np
import pytest

from nscli import metrics
from nscli.runner import simulate
from nscli.scenario import load_scenario

from scenario_runs import SCEN

AT, OVER = 0.5, 0.2
KINDS = {
    "set": {"set": {"task": "joints13", "target": [0.45, -1.30], "stiffness": 1200}},
    "move": {"move": {"task": "joints13", "level": 2}},
    "swap": {"swap": ["rotation", "joints13"]},
    "deactivate": {"deactivate": "rotation"},
    "activate": {"activate": "rotation"},
}


def run_kind(kind: str, method: str):
    sc = load_scenario(SCEN / "planar4_priority_swap.yaml", {
        "sim.duration": 0.9, "projector.method": method, "schedule": [{"at": AT, "over": OVER, **KINDS[kind]}]})
    res = simulate(sc)
    assert not res.diverged, res.diverged_reason
    s = res.series
    step = np.abs(np.diff(s.tau, axis=0)).max(axis=1)  # step[k - 1] = max_j |tau_j(k) - tau_j(k - 1)|
    return res, metrics.compute(res), step, s.t[1:]


@pytest.fixture(scope="module", params=list(KINDS))
def pair(request):
    kind = request.param
    return kind, run_kind(kind, "continuous"), run_kind(kind, "discontinuous")


def test_event_kind_shaped_under_continuous_jump_under_discontinuous(pair):
    kind, (rc, mc, sc_, t), (rd, md, sd, _) = pair
    dt = rc.scenario.sim.dt
    k0 = int(round(AT / dt))  # the step at t = at
    win = (t >= AT - 1e-9) & (t <= AT + OVER + 1e-9)
    settled = (t >= 0.3) & (t < AT - 1e-9)
    full_change = sd[k0 - 1]  # the discontinuous projector's step at `at`
    # discontinuous: the change comes at once, in the step at `at`
    assert full_change == sd[win].max() and full_change > 100.0, (kind, full_change)
    assert md["events"][0]["torque_jump_max"] == pytest.approx(full_change)
    assert md["events"][0]["torque_rate_violations"] >= 1
    # continuous: no step larger than the shaping allows
    natural = sc_[settled].max()
    bound = natural + 2.0 * (1.5 * dt / OVER) * full_change
    assert sc_[win].max() <= bound, (kind, sc_[win].max(), bound)
    assert sc_[win].max() < 0.01 * full_change
    # the cubic starts with zero slope: the first step of the window is a settled-run step
    assert sc_[k0 - 1] <= natural, (kind, sc_[k0 - 1], natural)
    e = mc["events"][0]
    assert e["kind"] == kind and e["at"] == AT
    assert e["torque_jump_max"] == pytest.approx(sc_[win].max())
    # outside the window the hierarchy is strict again
    assert e["priority_leak_max_after"] < 1e-9


def test_event_kind_reaches_the_new_hierarchy(pair):
    """After the window both methods run the same strict hierarchy: the same end state."""
    kind, (rc, mc, *_), (rd, md, *_) = pair
    stack_c, stack_d = rc.scenario.schedule.stack(0.85), rd.scenario.schedule.stack(0.85)
    assert stack_c == stack_d and all(p == 1.0 for _, p in stack_c)
    before = rc.scenario.schedule.stack(0.4)
    expect = {"set": before, "deactivate": [(0, 1.0), (2, 1.0)], "activate": [(0, 1.0), (1, 1.0), (2, 1.0)],
              "move": [(0, 1.0), (2, 1.0), (1, 1.0)], "swap": [(0, 1.0), (2, 1.0), (1, 1.0)]}[kind]
    assert stack_c == expect
    if kind == "activate":
        assert before == [(0, 1.0), (2, 1.0)]  # a task whose first event is activate starts outside
    if kind == "set":  # the new reference and gain hold after the window
        task = rc.scenario.tasks[2]
        assert np.allclose(task.reference(0.85)[0], [0.45, -1.30]) and np.allclose(task.K, 1200)


def test_set_blends_the_reference_through_the_cubic():
    """x_d = (1 - s) x_old + s x_new with s the cubic (and x_d' with the s' term)."""
    res, *_ = run_kind("set", "continuous")
    sc = res.scenario
    task = sc.tasks[2]
    sc.schedule.reset()
    old, new = np.array([0.35, -1.40]), np.array([0.45, -1.30])
    for u in (0.0, 0.2, 0.5, 0.9, 1.0):
        t = AT + u * OVER
        sc.schedule.apply_parameters(t)
        s = 3 * u * u - 2 * u ** 3
        x, v = task.reference(t)
        assert np.allclose(x, (1 - s) * old + s * new, atol=1e-12), u
        assert np.allclose(v, 6 * u * (1 - u) / OVER * (new - old), atol=1e-9), u
        assert np.allclose(task.K, (1 - s) * 2400 + s * 1200), u


# ------------------------------------------------------------------ triggers

TRIGGERS = [  # (when, expected quantity) on slider_wall's wall: z = position, activation a(z)
    {"when": {"task": "wall", "z_above": 0.52}, "over": 0.1, "set": {"task": "pull", "target": [0.0]}},
    {"when": {"task": "wall", "z_below": 0.3}, "over": 0.1, "set": {"task": "pull", "target": [1.2]}},
    {"when": {"task": "wall", "activation_above": 0.05}, "over": 0.1, "set": {"task": "pull", "target": [0.1]}},
    {"when": {"task": "wall", "activation_below": 0.01}, "over": 0.1, "set": {"task": "pull", "target": [1.0]}},
]


def expected_starts(res, events, continuous):
    """The README's rule, from the recorded series."""
    s = res.series
    t = s.t
    ready = 0.0
    out = []
    for ev in events:
        (key, value), = [(k, v) for k, v in ev["when"].items() if k != "task"]
        quantity, op = key.rsplit("_", 1)
        x = s.gate[:, 0] if quantity == "activation" else s.z[:, 0]
        held = x > value if op == "above" else x < value
        k = next(k for k in range(1, len(t)) if t[k] >= ready and held[k - 1])
        out.append(t[k])
        ready = t[k] + (ev["over"] if continuous else 0.0)
    return out


@pytest.mark.parametrize("method", ["continuous", "discontinuous"])
def test_triggers_above_and_below_on_z_and_activation(method):
    sc = load_scenario(SCEN / "slider_wall.yaml", {"sim.duration": 2.5, "projector.method": method,
                                                   "schedule": TRIGGERS})
    res = simulate(sc)
    assert not res.diverged
    ev = metrics.compute(res)["events"]
    want = expected_starts(res, TRIGGERS, method == "continuous")
    assert [e["at"] for e in ev] == pytest.approx(want, abs=1e-12)
    assert all(e["triggered"] for e in ev)
    # they did not all fire back to back: each waited for its condition
    assert len(set(np.round(np.diff(want), 6))) > 1
