"""Reference trajectories of task coordinates.

A reference is constant, or interpolated between waypoints ``(t_k, x_k)``: linearly, or
with a minimum-jerk profile per segment (rest to rest, s(u) = 10u^3 - 15u^4 + 6u^5).
Before the first waypoint the reference holds the first value, after the last the last.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

KINDS = ("constant", "linear", "min_jerk")


@dataclass(frozen=True)
class Reference:
    """x_d(t) and its time derivative; ``times`` strictly increasing."""

    kind: str
    times: tuple[float, ...]
    values: np.ndarray  # (k, m)

    @classmethod
    def constant(cls, value: np.ndarray) -> Reference:
        return cls("constant", (0.0,), np.atleast_2d(np.asarray(value, dtype=float)))

    @property
    def dim(self) -> int:
        return int(self.values.shape[1])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(x_d(t), xdot_d(t)); arrays of shape (m,)."""
        vals = self.values
        if self.kind == "constant" or t <= self.times[0]:
            return vals[0], np.zeros(self.dim)
        if t >= self.times[-1]:
            return vals[-1], np.zeros(self.dim)
        k = bisect.bisect_right(self.times, t) - 1
        t0, t1 = self.times[k], self.times[k + 1]
        T = t1 - t0
        u = (t - t0) / T
        dx = vals[k + 1] - vals[k]
        if self.kind == "linear":
            s, ds = u, 1.0 / T
        else:
            s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
            ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / T
        return vals[k] + s * dx, ds * dx
