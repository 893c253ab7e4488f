"""Joint-space compliance on a subset of joints (2013 Sec. VII, level 3: joint 1)."""

from __future__ import annotations

import numpy as np

from ..errors import did_you_mean
from ..kernels import lazy
from ..state import State
from .base import Compliance, Context, TaskEval

ks = lazy("step")  # nscli.kernels.step, imported at its first use


def joint_units(robot, idx) -> tuple[str, str]:
    """(unit of q, unit of the joint force) over the joints ``idx``: rad/Nm, m/N or both."""
    m = robot.model
    us = sorted({"m" if m.joints[int(k) + 1].shortname().startswith("JointModelP") else "rad" for k in idx})
    return " | ".join(us), " | ".join(sorted({"N" if u == "m" else "Nm" for u in us}, reverse=True))


class JointTask(Compliance):
    """x = q[idx]; J = selection rows of the identity."""

    kind = "joint"
    description = "joint positions of a subset of joints [rad or m]"
    keys = frozenset({"joints", "target", "trajectory"})

    def __init__(self, name, n, idx, K, D, reference, *, kernels: str = "compiled") -> None:
        super().__init__(name, len(idx), K, D, reference, kernels=kernels)
        self.idx = np.asarray(idx, dtype=int)
        self.J = np.zeros((len(idx), n))
        self.J[np.arange(len(idx)), self.idx] = 1.0
        self._rate = np.zeros_like(self.J)

    @classmethod
    def from_node(cls, node: dict, ctx: Context) -> JointTask:
        rd, path, robot = ctx.rd, ctx.path, ctx.robot
        joints = rd.get(node, "joints", path, list(robot.joint_names))
        if not isinstance(joints, list) or not joints:
            rd.fail(f"{path}.joints", "must be a non-empty list of joint names")
        for j, jn in enumerate(joints):
            if jn not in robot.joint_names:
                rd.fail(f"{path}.joints[{j}]", f"{jn!r} is not a controlled joint of {robot.name}; "
                                               f"{did_you_mean(str(jn), robot.joint_names)}")
        idx = [robot.joint_names.index(j) for j in joints]
        ref = rd.reference(node, path, len(idx), f" (one per joint {joints})")
        K = rd.gains(node, "stiffness", path, len(idx), what=f" (one per joint {joints})")
        D = rd.gains(node, "damping", path, len(idx), what=f" (one per joint {joints})")
        return cls(ctx.name, robot.nv, idx, K, D, ref, kernels=ctx.kernels)

    def units(self, robot) -> tuple[str, str]:
        return joint_units(robot, self.idx)

    def jacobian(self, state: State) -> np.ndarray:
        return self.J

    def drift(self, state: State) -> np.ndarray:
        return np.zeros(self.dim)  # J is constant

    def jacobian_rate(self, state: State) -> np.ndarray:
        """dJ/dt: zero (J is constant)."""
        return self._rate

    def evaluate(self, state: State) -> TaskEval:
        ref_x, ref_v = self.reference(state.t)
        if self.compiled:
            err, F, V = ks.joint_compliance(state.q, state.v, self.idx, ref_x, ref_v, self.K, self.D)
            return TaskEval(self.J, F, err, V)
        err = state.q[self.idx] - ref_x
        F, V = self.force(err, state.v[self.idx] - ref_v)
        return TaskEval(self.J, F, err, V)
