"""Damped least squares: N = I - J^T (J^*)^T with J^* = J^T (J J^T + lambda I)^-1 (2012, eq. (7)).

In singular values, J^* = V diag(sigma / (sigma^2 + lambda)) U^T, so the activation of
direction k is a_k = sigma_k^2 / (sigma_k^2 + lambda): never exactly 1, hence the
hierarchy is never strict (a priority leak of order lambda / sigma^2).

Scenario key (``projector:``): ``damping`` lambda (default 0.05).
"""

from __future__ import annotations

import numpy as np

from ..kernels import lazy
from ..reader import Reader
from .hierarchy import ActivationRule, binary_gate


kh = lazy("hierarchy")  # nscli.kernels.hierarchy, imported at its first use

class DampedLeastSquares(ActivationRule):
    name = "dls"
    description = "damped least squares inverse, J^T (J J^T + lambda I)^-1 (2012, eq. (7))"
    keys = frozenset({"damping"})

    def __init__(self, damping: float = 0.05) -> None:
        self.damping = float(damping)

    @classmethod
    def from_node(cls, node: dict, rd: Reader, path: str, shape: str) -> DampedLeastSquares:
        return cls(rd.number(node, "damping", path, 0.05, positive=True))

    gate = staticmethod(binary_gate)

    def direction_activation(self, sigma: np.ndarray) -> np.ndarray:
        s2 = sigma * sigma
        return s2 / (s2 + self.damping)

    def kernel_rule(self) -> tuple[int, tuple[float, ...]]:
        return kh.DLS, (self.damping,)
