"""Smooth witnesses near parallel (nscli.geometry.blend): a continuous distance gradient.

A capsule of length l rotates by q about its midpoint, at height c above a box face and
above a long capsule, through parallel. The exact distance is c - r - (l/2)|sin q|: its
derivative jumps by l at q = 0 (the witness flips end to end). The smooth distance with
band delta is, by hand from d_delta = d - delta/4 (1 - |g0 - g1|/delta)^2 with the end
features g0,1 = c -/+ (l/2) sin q:

    d_delta'(q) = -(l^2 / (4 delta)) sin 2q   inside the band (l |sin q| < delta),
    |d_delta''| <= L = max(l^2 / (2 delta), l / 2)   everywhere,

so the gradient changes by at most L |dq|. Checked against finite differences of the
value; the compiled kernel's blends against the reference on random near-parallel pairs.
"""

from __future__ import annotations

import numpy as np
import pytest

from nscli import geometry as g
from nscli.kernels import distance as kd

ELL, RAD, C = 0.15, 0.05, 0.08  # capsule length, radius, axis height above the other body [m]
I3 = np.eye(3)


def _rot_y(q: float) -> np.ndarray:
    c, s = np.cos(q), np.sin(q)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


CAP = g.capsule(RAD, (-ELL / 2, 0.0, 0.0), (ELL / 2, 0.0, 0.0))
BOX = g.box((1.0, 1.0, 0.2))  # top face at z = 0.1
BOX_T = np.array([0.0, 0.0, -0.1])
LONG = g.capsule(0.02, (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0))  # a long capsule along x at z = 0


def _pose(q: float, other: str):
    """The rotating capsule at q and the fixed body: (shape, R, t) each; the axis height is C
    above the box face or the long capsule's axis."""
    return (CAP, _rot_y(q), np.array([0.0, 0.0, C])), ((BOX, I3, BOX_T) if other == "box" else (LONG, I3, np.zeros(3)))


def smooth(q: float, other: str, delta: float):
    """(d_delta, d, gradient d d_delta / dq from the witnesses)."""
    (sa, Ra, ta), (sb, Rb, tb) = _pose(q, other)
    hit = g.pair_distance(sa, Ra, ta, None, sb, Rb, tb, None)
    bl = g.pair_blend(sa, Ra, ta, sb, Rb, tb, hit, delta)
    axis = np.array([0.0, 1.0, 0.0])  # rotation about y through ta: point velocity axis x (p - ta)
    wits = [(1.0, hit.pa, hit.n)] if bl is None else \
        [(1.0 - bl.h, hit.pa, hit.n), (0.5 * bl.h, bl.pa[0], bl.n[0]), (0.5 * bl.h, bl.pa[1], bl.n[1])]
    grad = sum(w * float(n @ np.cross(axis, p - ta)) for w, p, n in wits)
    return hit.d - (bl.shift if bl is not None else 0.0), hit.d, grad


@pytest.mark.parametrize("other", ["box", "capsule"])
@pytest.mark.parametrize("delta", [0.005, 0.01, 0.03])
def test_gradient_lipschitz_through_parallel(other, delta):
    rb = 0.0 if other == "box" else LONG.radius
    L = max(ELL ** 2 / (2 * delta), ELL / 2)
    qs = np.linspace(-0.5, 0.5, 4001)  # dq = 2.5e-4 rad, through parallel at q = 0
    vals = np.array([smooth(q, other, delta) for q in qs])
    ds, d, grad = vals[:, 0], vals[:, 1], vals[:, 2]
    # the exact distance is the closed form; the smooth one at most delta/4 below, equal outside the band
    assert np.allclose(d, C - RAD - rb - ELL / 2 * np.abs(np.sin(qs)), atol=1e-12)
    bias = d - ds
    assert bias.min() >= 0.0 and bias.max() <= delta / 4 + 1e-15
    outside = ELL * np.abs(np.sin(qs)) >= delta
    assert np.all(bias[outside] == 0.0)
    assert bias[np.argmin(np.abs(qs))] == pytest.approx(delta / 4, rel=1e-9)
    # the witnesses' gradient is the derivative of the smooth value (central differences:
    # within L dq / 2 for a derivative of Lipschitz constant L, ~1e-9 where it is C^2)
    fd = (ds[2:] - ds[:-2]) / (qs[2:] - qs[:-2])
    err = np.abs(fd - grad[1:-1])
    assert err.max() <= L * (qs[1] - qs[0]) / 2
    assert np.median(err) < 1e-8
    # inside the band: the hand-derived derivative
    inside = ~outside
    assert np.allclose(grad[inside], -(ELL ** 2 / (4 * delta)) * np.sin(2 * qs[inside]), atol=1e-9)
    # the gradient changes by at most L |dq|
    slope = np.abs(np.diff(grad)) / np.diff(qs)
    assert slope.max() <= L * (1 + 1e-9)


@pytest.mark.parametrize("other", ["box", "capsule"])
def test_exact_witness_flips(other):
    """Without the band (delta = 0) the gradient jumps by l within one step of q through parallel:
    the defect the band removes (the test above would fail)."""
    g0 = smooth(-1e-4, other, 0.0)[2]
    g1 = smooth(1e-4, other, 0.0)[2]
    assert abs(g1 - g0) == pytest.approx(ELL, rel=1e-3)


def _rodrigues(w: np.ndarray) -> np.ndarray:
    """exp of the skew matrix of w (Rodrigues' formula, written out here)."""
    th = float(np.linalg.norm(w))
    if th == 0.0:
        return np.eye(3)
    k = w / th
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(th) * K + (1.0 - np.cos(th)) * K @ K


def _velocity(motion, p: np.ndarray) -> np.ndarray:
    """The velocity w x (p - o) + u of point p under the rigid motion (w, u, o)."""
    w, u, o = motion
    return np.cross(w, p - o) + u


def _moved(cap, Ra, ta, sb, tb, delta, motion, s: float):
    """(Hit, Blend) of the capsule at (Ra, ta) moved by s along the rigid motion (w, u, o)
    against the fixed body sb at tb."""
    w, u, o = motion
    E = _rodrigues(s * w)
    R, t = E @ Ra, E @ (ta - o) + o + s * u
    hit = g.pair_distance(cap, R, t, None, sb, I3, tb, None)
    return hit, g.pair_blend(cap, R, t, sb, I3, tb, hit, delta)


def test_witness_gradient_is_the_derivative_along_any_motion():
    """The smooth distance's witness gradient, (1 - h) n^T v(p_a) + h/2 sum_i n_i^T v(p_a,i)
    for a rigid motion v(p) = w x (p - o) + u of body a, equals the central difference of
    d_delta along that motion, for random near-parallel capsule-box and capsule-capsule pairs
    inside the band and random motions. (The rotation about the capsule's midpoint of the
    tests above moves the two end features oppositely: their gradients cancel there, so a
    wrong side of the features' normals is seen only by a general motion.)"""
    rng = np.random.default_rng(11)
    cap = g.capsule(0.03, (-0.08, 0.0, 0.0), (0.08, 0.0, 0.0))
    box, rod = g.box((0.5, 0.4, 0.2)), g.capsule(0.02, (-0.3, 0.0, 0.0), (0.3, 0.0, 0.0))
    tb = np.array([0.0, 0.0, -0.1])  # the box's top face and the rod's axis at z = 0
    e = 1e-7
    checked = {"box": 0, "capsule": 0}
    for i in range(200):
        kind, sb, tob = ("box", box, tb) if i % 2 == 0 else ("capsule", rod, np.zeros(3))
        delta = rng.uniform(0.005, 0.03)
        Ra = _rot_y(rng.normal(scale=0.02)) @ _rodrigues(np.array([0.0, 0.0, rng.uniform(-0.3, 0.3)]))
        ta = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05), C])
        motion = rng.normal(size=3), rng.normal(size=3), ta + rng.normal(scale=0.1, size=3)  # w, u, o
        hit, bl = _moved(cap, Ra, ta, sb, tob, delta, motion, 0.0)
        if bl is None or bl.h < 0.05:
            continue  # outside the band (the exact witness alone: tested elsewhere)
        wits = [(1.0 - bl.h, hit.pa, hit.n)] + [(0.5 * bl.h, bl.pa[k], bl.n[k]) for k in range(2)]
        grad = sum(om * float(n @ _velocity(motion, p)) for om, p, n in wits)
        ds = [h.d - (b.shift if b is not None else 0.0)
              for h, b in (_moved(cap, Ra, ta, sb, tob, delta, motion, s) for s in (e, 0.0, -e))]
        if abs((ds[0] - ds[1]) - (ds[1] - ds[2])) > 1e-4 * e:
            continue  # a feature exchange within e
        assert grad == pytest.approx((ds[0] - ds[2]) / (2 * e), abs=1e-6), kind
        checked[kind] += 1
    assert min(checked.values()) > 30, checked

def test_kernel_blends_equal_the_reference():
    rng = np.random.default_rng(7)
    n_active = 0
    for _ in range(400):
        # near-parallel capsule pairs and capsule-box pairs in random poses
        R = g._rotation_z_to(rng.normal(size=3))
        t = rng.normal(scale=0.3, size=3)
        u = R[:, 0] + rng.normal(scale=0.02, size=3)
        a0 = t + R[:, 2] * rng.uniform(0.06, 0.12) + rng.normal(scale=0.02, size=3)
        a1 = a0 + u * rng.uniform(0.05, 0.3)
        delta = rng.uniform(0.002, 0.03)
        h = rng.uniform(0.02, 0.2, size=3)
        for kind in ("box", "capsule"):
            if kind == "box":
                sb = g.box(2 * h)
                if g._segment_hits_box(R.T @ (a0 - t), R.T @ (a1 - t), h):
                    continue
                hit = g.capsule_box(a0, a1, 0.03, R, t, h)
                ref = g.blend(hit.d + 0.03, g.capsule_box_features(a0, a1, R, t, h), delta, 0.03, 0.0)
                got = kd.capsule_box_blend(tuple(a0), tuple(a1), 0.03, R, tuple(t), tuple(h), hit.d + 0.03, delta)
            else:
                b0 = t - R[:, 0] * rng.uniform(0.0, 0.2)
                b1 = t + R[:, 0] * rng.uniform(0.05, 0.3)
                hit = g.capsule_capsule(a0, a1, 0.03, b0, b1, 0.02)
                ref = g.blend(hit.d + 0.05, g.capsule_capsule_features(a0, a1, b0, b1), delta, 0.03, 0.02)
                got = kd.capsule_capsule_blend(tuple(a0), tuple(a1), 0.03, tuple(b0), tuple(b1), 0.02, hit.d + 0.05,
                                               delta)
                del sb
            if ref is None:
                assert got[0] == 0.0
                continue
            n_active += 1
            assert got[0] == pytest.approx(ref.h, abs=1e-12)
            assert got[1] == pytest.approx(ref.shift, abs=1e-14)
            for a, b in zip(got[2:], (ref.pa, ref.pb, ref.n)):
                assert np.max(np.abs(a - b)) < 1e-12
            sb = None
    assert n_active > 100  # the band was exercised

