"""Joint-space compliance on a subset of joints (2013 Sec. VII, level 3: joint 1)."""

from __future__ import annotations

import numpy as np

from ..kernels.step import joint_compliance
from ..state import State
from .base import Compliance, TaskEval


class JointTask(Compliance):
    """x = q[idx]; J = selection rows of the identity."""

    kind = "joint"

    def __init__(self, name, n, idx, K, D, reference) -> None:
        super().__init__(name, len(idx), K, D, reference)
        self.idx = np.asarray(idx, dtype=int)
        self.J = np.zeros((len(idx), n))
        self.J[np.arange(len(idx)), self.idx] = 1.0
        self._rate = np.zeros_like(self.J)

    def jacobian(self, state: State) -> np.ndarray:
        return self.J

    def jacobian_rate(self, state: State) -> np.ndarray:
        """dJ/dt: zero (J is constant)."""
        return self._rate

    def evaluate(self, state: State) -> TaskEval:
        ref_x, ref_v = self.reference(state.t)
        if self._compiled:
            err, F, V = joint_compliance(state.q, state.v, self.idx, ref_x, ref_v, self.K, self.D)
            return TaskEval(self.J, F, err, V)
        err = state.q[self.idx] - ref_x
        F, V = self.force(err, state.v[self.idx] - ref_v)
        return TaskEval(self.J, F, err, V)
