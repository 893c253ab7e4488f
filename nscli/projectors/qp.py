"""The numerical core of the QP-based peer methods (``hqp``, ``weighted``).

Both methods compute the joint torque u = tau - g (gravity compensated as under the
projectors, tau_mu added on top where enabled; without gravity compensation u = tau) from the scenario's own stack, with u as
the decision variable, so that torque limits are simple bounds and every task and
constraint is linear in u:

**Regular task i (a compliance F_i).** Its desired acceleration is the one its compliance
produces when it acts alone on the dynamically consistent controller,

.. math::  \\ddot x_i^{des} = J_i M^{-1} (J_i^T F_i - c) + \\dot J_i \\dot q,

with c = C(q, q') q' the Coriolis/centrifugal torque that neither the projectors nor these
methods compensate (tau_mu aside). Since \\ddot x_i = J_i M^{-1} (u - c) + \\dot J_i \\dot q,
the task row is

.. math::  A_i u = b_i, \\qquad A_i = J_i M^{-1}, \\quad b_i = J_i M^{-1} J_i^T F_i,

and neither c nor \\dot J_i \\dot q appears. Why this mapping: the level-1 task then has
exactly the closed-loop impedance Lambda_1 x~'' + D_1 x~' + K_1 x~ = 0 it has under the
projectors (same K, D, same Lambda), so differences between the methods measure how they
resolve the hierarchy, not a re-tuning of gains. (TSID's and most QP controllers'
convention, x''_des = -K_p e - K_d e' with unit-mass gains, would change every closed
loop.)

**Unilateral constraint (z, J_c, activation {start, full}, K_c, D_c).** It becomes an
inequality on its acceleration that keeps z out of its forbidden side (past ``full``): a
damped second-order barrier

.. math::  \\pm \\ddot z \\ \\ge\\ \\pm\\big(-k_p (z - z_{full}) - k_d \\dot z\\big), \\qquad
           k_p = K_c \\lambda_c^{-1},\\ k_d = \\max(D_c \\lambda_c^{-1}, 2\\sqrt{k_p}),

(+ for a decreasing activation, where the forbidden side is z < full; - for increasing),
with lambda_c^{-1} = J_c M^{-1} J_c^T the constraint's inverse inertia, so that where the
inequality binds z follows the constraint's own compliance centred at ``full``, with its
damping raised to critical where it is lower (a barrier that may overshoot is no barrier).
In u: z'' = J_c M^{-1} (u - c) + \\dot J_c \\dot q, with \\dot J_c \\dot q from the backward
difference of J_c over the last step (O(dt) accurate; 0 at the first step).

**Torque limits**: -tau_max - g <= u <= tau_max - g (box; without gravity compensation u
is the whole torque and c includes g). tau_mu, added by the runner on top, is not inside
the bounds: where it is enabled the plant may still clip (planar4_sim1: 1 step).

:func:`hqp` solves the strict hierarchy level by level (Kanoun, Lamiraux, Wieber 2011;
Escande, Mansard, Wieber 2014): level k minimizes its residual ||A_k u - b_k||^2 (an
inequality level: its violation ||v_k||^2 with C_k u + v_k >= d_k) subject to every higher
level kept at its optimum (equalities: A_j u = A_j u_j^*, inequalities with their optimal
slack: C_j u >= d_j - v_j^*) and the bounds. Each level adds rho ||u - u_{k-1}||^2_{M^-1},
rho = ``regularization`` times the level's scale, which makes its solution unique (the
smallest change, in the dynamically consistent metric, of the higher levels' solution) and
tends to the exact lexicographic minimum-norm solution as rho -> 0; the level torque is
tau_k = u_k - u_{k-1}, so the higher levels' accelerations are unchanged by the lower
levels up to the solver tolerance (tested). When the unconstrained cascade already
satisfies every inequality and bound it is the solution, computed in closed form as the
same regularized optimum (each level R^T (R R^T + rho I)^-1 of its residual), so that the
step from the closed form to the QPs when a barrier starts binding is no jump (tested;
as the rho -> 0 limit it was not: 7.1 Nm on panda_table at rho = 1e-2); the QPs
are solved only otherwise, each in the null space of the higher levels' equalities (see
:meth:`HQP._qp_cascade`), by DAQP (dual active set, exact at its optimum; the default) or
proxsuite (``qp_solver: proxsuite``; measured less accurate on these problems).

:func:`weighted` solves one QP: sum_i w_i ||A_i u - b_i||^2 + rho ||u||^2_{M^-1}, the
constraints as hard inequalities (no slack), the bounds.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

if TYPE_CHECKING:
    from ..state import State
    from ..tasks.base import TaskEval
    from .base import Problem

#: proxsuite's absolute tolerance (primal and dual residual), when it is the solver
EPS_ABS = 1e-8
#: an inequality row is counted as active when its slack is below this (relative to its scale)
ACTIVE_TOL = 1e-7
#: a level's direction counts only where its singular value within the higher levels' null
#: space exceeds SING times the size of its own rows (dependent levels get no torque)
SING = 1e-9


class Row(NamedTuple):
    """One level's rows in u: an equality task (A u = b) or an inequality (C u >= d)."""

    A: np.ndarray  # (m, n)
    b: np.ndarray  # (m,)
    inequality: bool


class Solution(NamedTuple):
    u: np.ndarray  # (n,) torque without gravity [Nm]
    levels: np.ndarray  # (r, n) tau_k = u_k - u_{k-1} per level (hqp); weighted: J-row split, see weighted()
    active: np.ndarray  # (r,) bool: an inequality row of the level is active at u
    qp_solves: int  # QPs solved this step (0: closed-form cascade)


def task_row(Minv: np.ndarray, J: np.ndarray, F: np.ndarray) -> Row:
    A = J @ Minv
    return Row(A, A @ (J.T @ F), False)


def barrier_row(Minv: np.ndarray, J: np.ndarray, c: np.ndarray, Jdot_v: float, z: float, zdot: float,
                full: float, increasing: bool, K: float, D: float) -> Row:
    """The constraint's barrier as one row C u >= d (see the module docstring)."""
    A = (J @ Minv)[0]  # (n,)
    lam_inv = float(A @ J[0])
    kp = K * lam_inv
    kd = max(D * lam_inv, 2.0 * np.sqrt(kp))
    zdd_min = -kp * (z - full) - kd * zdot  # z'' >= this (decreasing: forbidden z < full)
    # z'' = A u - A c + Jdot_v
    sign = -1.0 if increasing else 1.0
    return Row(sign * A[None, :], np.array([sign * (zdd_min + float(A @ c) - Jdot_v)]), True)


def _scale(A: np.ndarray) -> float:
    s = float(np.einsum("ij,ij->", A, A))
    return s if s > 0.0 else 1.0


class QPError(RuntimeError):
    """A level QP was not solved (proxsuite's status in the message)."""


class LevelQP(Protocol):
    """A level QP of fixed dimensions (n variables, n_eq equality and n_in inequality rows),
    solved again at every step (warm-started where the solver can)."""

    n: int
    n_eq: int
    n_in: int

    def solve(self, H: np.ndarray, g: np.ndarray, A: np.ndarray | None, b: np.ndarray | None, C: np.ndarray,
              lo: np.ndarray, hi: np.ndarray, lbox: np.ndarray, ubox: np.ndarray) -> tuple[np.ndarray, str]:
        """(x, status) of min 1/2 x^T H x + g^T x s.t. A x = b (None: no equality rows),
        lo <= C x <= hi, lbox <= x <= ubox; status "solved", "infeasible" or the solver's own word."""
        ...


class _LevelQP:
    """A proxsuite dense QP of fixed dimensions, warm-started from its previous solution."""

    def __init__(self, n: int, n_eq: int, n_in: int) -> None:
        import proxsuite

        self.n, self.n_eq, self.n_in = n, n_eq, n_in
        self.qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in, True)
        s = self.qp.settings
        s.eps_abs = EPS_ABS
        s.eps_rel = 0.0
        s.verbose = False
        self._init = False
        self._ws = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self._status = proxsuite.proxqp.QPSolverOutput

    def solve(self, H, g, A, b, C, lo, hi, lbox, ubox) -> tuple[np.ndarray, str]:
        """(x, status): status "solved", "infeasible" or another proxsuite status name."""
        if not self._init:
            self.qp.init(H, g, A, b, C, lo, hi, lbox, ubox)
            self.qp.solve()
            # only now: proxsuite 0.8 crashes when a warm start is asked for before any solve
            self.qp.settings.initial_guess = self._ws
            self._init = True
        else:
            self.qp.update(H, g, A, b, C, lo, hi, lbox, ubox)
            self.qp.solve()
        res = self.qp.results
        st = res.info.status
        if st == self._status.PROXQP_SOLVED:
            return np.array(res.x), "solved"
        if st == self._status.PROXQP_PRIMAL_INFEASIBLE:
            return np.array(res.x), "infeasible"
        return np.array(res.x), str(st).rsplit(".", 1)[-1]


class _DaqpQP:
    """The same level QP solved by DAQP (dual active-set; exact at its optimum, no iterations
    to a tolerance), the default: measured faster and more accurate than proxsuite on these
    small dense QPs (docs/findings.md)."""

    def __init__(self, n: int, n_eq: int, n_in: int) -> None:
        import daqp

        self.n, self.n_eq, self.n_in = n, n_eq, n_in
        self._solve = daqp.solve
        self._sense = np.zeros(n + n_in, dtype=np.intc)

    def solve(self, H, g, A, b, C, lo, hi, lbox, ubox) -> tuple[np.ndarray, str]:
        assert A is None or A.shape[0] == 0, "the cascade has no equality rows"
        bu = np.concatenate([ubox, hi])
        bl = np.concatenate([lbox, lo])
        x, _, flag, _ = self._solve(H, g, C, bu, bl, self._sense)
        if flag >= 1:
            return np.asarray(x), "solved"
        if flag == -1:
            return np.asarray(x), "infeasible"
        return np.asarray(x), f"daqp exit flag {flag}"


#: the level QP solvers (``projector.qp_solver``)
SOLVERS: dict[str, Callable[[int, int, int], LevelQP]] = {"daqp": _DaqpQP, "proxsuite": _LevelQP}


def _empty(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((0, n)), np.zeros(0)


class HQP:
    """The strict hierarchy of QPs of one run (the level QPs are kept for warm starts)."""

    def __init__(self, n: int, regularization: float = 1e-9, solver: str = "daqp") -> None:
        self.n = n
        self.rho = float(regularization)
        self.solver = SOLVERS[solver]
        self._qps: dict[tuple, LevelQP] = {}

    def _qp(self, key: tuple, n: int, n_eq: int, n_in: int) -> LevelQP:
        qp = self._qps.get(key)
        if qp is None or (qp.n, qp.n_eq, qp.n_in) != (n, n_eq, n_in):
            qp = self._qps[key] = self.solver(n, n_eq, n_in)
        return qp

    def solve(self, rows: list[Row], Minv: np.ndarray, lo: np.ndarray | None, hi: np.ndarray | None,
              L: np.ndarray | None = None) -> Solution:
        """Solve the levels ``rows`` (priority order) for u within [lo, hi] (None: no bounds).

        ``L``: the Cholesky factor of M (M = L L^T), for the closed-form cascade.
        """
        n = self.n
        if L is None:
            L = np.linalg.cholesky(np.linalg.inv(Minv))
        levels = self._cascade(rows, L)
        u = levels.sum(axis=0) if len(rows) else np.zeros(n)
        if self._feasible(rows, u, lo, hi):
            return Solution(u, levels, self._active(rows, u), 0)
        return self._qp_cascade(rows, Minv, lo, hi, L)

    def _cascade(self, rows: list[Row], L: np.ndarray) -> np.ndarray:
        """The lexicographic minimum-norm solution (metric M^-1) with every inequality
        ignored, regularized as the level QPs are, level torques (r, n). In tilde
        coordinates (u = L u~, J~ = J L^-T) the task row A u = b reads J~ u~ = b and the
        metric is the identity: each level adds the correction
        R^T (R R^T + rho I)^-1 (b - J~ u~) (rho = regularization x |J~|_F^2, the level
        QP's unconstrained optimum in :meth:`_qp_cascade`; R^+ as rho -> 0) within the
        null space P of the levels above, R = J~ P (singular values of R below SING times the size |J~|_F of the level's own
        rows cancelled: a level in the span of the levels above has no freedom left, and its
        round-off-sized R must not be inverted)."""
        n = self.n
        ut = np.zeros(n)
        P = np.eye(n)
        out = np.zeros((len(rows), n))
        last = max((k for k, row in enumerate(rows) if not row.inequality), default=-1)
        for k, row in enumerate(rows):
            if row.inequality:
                continue
            Jt = row.A @ L  # J M^-1 L = J L^-T
            R = Jt if k == 0 else Jt @ P
            res = row.b - Jt @ ut
            scale = float(np.einsum("ij,ij->", Jt, Jt))
            cut = SING * float(np.sqrt(scale))
            rho = self.rho * (scale if scale > 0.0 else 1.0)  # as the level QP's (_qp_cascade)
            if R.shape[0] == 1:  # one row: R^T / (|R|^2 + rho), no SVD
                s2 = float(R[0] @ R[0])
                if s2 <= cut * cut:
                    continue
                du = R[0] * (res[0] / (s2 + rho))
                if k != last:
                    P = P - np.outer(R[0], R[0]) / s2
            else:
                U, S, Vt = np.linalg.svd(R, full_matrices=False)
                keep = S > cut
                if not keep.any():
                    continue
                U, S, Vt = U[:, keep], S[keep], Vt[keep]
                du = Vt.T @ ((U.T @ res) * (S / (S * S + rho)))
                if k != last:
                    P = P - Vt.T @ Vt
            ut = ut + du
            out[k] = L @ du
        return out

    @staticmethod
    def _feasible(rows: list[Row], u: np.ndarray, lo, hi) -> bool:
        for row in rows:
            if row.inequality and (row.A @ u - row.b).min() < 0.0:
                return False
        if lo is not None and ((u - lo).min() < 0.0 or (hi - u).min() < 0.0):
            return False
        return True

    @staticmethod
    def _active(rows: list[Row], u: np.ndarray) -> np.ndarray:
        act = np.zeros(len(rows), dtype=bool)
        for k, row in enumerate(rows):
            if row.inequality:
                s = row.A @ u - row.b
                scale = np.sqrt(np.einsum("ij,ij->i", row.A, row.A)) * (np.abs(u).max() + 1.0)
                act[k] = bool(np.any(s <= ACTIVE_TOL * scale))
        return act

    def _qp_cascade(self, rows: list[Row], Minv: np.ndarray, lo, hi, L: np.ndarray) -> Solution:
        """The levels as QPs in the null space of the higher levels' kept equalities.

        In tilde coordinates u = L u~ the kept equalities of the levels above are
        J~_j u~ = const, so the free part is u~ = u~_{k-1} + Z y with Z an orthonormal basis
        of their null space: the equalities hold by construction, only the inequalities
        (kept with their optimal slacks) and the bounds remain, and y = 0 (the higher
        levels' solution) is always feasible. Level k then minimizes its residual plus
        rho ||y||^2 (= rho ||u - u_{k-1}||^2_{M^-1}); its optimum is kept by locking the
        row space of J~_k Z (equality levels) or by its inequality with the optimal slack.
        """
        n = self.n
        ut = np.zeros(n)
        Z = np.eye(n)
        levels = np.zeros((len(rows), n))
        In, in_d = _empty(n)  # kept inequalities in u~: In u~ >= in_d
        lo_ = lo if lo is not None else np.full(n, -np.inf)
        hi_ = hi if hi is not None else np.full(n, np.inf)
        solves = 0
        for k, row in enumerate(rows):
            p = Z.shape[1]
            if p == 0:
                break
            At = row.A @ L  # the row in u~
            # constraints on y: kept inequalities, the level's own (inequality levels), bounds L u~ in [lo, hi]
            Ck = [In @ Z] + ([At @ Z] if row.inequality else []) + [L @ Z]
            dl = [in_d - In @ ut] + ([row.b - At @ ut] if row.inequality else []) + [lo_ - L @ ut]
            du = [np.full(In.shape[0], np.inf)] + ([np.full(row.b.shape[0], np.inf)] if row.inequality else []) \
                + [hi_ - L @ ut]
            C, l_in, u_in = np.vstack(Ck), np.concatenate(dl), np.concatenate(du)
            nobox_lo, nobox_hi = np.full(p, -np.inf), np.full(p, np.inf)
            if row.inequality:
                # the smallest change that meets the inequality; if none does, the smallest violation
                y, st = self._qp(("in", k), p, 0, C.shape[0]).solve(
                    np.eye(p), np.zeros(p), None, None, C, l_in, u_in, nobox_lo, nobox_hi)
                solves += 1
                v = None
                if st == "infeasible":
                    y, v = self._slack(k, row, At, Z, ut, In, in_d, L, lo_, hi_)
                    solves += 1
                elif st != "solved":
                    raise QPError(f"hqp: the QP of level {k + 1} was not solved ({st})")
                ut = ut + Z @ y
                In = np.vstack([In, At])
                in_d = np.concatenate([in_d, row.b if v is None else row.b - v])
            else:
                # rotate the free space to R's right singular vectors: R Z = U S, so the
                # Hessian S^T S + rho I is diagonal (proxsuite's equilibration then copes with
                # the tiny rho; in other coordinates it stalls)
                _, S, Vt = np.linalg.svd(At @ Z, full_matrices=True)
                rank = int(np.sum(S > SING * float(np.sqrt(np.einsum("ij,ij->", At, At)))))
                if rank == 0:  # in the span of the levels above: nothing left for it
                    levels[k] = L @ ut - (levels[:k].sum(axis=0) if k else 0.0)
                    continue
                Z = Z @ Vt.T
                R = At @ Z
                C = np.vstack([In @ Z, L @ Z])
                rho = self.rho * _scale(At)
                H = R.T @ R + rho * np.eye(p)
                g = -(R.T @ (row.b - At @ ut))
                y, st = self._qp(("eq", k), p, 0, C.shape[0]).solve(
                    H, g, None, None, C, l_in, u_in, nobox_lo, nobox_hi)
                solves += 1
                if st != "solved":
                    raise QPError(f"hqp: the QP of level {k + 1} was not solved ({st})")
                ut = ut + Z @ y
                # keep the level's optimum: lock the row space of R (its first `rank` columns)
                Z = Z[:, rank:]
            levels[k] = L @ ut - (levels[:k].sum(axis=0) if k else 0.0)
        u = L @ ut
        return Solution(u, levels, self._active(rows, u), solves)

    def _slack(self, k, row, At, Z, ut, In, in_d, L, lo_, hi_):
        """min ||v||^2 + rho ||y||^2, v >= 0, with the level's rows relaxed by v."""
        p, m = Z.shape[1], row.A.shape[0]
        rho = self.rho * _scale(At @ Z)
        N = p + m
        H = np.zeros((N, N))
        H[:p, :p] = rho * np.eye(p)
        H[p:, p:] = np.eye(m)
        C = np.vstack([np.hstack([In @ Z, np.zeros((In.shape[0], m))]),
                       np.hstack([At @ Z, np.eye(m)]),
                       np.hstack([L @ Z, np.zeros((self.n, m))])])
        l_in = np.concatenate([in_d - In @ ut, row.b - At @ ut, lo_ - L @ ut])
        u_in = np.concatenate([np.full(In.shape[0] + m, np.inf), hi_ - L @ ut])
        lbox = np.concatenate([np.full(p, -np.inf), np.zeros(m)])
        ubox = np.full(N, np.inf)
        x, st = self._qp(("slack", k), N, 0, C.shape[0]).solve(H, np.zeros(N), None, None, C, l_in, u_in, lbox, ubox)
        if st != "solved":
            raise QPError(f"hqp: the slack QP of level {k + 1} was not solved ({st})")
        return x[:p], np.maximum(x[p:], 0.0)


# --- the scenario's stack as rows ------------------------------------------------------

class QPStep:
    """Per-run data of a QP method: M^-1 and c of the step, the constraints' previous J."""

    def __init__(self, problem: Problem) -> None:
        self.p = problem
        self.dt = problem.dt
        self.Minv = np.zeros((problem.robot.nv, problem.robot.nv))
        self.c = np.zeros(problem.robot.nv)
        self._J_prev: dict[int, tuple[float, np.ndarray]] = {}
        self.t = 0.0

    def update(self, state: State) -> None:
        Li = state.Linv
        self.Minv = Li.T @ Li
        # the torque not in u: C(q, q') q' always; g(q) too where the runner does not add it
        self.c = state.h - state.g if self.p.gravity_compensation else state.h
        self.t = state.t

    def jdot_v(self, i: int, J: np.ndarray, v: np.ndarray) -> float:
        """J_c' q' of constraint i by the backward difference of J_c over the last step; 0 at
        its first step and where the constraint was absent at the previous step (a schedule)."""
        prev = self._J_prev.get(i)
        self._J_prev[i] = (self.t, J.copy())
        if prev is None or abs(self.t - prev[0] - self.dt) > 1e-6 * self.dt:
            return 0.0
        return float(((J - prev[1]) @ v)[0]) / self.dt


def constraint_row(step: QPStep, task, ev: TaskEval, v: np.ndarray, i: int) -> Row:
    act = task.activation
    return barrier_row(step.Minv, ev.J, step.c, step.jdot_v(i, ev.J, v), ev.z, ev.zdot, act.full,
                       act.full > act.start, task.K, task.D)


def level_groups(stack, levels: list[int]) -> list[list[int]]:
    """Task indices per QP level, in priority order: the scenario's levels for the fixed stack
    (constraints of a mixed level first, as a level of their own), the entries of presence > 0
    under a schedule (each a level)."""
    if stack is not None:
        return [[i] for i, p in stack if p > 0.0]
    groups: list[list[int]] = []
    prev = None
    for i, lv in enumerate(levels):
        if lv != prev:
            groups.append([])
            prev = lv
        groups[-1].append(i)
    return groups


def entry_rows(step: QPStep, state: State, evals: list[TaskEval], stack, levels: list[int],
               tasks=None) -> list[tuple[Row, tuple[int, ...]]]:
    """(row, tasks) per QP level of the step (see :func:`level_groups`)."""
    tasks = step.p.tasks if tasks is None else tasks
    step.update(state)
    out: list[tuple[Row, tuple[int, ...]]] = []
    for group in level_groups(stack, levels):
        ineq = [i for i in group if tasks[i].is_constraint]
        eq = [i for i in group if not tasks[i].is_constraint]
        if ineq:
            rs = [constraint_row(step, tasks[i], evals[i], state.v, i) for i in ineq]
            out.append((Row(np.vstack([r.A for r in rs]), np.concatenate([r.b for r in rs]), True), tuple(ineq)))
        if eq:
            rs = [task_row(step.Minv, evals[i].J, evals[i].F) for i in eq]
            out.append((Row(np.vstack([r.A for r in rs]), np.concatenate([r.b for r in rs]), False), tuple(eq)))
    return out


def barrier_refusal(method: str, sc) -> tuple[str, str] | None:
    """What the QP methods cannot run: a constraint without stiffness has no barrier
    (k_p = 0 leaves a velocity damper, or with no damping z'' >= 0 everywhere)."""
    for i, t in enumerate(sc.tasks):
        if t.is_constraint and not (getattr(t, "K", 0.0) > 0.0):
            return (f"tasks[{i}].stiffness", f"method {method} makes constraint {t.name!r} a barrier "
                    "z'' >= -k_p (z - full) - k_d z' with k_p from its stiffness, which must be > 0 "
                    "(0 is valid for the projector methods)")
    return None


#: the QP's torque bounds stay this far inside the effort limits [Nm], so that the
#: solver's tolerance never shows as a saturated step
BOUND_MARGIN = 1e-6


def effort_bound(problem: Problem) -> np.ndarray | None:
    """The torque bound of the QPs (effort limits less BOUND_MARGIN), None without limits."""
    eff = getattr(problem.robot, "effort", None)
    if not problem.torque_limits or eff is None or not np.all(np.isfinite(eff)) or np.any(np.asarray(eff) <= 0):
        return None
    return np.asarray(eff, dtype=float) - BOUND_MARGIN


def bounds(problem: Problem, state: State, e: np.ndarray | None = None) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Bounds on u (tau - g, or tau without gravity compensation) from the robot's effort
    limits (None where it has none); ``e``: :func:`effort_bound` computed once per run.
    tau_mu, added by the runner after the method, is not inside them: the plant clips it."""
    if e is None:
        e = effort_bound(problem)
    if e is None:
        return None, None
    if not problem.gravity_compensation:  # u is the whole commanded torque
        return -e, e.copy()
    return -e - state.g, e - state.g


class BoundChanges:
    """Steps where the set of torque bounds active at the solution changes (the QPs' other
    active set), and the steps with any bound active."""

    def __init__(self, n: int) -> None:
        self.prev: np.ndarray | None = None
        self.changes = 0
        self.steps = 0

    def update(self, u: np.ndarray, lo: np.ndarray | None, hi: np.ndarray | None) -> None:
        if lo is None:
            return
        tol = 1e-7 * (1.0 + np.abs(hi - lo))
        now = (u - lo <= tol) | (hi - u <= tol)
        if self.prev is not None and np.any(now != self.prev):
            self.changes += 1
        self.steps += bool(now.any())
        self.prev = now

    def summary(self) -> dict:
        return {"bound_set_changes": self.changes, "bound_active_steps": self.steps}


def active_changes(prev: np.ndarray | None, now: np.ndarray, changes: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Count active-set changes per task (in place) and return ``now`` as the next ``prev``."""
    if prev is not None:
        changes += prev != now
    steps += now
    return now.copy()



__all__ = ["ACTIVE_TOL", "BOUND_MARGIN", "EPS_ABS", "HQP", "QPError", "QPStep", "Row", "Solution", "active_changes",
           "BoundChanges", "barrier_refusal", "barrier_row", "bounds", "entry_rows", "level_groups", "task_row"]
