"""Signed distances against analytic values, distance Jacobians against finite differences."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nscli import geometry as g
from nscli.scenario import load_scenario
from nscli.state import State

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
I3 = np.eye(3)
Z3 = np.zeros(3)


def rot(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.linalg.det(Q))


def test_sphere_sphere_exact():
    a, b = g.sphere(0.1), g.sphere(0.2)
    hit = g.pair_distance(a, I3, np.array([1.0, 0, 0]), None, b, I3, Z3, None)
    assert hit.d == pytest.approx(0.7, abs=1e-15)
    assert np.allclose(hit.pa, [0.9, 0, 0]) and np.allclose(hit.pb, [0.2, 0, 0]) and np.allclose(hit.n, [1, 0, 0])
    hit = g.pair_distance(a, I3, np.array([0.25, 0, 0]), None, b, I3, Z3, None)
    assert hit.d == pytest.approx(-0.05, abs=1e-15)  # signed: penetration


def test_capsule_capsule_crossed():
    a = g.capsule(0.05, (-1, 0, 0), (1, 0, 0))
    b = g.capsule(0.05, (0, -1, 0), (0, 1, 0))
    hit = g.pair_distance(a, I3, np.array([0, 0, 0.5]), None, b, I3, Z3, None)
    assert hit.d == pytest.approx(0.4, abs=1e-14) and np.allclose(hit.n, [0, 0, 1])


def test_sphere_box_face_edge_corner():
    box = g.box((0.4, 0.6, 0.2))
    s = g.sphere(0.05)
    for center, expect in [((0.0, 0.0, 0.5), 0.4 - 0.05), ((0.5, 0.5, 0.0), np.hypot(0.3, 0.2) - 0.05),
                           ((0.5, 0.6, 0.4), np.linalg.norm([0.3, 0.3, 0.3]) - 0.05)]:
        hit = g.pair_distance(s, I3, np.array(center), None, box, I3, Z3, None)
        assert hit.d == pytest.approx(expect, abs=1e-14)


def _brute_capsule_box(a0, a1, r, R, t, h, n=20001):
    pts = a0[None] + np.linspace(0, 1, n)[:, None] * (a1 - a0)[None]
    loc = (pts - t) @ R
    return float(np.min(np.linalg.norm(loc - np.clip(loc, -h, h), axis=1))) - r


def test_capsule_box_against_dense_sampling():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(150):
        R, t, h = rot(rng), rng.normal(size=3) * 0.2, rng.uniform(0.05, 0.3, 3)
        a0 = rng.normal(size=3)
        a1 = a0 + rng.normal(size=3) * 0.4
        hit = g.capsule_box(a0, a1, 0.05, R, t, h)
        if hit is None:
            continue
        ref = _brute_capsule_box(a0, a1, 0.05, R, t, h)
        # dense sampling overestimates by at most (L / n)^2 / (2 d); exact must not be above it
        assert hit.d <= ref + 1e-12 and ref - hit.d < 1e-6, (hit.d, ref)
        checked += 1
    assert checked > 100


def test_box_box_through_fcl():
    a, b = g.box((0.2, 0.2, 0.2)), g.box((0.4, 0.4, 0.4))
    hit = g.pair_distance(a, I3, np.array([0.0, 0.0, 0.6]), None, b, I3, Z3, None)
    assert hit.d == pytest.approx(0.3, abs=1e-6) and hit.n[2] == pytest.approx(1.0, abs=1e-6)


def _fd_check(sc, idx, seed, n=3, tol=1e-5):
    rng = np.random.default_rng(seed)
    task = sc.tasks[idx]
    st = State(sc.robot, np.array(sc.sim.gravity))
    q0 = sc.q0 + rng.normal(size=sc.robot.nv) * 0.05
    checked = 0
    for _ in range(n):
        q = q0 + rng.normal(size=sc.robot.nv) * 0.02
        st.update(0.0, q, np.zeros_like(q))
        ev = task.evaluate(st)
        h = 1e-6
        fd = np.zeros(sc.robot.nv)
        for k in range(sc.robot.nv):
            e = np.zeros_like(q)
            e[k] = h
            st.update(0.0, q + e, np.zeros_like(q))
            zp = task.evaluate(st).z
            st.update(0.0, q - e, np.zeros_like(q))
            zm = task.evaluate(st).z
            fd[k] = (zp - zm) / (2 * h)
        assert np.abs(ev.J[0] - fd).max() < tol * max(1.0, np.abs(fd).max()), (ev.J[0], fd)
        checked += 1
    return checked


@pytest.mark.parametrize("smoothing", [0.0, 0.001])
def test_collision_jacobian_finite_differences(smoothing):
    sc = load_scenario(SCEN / "panda_table.yaml", {"tasks.table_avoidance.smoothing": smoothing})
    assert _fd_check(sc, 0, seed=1) == 3


def test_self_collision_jacobian_finite_differences():
    sc = load_scenario(SCEN / "baxter_hands.yaml")
    idx = [t.kind for t in sc.tasks].index("self_collision")
    assert _fd_check(sc, idx, seed=2) == 3


def test_soft_min_bounds_true_min():
    sc = load_scenario(SCEN / "panda_table.yaml")
    st = State(sc.robot, np.array(sc.sim.gravity))
    st.update(0.0, sc.q0, np.zeros_like(sc.q0))
    ev = sc.tasks[0].evaluate(st)
    npairs = len(sc.tasks[0].bodies)
    assert ev.z <= ev.distance <= ev.z + 0.001 * np.log(npairs) + 1e-12
    assert ev.distance == pytest.approx(0.30, abs=1e-3)  # fingertips 0.30 m above the table


def test_batch_fast_path_equals_pairwise():
    rng = np.random.default_rng(11)
    R, t, h = rot(rng), rng.normal(size=3) * 0.1, np.array([0.3, 0.4, 0.05])
    A0 = rng.normal(size=(200, 3)) * 0.6
    A1 = A0 + rng.normal(size=(200, 3)) * 0.1
    radii = rng.uniform(0.01, 0.05, 200)
    d, pa, pb, n, ok = g.capsules_box_batch(A0, A1, radii, R, t, h)
    assert ok.sum() >= 15  # enough samples take the fast path
    for i in np.nonzero(ok)[0]:
        hit = g.capsule_box(A0[i], A1[i], radii[i], R, t, h)
        assert hit.d == pytest.approx(d[i], abs=1e-12)
        assert np.allclose(hit.pa, pa[i], atol=1e-12) and np.allclose(hit.pb, pb[i], atol=1e-12)
        assert np.allclose(hit.n, n[i], atol=1e-12)


def test_capsule_through_box_is_penetrating():
    """A segment crossing the box with both ends outside (not in one face's slab) must not
    be reported as separated (review finding: 5.7 % of such segments were)."""
    rng = np.random.default_rng(21)
    h = np.array([0.5, 0.3, 0.05])
    box = g.Shape("box", half=tuple(h))
    n = 0
    while n < 300:
        p, q = rng.uniform(-0.6, 0.6, 3), rng.uniform(-0.6, 0.6, 3)
        if np.all(np.abs(p) <= h) or np.all(np.abs(q) <= h):
            continue
        pts = p + np.linspace(0, 1, 2001)[:, None] * (q - p)
        if not np.any(np.all(np.abs(pts) < h, axis=1)):
            continue  # does not cross the interior
        hit = g.pair_distance(g.capsule(0.01, p, q), I3, Z3, None, box, I3, Z3, None)
        assert hit.d < 0, (p, q, hit.d)
        n += 1
