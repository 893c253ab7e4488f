"""tau_mu of Dietrich et al. 2013, eq. (22), from first principles; and Prop. 1.

The reference below shares nothing with nscli.compensation or nscli.kernels.compensation
but the paper's equations. Task Jacobians and their time derivatives come from
Pinocchio (``computeFrameJacobian``, ``getFrameJacobianTimeVariation``), M from ``crba``,
C from ``computeCoriolisMatrix`` with M' = C + C^T (checked here against a finite
difference of M). The time derivative of the 2013 coordinates is *analytic* (product rule
on Lambda_1, X_1 = J_1^{M+}, N_i, Z_i = J_i M^-1 N_i, Lambda_i, Jbar_i), where nscli takes
a central difference in q along q'. mu = Lambda (Jbar M^-1 C - Jbar') Jbar^-1 (eq. (17))
is built as a full n x n matrix in one basis Z_r of the last null space (an SVD here); its
block (r, r) is the only one that needs the basis' own derivative, and eq. (22) drops
it. The rows of Jbar' Jbar^-1 of the last level follow from Jbar_r X_j = 0 (j < r):
(Jbar_r' X_j) = -Jbar_r X_j'.

The runner's recorded tau_mu at states of a simulated trajectory (planar4: TCP, rotation,
joint 1; panda: TCP position, elbow position, posture) must agree with it to 1e-7 of the
largest |tau_mu| at those states (measured: 2.9e-9 compiled and 2.1e-9 numpy on planar4,
4.3e-9 on the panda: the difference quotient of the decomposition, step 1e-6 rad; a
factor 0.5, a sign or a dropped term is O(1)).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yaml

from nscli import metrics
from nscli.kernels import using
from nscli.runner import simulate
from nscli.scenario import load_scenario

from scenario_runs import SCEN

LWA = pin.LOCAL_WORLD_ALIGNED
REL = 1e-7  # bound on |tau_mu_nscli - tau_mu_ref| / max |tau_mu_ref|


def inv(A):
    return np.linalg.inv(A)


def level_jacobians(model, data, q, v, rows):
    """[(J_i, J_i')] of the levels; ``rows``: per level a list of ("frame", frame_id, row
    indices of [v; omega] in LOCAL_WORLD_ALIGNED) or ("joints", velocity indices)."""
    pin.computeJointJacobians(model, data, q)
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    pin.updateFramePlacements(model, data)
    out = []
    for spec in rows:
        if spec[0] == "frame":
            _, fid, idx = spec
            J = pin.getFrameJacobian(model, data, fid, LWA)[idx]
            dJ = pin.getFrameJacobianTimeVariation(model, data, fid, LWA)[idx]
        else:
            J = np.eye(model.nv)[spec[1]]
            dJ = np.zeros_like(J)  # constant selection
        out.append((np.array(J), np.array(dJ)))
    return out


def mass_and_coriolis(model, data, q, v):
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    C = np.array(pin.computeCoriolisMatrix(model, data, q, v))
    return M, C


def tau_mu_reference(M, C, levels, v):
    """eq. (22) with analytic derivatives; ``levels`` = [(J_i, J_i')]."""
    n = len(v)
    r = len(levels)
    Mi = inv(M)
    dM = C + C.T  # Pinocchio's C satisfies M' = C + C^T (checked in a test below)
    dMi = -Mi @ dM @ Mi
    I = np.eye(n)
    Jb, dJb, X, dX, Lam = [], [], [], [], []
    for i in range(r - 1):
        J, dJ = levels[i]
        if i == 0:
            A = J @ Mi @ J.T
            dA = dJ @ Mi @ J.T + J @ dMi @ J.T + J @ Mi @ dJ.T
            L = inv(A)
            dL = -L @ dA @ L
            X.append(Mi @ J.T @ L)  # J_1^{M+}
            dX.append(dMi @ J.T @ L + Mi @ dJ.T @ L + Mi @ J.T @ dL)
            Jb.append(J)
            dJb.append(dJ)
            Lam.append(L)
            continue
        Ja = np.vstack([lv[0] for lv in levels[:i]])
        dJa = np.vstack([lv[1] for lv in levels[:i]])
        G = Ja @ Mi @ Ja.T
        dG = dJa @ Mi @ Ja.T + Ja @ dMi @ Ja.T + Ja @ Mi @ dJa.T
        Gi = inv(G)
        dGi = -Gi @ dG @ Gi
        Na = I - Ja.T @ Gi @ Ja @ Mi  # eq. (10)
        dNa = -(dJa.T @ Gi @ Ja @ Mi + Ja.T @ dGi @ Ja @ Mi + Ja.T @ Gi @ dJa @ Mi + Ja.T @ Gi @ Ja @ dMi)
        Z = J @ Mi @ Na  # eq. (13)
        dZ = dJ @ Mi @ Na + J @ dMi @ Na + J @ Mi @ dNa
        L = Z @ M @ Z.T  # eq. (18)
        dL = dZ @ M @ Z.T + Z @ dM @ Z.T + Z @ M @ dZ.T
        Li = inv(L)
        X.append(Z.T)
        dX.append(dZ.T)
        Jb.append(Li @ Z @ M)  # eq. (5)
        dJb.append(-Li @ dL @ Li @ Z @ M + Li @ (dZ @ M + Z @ dM))
        Lam.append(L)
    # last level: Z_r = V_{r-1}^T, an orthonormal basis of null(J_aug,r-1)
    Ja = np.vstack([lv[0] for lv in levels[:r - 1]])
    _, sv, Vt = np.linalg.svd(Ja)
    Zr = Vt[int(np.sum(sv > 1e-10 * sv[0])):]
    Lr = Zr @ M @ Zr.T
    Jb.append(inv(Lr) @ Zr @ M)
    X.append(Zr.T)
    Lam.append(Lr)
    dims = [x.shape[1] for x in X]
    off = np.concatenate([[0], np.cumsum(dims)])
    Jbar, Xf = np.vstack(Jb), np.hstack(X)
    assert np.allclose(Jbar @ Xf, I, atol=1e-9)  # X = Jbar^-1 (eq. (4), (8))
    Lf = Xf.T @ M @ Xf  # eq. (16): block diagonal
    D = np.full((n, n), np.nan)  # Jbar' Jbar^-1, without its (r, r) block
    for i in range(r):
        a, b = off[i], off[i + 1]
        if i < r - 1:
            D[a:b] = dJb[i] @ Xf
        else:
            for j in range(r - 1):
                D[a:b, off[j]:off[j + 1]] = -Jb[i] @ dX[j]
    mu = Lf @ (Jbar @ Mi @ C @ Xf - np.nan_to_num(D))  # eq. (17); its (r, r) block is unused
    nu = Jbar @ v
    tau = np.zeros(n)
    for i in range(r):
        a, b = off[i], off[i + 1]
        assert np.allclose(Lf[a:b, :a], 0, atol=1e-9) and np.allclose(Lf[a:b, b:], 0, atol=1e-9)
        acc = np.zeros(b - a)
        for j in range(r):
            if j != i:
                c, d = off[j], off[j + 1]
                acc += mu[a:b, c:d] @ nu[c:d]
        tau += Jb[i].T @ acc
    return tau


def states(res, count):
    """``count`` recorded steps spread over the run where the arm moves (|q'| above 20 % of its max)."""
    s = res.series
    speed = np.linalg.norm(s.v, axis=1)
    moving = np.nonzero(speed > 0.2 * speed.max())[0]
    return moving[np.linspace(0, len(moving) - 1, count).astype(int)]


def compare(res, rows, count=6):
    model = res.scenario.robot.model
    data = model.createData()
    s = res.series
    ref, got = [], []
    for k in states(res, count):
        q, v = s.q[k], s.v[k]
        M, C = mass_and_coriolis(model, data, q, v)
        ref.append(tau_mu_reference(M, C, level_jacobians(model, data, q, v, rows), v))
        got.append(s.tau_mu[k])
    ref, got = np.array(ref), np.array(got)
    scale = np.abs(ref).max()
    err = np.abs(got - ref).max() / scale
    return ref, got, scale, err


@pytest.fixture(scope="module")
def planar4():
    sc = load_scenario(SCEN / "planar4_sim1.yaml", {"sim.duration": 0.4})
    return simulate(sc)


@pytest.mark.parametrize("mode", ["compiled", "numpy"])
def test_planar4_tau_mu_matches_first_principles(planar4, mode):
    """Both kernel modes: the compiled kernel and the numpy reference (nscli.compensation)."""
    if mode == "compiled":
        res = planar4
    else:
        with using("numpy"):
            res = simulate(load_scenario(SCEN / "planar4_sim1.yaml", {"sim.duration": 0.4}))
    assert res.info["kernels"] == mode
    fid = res.scenario.robot.model.getFrameId("tcp")
    # TCP x, z (rows 0, 2); rotation about y (row 4: on a planar arm J_l^-1(e) keeps the y axis); joint 1
    ref, got, scale, err = compare(res, [("frame", fid, [0, 2]), ("frame", fid, [4]), ("joints", [0])])
    assert scale > 1.0  # tau_mu is not negligible at these states (tens of Nm in sim 1)
    assert err < REL, (err, ref, got)


def test_reference_is_power_conserving_and_uses_pinocchios_mdot(planar4):
    """Checks of the reference itself: M' = C + C^T (central difference of crba along q'),
    and tau_mu^T q' = 0 (2013: mu_ij = -mu_ji^T), which needs correct derivatives."""
    res = planar4
    model = res.scenario.robot.model
    data = model.createData()
    fid = model.getFrameId("tcp")
    k = states(res, 3)[1]
    q, v = res.series.q[k], res.series.v[k]
    M, C = mass_and_coriolis(model, data, q, v)
    h = 1e-6
    Mp, _ = mass_and_coriolis(model, data, q + h * v, v)
    Mm, _ = mass_and_coriolis(model, data, q - h * v, v)
    assert np.allclose((Mp - Mm) / (2 * h), C + C.T, rtol=0, atol=1e-7 * np.abs(C).max())
    tau = tau_mu_reference(M, C, level_jacobians(model, data, q, v, [
        ("frame", fid, [0, 2]), ("frame", fid, [4]), ("joints", [0])]), v)
    assert abs(tau @ v) < 1e-10 * np.abs(tau).max() * np.abs(v).max()


PANDA = {
    "schema": 1, "name": "panda_tau_mu",
    "robot": {"name": "panda", "q0": [0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.5]},
    "sim": {"dt": 0.001, "duration": 0.3},
    "tasks": [
        {"name": "tcp", "kind": "cartesian_position", "frame": "tcp", "stiffness": 600, "damping": 30,
         "target": [0.45, 0.15, 0.35]},
        {"name": "elbow", "kind": "cartesian_position", "frame": "panda_link4", "axes": ["x", "y"],
         "stiffness": 300, "damping": 10, "target": [0.05, 0.2]},
        {"name": "posture", "kind": "joint", "stiffness": 20, "damping": 3,
         "target": [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]},
    ],
    "projector": {"method": "continuous", "weighting": "dynamic"},
    "controller": {"coriolis_compensation": True},
}


def test_panda_tau_mu_matches_first_principles(tmp_path):
    f = tmp_path / "panda_tau_mu.yaml"
    f.write_text(yaml.safe_dump(PANDA))
    res = simulate(load_scenario(f))
    assert not res.diverged, res.diverged_reason
    model = res.scenario.robot.model
    tcp = res.scenario.tasks[0].frame_id  # the robot's `tcp` alias
    elbow = model.getFrameId("panda_link4")
    assert res.scenario.tasks[1].frame_id == elbow
    ref, got, scale, err = compare(res, [("frame", tcp, [0, 1, 2]), ("frame", elbow, [0, 1]),
                                         ("joints", list(range(model.nv)))])
    assert scale > 0.1
    assert err < REL, (err, ref, got)


# ------------------------------------------------------------------ Prop. 1 (2013, eq. (26)-(27))


DT = 1e-4  # [s]: the balance holds in continuous time; the residual shrinks with dt (2.2e-3 at 2e-4 s)


def level1_energy_balance(coriolis: bool, at_goal: bool):
    """planar4_sim1 for 0.5 s at dt = DT; returns (S_1(t), dissipated(t), result, metrics), the integral of
    v_1^T D_1 v_1 (v_1 = J_1 q', D_1 the TCP damping) from Pinocchio's TCP Jacobian.

    ``at_goal``: the TCP target is where the TCP starts, so S_1(0) = 0 while the lower
    levels (rotation, joint 1) start far from theirs: a case built for Prop. 1."""
    over = {"sim.duration": 0.5, "sim.dt": DT, "controller.coriolis_compensation": coriolis}
    sc = load_scenario(SCEN / "planar4_sim1.yaml", over)
    model = sc.robot.model
    data = model.createData()
    fid = model.getFrameId("tcp")
    if at_goal:
        pin.framesForwardKinematics(model, data, np.array(sc.q0))
        p = data.oMf[fid].translation
        sc = load_scenario(SCEN / "planar4_sim1.yaml", {**over, "tasks.tcp.target": [float(p[0]), float(p[2])]})
    res = simulate(sc)
    assert not res.diverged
    s = res.series
    S1 = s.kinetic[:, 0] + s.potential[:, 0]
    D1 = np.diag(sc.tasks[0].D)
    p1 = np.empty(len(s.t))
    for k in range(len(s.t)):
        J1 = pin.computeFrameJacobian(model, data, s.q[k], fid, LWA)[[0, 2]]
        v1 = J1 @ s.v[k]
        p1[k] = v1 @ D1 @ v1
    dt = sc.sim.dt
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (p1[1:] + p1[:-1]) * dt)])  # trapezoid
    return S1, dissipated, res, metrics.compute(res)


def test_prop1_level1_energy_is_only_dissipated():
    """eq. (27) with F_ext = 0: S_1' = -v_1^T D_1 v_1. With tau_mu the balance
    S_1(t) - S_1(0) + int v_1^T D_1 v_1 holds to the integration error (measured 1.1e-3 of
    S_1(0) at dt = 1e-4 s, first order in dt); without, the lower levels' Coriolis
    couplings feed level 1 (1.4e-2, not shrinking with dt)."""
    S1, diss, *_ = level1_energy_balance(True, False)
    resid = np.abs(S1 - S1[0] + diss).max() / S1[0]
    assert np.all(np.diff(S1) <= 1e-12)  # Prop. 1: S_1 never increases
    S1n, dissn, *_ = level1_energy_balance(False, False)
    resid_n = np.abs(S1n - S1n[0] + dissn).max() / S1n[0]
    assert resid < 3e-3, resid
    assert resid_n > 5 * resid, (resid, resid_n)


def test_prop1_level1_at_rest_stays_at_rest():
    """TCP at its goal and at rest (S_1(0) = 0), the lower levels far from theirs: with
    tau_mu no energy can reach level 1 (S_1 >= 0, S_1' <= 0), so the TCP does not move;
    without tau_mu the couplings mu_1j v_j push it away (measured at dt = 1e-4 s: S_1 max
    1e-4 J vs 0.85 J, TCP error max 1.0e-4 m vs 3.5e-2 m)."""
    S1, _, res, m = level1_energy_balance(True, True)
    S1n, _, resn, mn = level1_energy_balance(False, True)
    assert S1[0] < 1e-20 and S1n[0] < 1e-20
    assert m["levels"]["rotation"]["error_max"] > 0.1  # the lower levels do move
    assert S1n.max() > 1000 * S1.max(), (S1.max(), S1n.max())
    assert mn["levels"]["tcp"]["error_max"] > 30 * m["levels"]["tcp"]["error_max"]
