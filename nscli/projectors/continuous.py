"""Continuous null space projection shaping (Dietrich et al. 2012, Sec. III).

N = I - V A_des V^T (eq. (21)); for a (1 x n) constraint with normalized Jacobian
J_1xn this is N = I - J_1xn^T a_des J_1xn (eq. (22)), computed without an SVD. The
activation of a constraint direction follows its activation variable z through the
shaped N_des(z) (eq. (15), (18)-(19)); singular directions of every level are shaped in
sigma, A_des(sigma) (Sec. III-E), so a Jacobian losing rank fades its direction out
continuously instead of cancelling it at epsilon.

Scenario keys (``projector:``): ``singular: {start, full}`` of A_des(sigma) (default
{0, 0.01}), shaped by ``projector.shape``.
"""

from __future__ import annotations

import numpy as np

from ..activation import Activation
from ..kernels import lazy
from ..reader import Reader
from ..tasks.base import Task, TaskEval
from .hierarchy import ActivationRule


kh = lazy("hierarchy")  # nscli.kernels.hierarchy, imported at its first use

class Continuous(ActivationRule):
    name = "continuous"
    description = "shaped activations, N = I - V A_des V^T (Dietrich 2012, eq. (18)-(23))"
    keys = frozenset({"singular"})
    blends_schedule = True

    def __init__(self, sigma_activation: Activation) -> None:
        self.sigma_activation = sigma_activation

    @classmethod
    def from_node(cls, node: dict, rd: Reader, path: str, shape: str) -> Continuous:
        p = f"{path}.singular"
        sing = rd.mapping(rd.get(node, "singular", path, {}), p, {"start", "full"})
        s0 = rd.number(sing, "start", p, 0.0, nonneg=True)
        s1 = rd.number(sing, "full", p, 0.01, positive=True)
        if s1 <= s0:
            rd.fail(f"{p}.full", f"must be greater than start ({s0})")
        return cls(Activation(s0, s1, shape))

    def gate(self, task: Task, ev: TaskEval) -> float:
        act = task.activation
        return 1.0 if act is None else act.value(ev.z)

    def direction_activation(self, sigma: np.ndarray) -> np.ndarray:
        act = self.sigma_activation
        s = np.clip((sigma - act.start) / act.width, 0.0, 1.0)
        return s if act.shape == "linear" else s * s * (3.0 - 2.0 * s)  # = Activation.value, vectorized

    def kernel_rule(self) -> tuple[int, tuple[float, ...]]:
        act = self.sigma_activation
        return kh.CONTINUOUS, (act.start, act.width, 1.0 if act.shape == "linear" else 0.0)
