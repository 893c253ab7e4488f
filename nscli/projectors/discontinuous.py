"""The classical projector: singular values below epsilon cancelled (2012, eq. (12))."""

from __future__ import annotations

import numpy as np

from .base import Projector, binary_gate


class Discontinuous(Projector):
    name = "discontinuous"

    def __init__(self, epsilon: float = 1e-4) -> None:
        self.epsilon = float(epsilon)

    gate = staticmethod(binary_gate)

    def direction_activation(self, sigma: np.ndarray) -> np.ndarray:
        return (sigma >= self.epsilon).astype(float)

    def kernel_rule(self) -> tuple[int, tuple[float, ...]]:
        return 1, (self.epsilon,)
