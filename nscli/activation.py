"""Activation shaping of unilateral constraints and singular directions.

Dietrich et al. 2012, Sec. III-C: the null space projector of a constraint is shaped as
a function ``N_des(z)`` of an activation variable ``z`` (a joint angle, a distance, a
manipulability measure, a singular value). The activation of that direction is

.. math::  a(z) = 1 - N_{des}(z)  \\qquad \\text{(2012, eq. (15))}

With ``z1`` the value where the transition starts (``start``) and ``z2`` the value of
full activation (``full``), the cubic of eq. (18)-(19) is

.. math::  N_{des}(z) = g(z) = 1 - 3 s^2 + 2 s^3,\\quad s = (z - z_1)/(z_2 - z_1)

which satisfies g(z1) = 1, g'(z1) = 0, g(z2) = 0, g'(z2) = 0 and has its steepest slope
``N'_max = 1.5 / |z2 - z1|`` at the middle of the interval. Given ``N'_max`` the
interval is therefore ``1.5 / N'_max``; the affine shape needs only ``1 / N'_max``,
2/3 of the cubic's (2012, end of Sec. III-C). A torque-rate budget fixes ``N'_max``
through eq. (20): ``N'_max = tau_rate_max / |z_rate * tau_sec|``.

``z`` may grow or shrink toward full activation (an upper end stop vs. a distance).
"""

from __future__ import annotations

import math
from typing import NamedTuple

SHAPES = ("cubic", "linear")
#: the narrowest transition interval, relative to max(1, |z| at its ends): narrower ones
#: cannot be resolved in floating point (the slope would overflow or divide by zero)
MIN_REL_WIDTH = 1e-9


class ActivationError(ValueError):
    """Parameters that give no usable transition interval (the loader adds file and key path)."""


class Activation(NamedTuple):
    """A transition from ``a = 0`` at ``start`` to ``a = 1`` at ``full`` (units of z)."""

    start: float
    full: float
    shape: str = "cubic"

    @property
    def width(self) -> float:
        """Signed width ``full - start`` of the transition interval."""
        return self.full - self.start

    @property
    def n_max(self) -> float:
        """Steepest slope max |dN_des/dz| [1/unit of z]."""
        return slope_factor(self.shape) / abs(self.width)

    def progress(self, z: float) -> float:
        """Normalized position ``s`` in the interval, clipped to [0, 1]."""
        s = (z - self.start) / self.width
        return 0.0 if s <= 0.0 else (1.0 if s >= 1.0 else s)

    def value(self, z: float) -> float:
        """Activation a(z) = 1 - N_des(z) in [0, 1] (2012, eq. (15), (18)-(19))."""
        return shape_value(self.shape, self.progress(z))

    def slope(self, z: float) -> float:
        """da/dz; -dN_des/dz (2012, eq. (17))."""
        s = (z - self.start) / self.width
        if s <= 0.0 or s >= 1.0:
            return 0.0
        if self.shape == "linear":
            return 1.0 / self.width
        return 6.0 * s * (1.0 - s) / self.width

    def engaged(self, z: float) -> bool:
        """True once z is past ``start`` (the repulsive potential acts)."""
        return (z - self.start) / self.width > 0.0


def slope_factor(shape: str) -> float:
    """max |d a/d s| over the normalized interval: 1.5 (cubic) or 1 (linear)."""
    return 1.5 if shape == "cubic" else 1.0


def shape_value(shape: str, s: float) -> float:
    """The shaped activation on the normalized interval s in [0, 1]."""
    if shape == "linear":
        return s
    return s * s * (3.0 - 2.0 * s)


def interval_from_n_max(n_max: float, shape: str = "cubic") -> float:
    """Width |z2 - z1| of the transition with steepest slope ``n_max`` (2012, Sec. III-C)."""
    return slope_factor(shape) / n_max


def n_max_from_budget(tau_rate_max: float, z_rate_max: float, tau_sec_max: float) -> float:
    """N'_max from a projected-torque-rate budget, 2012 eq. (20)."""
    n = tau_rate_max / abs(z_rate_max * tau_sec_max)
    if not (math.isfinite(n) and n > 0):
        raise ActivationError(f"the budget gives N'_max = torque_rate_max / (z_rate_max tau_sec_max) = {n:g}, "
                              "which is not a positive finite slope")
    return n


def from_n_max(
    *, start: float | None = None, full: float | None = None, n_max: float, increasing: bool, shape: str = "cubic"
) -> Activation:
    """Build an :class:`Activation` from one end of the interval and ``N'_max``."""
    if not (math.isfinite(n_max) and n_max > 0):
        raise ActivationError(f"N'_max = {n_max:g} must be a positive finite slope")
    width = interval_from_n_max(n_max, shape) * (1.0 if increasing else -1.0)
    end = start if start is not None else full
    assert end is not None
    if not math.isfinite(width) or abs(width) < MIN_REL_WIDTH * max(1.0, abs(end)):
        widest = slope_factor(shape) / (MIN_REL_WIDTH * max(1.0, abs(end)))
        raise ActivationError(f"N'_max = {n_max:g} makes the transition interval {abs(width):.3g} wide, too narrow "
                              f"to resolve next to {end:g}; N'_max must be at most {widest:.3g} here")
    if start is not None:
        return Activation(start, start + width, shape)
    return Activation(end - width, end, shape)
