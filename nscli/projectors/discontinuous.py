"""The classical projector: singular values below epsilon cancelled (2012, eq. (12)).

Scenario key (``projector:``): ``epsilon`` (default 1e-4).
"""

from __future__ import annotations

import numpy as np

from ..kernels import lazy
from ..reader import Reader
from .hierarchy import ActivationRule, binary_gate


kh = lazy("hierarchy")  # nscli.kernels.hierarchy, imported at its first use

class Discontinuous(ActivationRule):
    name = "discontinuous"
    description = "classical projector, singular values < epsilon cancelled (2012, eq. (12))"
    keys = frozenset({"epsilon"})

    def __init__(self, epsilon: float = 1e-4) -> None:
        self.epsilon = float(epsilon)

    @classmethod
    def from_node(cls, node: dict, rd: Reader, path: str, shape: str) -> Discontinuous:
        return cls(rd.number(node, "epsilon", path, 1e-4, positive=True))

    gate = staticmethod(binary_gate)

    def direction_activation(self, sigma: np.ndarray) -> np.ndarray:
        return (sigma >= self.epsilon).astype(float)

    def kernel_rule(self) -> tuple[int, tuple[float, ...]]:
        return kh.DISCONTINUOUS, (self.epsilon,)
