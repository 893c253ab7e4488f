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
