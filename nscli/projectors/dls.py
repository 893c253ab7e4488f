"""Damped least squares: N = I - J^T (J^*)^T with J^* = J^T (J J^T + lambda I)^-1 (2012, eq. (7)).

In singular values, J^* = V diag(sigma / (sigma^2 + lambda)) U^T, so the activation of
direction k is a_k = sigma_k^2 / (sigma_k^2 + lambda): never exactly 1, hence the
hierarchy is never strict (a priority leak of order lambda / sigma^2).
"""

from __future__ import annotations

import numpy as np

from .base import Projector, binary_gate


class DampedLeastSquares(Projector):
    name = "dls"

    def __init__(self, damping: float = 0.05) -> None:
        self.damping = float(damping)

    gate = staticmethod(binary_gate)

    def direction_activation(self, sigma: np.ndarray) -> np.ndarray:
        s2 = sigma * sigma
        return s2 / (s2 + self.damping)

    def kernel_rule(self) -> tuple[int, tuple[float, ...]]:
        return 2, (self.damping,)
