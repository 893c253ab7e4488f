"""Kinematics and dynamics of nscli.state against finite differences and Pinocchio, and the
2013 null space coordinates of nscli.compensation (Dietrich et al. 2013, eq. (4)-(18))."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from nscli import compensation
from nscli.activation import Activation
from nscli.hierarchy import Hierarchy
from nscli.projectors import Discontinuous
from nscli.robot import RobotModel, load_robot_spec
from nscli.scenario import load_scenario
from nscli.state import State
from nscli.tasks.cartesian import CartesianTask
from nscli.tasks.manipulability import Manipulability
from nscli.trajectory import Reference

ROOT = Path(__file__).resolve().parent.parent
GRAVITY = np.array([0.0, 0.0, -9.81])
ROBOTS = ["planar3", "planar4"]
SEEDS = [0, 1, 2, 3, 4]

_ROBOTS: dict[str, RobotModel] = {}


def robot(name: str) -> RobotModel:
    if name not in _ROBOTS:
        _ROBOTS[name] = RobotModel(load_robot_spec(ROOT / "robots" / f"{name}.yaml"))
    return _ROBOTS[name]


def rand_q(rng, n):
    return rng.uniform(-np.pi, np.pi, n)


def at(st: State, q: np.ndarray) -> State:
    st.update(0.0, np.array(q, dtype=float), np.zeros(st.n))
    return st


def pose(st: State, q: np.ndarray, fid: int) -> tuple[np.ndarray, np.ndarray]:
    at(st, q)
    return st.frame_position(fid).copy(), st.frame_rotation(fid).copy()


# --- frame Jacobian --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("seed", SEEDS)
def test_frame_jacobian_vs_finite_differences(name, seed):
    rm = robot(name)
    st = State(rm, GRAVITY)
    fid = rm.frame_id("tcp")
    rng = np.random.default_rng(seed)
    q = rand_q(rng, rm.nv)
    J = at(st, q).frame_jacobian(fid).copy()
    assert J.shape == (6, rm.nv)
    h = 1e-6
    Jfd = np.zeros((6, rm.nv))
    for k in range(rm.nv):
        e = np.zeros(rm.nv)
        e[k] = h
        pp, Rp = pose(st, q + e, fid)
        pm, Rm = pose(st, q - e, fid)
        Jfd[:3, k] = (pp - pm) / (2 * h)
        # world angular velocity: R(q+h) = exp(w 2h) R(q-h)
        Jfd[3:, k] = pin.log3(Rp @ Rm.T) / (2 * h)
    np.testing.assert_allclose(J, Jfd, atol=1e-8)
    # planar in x-z: no y motion, rotation about y only
    np.testing.assert_allclose(J[[1, 3, 5]], 0.0, atol=1e-12)
    assert np.linalg.norm(J[[0, 2]]) > 0.1


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("seed", SEEDS)
def test_frame_jacobian_derivative_vs_finite_differences(name, seed):
    rm = robot(name)
    st = State(rm, GRAVITY)
    fid = rm.frame_id("tcp")
    rng = np.random.default_rng(50 + seed)
    q = rand_q(rng, rm.nv)
    H = at(st, q).frame_jacobian_derivative(fid).copy()
    assert H.shape == (6, rm.nv, rm.nv)
    h = 1e-5
    Hfd = np.zeros_like(H)
    for k in range(rm.nv):
        e = np.zeros(rm.nv)
        e[k] = h
        Jp = at(st, q + e).frame_jacobian(fid).copy()
        Jm = at(st, q - e).frame_jacobian(fid).copy()
        Hfd[:, :, k] = (Jp - Jm) / (2 * h)
    np.testing.assert_allclose(H, Hfd, atol=1e-6)
    # and against Pinocchio's own time derivative: dJ/dt = sum_k dJ/dq_k v_k
    v = rng.normal(size=rm.nv)
    m, d = st.model, st.data
    pin.computeJointJacobiansTimeVariation(m, d, q, v)
    pin.updateFramePlacements(m, d)
    dJ = pin.getFrameJacobianTimeVariation(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose(H @ v, dJ, atol=1e-9)


# --- manipulability gradient -----------------------------------------------------------------
def _manip_task(rm: RobotModel) -> Manipulability:
    ref = Reference.constant(np.zeros(2))
    cart = CartesianTask("tcp", "cartesian_position", rm.frame_id("tcp"), [0, 2],
                         np.ones(2), np.ones(2), ref)
    return Manipulability("manip", cart, Activation(0.05, 0.02), 10.0, 1.0)


def _w_independent(rm: RobotModel, q: np.ndarray) -> float:
    m = rm.model
    d = m.createData()
    J = pin.computeFrameJacobian(m, d, q, rm.frame_id("tcp"), pin.LOCAL_WORLD_ALIGNED)[[0, 2]]
    return float(np.sqrt(np.linalg.det(J @ J.T)))


@pytest.mark.parametrize("seed", range(8))
def test_manipulability_gradient_vs_finite_differences(seed):
    rm = robot("planar3")
    st = State(rm, GRAVITY)
    task = _manip_task(rm)
    rng = np.random.default_rng(90 + seed)
    q = rand_q(rng, rm.nv)
    w, grad = task.measure(at(st, q))
    assert w == pytest.approx(_w_independent(rm, q), rel=1e-12)
    assert w > 1e-3  # away from the singularity for these seeds
    h = 1e-6
    gfd = np.array([
        (_w_independent(rm, q + h * e) - _w_independent(rm, q - h * e)) / (2 * h)
        for e in np.eye(rm.nv)
    ])
    np.testing.assert_allclose(grad, gfd, atol=1e-7, rtol=1e-6)
    # w does not depend on the base rotation q1 (J J^T is rotated, not changed)
    assert abs(grad[0]) < 1e-10
    ev = task.evaluate(st)
    np.testing.assert_allclose(ev.J[0], grad)
    assert ev.z == w


# --- inertia --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("seed", SEEDS)
def test_inertia_spd_and_equal_to_crba(name, seed):
    rm = robot(name)
    st = State(rm, GRAVITY)
    rng = np.random.default_rng(150 + seed)
    q = rand_q(rng, rm.nv)
    at(st, q)
    M = st.M
    np.testing.assert_allclose(M, M.T, atol=0.0)
    assert np.linalg.eigvalsh(M).min() > 0.0
    m = rm.model
    d = m.createData()
    Mc = pin.crba(m, d, q)
    Mc = np.triu(Mc) + np.triu(Mc, 1).T
    np.testing.assert_allclose(M, Mc, atol=1e-12)
    # independent of crba: columns from inverse dynamics, M e_k = rnea(q, 0, e_k) - g(q)
    g = pin.rnea(st.model, st.model.createData(), q, np.zeros(rm.nv), np.zeros(rm.nv))
    Mr = np.column_stack([pin.rnea(st.model, st.model.createData(), q, np.zeros(rm.nv), e) - g
                          for e in np.eye(rm.nv)])
    np.testing.assert_allclose(M, Mr, atol=1e-10)
    np.testing.assert_allclose(st.g, g, atol=1e-10)
    np.testing.assert_allclose(st.L @ st.L.T, M, atol=1e-12)
    np.testing.assert_allclose(st.Linv @ st.L, np.eye(rm.nv), atol=1e-10)
    x = rng.normal(size=rm.nv)
    np.testing.assert_allclose(st.minv_times(x), np.linalg.solve(M, x), rtol=1e-9, atol=1e-9)


# --- 2013 decomposition ----------------------------------------------------------------------
_SC = None


def scenario():
    global _SC
    if _SC is None:
        _SC = load_scenario(ROOT / "scenarios" / "planar4_sim1.yaml")
    return _SC


@pytest.mark.parametrize("seed", range(6))
def test_decomposition_energies_and_block_diagonal_inertia(seed):
    sc = scenario()
    st = State(sc.robot, np.array(sc.sim.gravity))
    rng = np.random.default_rng(200 + seed)
    q = np.array(sc.q0) + rng.normal(scale=0.5, size=sc.robot.nv)
    v = rng.normal(size=sc.robot.nv)
    st.update(0.0, q, v)
    Js = [t.evaluate(st).J for t in sc.tasks]
    assert [J.shape[0] for J in Js] == [2, 1, 1]
    M = st.M
    dec = compensation.decompose(M, Js)
    dims = [X.shape[1] for X in dec.X]
    assert dims == [J.shape[0] for J in dec.Jbar] == [2, 1, 1]
    X = np.hstack(dec.X)
    Jb = np.vstack(dec.Jbar)
    n = sc.robot.nv
    # Jbar Jbar^-1 = I (eq. (4), (8))
    np.testing.assert_allclose(Jb @ X, np.eye(n), atol=1e-9)
    np.testing.assert_allclose(X @ Jb, np.eye(n), atol=1e-9)
    # Jbar_1 = J_1 and Z_i orthogonal to the augmented Jacobian above it (eq. (7))
    np.testing.assert_allclose(dec.Jbar[0], Js[0], atol=1e-12)
    for i in range(1, len(Js)):
        Ja = np.vstack(Js[:i])
        np.testing.assert_allclose(Ja @ dec.X[i], 0.0, atol=1e-9)
    # Lambda = Jbar^-T M Jbar^-1 block diagonal with the blocks of eq. (18)
    Lam = X.T @ M @ X
    off = np.cumsum([0] + dims)
    for i in range(len(dims)):
        for j in range(len(dims)):
            blk = Lam[off[i]:off[i + 1], off[j]:off[j + 1]]
            if i == j:
                np.testing.assert_allclose(blk, dec.Lam[i], rtol=1e-9, atol=1e-10)
            else:
                np.testing.assert_allclose(blk, 0.0, atol=1e-9 * np.abs(Lam).max())
    np.testing.assert_allclose(dec.Lam[0], np.linalg.inv(Js[0] @ np.linalg.solve(M, Js[0].T)), rtol=1e-9)
    # the level kinetic energies sum to the total (eq. (26))
    T = compensation.kinetic_energies(dec, v)
    assert np.all(T >= 0.0)
    assert T.sum() == pytest.approx(0.5 * v @ M @ v, rel=1e-10)
    # each term is 1/2 v_i^T Lambda_i v_i with v_i = Jbar_i q' (eq. (3))
    for i in range(len(dims)):
        vi = dec.Jbar[i] @ v
        assert T[i] == pytest.approx(0.5 * vi @ dec.Lam[i] @ vi, rel=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_decomposition_reproduces_classical_projection(seed):
    """Jbar_i^T Z_i J_i^T = N_i J_i^T (2013, eq. (12)) for 2 <= i < r, with N_i the
    dynamically consistent projector of the hierarchy (and of eq. (10))."""
    sc = scenario()
    st = State(sc.robot, np.array(sc.sim.gravity))
    rng = np.random.default_rng(300 + seed)
    q = np.array(sc.q0) + rng.normal(scale=0.5, size=sc.robot.nv)
    st.update(0.0, q, np.zeros(sc.robot.nv))
    h = Hierarchy(sc.tasks, Discontinuous(1e-4), dynamic=True)
    evals = h.evaluate(st)
    Js = [e.J for e in evals]
    dec = compensation.decompose(st.M, Js)
    Ns = h.projectors(st, evals)
    for i in range(1, len(Js) - 1):
        Z = dec.X[i].T
        np.testing.assert_allclose(dec.Jbar[i].T @ Z @ Js[i].T, Ns[i] @ Js[i].T, atol=1e-8)
