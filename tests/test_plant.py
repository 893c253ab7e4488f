"""PyBullet integrates the plant Pinocchio models: one-step acceleration vs pin.aba."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from nscli.plant import Plant
from nscli.robot import RobotModel, available_robots, load_robot_spec

ROBOTS = sorted(available_robots(Path(__file__).resolve().parent.parent))


@pytest.mark.parametrize("name", ROBOTS)
def test_one_step_acceleration_matches_aba(name):
    """(v1 - v0) / dt from PyBullet (semi-implicit Euler) equals aba(q0, v0, tau).

    Tolerance 1e-8 relative to the acceleration scale: the two differ only by
    floating-point rounding of two independent articulated-body implementations
    (measured ~1e-13); a wrong mass, damping or inertia gives errors of O(1e-2..1).
    """
    rm = RobotModel(load_robot_spec(available_robots()[name]))
    model = rm.model.copy()
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = model.createData()
    rng = np.random.default_rng(7)
    for trial in range(3):
        # inside the joint limits: PyBullet enforces them as hard end stops, the model does not
        # (continuous joints: anywhere, past +-pi too; Pinocchio takes their cos/sin)
        lo = np.where(rm.continuous, -4.0, np.maximum(rm.lower, -1.0) + 0.05)
        hi = np.where(rm.continuous, 4.0, np.minimum(rm.upper, 1.0) - 0.05)
        q0 = rng.uniform(lo, hi)
        v0 = rng.uniform(-1, 1, rm.nv)
        tau = rng.uniform(-5, 5, rm.nv)
        with Plant(rm, 1e-3, [0, 0, -9.81], q0) as plant:
            for j, (qj, vj) in enumerate(zip(q0, v0)):
                plant.p.resetJointState(plant.body, plant.idx[j], qj, vj, physicsClientId=plant.cid)
            q, v = plant.read()
            plant.step(tau)
            _, v1 = plant.read()
        acc_pb = (v1 - v) / 1e-3
        acc_pin = pin.aba(model, data, rm.to_pin(q), v, tau)
        scale = max(1.0, float(np.abs(acc_pin).max()))
        assert np.abs(acc_pb - acc_pin).max() < 1e-8 * scale, (name, trial)
