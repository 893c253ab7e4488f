"""Mathematical properties of the activation shaping (Dietrich et al. 2012, Sec. III-C).

N_des(z) = 1 - a(z) (eq. (15)); the cubic g(z) of eq. (18)-(19) must satisfy
g(z1) = 1, g'(z1) = 0, g(z2) = 0, g'(z2) = 0 and max |g'| = -g'((z1 + z2)/2) = N'_max.
All derivatives here are finite differences of ``Activation.value``; nothing is taken
from the closed forms in nscli.activation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from nscli import activation as act_mod
from nscli.activation import Activation

FULL = 0.8  # z = z_pot = 0.8 in 2012 Fig. 3
N_MAX_CASES = [(2.0, 0.75), (5.0, 0.30), (20.0, 0.075)]  # N'_max -> cubic interval width


def cubic(n_max: float, increasing: bool = True, full: float = FULL) -> Activation:
    # NB: from_n_max has no default for `start`, so it must be passed explicitly.
    return act_mod.from_n_max(start=None, full=full, n_max=n_max, increasing=increasing, shape="cubic")


def n_des(act: Activation, z: float) -> float:
    return 1.0 - act.value(z)


def fd(f, z: float, h: float) -> float:
    return (f(z + h) - f(z - h)) / (2.0 * h)


@pytest.mark.parametrize("n_max,width", N_MAX_CASES)
def test_cubic_interval_width(n_max, width):
    act = cubic(n_max)
    assert act.full == pytest.approx(FULL, abs=1e-15)
    assert act.full - act.start == pytest.approx(width, rel=1e-12)
    assert act.width == pytest.approx(width, rel=1e-12)
    assert act.n_max == pytest.approx(n_max, rel=1e-12)


@pytest.mark.parametrize("n_max,width", N_MAX_CASES)
def test_cubic_boundary_conditions(n_max, width):
    """g(z1) = 1, g'(z1) = 0, g(z2) = 0, g'(z2) = 0 (2012, after eq. (20))."""
    act = cubic(n_max)
    z1, z2 = act.start, act.full
    g = lambda z: n_des(act, z)  # noqa: E731
    assert g(z1) == pytest.approx(1.0, abs=1e-12)
    assert g(z2) == pytest.approx(0.0, abs=1e-12)
    # outside the interval N_des is constant (eq. (18))
    for dz in (1e-3, 0.1, 1.0, 10.0):
        assert g(z1 - dz) == 1.0
        assert g(z2 + dz) == 0.0
    # one-sided differences from inside the interval; a kink (e.g. the affine shape)
    # would give |g'| = n_max * 2/3 here, far above the tolerance
    h = 1e-7 * width
    for z0, sign in ((z1, +1.0), (z2, -1.0)):
        inner = (g(z0 + sign * h) - g(z0)) / (sign * h)
        central = fd(g, z0, h)
        assert abs(inner) < 1e-5 * n_max, (z0, inner)
        assert abs(central) < 1e-5 * n_max, (z0, central)


@pytest.mark.parametrize("n_max,width", N_MAX_CASES)
def test_cubic_max_slope_is_n_max_at_middle(n_max, width):
    act = cubic(n_max)
    z1, z2 = act.start, act.full
    zs = np.linspace(z1 - 0.2 * width, z2 + 0.2 * width, 20001)
    h = 1e-6 * width
    slopes = np.array([fd(lambda z: n_des(act, z), z, h) for z in zs])
    i = int(np.argmax(np.abs(slopes)))
    assert np.max(np.abs(slopes)) == pytest.approx(n_max, rel=1e-3)
    # -g'((z1+z2)/2) = N'_max: reached at the middle, and g decreasing there
    assert slopes[i] < 0.0
    assert abs(zs[i] - 0.5 * (z1 + z2)) <= 2.0 * (zs[1] - zs[0])
    assert fd(lambda z: n_des(act, z), 0.5 * (z1 + z2), h) == pytest.approx(-n_max, rel=1e-6)
    # g never leaves [0, 1] and is monotone
    vals = np.array([n_des(act, z) for z in zs])
    assert vals.min() >= 0.0 and vals.max() <= 1.0
    assert np.all(np.diff(vals) <= 1e-15)


@pytest.mark.parametrize("n_max,width", N_MAX_CASES)
def test_cubic_is_a_third_order_polynomial(n_max, width):
    """Inside [z1, z2] N_des is exactly the cubic of eq. (19): a degree-3 fit is exact."""
    act = cubic(n_max)
    zs = np.linspace(act.start, act.full, 101)
    vals = np.array([n_des(act, z) for z in zs])
    c3 = np.polyfit(zs, vals, 3)
    assert np.max(np.abs(np.polyval(c3, zs) - vals)) < 1e-9
    c2 = np.polyfit(zs, vals, 2)
    assert np.max(np.abs(np.polyval(c2, zs) - vals)) > 1e-3  # genuinely cubic


@pytest.mark.parametrize("n_max", [2.0, 5.0, 20.0])
def test_linear_interval_is_two_thirds_of_cubic(n_max):
    cub = cubic(n_max)
    lin = act_mod.from_n_max(start=None, full=FULL, n_max=n_max, increasing=True, shape="linear")
    assert lin.width / cub.width == pytest.approx(2.0 / 3.0, rel=1e-12)
    assert lin.full == pytest.approx(FULL)
    # the affine shape has the same steepest slope N'_max, constant in the interval
    h = 1e-6 * lin.width
    zs = np.linspace(lin.start, lin.full, 201)[5:-5]
    slopes = np.array([fd(lambda z: n_des(lin, z), z, h) for z in zs])
    np.testing.assert_allclose(slopes, -n_max, rtol=1e-6)
    assert lin.n_max == pytest.approx(n_max, rel=1e-12)
    assert act_mod.interval_from_n_max(n_max, "linear") / act_mod.interval_from_n_max(n_max, "cubic") == pytest.approx(2 / 3)


@pytest.mark.parametrize(
    "rate,zdot,tau_sec",
    [(100.0, 0.5, 40.0), (250.0, -2.0, 25.0), (10.0, 0.1, -4.0), (1.0e3, 3.0, 12.5)],
)
def test_n_max_from_budget_is_eq20(rate, zdot, tau_sec):
    """N'_max = tau_rate_max |z' tau_sec|^-1 (2012, eq. (20))."""
    expected = rate / abs(zdot * tau_sec)
    assert act_mod.n_max_from_budget(rate, zdot, tau_sec) == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize("shape", ["cubic", "linear"])
def test_budget_bounds_projected_torque_rate(shape):
    """The point of eq. (16)-(20): with z moving at z' through the interval, the projected
    torque N_des(z) tau_sec changes at most at tau_rate_max (attained for the chosen N'_max)."""
    rate, zdot, tau_sec = 200.0, 0.4, 30.0
    n_max = act_mod.n_max_from_budget(rate, zdot, tau_sec)
    act = act_mod.from_n_max(start=0.1, full=None, n_max=n_max, increasing=True, shape=shape)
    T = abs(act.width / zdot)
    ts = np.linspace(-0.1 * T, 1.1 * T, 24001)
    tau = np.array([n_des(act, act.start + zdot * t) * tau_sec for t in ts])
    rates = np.diff(tau) / np.diff(ts)
    assert np.max(np.abs(rates)) <= rate * (1 + 1e-6)
    assert np.max(np.abs(rates)) == pytest.approx(rate, rel=1e-3)


@pytest.mark.parametrize("shape", ["cubic", "linear"])
@pytest.mark.parametrize("increasing", [True, False])
def test_slope_matches_finite_differences(shape, increasing):
    rng = np.random.default_rng(7)
    act = act_mod.from_n_max(start=0.3, full=None, n_max=4.0, increasing=increasing, shape=shape)
    lo, hi = sorted((act.start, act.full))
    w = hi - lo
    zs = np.concatenate([rng.uniform(lo - 0.5 * w, hi + 0.5 * w, 200), rng.uniform(lo, hi, 100)])
    h = 1e-7 * w
    for z in zs:
        if min(abs(z - lo), abs(z - hi)) < 10 * h:
            continue
        num = fd(act.value, float(z), h)
        assert act.slope(float(z)) == pytest.approx(num, rel=1e-5, abs=1e-6 * act.n_max), z


@pytest.mark.parametrize("shape", ["cubic", "linear"])
@pytest.mark.parametrize("n_max", [2.0, 5.0, 20.0])
def test_decreasing_is_mirror_of_increasing(shape, n_max):
    """A decreasing activation (start > full, e.g. a distance or a manipulability) is the
    increasing one reflected: a_dec(z) = a_inc(-z), a_dec'(z) = -a_inc'(-z)."""
    dec = act_mod.from_n_max(start=None, full=0.2, n_max=n_max, increasing=False, shape=shape)
    assert dec.start > dec.full
    assert dec.start - dec.full == pytest.approx(act_mod.interval_from_n_max(n_max, shape))
    assert dec.n_max == pytest.approx(n_max)
    inc = Activation(-dec.start, -dec.full, shape)
    w = dec.start - dec.full
    h = 1e-7 * w
    for z in np.linspace(dec.full - w, dec.start + w, 301):
        z = float(z)
        assert dec.value(z) == pytest.approx(inc.value(-z), abs=1e-13)
        assert dec.slope(z) == pytest.approx(-inc.slope(-z), abs=1e-9 * n_max)
        assert dec.engaged(z) == (z < dec.start)
        assert dec.progress(z) == pytest.approx(inc.progress(-z), abs=1e-13)
    assert dec.value(dec.start + 1e-9) == 0.0 and dec.value(dec.full - 1e-9) == 1.0
    # a decreasing activation grows as z falls
    zs = np.linspace(dec.start + 0.1, dec.full - 0.1, 500)
    vals = np.array([dec.value(float(z)) for z in zs])
    assert np.all(np.diff(vals) >= -1e-15) and vals[-1] == 1.0 and vals[0] == 0.0
    if shape == "cubic":
        mid = 0.5 * (dec.start + dec.full)
        assert fd(lambda z: n_des(dec, z), mid, h) == pytest.approx(+n_max, rel=1e-6)


def test_from_n_max_with_start_or_full_agree():
    a = act_mod.from_n_max(start=0.05, full=None, n_max=5.0, increasing=True, shape="cubic")
    b = act_mod.from_n_max(start=None, full=0.35, n_max=5.0, increasing=True, shape="cubic")
    assert a.start == pytest.approx(b.start) and a.full == pytest.approx(b.full)
    c = act_mod.from_n_max(start=0.35, full=None, n_max=5.0, increasing=False, shape="cubic")
    assert c.full == pytest.approx(0.05)
    assert math.isclose(c.value(0.2), a.value(0.2))  # symmetric about the middle
