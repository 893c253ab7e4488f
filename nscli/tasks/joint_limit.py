"""Joint end stop as a unilateral constraint: z is the joint angle (2012, Sec. III-C)."""

from __future__ import annotations

import numpy as np

from ..errors import did_you_mean
from ..state import State
from .base import Context, TaskEval, UnilateralConstraint
from .joint import joint_units


class JointLimit(UnilateralConstraint):
    """z = q_j; J = e_j^T (already normalized, so sigma = 1 and eq. (22) applies)."""

    kind = "joint_limit"
    description = "unilateral: joint end stop, z = joint position"
    keys = frozenset({"joint", "activation"})

    def __init__(self, name, n, joint_index, activation, K, D, *, kernels: str = "compiled") -> None:
        super().__init__(name, activation, K, D, kernels=kernels)
        self.j = int(joint_index)
        self.J = np.zeros((1, n))
        self.J[0, self.j] = 1.0

    @classmethod
    def from_node(cls, node: dict, ctx: Context) -> JointLimit:
        rd, path, robot = ctx.rd, ctx.path, ctx.robot
        activation, K, D = cls.spring(node, ctx)
        jn = rd.string(node, "joint", path)
        if jn not in robot.joint_names:
            rd.fail(f"{path}.joint", f"{jn!r} is not a controlled joint of {robot.name}; {did_you_mean(jn, robot.joint_names)}")
        return cls(ctx.name, robot.nv, robot.joint_names.index(jn), activation, K, D, kernels=ctx.kernels)

    def units(self, robot) -> tuple[str, str]:
        return joint_units(robot, [self.j])

    def jacobian(self, state: State) -> np.ndarray:
        return self.J

    def drift(self, state: State) -> np.ndarray:
        return np.zeros(1)

    def evaluate(self, state: State) -> TaskEval:
        return self.constraint_eval(self.J, float(state.q[self.j]), float(state.v[self.j]))
