"""References and task kinds not covered by the shipped scenarios."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from nscli import metrics
from nscli.runner import simulate
from nscli.scenario import load_dict
from nscli.trajectory import Reference

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.mark.parametrize("kind", ["linear", "min_jerk"])
def test_reference_endpoints_and_derivative(kind):
    ref = Reference(kind, (0.5, 1.5, 3.0), np.array([[0.0, 1.0], [1.0, -1.0], [2.0, 0.0]]))
    assert np.array_equal(ref(0.0)[0], [0.0, 1.0]) and np.array_equal(ref(9.0)[0], [2.0, 0.0])
    assert np.allclose(ref(1.5)[0], [1.0, -1.0])
    h = 1e-6
    for t in np.linspace(0.51, 2.99, 37):
        fd = (ref(t + h)[0] - ref(t - h)[0]) / (2 * h)
        assert np.allclose(ref(t)[1], fd, atol=1e-6), t
    if kind == "min_jerk":  # rest to rest: zero velocity at the waypoints
        assert np.allclose(ref(1.5)[1], 0.0) and np.allclose(ref(0.5 + 1e-9)[1], 0.0, atol=1e-6)


def test_cartesian_pose_task_converges():
    """A pose task (x, z and the rotation about y) on planar4 drives its error to zero."""
    raw = yaml.safe_load((SCEN / "planar4_sim1.yaml").read_text())
    raw["controller"]["coriolis_compensation"] = False
    raw["sim"]["duration"] = 1.5
    raw["tasks"] = [
        {"name": "pose", "kind": "cartesian_pose", "frame": "tcp", "axes": ["x", "z", "ry"],
         "stiffness": [1000, 1000, 800], "damping": [40, 40, 5], "target": [0.9, 0.8, 0.0, 1.57, 0.0]},
        {"name": "joint1", "kind": "joint", "joints": ["j1"], "stiffness": 2400, "damping": 15, "target": [0.35]},
    ]
    sc = load_dict(raw, "pose.yaml", base=SCEN)
    m = metrics.compute(simulate(sc))
    assert m["levels"]["pose"]["error_max"] > 0.2
    assert m["levels"]["pose"]["error_final"] < 1e-4
    assert m["levels"]["pose"]["priority_leak_max"] < 1e-9


def test_orientation_jacobian_is_the_derivative_of_the_error():
    """J_e = Jlog3(exp3(-e)) J_omega is d e / d q of e = log3(R R_d^T), also far from R_d
    (review finding: J_omega alone was off by 0.1-0.6 at |e| ~ 0.8 rad)."""
    from nscli.scenario import load_dict
    from nscli.state import State

    raw = yaml.safe_load((SCEN / "panda_task_switch.yaml").read_text())
    raw.pop("schedule")
    raw["tasks"][1]["target"] = [3.0, 0.4, 0.2]
    raw["tasks"][1]["axes"] = ["rx", "rz"]
    sc = load_dict(raw, "o.yaml", base=SCEN)
    task = sc.tasks[1]
    st = State(sc.robot, np.zeros(3))
    rng = np.random.default_rng(4)
    q = sc.q0 + rng.normal(size=7) * 0.3
    st.update(0.0, q, np.zeros(7))
    ev = task.evaluate(st)
    assert np.linalg.norm(ev.error) > 0.3
    fd = np.zeros_like(ev.J)
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = 1e-6
        st.update(0.0, q + dq, np.zeros(7))
        ep = task.evaluate(st).error
        st.update(0.0, q - dq, np.zeros(7))
        em = task.evaluate(st).error
        fd[:, k] = (ep - em) / 2e-6
    assert np.abs(ev.J - fd).max() < 1e-7
