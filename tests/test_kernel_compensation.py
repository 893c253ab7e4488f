"""The compiled tau_mu (nscli.kernels.compensation) equals the reference decompose + tau_mu."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nscli import compensation as c
from nscli.kernels import compensation as kc
from nscli.scenario import load_scenario
from nscli.state import State

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
H = 1e-6  # the runner's FD_STEP


def reference(Ms, Js, C, v, h=H):
    d = c.decompose(Ms, Js)
    return c.tau_mu(c.split(d, 0), c.split(d, 1), c.split(d, 2), h, Ms[0], C, v)


def synthetic(rng, n, dims, h=H):
    """M, Js at q and q +- h u as smooth first-order changes, random C and v."""
    A = rng.normal(size=(n, n))
    M = A @ A.T + n * np.eye(n)
    dM = rng.normal(size=(n, n))
    dM = dM + dM.T
    Ms = np.stack([M, M + h * dM, M - h * dM])
    Js = []
    for m in dims:
        J, dJ = rng.normal(size=(m, n)), rng.normal(size=(m, n))
        Js.append(np.stack([J, J + h * dJ, J - h * dJ]))
    return Ms, Js, rng.normal(size=(n, n)), rng.normal(size=n)


def rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def noise_floor(Ms, Js, C, v, ref, k=3):
    """How much the reference itself moves when M changes by 1 ulp (the central difference
    divides rounding by 2h = 2e-6): the scale of any kernel-vs-reference deviation."""
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(k):
        Mp = Ms * (1.0 + np.finfo(float).eps * rng.choice([-1.0, 1.0], size=Ms.shape))
        worst = max(worst, rel(reference(0.5 * (Mp + Mp.transpose(0, 2, 1)), Js, C, v), ref))
    return worst


@pytest.mark.parametrize("n,dims", [
    (2, [1, 1]), (3, [1, 1]), (3, [1, 1, 1]), (4, [2, 1, 1]), (4, [1, 2, 1]), (4, [2, 2]),
    (4, [2, 2, 1]),  # the last level's null space is empty
    (5, [3, 1]), (6, [1, 1, 1, 1, 1]), (7, [6, 1]), (7, [6, 1, 1]), (7, [3, 2, 1, 1]), (7, [1, 6]),
])
def test_kernel_equals_reference_synthetic(n, dims):
    rng = np.random.default_rng(n * 100 + len(dims) * 10 + dims[0])
    for _ in range(4):
        Ms, Js, C, v = synthetic(rng, n, dims)
        ref = reference(Ms, Js, C, v)
        tau = kc.tau_mu(Ms, Js, C, v, H)
        assert tau.shape == ref.shape
        err = rel(tau, ref)
        # random (poorly conditioned) stacks: ~1e-8, as the reference under a 1-ulp change of M
        assert err < 1e-7 and err <= 10.0 * noise_floor(Ms, Js, C, v, ref) + 1e-10, err


def test_kernel_zero_speed_and_shape_checks():
    rng = np.random.default_rng(0)
    Ms, Js, C, _ = synthetic(rng, 4, [2, 1, 1])
    assert np.array_equal(kc.tau_mu(Ms, Js, C, np.zeros(4), H), np.zeros(4))
    assert np.array_equal(kc.offsets([2, 1, 1]), [0, 2, 3, 4])


def _stacks(sc, states, q, v, h=H):
    """What Controller.tau_mu stacks: M and the regular levels' Jacobians at q, q +- h u."""
    st, sp, sm = states
    u = v / np.linalg.norm(v)
    st.update(0.0, q, v)
    sp.update(0.0, q + h * u, v, kinematics_only=True)
    sm.update(0.0, q - h * u, v, kinematics_only=True)
    reg = [t for t in sc.tasks if not t.is_constraint]
    Ms = np.stack([st.M, sp.M, sm.M])
    Js = [np.stack([t.jacobian(st), t.jacobian(sp), t.jacobian(sm)]) for t in reg]
    return Ms, Js, st.C, v


def _states(sc):
    g = np.array(sc.sim.gravity)
    return State(sc.robot, g, need_coriolis=True), State(sc.robot, g), State(sc.robot, g)


def test_kernel_on_planar4_sim1_trajectory():
    """States the scenario actually reaches (the first 0.3 s, fast transients) and the power
    property tau_mu^T q' = 0 of eq. (22)."""
    from nscli.runner import simulate

    sc = load_scenario(SCEN / "planar4_sim1.yaml", {"sim.duration": 0.3})
    res = simulate(sc)
    assert not res.diverged, res.diverged_reason
    states = _states(sc)
    worst = 0.0
    for k in range(1, len(res.series.t), 15):
        q, v = res.series.q[k], res.series.v[k]
        Ms, Js, C, v = _stacks(sc, states, q, v)
        assert [J.shape[1] for J in Js] == [2, 1, 1]
        ref = reference(Ms, Js, C, v)
        tau = kc.tau_mu(Ms, Js, C, v, H)
        worst = max(worst, rel(tau, ref))
        assert abs(tau @ v) <= 1e-7 * np.linalg.norm(tau) * np.linalg.norm(v), (k, tau @ v)
        assert abs(ref @ v) <= 1e-7 * np.linalg.norm(ref) * np.linalg.norm(v)
    assert worst < 1e-8, worst


@pytest.mark.parametrize("name", ["planar4_sim1", "panda_table", "baxter_hands"])
def test_kernel_on_scenario_states(name):
    """Random states around q0 of real robots: 2+1+1 in 4 DOF, 6+7 in 7 DOF, 6+14 in 14 DOF."""
    sc = load_scenario(SCEN / f"{name}.yaml")
    states = _states(sc)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = sc.q0 + rng.normal(size=sc.robot.nv) * 0.3
        v = rng.normal(size=sc.robot.nv)
        Ms, Js, C, v = _stacks(sc, states, q, v)
        ref = reference(Ms, Js, C, v)
        tau = kc.tau_mu(Ms, Js, C, v, H)
        err = rel(tau, ref)
        assert err < (1e-8 if name == "planar4_sim1" else 1e-7), err
        assert err <= 10.0 * noise_floor(Ms, Js, C, v, ref) + 1e-9, err
        assert abs(tau @ v) <= 1e-7 * np.linalg.norm(tau) * np.linalg.norm(v)


def test_last_level_enters_only_through_its_projector_at_q():
    """The argument the kernel rests on (module docstring): the reference's tau_mu does not
    change when the last level's basis at q is rotated and its basis at q +- h u replaced."""
    rng = np.random.default_rng(3)
    Ms, Js, C, v = synthetic(rng, 7, [3, 1, 1])
    d = c.decompose(Ms, Js)
    parts = [c.split(d, k) for k in range(3)]
    ref = c.tau_mu(*parts, H, Ms[0], C, v)
    out = []
    for k, p in enumerate(parts):
        Z = p.X[-1].T
        Q, _ = np.linalg.qr(rng.normal(size=(Z.shape[0], Z.shape[0])))
        Z = Q @ Z if k == 0 else rng.normal(size=Z.shape)  # rotated at q, garbage at q +- h u
        Li = Z @ Ms[k] @ Z.T
        out.append(c.Decomposition(p.X[:-1] + [Z.T], p.Jbar[:-1] + [np.linalg.solve(Li, Z @ Ms[k])], p.Lam[:-1] + [Li]))
    assert rel(c.tau_mu(*out, H, Ms[0], C, v), ref) < 1e-9
    # and the projector form the kernel uses is the reference's Z^T (Z M Z^T)^-1 Z
    Ja = np.concatenate([J[0] for J in Js[:-1]])
    Minv = np.linalg.inv(Ms[0])
    P = Minv - Minv @ Ja.T @ np.linalg.solve(Ja @ Minv @ Ja.T, Ja @ Minv)
    Z = parts[0].X[-1].T
    assert np.allclose(Z.T @ np.linalg.solve(Z @ Ms[0] @ Z.T, Z), P, atol=1e-12)


def _raises_both(Ms, Js, C, v, level):
    with pytest.raises(np.linalg.LinAlgError):
        reference(Ms, Js, C, v)
    with pytest.raises(np.linalg.LinAlgError, match=f"level {level} is singular"):
        kc.tau_mu(Ms, Js, C, v, H)


def test_singular_levels_raise():
    rng = np.random.default_rng(7)
    Ms, Js, C, v = synthetic(rng, 4, [2, 1, 1])
    J1 = Js[0].copy()
    J1[:, 1] = 0.0  # a zero row
    _raises_both(Ms, [J1, Js[1], Js[2]], C, v, 1)
    J1 = Js[0].copy()
    J1[:, 1] = 2.0 * J1[:, 0]  # dependent rows within a level
    _raises_both(Ms, [J1, Js[1], Js[2]], C, v, 1)
    Ms7, Js7, C7, v7 = synthetic(rng, 7, [3, 2, 1])
    J2 = Js7[1].copy()
    J2[:, 0] = 0.0  # level 2 of 3
    _raises_both(Ms7, [Js7[0], J2, Js7[2]], C7, v7, 2)
    # singular only at q - h u
    J1 = Js[0].copy()
    J1[2, 1] = 0.0
    with pytest.raises(np.linalg.LinAlgError, match=r"level 1 is singular at q - h u"):
        kc.tau_mu(Ms, [J1, Js[1], Js[2]], C, v, H)
    # a level 1e-6 off the span of the levels above (Lambda_2^-1 ~1e-12 of J_2 M^-1 J_2^T,
    # above rounding): neither refuses, and they agree as far as the conditioning allows
    J2 = Js[0][:, :1, :] * 3.0 + 1e-6 * rng.normal(size=(1, 1, 4))
    ref = reference(Ms, [Js[0], J2, Js[2]], C, v)
    assert np.all(np.isfinite(ref))
    assert rel(kc.tau_mu(Ms, [Js[0], J2, Js[2]], C, v, H), ref) < 1e-2
    # 1e-9 off: below rounding of the Schur complement, the kernel refuses
    J2 = Js[0][:, :1, :] * 3.0 + 1e-9 * rng.normal(size=(1, 1, 4))
    with pytest.raises(np.linalg.LinAlgError, match="level 2 is singular"):
        kc.tau_mu(Ms, [Js[0], J2, Js[2]], C, v, H)
    # the last level's Jacobian is never used (its null space basis is), so it may be singular
    J3 = np.zeros_like(Js[2])
    assert rel(kc.tau_mu(Ms, [Js[0], Js[1], J3], C, v, H), reference(Ms, [Js[0], Js[1], J3], C, v)) < 1e-8
    # M not positive definite
    Mb = Ms.copy()
    Mb[0, 3, 3] = -1.0
    with pytest.raises(np.linalg.LinAlgError, match="M is not positive definite"):
        kc.tau_mu(Mb, Js, C, v, H)
