"""The example-robot-data scenarios (issue: real robots) against what they must show."""

from __future__ import annotations

import numpy as np
import pytest
from scenario_runs import run


@pytest.fixture(scope="module")
def table():
    return {m: run("panda_table", **{"projector.method": m}) for m in ("continuous", "discontinuous")}


def test_panda_table_continuous_smooth(table):
    """2012 Fig. 11 left: no chattering, torque rate within libfranka's 1000 Nm/s."""
    res, m = table["continuous"]
    L = m["levels"]["table_avoidance"]
    assert L["contact_episodes"] >= 1
    assert L["activation_switches"] <= 2 * L["contact_episodes"]
    assert m["torque_rate_violations"] == 0
    assert L["min_distance"] > 0 and L["penetration_max"] == 0


def test_panda_table_discontinuous_chatters(table):
    """2012 Fig. 11 right: the tasks compete at the activation border; torque peaks."""
    _, m = table["discontinuous"]
    L = m["levels"]["table_avoidance"]
    assert L["activation_switches"] > 10
    assert m["torque_rate_violations"] > 0 and m["torque_jump_max"] > 1.0
    assert L["min_distance"] > 0
    _, mc = table["continuous"]
    assert m["torque_jump_max"] > 10 * mc["torque_jump_max"]


def test_panda_table_activates_after_quarter_metre(table):
    res, _ = table["continuous"]
    s = res.series
    k = int(np.argmax(s.gate[:, 0] > 0))
    assert k > 0
    tcp = res.scenario.tasks[1]
    drop = res.scenario.tasks[1].reference(0.0)[0][2] - tcp.reference(s.t[k])[0][2]
    assert 0.22 < drop < 0.28  # reference travel when the constraint engages


def test_baxter_hands():
    out = {m: run("baxter_hands", **{"projector.method": m}) for m in ("continuous", "discontinuous")}
    (_, mc), (_, md) = out["continuous"], out["discontinuous"]
    for m in (mc, md):
        assert m["levels"]["hands"]["min_distance"] > 0
    assert mc["levels"]["hands"]["time_in_contact_zone"] > 0.5  # the hands really met
    assert mc["torque_rate_violations"] == 0 < md["torque_rate_violations"]
    assert md["levels"]["hands"]["activation_switches"] > 10
    # feasibility ratio r = |tau_sec,proj| / |tau_sec| (2012 Fig. 8): the infeasible part is
    # filtered out, not all of it; the classical projector cuts it almost entirely at times
    assert 0.1 < mc["feasibility_ratio_min"] < 0.9
    assert md["feasibility_ratio_min"] < mc["feasibility_ratio_min"]


def test_panda_joint_limit():
    _, mc = run("panda_joint_limit")
    _, md = run("panda_joint_limit", **{"projector.method": "discontinuous"})
    for m in (mc, md):
        L = m["levels"]["joint1_stop"]
        assert L["time_in_contact_zone"] > 0.5 and L["z_max"] < 0.5  # the stop holds
    assert mc["torque_rate_violations"] == 0 and mc["levels"]["joint1_stop"]["activation_switches"] == 0
    assert md["levels"]["joint1_stop"]["activation_switches"] > 10


def test_ur5_singularity_methods():
    """Discontinuous: a torque jump where sigma crosses epsilon; dls: smooth but leaky;
    continuous (band 0.3): smooth with less leak than dls."""
    m = {k: run("ur5_singularity", **{"projector.method": k})[1] for k in ("continuous", "discontinuous", "dls")}
    assert m["discontinuous"]["torque_jump_max"] > 50 * m["continuous"]["torque_jump_max"]
    assert m["continuous"]["torque_rate_violations"] == 0
    assert m["dls"]["levels"]["tcp"]["priority_leak_max"] > m["continuous"]["levels"]["tcp"]["priority_leak_max"]
