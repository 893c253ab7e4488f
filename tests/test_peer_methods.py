"""The QP peer methods (hqp, weighted): the lexicographic solution from its definition,
the anchor against the discontinuous projector, strict priority at solver tolerance,
the barrier law, two QP solvers against each other, and whole runs.

Expected values come from the problems' definitions (optimality conditions checked by
perturbation, the closed form of the projector hierarchy, a second QP solver), not from
the implementation under test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nscli.projectors.base import LevelsOut
from nscli.projectors.qp import HQP, Row, barrier_row, task_row
from nscli.runner import Controller
from nscli.scenario import load_scenario
from nscli.state import State

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


def spd(rng, n):
    X = rng.normal(size=(n, n))
    return X @ X.T + n * np.eye(n)


def stack(rng, n, dims):
    M = spd(rng, n)
    Minv = np.linalg.inv(M)
    Js = [rng.normal(size=(m, n)) for m in dims]
    Fs = [rng.normal(size=m) for m in dims]
    return M, Minv, Js, Fs, [task_row(Minv, J, F) for J, F in zip(Js, Fs)]


def null_basis(A: np.ndarray) -> np.ndarray:
    _, S, Vt = np.linalg.svd(A)
    rank = int(np.sum(S > 1e-10 * S[0]))
    return Vt[rank:].T


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dims", [(3, 2, 1), (2, 2, 2, 2), (3, 2, 7), (6, 7)])
def test_equality_cascade_is_the_lexicographic_minimum(seed, dims):
    """Each level optimal among the higher levels' optima (checked by moving along their
    common null space), and the result of minimum M^-1 norm among all of them."""
    rng = np.random.default_rng(seed)
    n = 7
    M, Minv, Js, Fs, rows = stack(rng, n, dims)
    sol = HQP(n).solve(rows, Minv, None, None, np.linalg.cholesky(M))
    u = sol.u
    assert np.allclose(sol.levels.sum(axis=0), u, atol=1e-12)
    kept = np.zeros((0, n))
    for row in rows:
        Z = null_basis(kept) if kept.shape[0] else np.eye(n)
        # the level's residual gradient vanishes within the kept null space: Z^T A^T (A u - b) = 0
        g = Z.T @ row.A.T @ (row.A @ u - row.b)
        assert np.linalg.norm(g) <= 1e-9 * (1 + np.linalg.norm(row.A) ** 2 * np.linalg.norm(u)), g
        kept = np.vstack([kept, row.A])
    Z = null_basis(kept)
    if Z.shape[1]:  # the leftover freedom carries no torque in the M^-1 metric
        assert np.linalg.norm(Z.T @ (Minv @ u)) <= 1e-10 * np.linalg.norm(Minv @ u)


@pytest.mark.parametrize("seed", range(6))
def test_lower_levels_leave_higher_accelerations_alone(seed):
    """Strict priority: J_i M^-1 sum_{k>i} tau_k = 0 for every level (closed form and QP path)."""
    rng = np.random.default_rng(seed)
    n = 7
    M, Minv, Js, Fs, rows = stack(rng, n, (3, 2, 7))
    c = rng.normal(size=n)
    bar = barrier_row(Minv, rng.normal(size=(1, n)), c, 0.0, 0.021, -1.0, 0.02, False, 2000.0, 40.0)
    for rws in (rows, [bar] + rows):
        sol = HQP(n).solve(rws, Minv, None, None, np.linalg.cholesky(M))
        below = np.cumsum(sol.levels[::-1], axis=0)[::-1]
        for k, row in enumerate(rws[:-1]):
            leak = np.abs(row.A @ below[k + 1]).max()
            assert leak <= 1e-9 * (1 + np.abs(row.A @ sol.u).max()), (k, leak)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("solver", ["daqp", "proxsuite"])
def test_qp_path_matches_two_solvers_and_the_barrier(seed, solver):
    """With a binding barrier on top, both QP solvers give the same torque; the barrier holds
    with equality; without it the QP cascade gives the closed form's answer. (proxsuite needs
    qp_regularization 1e-6 here: at the default 1e-9 it stops at its iteration limit, which is
    why DAQP is the default.)"""
    rho = 1e-6 if solver == "proxsuite" else 1e-9
    rng = np.random.default_rng(100 + seed)
    n = 7
    M, Minv, Js, Fs, rows = stack(rng, n, (3, 2))
    L = np.linalg.cholesky(M)
    c = rng.normal(size=n)
    Jc = rng.normal(size=(1, n))
    free = HQP(n).solve(rows, Minv, None, None, L).u
    # a barrier that the unconstrained solution violates: z'' >= current + 1
    zdd_free = float((Jc @ Minv @ (free - c))[0])
    K, D, full, z, zdot = 2000.0, 40.0, 0.02, 0.025, -0.5
    lam_inv = float((Jc @ Minv @ Jc.T)[0, 0])
    kp = K * lam_inv
    kd = max(D * lam_inv, 2 * np.sqrt(kp))
    bound = -kp * (z - full) - kd * zdot
    shift = zdd_free - bound - 1.0  # move the drift so that the free solution is 1 below the bound
    bar = barrier_row(Minv, Jc, c, shift, z, zdot, full, False, K, D)
    sol = HQP(n, rho, solver=solver).solve([bar] + rows, Minv, None, None, L)
    ref = HQP(n, rho, solver="daqp").solve([bar] + rows, Minv, None, None, L)
    assert sol.qp_solves > 0 and sol.active[0]
    zdd = float((Jc @ Minv @ (sol.u - c))[0]) + shift
    assert abs(zdd - bound) <= 1e-6 * (1 + abs(bound)), (zdd, bound)
    tol = 1e-3 if solver == "proxsuite" else 1e-6  # proxsuite (eps_abs 1e-8): measured <= 3.6e-4 relative
    assert np.allclose(sol.u, ref.u, rtol=tol, atol=tol * np.abs(ref.u).max())
    # the QP cascade without binding rows equals the closed form (to the regularization's bias)
    h = HQP(n, rho, solver=solver)
    qp = h._qp_cascade(rows, Minv, None, None, L)
    assert np.allclose(qp.u, free, rtol=tol, atol=tol * np.abs(free).max())


@pytest.mark.parametrize("rho", [1e-9, 1e-3, 1e-1])
@pytest.mark.parametrize("dims", [(3, 2), (1, 3, 2), (2, 1)])
def test_closed_form_is_the_regularized_optimum_of_the_level_qps(rho, dims):
    """Where no inequality binds, the closed-form cascade is the solution the level QPs
    (DAQP, each level's residual + rho ||y||^2) give, at any qp_regularization: the step
    from one path to the other when a barrier starts binding is no torque jump. (The
    closed form was the rho -> 0 limit: at rho = 1e-2 on panda_table a 7.1 Nm jump at
    the barrier's activation, at rho = 0.1 on panda_joint_limit 2.6 Nm / 216 violations.)"""
    rng = np.random.default_rng(7 + len(dims))
    n = 7
    M, Minv, Js, Fs, rows = stack(rng, n, dims)
    L = np.linalg.cholesky(M)
    h = HQP(n, rho)
    closed = h.solve(rows, Minv, None, None, L)
    assert closed.qp_solves == 0
    qp = h._qp_cascade(rows, Minv, None, None, L)
    assert qp.qp_solves == len(dims)
    tol = 1e-6  # DAQP on the level Hessians R^T R + rho I (as the other QP tests)
    assert np.allclose(closed.u, qp.u, rtol=tol, atol=tol * np.abs(qp.u).max())
    assert np.allclose(closed.levels, qp.levels, rtol=tol, atol=tol * np.abs(qp.u).max())


def _states_from(sc_name: str, method: str, times, **over):
    from nscli.runner import simulate

    sc = load_scenario(SCEN / f"{sc_name}.yaml", {"projector.method": method, **over})
    res = simulate(sc)
    s = res.series
    idx = [int(np.searchsorted(s.t, t)) for t in times]
    return [(s.t[i], s.q[i].copy(), s.v[i].copy()) for i in idx]


def _solve_at(sc_name: str, method: str, t, q, v, **over):
    sc = load_scenario(SCEN / f"{sc_name}.yaml", {"projector.method": method, **over})
    ctl = Controller(sc)
    st = State(sc.robot, np.array(sc.sim.gravity), kernels=sc.kernels)
    st.update(t, q, v)
    evals = [task.evaluate(st) for task in sc.tasks]
    r, n = len(sc.tasks), sc.robot.nv
    out = LevelsOut(np.zeros((r, n)), np.zeros((r, n)), np.zeros(r), np.zeros(r), np.zeros(r), np.zeros(r))
    ctl.resolver.solve(st, evals, None, out)
    return st, evals, out


@pytest.fixture(scope="module")
def sim1_states():
    return _states_from("planar4_sim1", "discontinuous", [0.05, 0.2, 0.6, 1.5], **{"sim.duration": 1.6})


def test_hqp_anchor_against_discontinuous_on_planar4_sim1(sim1_states):
    """Same state, same strict hierarchy (W = M): the level-1 torque and the level-1 task
    acceleration coincide; below, hqp reaches each level's decoupled acceleration
    J_i M^-1 J_i^T F_i exactly (where the levels above leave it free) while the projector
    leaves the higher levels' coupling in it."""
    for t, q, v in sim1_states:
        st, evals, out_d = _solve_at("planar4_sim1", "discontinuous", t, q, v)
        _, _, out_h = _solve_at("planar4_sim1", "hqp", t, q, v,  # rho -> 0: the exact lexicographic minimum
                                **{"sim.torque_limits": False, "projector.qp_regularization": 1e-15})
        Minv = st.Linv.T @ st.Linv
        J1 = evals[0].J
        assert np.allclose(out_h.tau[0], out_d.tau[0], rtol=1e-9, atol=1e-9)
        a_d = J1 @ Minv @ out_d.tau.sum(axis=0)
        a_h = J1 @ Minv @ out_h.tau.sum(axis=0)
        assert np.allclose(a_h, a_d, rtol=1e-9, atol=1e-9 * (1 + np.abs(a_d).max()))
        # level 2: hqp hits its decoupled target b_2 when [J1; J2] has full row rank
        J2, F2 = evals[1].J, evals[1].F
        b2 = J2 @ Minv @ J2.T @ F2
        assert np.allclose(J2 @ Minv @ out_h.tau.sum(axis=0), b2, rtol=1e-8, atol=1e-8 * (1 + np.abs(b2).max()))
        # the projector does not: its level-2 acceleration keeps the coupling of level 1
        # (J_2 M^-1 tau_1) and the projection of F_2, which hqp compensates
        a2_d = J2 @ Minv @ out_d.tau.sum(axis=0)
        assert np.abs(a2_d - b2).max() > 1e-2 * np.abs(b2).max()


def test_hqp_equals_discontinuous_on_a_decoupled_stack():
    """Levels mutually orthogonal in the M^-1 metric: nothing to compensate, the torques are equal."""
    rng = np.random.default_rng(7)
    n = 6
    M = spd(rng, n)
    L = np.linalg.cholesky(M)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    # J~ rows orthonormal blocks => J = J~ L^T decoupled in M^-1
    Jt = [Q[:2], Q[2:3], Q[3:6]]
    Js = [J @ L.T for J in Jt]
    Fs = [rng.normal(size=J.shape[0]) for J in Js]
    Minv = np.linalg.inv(M)
    sol = HQP(n, 1e-15).solve([task_row(Minv, J, F) for J, F in zip(Js, Fs)], Minv, None, None, L)
    proj = sum(J.T @ F for J, F in zip(Js, Fs))  # decoupled: every projector leaves J^T F as it is
    assert np.allclose(sol.u, proj, rtol=1e-10, atol=1e-10)


def test_barrier_row_is_the_stated_law():
    rng = np.random.default_rng(3)
    n = 5
    Minv = np.linalg.inv(spd(rng, n))
    J = rng.normal(size=(1, n))
    c = rng.normal(size=n)
    for increasing, sgn in ((False, 1.0), (True, -1.0)):
        row = barrier_row(Minv, J, c, 0.3, 0.05, -0.2, 0.02, increasing, 500.0, 1.0)
        u = rng.normal(size=n) * 10
        zdd = float((J @ Minv @ (u - c))[0]) + 0.3
        lam_inv = float((J @ Minv @ J.T)[0, 0])
        kp = 500.0 * lam_inv
        kd = max(1.0 * lam_inv, 2 * np.sqrt(kp))  # damping raised to critical
        bound = -kp * (0.05 - 0.02) - kd * (-0.2)
        assert np.isclose(float((row.A @ u)[0] - row.b[0]), sgn * (zdd - bound), rtol=1e-12, atol=1e-9)


def test_single_task_is_the_minimum_norm_torque():
    """One regular task: J M^-1 u = J M^-1 J^T F has the M^-1-minimum-norm solution u = J^T F."""
    rng = np.random.default_rng(4)
    n = 7
    M, Minv, Js, Fs, rows = stack(rng, n, (3,))
    sol = HQP(n, 1e-15).solve(rows, Minv, None, None, np.linalg.cholesky(M))  # rho -> 0
    assert np.allclose(sol.u, Js[0].T @ Fs[0], rtol=1e-9)
    # at rho > 0 the level's regularized optimum (R R^T + rho I)^-1: the bias the docs state
    R = Js[0] @ np.linalg.inv(np.linalg.cholesky(M)).T  # J~ = J L^-T
    rho = 1e-3 * float(np.sum(R * R))
    b = rows[0].b
    ut = R.T @ np.linalg.solve(R @ R.T + rho * np.eye(3), b)
    assert np.allclose(HQP(n, 1e-3).solve(rows, Minv, None, None, np.linalg.cholesky(M)).u,
                       np.linalg.cholesky(M) @ ut, rtol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_a_dependent_level_gets_no_torque(seed):
    """A level in the span of the levels above has no freedom left: it adds nothing (before,
    its round-off-sized projection was inverted: 1e15 Nm), in closed form and on the QP path."""
    rng = np.random.default_rng(20 + seed)
    n = 7
    M = spd(rng, n)
    Minv = np.linalg.inv(M)
    L = np.linalg.cholesky(M)
    J1 = rng.normal(size=(3, n))
    J3 = rng.normal(size=(2, n))
    mix = rng.normal(size=(2, 3))
    rows = [task_row(Minv, J1, rng.normal(size=3)), task_row(Minv, mix @ J1, rng.normal(size=2)),
            task_row(Minv, J3, rng.normal(size=2))]
    without = HQP(n).solve([rows[0], rows[2]], Minv, None, None, L)
    sol = HQP(n).solve(rows, Minv, None, None, L)
    assert np.abs(sol.levels[1]).max() <= 1e-9 * np.abs(without.u).max()
    assert np.allclose(sol.u, without.u, rtol=1e-9, atol=1e-9 * np.abs(without.u).max())
    c = rng.normal(size=n)
    Jc = rng.normal(size=(1, n))
    zdd = float((Jc @ Minv @ (without.u - c))[0])
    bar = barrier_row(Minv, Jc, c, 0.0, 0.03, 0.0, 0.02, False, 10.0, 0.0)
    bar = Row(bar.A, bar.b - bar.b + (float((bar.A @ without.u)[0]) + 1.0) * np.ones(1), True)  # binds
    del zdd
    q_without = HQP(n).solve([bar, rows[0], rows[2]], Minv, None, None, L)
    q_sol = HQP(n).solve([bar] + rows, Minv, None, None, L)
    assert q_sol.qp_solves > 0 and np.all(np.isfinite(q_sol.u))
    assert np.abs(q_sol.levels[2]).max() <= 1e-6 * np.abs(q_without.u).max()
    assert np.allclose(q_sol.u, q_without.u, rtol=1e-6, atol=1e-6 * np.abs(q_without.u).max())


def test_jdot_v_is_zero_after_a_gap():
    """The backward difference J_c' q' uses only the previous step's J_c (a constraint absent
    for a while under a schedule starts again from 0, not from an old Jacobian)."""
    from types import SimpleNamespace

    from nscli.projectors.qp import QPStep

    dt = 1e-3
    prob = SimpleNamespace(dt=dt, robot=SimpleNamespace(nv=2), gravity_compensation=True)
    st = QPStep(prob)
    v = np.array([1.0, -2.0])
    J0, J1, J5 = np.array([[1.0, 0.0]]), np.array([[1.0, 0.1]]), np.array([[3.0, 7.0]])
    st.t = 0.0
    assert st.jdot_v(0, J0, v) == 0.0
    st.t = dt
    assert st.jdot_v(0, J1, v) == pytest.approx(((J1 - J0) @ v)[0] / dt)
    st.t = 5 * dt  # absent at 2 dt .. 4 dt
    assert st.jdot_v(0, J5, v) == 0.0


def test_weighted_matches_an_independent_solver():
    """weighted's QP (costs, hard barrier, bounds) against scipy's SLSQP on the same problem."""
    from scipy.optimize import minimize

    from nscli.projectors.weighted import WeightedQP, WeightedResolver

    rng = np.random.default_rng(9)
    n = 5
    M = spd(rng, n)
    Minv = np.linalg.inv(M)
    Js = [rng.normal(size=(2, n)), rng.normal(size=(3, n))]
    Fs = [rng.normal(size=2) * 5, rng.normal(size=3) * 5]
    rows = [task_row(Minv, J, F) for J, F in zip(Js, Fs)]
    w = [1.0, 1e-3]
    Jc = rng.normal(size=(1, n))
    c = rng.normal(size=n)
    free = np.linalg.lstsq(np.vstack([np.sqrt(wi) * r.A for wi, r in zip(w, rows)]),
                           np.concatenate([np.sqrt(wi) * r.b for wi, r in zip(w, rows)]), rcond=None)[0]
    bar0 = barrier_row(Minv, Jc, c, 0.0, 0.03, 0.0, 0.02, False, 10.0, 0.0)
    bar = Row(bar0.A, np.array([float((bar0.A @ free)[0]) + 0.5]), True)  # the free optimum violates it
    lo, hi = -np.full(n, 8.0), np.full(n, 8.0)
    res = object.__new__(WeightedResolver)  # only its _solve and QP cache
    res.n, res.rho, res._qps, res.infeasible = n, 1e-12, {}, 0
    from nscli.projectors.qp import SOLVERS

    res.solver = SOLVERS["daqp"]
    u, used = WeightedResolver._solve(res, ("main",), list(zip(w, rows)), [bar], Minv, lo, hi)
    assert used

    def f(x):
        return sum(wi * float(np.sum((r.A @ x - r.b) ** 2)) for wi, r in zip(w, rows))

    ref = minimize(f, np.clip(free, lo, hi), method="SLSQP", bounds=list(zip(lo, hi)),
                   constraints=[{"type": "ineq", "fun": lambda x: float((bar.A @ x - bar.b)[0])}],
                   options={"ftol": 1e-14, "maxiter": 500})
    assert ref.success
    assert f(u) <= f(ref.x) * (1 + 1e-6) + 1e-12  # at least as good as SLSQP's optimum
    assert np.allclose(u, ref.x, rtol=1e-4, atol=1e-4 * np.abs(ref.x).max())
    del WeightedQP


def test_weighted_keeps_per_task_weights_in_a_shared_level():
    """Two tasks on one level: each keeps its own weight (before, the level's first task's)."""
    from nscli.runner import simulate

    base = {"projector.method": "weighted", "sim.duration": 0.05, "tasks.joint1.level": 2,
            "tasks.rotation.level": 2}
    a = simulate(load_scenario(SCEN / "planar4_sim1.yaml", base)).series.tau
    b = simulate(load_scenario(SCEN / "planar4_sim1.yaml", {**base, "projector.weights": {"joint1": 1e-9}})).series.tau
    assert np.abs(a - b).max() > 1e-3 * np.abs(a).max()


def test_weighted_ranks_follow_the_schedule():
    """Under a schedule the weights follow the step's stack: the priority swap changes them."""
    from nscli.runner import simulate

    sc = load_scenario(SCEN / "planar4_priority_swap.yaml", {"projector.method": "weighted"})
    from nscli import metrics

    m = metrics.compute(simulate(sc))
    assert max(e["torque_jump_max"] for e in m["events"]) > 1.0  # the swap acts (it was 1e-4 Nm)


def test_hqp_barrier_without_gravity_compensation():
    """The barrier holds whether or not the runner adds g(q) (u then is the whole torque)."""
    from scenario_runs import run

    _, m = run("panda_table", **{"projector.method": "hqp", "sim.duration": 4.0,
                                  "controller.gravity_compensation": False})
    assert m["levels"]["table_avoidance"]["z_min"] >= 0.02 - 1e-4


@pytest.mark.parametrize("method", ["hqp", "weighted"])
def test_panda_table_barrier_keeps_the_distance(method):
    """End to end: the barrier at `full` = 0.02 m holds the hand above the table."""
    from scenario_runs import run

    over = {"projector.method": method, "sim.duration": 3.0}
    if method == "weighted":
        over["projector.weight_ratio"] = 1e-5
    res, m = run("panda_table", **over)
    z_min = m["levels"]["table_avoidance"]["z_min"]
    assert z_min >= 0.02 - 1e-4, z_min
    assert m["levels"]["table_avoidance"]["activation_switches"] is None  # not defined for a QP
    assert m["method"]["active_set_changes"] >= 1


def test_findings_table_is_generated():
    """docs/findings.md holds exactly the tables docs/peer_table.py makes from the baselines
    (the metrics of every run, the step times by method)."""
    import importlib.util

    root = Path(__file__).resolve().parent.parent
    spec = importlib.util.spec_from_file_location("peer_table", root / "docs" / "peer_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    doc = (root / "docs" / "findings.md").read_text()
    assert mod.in_document(doc) == mod.table(), "regenerate: python docs/peer_table.py"
    assert mod.in_document(doc, mod.TIMING_START, mod.TIMING_END) == mod.timing_table(), \
        "regenerate: python docs/peer_table.py"


@pytest.mark.parametrize("method", ["hqp", "weighted"])
def test_refused_at_load_where_the_barrier_has_no_stiffness(method, tmp_path):
    """validate and run refuse alike (the loader asks the chosen method), naming the key path."""
    from nscli.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"tasks\[0\]\.stiffness.*must be > 0"):
        load_scenario(SCEN / "panda_table.yaml", {"projector.method": method, "tasks.table_avoidance.stiffness": 0})
    if method == "weighted":
        with pytest.raises(ScenarioError, match=r"projector\.weights.*'nope' is not a task"):
            load_scenario(SCEN / "panda_table.yaml", {"projector.method": method, "projector.weights": {"nope": 1.0}})


def test_torque_split_metrics_are_null_without_a_split():
    """weighted without diagnostics writes its whole torque on one row: the metrics of the
    per-level split are undefined (null), not the 0 the empty rows would give; with the
    diagnostics they are numbers (the prefix solves give the lower levels a torque)."""
    from scenario_runs import run

    over = {"projector.method": "weighted", "sim.duration": 0.5}
    _, off = run("planar4_sim1", **over, **{"projector.diagnostics": False})
    _, on = run("planar4_sim1", **over)
    assert off["projected_torque_rate_max"] is None and off["feasibility_ratio_min"] is None
    assert all(L.get("feasibility_ratio_min", None) is None for L in off["levels"].values())
    assert on["projected_torque_rate_max"] > 0.0 and on["feasibility_ratio_min"] > 0.0
    assert off["torque_jump_max"] == pytest.approx(on["torque_jump_max"], rel=1e-9)  # the same torque
