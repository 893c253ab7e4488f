"""Joint end stop as a unilateral constraint: z is the joint angle (2012, Sec. III-C)."""

from __future__ import annotations

import numpy as np

from ..state import State
from .base import TaskEval, UnilateralConstraint


class JointLimit(UnilateralConstraint):
    """z = q_j; J = e_j^T (already normalized, so sigma = 1 and eq. (22) applies)."""

    kind = "joint_limit"

    def __init__(self, name, n, joint_index, activation, K, D) -> None:
        super().__init__(name, activation, K, D)
        self.j = int(joint_index)
        self.J = np.zeros((1, n))
        self.J[0, self.j] = 1.0

    def evaluate(self, state: State) -> TaskEval:
        return self.constraint_eval(self.J, float(state.q[self.j]), float(state.v[self.j]))
