"""Algebraic properties of the hierarchy's projectors (nscli.hierarchy) on real robot states.

References: Dietrich et al. 2012 eq. (1), (3), (7), (21)-(23); Dietrich et al. 2013
eq. (10)-(12). Every expected value is computed here from the classical formulas with
plain numpy (np.linalg.solve / inv on M), never through nscli's tilde coordinates.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from nscli.activation import Activation
from nscli.hierarchy import Hierarchy
from nscli.projectors import Continuous, DampedLeastSquares, Discontinuous
from nscli.robot import RobotModel, load_robot_spec
from nscli.scenario import load_dict
from nscli.state import State
from nscli.tasks.base import Task, TaskEval

ROOT = Path(__file__).resolve().parent.parent
GRAVITY = np.array([0.0, 0.0, -9.81])

SIGMA_ACT = Activation(0.0, 0.01)
METHODS = {
    "continuous": lambda: Continuous(SIGMA_ACT),
    "discontinuous": lambda: Discontinuous(1e-4),
    "dls": lambda: DampedLeastSquares(0.05),
}
STRICT = ["continuous", "discontinuous"]
WEIGHTINGS = [True, False]  # dynamic, identity

CONSTRAINT_ACT = Activation(0.0, 1.0)  # increasing, N'_max = 1.5
Z_OFF, Z_ON = -5.0, 5.0  # far outside / inside the band


# --- fixtures and helpers --------------------------------------------------------------
_ROBOTS: dict[str, RobotModel] = {}


def robot(name: str) -> RobotModel:
    if name not in _ROBOTS:
        _ROBOTS[name] = RobotModel(load_robot_spec(ROOT / "robots" / f"{name}.yaml"))
    return _ROBOTS[name]


def make_state(name: str, seed: int) -> State:
    rm = robot(name)
    rng = np.random.default_rng(seed)
    st = State(rm, GRAVITY)
    st.update(0.0, rng.uniform(-np.pi, np.pi, rm.nv), rng.normal(size=rm.nv))
    return st


class FakeTask(Task):
    """A level with a fixed Jacobian and force; a constraint if ``activation`` is given."""

    kind = "fake"

    def __init__(self, name, J, F, activation: Activation | None = None, z: float = float("nan")):
        super().__init__(name, J.shape[0])
        self.J = np.array(J, dtype=float)
        self.F = np.array(F, dtype=float)
        self.activation = activation
        self.z = z

    def evaluate(self, state: State) -> TaskEval:
        return TaskEval(self.J, self.F, np.zeros(self.dim), 0.0, self.z)


def regular(rng, m, n, name="reg"):
    return FakeTask(name, rng.normal(size=(m, n)), rng.normal(size=m))


def constraint(rng, n, z, act=CONSTRAINT_ACT, name="con"):
    return FakeTask(name, rng.normal(size=(1, n)), rng.normal(size=1), act, z)


def weight(state: State, dynamic: bool) -> np.ndarray:
    return state.M if dynamic else np.eye(state.n)


def classical_projector(Ja: np.ndarray | None, W: np.ndarray) -> np.ndarray:
    """N = I - J^T (J^{W+})^T, J^{W+} = W^-1 J^T (J W^-1 J^T)^-1 (2012 eq. (1), (3))."""
    n = W.shape[0]
    if Ja is None or Ja.shape[0] == 0:
        return np.eye(n)
    WiJt = np.linalg.solve(W, Ja.T)
    Jpinv = WiJt @ np.linalg.inv(Ja @ WiJt)
    return np.eye(n) - Ja.T @ Jpinv.T


def is_active(task: Task) -> bool:
    """All levels in the binary stacks are either fully active or fully inactive."""
    return task.activation is None or task.activation.value(task.z) == 1.0


def binary_stacks(n: int, rng) -> list[list[Task]]:
    """Stacks of regular levels and constraints far off / far on the band."""
    if n == 4:
        return [
            [regular(rng, 2, n), regular(rng, 1, n), regular(rng, 2, n)],
            [constraint(rng, n, Z_OFF), regular(rng, 2, n), constraint(rng, n, Z_ON), regular(rng, 2, n)],
            [constraint(rng, n, Z_ON), regular(rng, 1, n), constraint(rng, n, Z_OFF), regular(rng, 1, n), regular(rng, 4, n)],
            [regular(rng, 1, n), regular(rng, 1, n), regular(rng, 1, n), regular(rng, 1, n), regular(rng, 2, n)],
        ]
    return [
        [regular(rng, 1, n), constraint(rng, n, Z_ON), regular(rng, 2, n)],
        [constraint(rng, n, Z_OFF), regular(rng, 2, n), regular(rng, 3, n)],
        [constraint(rng, n, Z_ON), constraint(rng, n, Z_ON), regular(rng, 1, n)],
    ]


CASES = [("planar4", s) for s in (1, 2, 3)] + [("planar3", s) for s in (4, 5, 6)]


def aug(tasks: list[Task], evals: list[TaskEval], upto: int) -> np.ndarray | None:
    rows = [evals[k].J for k in range(upto) if is_active(tasks[k])]
    return np.vstack(rows) if rows else None


# --- binary activations: the classical augmented projector --------------------------------
@pytest.mark.parametrize("method", STRICT)
@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", CASES)
def test_binary_activations_give_classical_projectors(method, dynamic, robot_name, seed):
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(100 + seed)
    W = weight(st, dynamic)
    Minv = np.linalg.inv(st.M)
    n = st.n
    for tasks in binary_stacks(n, rng):
        h = Hierarchy(tasks, METHODS[method](), dynamic=dynamic)
        evals = h.evaluate(st)
        out = h.compute(st, evals)
        # precondition: all levels but the last have binary activations (well conditioned)
        for i, t in enumerate(tasks[:-1]):
            assert out.act_min[i] == (1.0 if is_active(t) else 0.0), (i, out.act_min)
        Ns = h.projectors(st, evals)
        assert len(Ns) == len(tasks)
        for i, N in enumerate(Ns):
            scale = max(1.0, np.linalg.norm(N))
            # idempotent
            np.testing.assert_allclose(N @ N, N, atol=1e-9 * scale)
            # classical augmented projector of the active levels above i (2013, eq. (10))
            Ja = aug(tasks, evals, i)
            np.testing.assert_allclose(N, classical_projector(Ja, W), atol=1e-9 * scale)
            # rank = n - number of locked directions
            assert np.linalg.matrix_rank(N, tol=1e-8) == n - (0 if Ja is None else Ja.shape[0])
            for k in range(i):
                if not is_active(tasks[k]):
                    continue
                Jk = evals[k].J
                np.testing.assert_allclose(Jk @ N.T, 0.0, atol=1e-9 * scale * np.linalg.norm(Jk))
                if dynamic:
                    np.testing.assert_allclose(Jk @ Minv @ N, 0.0, atol=1e-9 * scale * np.linalg.norm(Jk @ Minv))
            if dynamic:
                MiN = np.linalg.solve(st.M, N)
                np.testing.assert_allclose(MiN, MiN.T, atol=1e-9 * np.linalg.norm(MiN))
            else:
                np.testing.assert_allclose(N, N.T, atol=1e-12 * scale)
        # inactive constraints do not lock anything: the projector below equals the one above
        for i, t in enumerate(tasks[:-1]):
            if not is_active(t):
                np.testing.assert_allclose(Ns[i + 1], Ns[i], atol=1e-10)
                assert out.gate[i] == 0.0


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", CASES[::2])
def test_tau_is_projected_task_torque(method, dynamic, robot_name, seed):
    """tau_i = N_i J_i^T F_i (2013, eq. (12), (21)); also with partial activations."""
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(200 + seed)
    n = st.n
    stacks = binary_stacks(n, rng) + [
        [constraint(rng, n, 0.37), regular(rng, 2, n), constraint(rng, n, 0.81), regular(rng, n, n)],
        [regular(rng, 1, n), constraint(rng, n, 0.5), regular(rng, 1, n)],
    ]
    for tasks in stacks:
        h = Hierarchy(tasks, METHODS[method](), dynamic=dynamic)
        evals = h.evaluate(st)
        out = h.compute(st, evals)
        Ns = h.projectors(st, evals)
        for i, (N, ev) in enumerate(zip(Ns, evals)):
            raw = ev.J.T @ ev.F
            np.testing.assert_allclose(out.tau_raw[i], raw, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(out.tau[i], N @ raw, atol=1e-9 * max(1.0, np.linalg.norm(N) * np.linalg.norm(raw)))
        np.testing.assert_allclose(out.tau[0], evals[0].J.T @ evals[0].F, atol=1e-9)  # N_1 = I


# --- damped least squares ------------------------------------------------------------------
@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", CASES)
@pytest.mark.parametrize("m", [1, 2])
def test_dls_single_level_matches_eq7(dynamic, robot_name, seed, m):
    """N = I - J^T (J^*)^T, J^* = W^-1 J^T (J W^-1 J^T + lambda I)^-1 (2012 eq. (7)),
    and the hierarchy is not strict: J N^T != 0 (a leak of order lambda / sigma^2)."""
    lam = 0.05
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(300 + seed)
    n = st.n
    W = weight(st, dynamic)
    # scale J so that the weighted singular values are O(1): the leak is then obvious
    J = rng.normal(size=(m, n))
    G = J @ np.linalg.solve(W, J.T)
    J = J / np.sqrt(np.linalg.eigvalsh(G).max())
    tasks = [FakeTask("t1", J, rng.normal(size=m)), regular(rng, 2, n, "t2")]
    h = Hierarchy(tasks, DampedLeastSquares(lam), dynamic=dynamic)
    evals = h.evaluate(st)
    N2 = h.projectors(st, evals)[1]
    WiJt = np.linalg.solve(W, J.T)
    Jstar = WiJt @ np.linalg.inv(J @ WiJt + lam * np.eye(m))
    expected = np.eye(n) - J.T @ Jstar.T
    np.testing.assert_allclose(N2, expected, atol=1e-10)
    # the leak in the coordinates where W^-1 is the identity (W = Lw Lw^T, J~ = J Lw^-T,
    # P~ = Lw^-1 N Lw): J~ P~ = J W^-1 N Lw = U S (I - A) V^T has the singular values
    # sigma (1 - a) = sigma lambda / (sigma^2 + lambda)
    sig = np.sqrt(np.linalg.eigvalsh(J @ WiJt))
    leak_expected = np.sort(sig * lam / (sig**2 + lam))
    Lw = np.linalg.cholesky(W)
    leak = np.sort(np.linalg.svd(J @ np.linalg.inv(Lw).T @ np.linalg.inv(Lw) @ N2 @ Lw, compute_uv=False))
    np.testing.assert_allclose(leak, leak_expected, rtol=1e-8)
    assert np.linalg.norm(J @ N2.T) > 1e-3 * np.linalg.norm(J)  # J N^T != 0
    assert np.linalg.norm(N2 @ N2 - N2) > 1e-3  # not idempotent
    # strict methods on the same stack: no leak
    for strict in (Continuous(SIGMA_ACT), Discontinuous(1e-4)):
        Ns = Hierarchy(tasks, strict, dynamic=dynamic).projectors(st, evals)
        assert np.linalg.norm(J @ Ns[1].T) < 1e-10 * np.linalg.norm(J)


@pytest.mark.parametrize("dynamic", WEIGHTINGS)
def test_dls_leak_shows_in_leak_acc(dynamic):
    st = make_state("planar4", 11)
    rng = np.random.default_rng(11)
    tasks = [regular(rng, 2, 4, "t1"), regular(rng, 2, 4, "t2")]
    evals = Hierarchy(tasks, Discontinuous(), dynamic).evaluate(st)
    # the metric in which the hierarchy is strict: accelerations for W = M, forces for W = I
    key = "leak_acc" if dynamic else "leak_force"
    strict = getattr(Hierarchy(tasks, Discontinuous(), dynamic).compute(st, evals), key)[0]
    damped = getattr(Hierarchy(tasks, DampedLeastSquares(0.05), dynamic).compute(st, evals), key)[0]
    assert strict < 1e-9 * damped
    assert damped > 1e-6


# --- continuous method: partial activation -------------------------------------------------
def _metric(st: State, dynamic: bool):
    return (st.L, np.linalg.inv(st.L)) if dynamic else (np.eye(st.n), np.eye(st.n))


@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", CASES)
def test_partial_activation_spectrum(dynamic, robot_name, seed):
    """L^-1 N L (or N) is symmetric with eigenvalues in [0, 1]; directly below a 1-D
    constraint with activation a it is I - a v v^T, eigenvalues {1 - a, 1, ..., 1}."""
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(400 + seed)
    n = st.n
    L, Li = _metric(st, dynamic)
    for z in (0.05, 0.3, 0.5, 0.77, 0.95):
        a = CONSTRAINT_ACT.value(z)
        tasks = [constraint(rng, n, z), regular(rng, 1, n), constraint(rng, n, 1.0 - z), regular(rng, 2, n)]
        h = Hierarchy(tasks, Continuous(SIGMA_ACT), dynamic=dynamic)
        evals = h.evaluate(st)
        Ns = h.projectors(st, evals)
        for i, N in enumerate(Ns):
            P = Li @ N @ L
            np.testing.assert_allclose(P, P.T, atol=1e-10)
            ev = np.linalg.eigvalsh(0.5 * (P + P.T))
            assert ev.min() >= -1e-10 and ev.max() <= 1 + 1e-10, (i, ev)
        ev2 = np.linalg.eigvalsh(Li @ Ns[1] @ L)
        np.testing.assert_allclose(ev2, np.sort([1.0 - a] + [1.0] * (n - 1)), atol=1e-10)
        # its direction is the constraint's (metric-weighted) Jacobian, 2012 eq. (22)
        Jt = evals[0].J @ Li.T
        v = Jt[0] / np.linalg.norm(Jt)
        np.testing.assert_allclose(Li @ Ns[1] @ L, np.eye(n) - a * np.outer(v, v), atol=1e-10)


def _p_below_full_level(P: np.ndarray, Jt: np.ndarray) -> np.ndarray:
    """P - P J~^T (J~ P J~^T)^-1 J~ P: what a fully active level leaves of P (derived from
    B (I - V V^T) B^T with V a basis of the rows of J~ B, P = B B^T)."""
    PJt = P @ Jt.T
    return P - PJt @ np.linalg.solve(Jt @ PJt, PJt.T)


@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", CASES[:4])
def test_full_levels_below_partial_constraint(dynamic, robot_name, seed):
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(450 + seed)
    n = st.n
    L, Li = _metric(st, dynamic)
    tasks = [constraint(rng, n, 0.42), regular(rng, 1, n), regular(rng, n - 2, n), regular(rng, 1, n)]
    h = Hierarchy(tasks, Continuous(SIGMA_ACT), dynamic=dynamic)
    evals = h.evaluate(st)
    Ps = [Li @ N @ L for N in h.projectors(st, evals)]
    a = CONSTRAINT_ACT.value(0.42)
    Jt0 = evals[0].J @ Li.T
    v = Jt0[0] / np.linalg.norm(Jt0)
    P = np.eye(n) - a * np.outer(v, v)
    np.testing.assert_allclose(Ps[1], P, atol=1e-10)
    for i in (1, 2):
        P = _p_below_full_level(P, evals[i].J @ Li.T)
        np.testing.assert_allclose(Ps[i + 1], P, atol=1e-9)


def _sweep(st, tasks_of_z, zs, dynamic, method):
    L, Li = _metric(st, dynamic)
    out = []
    for z in zs:
        tasks = tasks_of_z(float(z))
        h = Hierarchy(tasks, method, dynamic=dynamic)
        out.append([Li @ N @ L for N in h.projectors(st, h.evaluate(st))])
    return out


@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("n_max", [1.5, 5.0])
@pytest.mark.parametrize("robot_name,seed", [("planar4", 21), ("planar3", 22)])
def test_continuity_in_z(dynamic, n_max, robot_name, seed):
    """||N(z + dz) - N(z)|| <= N'_max |dz| (spectral norm, tilde coordinates: the change is
    -(a(z+dz) - a(z)) v v^T with |v| = 1); in joint coordinates the constant becomes
    |L v| |L^-T v|. The bound is attained at the middle of the band. The discontinuous
    method, in contrast, jumps by 1 at ``start``."""
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(seed)
    n = st.n
    act = Activation(0.0, 1.5 / n_max)
    Jc, Fc = rng.normal(size=(1, n)), rng.normal(size=1)
    J2, F2 = rng.normal(size=(1, n)), rng.normal(size=1)
    J3, F3 = rng.normal(size=(2, n)), rng.normal(size=2)

    def tasks_of_z(z):
        return [FakeTask("c", Jc, Fc, act, z), FakeTask("t2", J2, F2), FakeTask("t3", J3, F3)]

    dz = act.width / 200
    zs = act.start - 0.2 * act.width + dz * np.arange(281)
    Ps = _sweep(st, tasks_of_z, zs, dynamic, Continuous(SIGMA_ACT))
    zs_f = act.start - 0.2 * act.width + dz / 3 * np.arange(841)  # a 3x finer sweep
    Pf = _sweep(st, tasks_of_z, zs_f, dynamic, Continuous(SIGMA_ACT))

    def steps(P, lvl):
        return np.array([np.linalg.norm(P[k + 1][lvl] - P[k][lvl], 2) for k in range(len(P) - 1)])

    # the level right below the constraint, tilde coordinates: exact bound N'_max |dz|
    for d, h_ in ((steps(Ps, 1), dz), (steps(Pf, 1), dz / 3)):
        assert np.max(d) <= n_max * h_ * (1 + 1e-9) + 1e-12
        assert np.max(d) == pytest.approx(n_max * h_, rel=1e-4)  # attained up to O(dz^2)
    # joint coordinates: N = I - a (L v)(L^-T v)^T, constant |L v| |L^-T v|
    L, Li = _metric(st, dynamic)
    Jt = Jc @ Li.T
    v = Jt[0] / np.linalg.norm(Jt)
    C = np.linalg.norm(L @ v) * np.linalg.norm(Li.T @ v)
    Nj = [L @ P[1] @ Li for P in Ps]
    dN = np.array([np.linalg.norm(Nj[k + 1] - Nj[k], 2) for k in range(len(zs) - 1)])
    assert np.max(dN) <= n_max * C * dz * (1 + 1e-8) + 1e-12
    assert np.max(dN) == pytest.approx(n_max * C * dz, rel=1e-4)
    if not dynamic:
        assert C == pytest.approx(1.0)
    # the levels below a fully active level: Lipschitz too (no jump anywhere): the
    # difference quotient does not grow when the step is refined
    for lvl in (2,):
        lip = np.max(steps(Ps, lvl)) / dz
        lip_f = np.max(steps(Pf, lvl)) / (dz / 3)
        assert lip > 0.0
        assert lip_f <= lip * 1.02 + 1e-9, (lip, lip_f)
    # discontinuous: a jump of the full direction across `start`
    Pd = _sweep(st, tasks_of_z, [act.start - 1e-9, act.start + 1e-9], dynamic, Discontinuous(1e-4))
    assert np.linalg.norm(Pd[1][1] - Pd[0][1], 2) == pytest.approx(1.0, rel=1e-9)


@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", CASES[::2])
def test_continuous_past_full_equals_discontinuous_engaged(dynamic, robot_name, seed):
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(500 + seed)
    n = st.n
    Jc, Fc = rng.normal(size=(1, n)), rng.normal(size=1)
    rest = [regular(rng, 1, n, "t2"), regular(rng, 2, n, "t3")]
    for z_cont, z_disc in ((1.0 + 1e-9, 0.3), (1.7, 1e-6), (3.0, 0.999)):
        hc = Hierarchy([FakeTask("c", Jc, Fc, CONSTRAINT_ACT, z_cont)] + rest, Continuous(SIGMA_ACT), dynamic)
        hd = Hierarchy([FakeTask("c", Jc, Fc, CONSTRAINT_ACT, z_disc)] + rest, Discontinuous(1e-4), dynamic)
        ec, ed = hc.evaluate(st), hd.evaluate(st)
        for Nc, Nd in zip(hc.projectors(st, ec), hd.projectors(st, ed)):
            np.testing.assert_allclose(Nc, Nd, atol=1e-10)
        np.testing.assert_allclose(hc.compute(st, ec).tau, hd.compute(st, ed).tau, atol=1e-9)
    # and before start both leave the constraint out
    hc = Hierarchy([FakeTask("c", Jc, Fc, CONSTRAINT_ACT, -1e-9)] + rest, Continuous(SIGMA_ACT), dynamic)
    hd = Hierarchy([FakeTask("c", Jc, Fc, CONSTRAINT_ACT, -0.5)] + rest, Discontinuous(1e-4), dynamic)
    for Nc, Nd in zip(hc.projectors(st, hc.evaluate(st)), hd.projectors(st, hd.evaluate(st))):
        np.testing.assert_allclose(Nc, Nd, atol=1e-10)


# --- strictness and leaks ------------------------------------------------------------------
def _leak_reference(st: State, evals, tau: np.ndarray) -> np.ndarray:
    r = len(evals)
    out = np.zeros(r)
    for i in range(r - 1):
        below = tau[i + 1:].sum(axis=0)
        out[i] = np.linalg.norm(evals[i].J @ np.linalg.solve(st.M, below))
    return out


def _leak_scale(st, ev, tau, i):
    below = tau[i + 1:].sum(axis=0)
    return np.linalg.norm(ev.J @ np.linalg.inv(st.M), 2) * np.linalg.norm(below)


@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", CASES)
def test_full_level_strict_under_partial_higher_level(dynamic, robot_name, seed):
    """A fully active level is not disturbed by lower levels even if a level above it (or
    between) is only partially active. Only the dynamically consistent weighting can make
    J_i M^-1 tau_k vanish, so the acceleration leak is checked for dynamic=True; with
    identity weighting the force leak (J_i^{+T} tau_k, 2012 Fig. 6) vanishes instead."""
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(600 + seed)
    n = st.n
    stacks = [
        ([constraint(rng, n, 0.5), regular(rng, 1, n), regular(rng, 1, n), regular(rng, 2, n)], [1, 2]),
        ([constraint(rng, n, 0.3), constraint(rng, n, 0.8), regular(rng, 1, n), regular(rng, n, n)], [2]),
        ([regular(rng, 1, n), constraint(rng, n, 0.6), regular(rng, 2, n)], [0]),
    ]
    for tasks, full_levels in stacks:
        h = Hierarchy(tasks, Continuous(SIGMA_ACT), dynamic=dynamic)
        evals = h.evaluate(st)
        out = h.compute(st, evals)
        ref = _leak_reference(st, evals, out.tau)
        for i in full_levels:
            assert out.act_min[i] == 1.0
            scale = _leak_scale(st, evals[i], out.tau, i)
            assert scale > 1e-3
            if dynamic:
                assert out.leak_acc[i] < 1e-9 * scale, (i, out.leak_acc[i], scale)
                assert ref[i] < 1e-9 * scale
            else:
                below = out.tau[i + 1:].sum(axis=0)
                J = evals[i].J
                assert out.leak_force[i] < 1e-9 * np.linalg.norm(below) * np.linalg.norm(np.linalg.pinv(J), 2)
                assert np.linalg.norm(J @ below) < 1e-9 * np.linalg.norm(J) * np.linalg.norm(below)
        # the partially active constraints do leak
        for i, t in enumerate(tasks[:-1]):
            if t.activation is not None and 0.0 < out.gate[i] < 1.0:
                assert ref[i] > 1e-6 * _leak_scale(st, evals[i], out.tau, i)


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", CASES[::2])
def test_leak_acc_matches_independent_computation(method, dynamic, robot_name, seed):
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(700 + seed)
    n = st.n
    stacks = binary_stacks(n, rng) + [
        [constraint(rng, n, 0.4), regular(rng, 2, n), regular(rng, 1, n), regular(rng, n, n)],
        [regular(rng, 2, n), constraint(rng, n, 0.9), regular(rng, 2, n)],
    ]
    for tasks in stacks:
        h = Hierarchy(tasks, METHODS[method](), dynamic=dynamic)
        evals = h.evaluate(st)
        out = h.compute(st, evals)
        ref = _leak_reference(st, evals, out.tau)
        tol = 1e-9 * np.array([_leak_scale(st, evals[i], out.tau, i) if i < len(tasks) - 1 else 1.0
                               for i in range(len(tasks))])
        assert np.all(np.abs(out.leak_acc - ref) <= tol + 1e-12), (out.leak_acc, ref)
        assert out.leak_acc[-1] == 0.0


# --- real tasks from a scenario ------------------------------------------------------------
def _scenario_with_joint_limit(method: str, weighting: str):
    raw = yaml.safe_load((ROOT / "scenarios" / "planar4_sim1.yaml").read_text())
    raw["tasks"].insert(0, {
        "name": "j3_limit", "kind": "joint_limit", "joint": "j3",
        "stiffness": 50.0, "damping": 1.0, "activation": {"start": -1.0, "full": -1.4},
    })
    raw["robot"]["q0"] = [0.4, -0.509, -0.5, 0.397]  # j3 above the stop (the test sets q itself)
    raw["projector"] = {"method": method, "weighting": weighting}
    return load_dict(raw, "planar4_sim1+limit", base=ROOT / "scenarios")


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("weighting", ["dynamic", "identity"])
def test_real_scenario_tasks(method, weighting):
    sc = _scenario_with_joint_limit(method, weighting)
    dynamic = weighting == "dynamic"
    proj = sc.projector.build()
    assert proj.name == method
    rng = np.random.default_rng(800)
    st = State(sc.robot, np.array(sc.sim.gravity))
    for q3 in (-0.5, -1.2, -2.0):  # before, inside, past the joint-limit band
        q = np.array(sc.q0, dtype=float) + rng.normal(scale=0.2, size=4)
        q[2] = q3
        st.update(0.3, q, rng.normal(size=4))
        h = Hierarchy(sc.tasks, proj, dynamic=dynamic)
        evals = h.evaluate(st)
        out = h.compute(st, evals)
        Ns = h.projectors(st, evals)
        W = weight(st, dynamic)
        for i, (N, ev) in enumerate(zip(Ns, evals)):
            raw_t = ev.J.T @ ev.F
            np.testing.assert_allclose(out.tau[i], N @ raw_t, atol=1e-9 * max(1.0, np.linalg.norm(raw_t)) * max(1.0, np.linalg.norm(N)))
        np.testing.assert_allclose(out.leak_acc, _leak_reference(st, evals, out.tau),
                                   atol=1e-9 * max(1.0, np.abs(out.tau).max()))
        a_lim = sc.tasks[0].activation.value(q3) if method == "continuous" else float(sc.tasks[0].activation.engaged(q3))
        if method != "dls" and a_lim in (0.0, 1.0):
            for i, N in enumerate(Ns):
                rows = [evals[k].J for k in range(i) if k > 0 or a_lim == 1.0]
                Ja = np.vstack(rows) if rows else None
                np.testing.assert_allclose(N, classical_projector(Ja, W), atol=1e-8 * max(1.0, np.linalg.norm(N)))
        if method == "continuous" and 0.0 < a_lim < 1.0:
            L, Li = _metric(st, dynamic)
            ev2 = np.linalg.eigvalsh(Li @ Ns[1] @ L)
            np.testing.assert_allclose(ev2, [1.0 - a_lim, 1.0, 1.0, 1.0], atol=1e-10)


# --- continuous method: singular directions (2012, Sec. III-E, eq. (21), (23)) -------------
def _jacobian_with_singular_values(rng, st, dynamic, sigma):
    """J with prescribed singular values of J~ = J L^-T (J itself for identity weighting)."""
    n, m = st.n, len(sigma)
    L, _ = _metric(st, dynamic)
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, m)))
    Jt = U @ np.diag(sigma) @ V.T
    return Jt @ L.T, V


@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", CASES[:4])
def test_partial_singular_direction(dynamic, robot_name, seed):
    """A level with a singular value inside the sigma band: P~ = I - V A_des(sigma) V^T
    (eq. (21)); v_k^T P~ = (1 - a_k) v_k^T (eq. (23)); levels below that are fully active
    stay strict; continuous in sigma with slope <= N'_max of the sigma activation."""
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(900 + seed)
    n = st.n
    L, Li = _metric(st, dynamic)
    s_small = 0.004
    J1, V = _jacobian_with_singular_values(rng, st, dynamic, [0.7, s_small])
    a = np.array([1.0, SIGMA_ACT.value(s_small)])
    assert 0.1 < a[1] < 0.9
    tasks = [FakeTask("t1", J1, rng.normal(size=2)), regular(rng, 1, n, "t2"), regular(rng, 2, n, "t3")]
    h = Hierarchy(tasks, Continuous(SIGMA_ACT), dynamic=dynamic)
    evals = h.evaluate(st)
    out = h.compute(st, evals)
    assert out.act_min[0] == pytest.approx(a[1], rel=1e-9)
    Ps = [Li @ N @ L for N in h.projectors(st, evals)]
    np.testing.assert_allclose(Ps[1], np.eye(n) - V @ np.diag(a) @ V.T, atol=1e-10)
    for k in range(2):
        np.testing.assert_allclose(V[:, k] @ Ps[1], (1 - a[k]) * V[:, k], atol=1e-10)
    for P in Ps:
        ev = np.linalg.eigvalsh(0.5 * (P + P.T))
        assert ev.min() >= -1e-10 and ev.max() <= 1 + 1e-10
    np.testing.assert_allclose(Ps[2], _p_below_full_level(Ps[1], evals[1].J @ Li.T), atol=1e-9)
    if dynamic:
        ref = _leak_reference(st, evals, out.tau)
        assert out.leak_acc[1] < 1e-9 * _leak_scale(st, evals[1], out.tau, 1)
        assert ref[0] > 1e-6 * _leak_scale(st, evals[0], out.tau, 0)  # the fading direction leaks
    # the discontinuous method keeps the direction (sigma >= epsilon) or drops it
    for s2, a2 in ((s_small, 1.0), (5e-5, 0.0)):
        Jd, Vd = _jacobian_with_singular_values(np.random.default_rng(seed), st, dynamic, [0.7, s2])
        hd = Hierarchy([FakeTask("t1", Jd, np.ones(2))] + tasks[1:], Discontinuous(1e-4), dynamic)
        Pd = Li @ hd.projectors(st, hd.evaluate(st))[1] @ L
        np.testing.assert_allclose(Pd, np.eye(n) - Vd @ np.diag([1.0, a2]) @ Vd.T, atol=1e-9)
    # continuity in sigma
    ds = SIGMA_ACT.full / 300
    sweep = np.arange(0.0, 1.3 * SIGMA_ACT.full, ds)
    prev = None
    worst = 0.0
    for s2 in sweep:
        Js, _ = _jacobian_with_singular_values(np.random.default_rng(seed), st, dynamic, [0.7, float(s2)])
        hs = Hierarchy([FakeTask("t1", Js, np.ones(2))] + tasks[1:], Continuous(SIGMA_ACT), dynamic)
        P = Li @ hs.projectors(st, hs.evaluate(st))[1] @ L
        if prev is not None:
            worst = max(worst, np.linalg.norm(P - prev, 2))
        prev = P
    assert worst <= SIGMA_ACT.n_max * ds * (1 + 1e-6) + 1e-9
    assert worst == pytest.approx(SIGMA_ACT.n_max * ds, rel=1e-3)


@pytest.mark.parametrize("dynamic", WEIGHTINGS)
@pytest.mark.parametrize("robot_name,seed", [("planar4", 31), ("planar3", 32)])
def test_projected_torque_rate_bound(dynamic, robot_name, seed):
    """2012 eq. (16)-(20) in the hierarchy: below a 1-D constraint, the projected torque of
    the next level changes by -(a(z+dz) - a(z)) (L v)(v^T L^-1 tau_sec), so
    |d tau / dz| <= N'_max |L v| |v^T L^-1 tau_sec|, attained at the middle of the band."""
    st = make_state(robot_name, seed)
    rng = np.random.default_rng(seed)
    n = st.n
    n_max = 5.0
    act = Activation(0.2, 0.2 + 1.5 / n_max)
    Jc, Fc = rng.normal(size=(1, n)), rng.normal(size=1)
    J2, F2 = rng.normal(size=(2, n)), rng.normal(size=2)
    L, Li = _metric(st, dynamic)
    dz = act.width / 300
    zs = act.start - 0.1 * act.width + dz * np.arange(361)
    taus = []
    for z in zs:
        h = Hierarchy([FakeTask("c", Jc, Fc, act, float(z)), FakeTask("t2", J2, F2)], Continuous(SIGMA_ACT), dynamic)
        taus.append(h.compute(st, h.evaluate(st)).tau[1])
    taus = np.array(taus)
    rate = np.linalg.norm(np.diff(taus, axis=0), axis=1) / dz
    Jt = Jc @ Li.T
    v = Jt[0] / np.linalg.norm(Jt)
    tau_sec = J2.T @ F2
    bound = n_max * np.linalg.norm(L @ v) * abs(v @ Li @ tau_sec)
    assert np.max(rate) <= bound * (1 + 1e-8)
    assert np.max(rate) == pytest.approx(bound, rel=1e-4)
    np.testing.assert_allclose(taus[0], tau_sec, atol=1e-9)  # before the band: unprojected
