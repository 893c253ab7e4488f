"""``threshold``: the classical projector with constraints entering at a fixed activation.

An activation rule inside nscli's hierarchy (so it runs in the compiled kernel): singular
directions are cancelled below ``epsilon`` as in ``discontinuous`` (Dietrich 2012, eq. (12)),
but a unilateral constraint's direction is locked (a = 1) only once its shaped activation
a(z) (2012, eq. (15), (18)) reaches ``threshold``, instead of as soon as its potential acts.
Its repulsive force is the same as under every method, so this isolates the switching point.

Scenario keys (``projector:``): ``threshold`` in (0, 1] (default 0.5) and ``epsilon``
(default 1e-4, the same key and meaning as for ``discontinuous``).
"""

from __future__ import annotations

import numpy as np

from nscli.projectors.hierarchy import ActivationRule


class Threshold(ActivationRule):
    name = "threshold"
    description = "classical projector; a constraint enters when its shaped activation reaches `threshold` (example plugin)"
    keys = frozenset({"threshold", "epsilon"})

    def __init__(self, threshold: float = 0.5, epsilon: float = 1e-4) -> None:
        self.threshold = float(threshold)
        self.epsilon = float(epsilon)

    @classmethod
    def from_node(cls, node, rd, path, shape):
        t = rd.number(node, "threshold", path, 0.5, positive=True)
        if t > 1.0:
            rd.fail(f"{path}.threshold", f"must be an activation in (0, 1], got {t!r}")
        return cls(t, rd.number(node, "epsilon", path, 1e-4, positive=True))

    def gate(self, task, ev) -> float:
        act = task.activation
        if act is None:
            return 1.0
        return 1.0 if act.value(ev.z) >= self.threshold else 0.0

    def direction_activation(self, sigma: np.ndarray) -> np.ndarray:
        return (sigma >= self.epsilon).astype(float)

    def kernel_rule(self):
        from nscli.kernels import hierarchy as kh  # here, not at import: it imports numba (~0.3 s)

        return kh.DISCONTINUOUS, (self.epsilon,)  # the gate above, the direction rule of eq. (12)
