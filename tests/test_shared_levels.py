"""Several tasks on one level (`level:`): they do not project each other, and the levels
below see the span of all of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from nscli import metrics
from nscli.activation import Activation
from nscli.hierarchy import Hierarchy
from nscli.projectors import Continuous
from nscli.robot import RobotModel, load_robot_spec
from nscli.runner import simulate
from nscli.scenario import load_dict
from nscli.state import State
from nscli.tasks.base import Task, TaskEval

ROOT = Path(__file__).resolve().parent.parent


class Fake(Task):
    def __init__(self, name, J, F, activation=None, z=np.nan):
        super().__init__(name, J.shape[0])
        self.J, self.F, self.activation, self.z = J, F, activation, z
        self.kind = "fake"

    def evaluate(self, state):
        return TaskEval(self.J, self.F, np.zeros(self.dim), 0.0, self.z)


def test_shared_level_projectors_and_torques():
    rm = RobotModel(load_robot_spec(ROOT / "robots" / "planar4.yaml"))
    st = State(rm, np.array([0, 0, -9.81]))
    rng = np.random.default_rng(8)
    st.update(0.0, rng.uniform(-1, 1, 4), np.zeros(4))
    act = Activation(1.0, 0.0)  # z = -1: fully active
    a = Fake("a", rng.normal(size=(1, 4)), rng.normal(size=1), act, -1.0)
    b = Fake("b", rng.normal(size=(1, 4)), rng.normal(size=1), act, -1.0)
    c = Fake("c", rng.normal(size=(2, 4)), rng.normal(size=2))
    tasks = [a, b, c]
    h = Hierarchy(tasks, Continuous(Activation(0.0, 1e-6)), dynamic=True, levels=[1, 1, 2])
    ev = h.evaluate(st)
    out = h.compute(st, ev)
    # same level: each torque is its own J^T F, not projected by the other
    assert np.allclose(out.tau[0], a.J.T @ a.F, atol=1e-12) and np.allclose(out.tau[1], b.J.T @ b.F, atol=1e-12)
    # the level below: the classical dynamically consistent projector of the stacked Jacobian
    Ja = np.vstack([a.J, b.J])
    Minv = np.linalg.inv(st.M)
    N = np.eye(4) - Ja.T @ np.linalg.solve(Ja @ Minv @ Ja.T, Ja @ Minv)
    assert np.allclose(h.projectors(st, ev)[2], N, atol=1e-9)
    assert np.allclose(out.tau[2], N @ c.J.T @ c.F, atol=1e-9)
    # strict: c does not accelerate either constraint; a and b leak nothing into each other's metric
    assert out.leak_acc[0] < 1e-9 and out.leak_acc[1] < 1e-9
    # the sequential order inside the level does not matter for what the level below sees
    h2 = Hierarchy([b, a, c], Continuous(Activation(0.0, 1e-6)), dynamic=True, levels=[1, 1, 2])
    assert np.allclose(h2.projectors(st, h2.evaluate(st))[2], N, atol=1e-9)


def test_two_obstacles_on_one_level():
    raw = yaml.safe_load((ROOT / "scenarios" / "panda_table.yaml").read_text())
    raw["sim"]["duration"] = 4.0
    raw["world"].append({"name": "wall", "kind": "box", "size": [0.6, 0.05, 0.6], "position": [0.45, -0.25, 0.45]})
    raw["tasks"][0]["obstacles"] = ["table"]
    raw["tasks"][0]["level"] = 1
    raw["tasks"].insert(1, {"name": "wall_avoidance", "kind": "collision", "level": 1,
                            "links": ["panda_link7", "panda_hand", "panda_leftfinger", "panda_rightfinger"],
                            "obstacles": ["wall"], "activation": {"start": 0.05, "full": 0.02},
                            "stiffness": 2000, "damping": 40})
    # push the TCP toward the wall too
    raw["tasks"][2]["trajectory"]["waypoints"][1]["value"][1] = -0.2
    sc = load_dict(raw, "two.yaml", base=ROOT / "scenarios")
    assert sc.levels == [1, 1, 2, 3]
    res = simulate(sc)
    m = metrics.compute(res)
    for name in ("table_avoidance", "wall_avoidance"):
        L = m["levels"][name]
        assert L["level"] == 1 and L["min_distance"] > 0 and L["time_in_contact_zone"] > 0, (name, L)
    assert m["torque_rate_violations"] == 0
    assert m["levels"]["tcp"]["level"] == 2
