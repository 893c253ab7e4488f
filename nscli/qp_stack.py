"""The numerical core of the QP-based peer methods (``hqp``, ``weighted``).

Both methods compute the joint torque u = tau - g (gravity compensated as under the
projectors, tau_mu added on top where enabled) from the scenario's own stack, with u as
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

**Torque limits**: -tau_max - g - tau_mu <= u <= tau_max - g - tau_mu (box).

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
satisfies every inequality and bound it is the solution, computed in closed form; the QPs
are solved (proxsuite, dense, warm-started from the previous step) only otherwise.

:func:`weighted` solves one QP: sum_i w_i ||A_i u - b_i||^2 + rho ||u||^2_{M^-1}, the
constraints as hard inequalities (no slack), the bounds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: proxsuite's absolute tolerance (primal and dual residual); the leak of a strict level
#: under ``hqp`` is at this level (tested)
EPS_ABS = 1e-9
#: an inequality row is counted as active when its slack is below this (relative to its scale)
ACTIVE_TOL = 1e-7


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


def _empty(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((0, n)), np.zeros(0)


class HQP:
    """The strict hierarchy of QPs of one run (the level QPs are kept for warm starts)."""

    def __init__(self, n: int, regularization: float = 1e-9) -> None:
        self.n = n
        self.rho = float(regularization)
        self._qps: dict[tuple, _LevelQP] = {}

    def _qp(self, key: tuple, n: int, n_eq: int, n_in: int) -> _LevelQP:
        qp = self._qps.get(key)
        if qp is None or (qp.n, qp.n_eq, qp.n_in) != (n, n_eq, n_in):
            qp = self._qps[key] = _LevelQP(n, n_eq, n_in)
        return qp

    def solve(self, rows: list[Row], Minv: np.ndarray, lo: np.ndarray | None, hi: np.ndarray | None) -> Solution:
        """Solve the levels ``rows`` (priority order) for u within [lo, hi] (None: no bounds)."""
        n, r = self.n, len(rows)
        cascade = self._cascade(rows, Minv)
        if self._feasible(rows, cascade[-1] if r else np.zeros(n), lo, hi):
            u = cascade[-1] if r else np.zeros(n)
            prev = np.vstack([np.zeros(n)] + cascade) if r else np.zeros((1, n))
            return Solution(u, np.diff(prev, axis=0), self._active(rows, u), 0)
        return self._qp_cascade(rows, Minv, lo, hi)

    def _cascade(self, rows: list[Row], Minv: np.ndarray) -> list[np.ndarray]:
        """Closed-form lexicographic solution with every inequality ignored (u_k per level), in
        the metric M^-1 (min-norm corrections), with the same rho regularization as the QPs."""
        n = self.n
        u = np.zeros(n)
        out = []
        # keep the equality rows of the higher levels: u moves in their M^-1-null space
        E = np.zeros((0, n))
        for row in rows:
            if row.inequality:
                out.append(u.copy())
                continue
            A, b = row.A, row.b
            # min ||A (u + du) - b||^2 + rho s ||du||^2_{M^-1}  s.t. E du = 0
            du = self._lsq_in_null(A, b - A @ u, E, Minv, self.rho * _scale(A))
            u = u + du
            out.append(u.copy())
            E = np.vstack([E, A])
        return out

    @staticmethod
    def _lsq_in_null(A, res, E, Minv, rho) -> np.ndarray:
        """argmin_du ||A du - res||^2 + rho du^T M^-1 du subject to E du = 0 (KKT system)."""
        n = A.shape[1]
        m = E.shape[0]
        H = A.T @ A + rho * Minv
        K = np.zeros((n + m, n + m))
        K[:n, :n] = H
        K[:n, n:] = E.T
        K[n:, :n] = E
        rhs = np.concatenate([A.T @ res, np.zeros(m)])
        sol = np.linalg.lstsq(K, rhs, rcond=None)[0] if m else np.linalg.solve(H, rhs)
        return sol[:n]

    @staticmethod
    def _feasible(rows: list[Row], u: np.ndarray, lo, hi) -> bool:
        for row in rows:
            if row.inequality and np.any(row.A @ u < row.b):
                return False
        if lo is not None and (np.any(u < lo) or np.any(u > hi)):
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

    def _qp_cascade(self, rows: list[Row], Minv: np.ndarray, lo, hi) -> Solution:
        n = self.n
        u = np.zeros(n)
        levels = np.zeros((len(rows), n))
        Eq, eq_b = _empty(n)  # kept equalities: Eq u = eq_b
        In, in_d = _empty(n)  # kept inequalities: In u >= in_d
        lbox = lo if lo is not None else np.full(n, -np.inf)
        ubox = hi if hi is not None else np.full(n, np.inf)
        solves = 0
        for k, row in enumerate(rows):
            if row.inequality:
                u_new, v = self._inequality_level(k, row, u, Minv, Eq, eq_b, In, in_d, lbox, ubox)
                solves += 1 + (v is not None)
                In = np.vstack([In, row.A])
                in_d = np.concatenate([in_d, row.b if v is None else row.b - v])
            else:
                rho = self.rho * _scale(row.A)
                H = row.A.T @ row.A + rho * Minv
                g = -(row.A.T @ row.b + rho * Minv @ u)
                u_new, st = self._qp(("eq", k), n, Eq.shape[0], In.shape[0]).solve(
                    H, g, Eq, eq_b, In, in_d, np.full(In.shape[0], np.inf), lbox, ubox)
                if st != "solved":
                    raise QPError(f"hqp: the QP of level {k + 1} was not solved ({st})")
                solves += 1
                Eq = np.vstack([Eq, row.A])
                eq_b = np.concatenate([eq_b, row.A @ u_new])
            levels[k] = u_new - u
            u = u_new
        return Solution(u, levels, self._active(rows, u), solves)

    def _inequality_level(self, k, row, u, Minv, Eq, eq_b, In, in_d, lbox, ubox):
        """The smallest change of u (metric M^-1) that satisfies the level's inequality and
        every kept row; where no such u exists, the smallest violation v >= 0 (slack QP).
        Returns (u_k, v) with v None when the inequality is met."""
        n, m = self.n, row.A.shape[0]
        C = np.vstack([In, row.A])
        d = np.concatenate([in_d, row.b])
        x, st = self._qp(("in", k), n, Eq.shape[0], C.shape[0]).solve(
            Minv, -(Minv @ u), Eq, eq_b, C, d, np.full(C.shape[0], np.inf), lbox, ubox)
        if st == "solved":
            return x, None
        if st != "infeasible":
            raise QPError(f"hqp: the QP of level {k + 1} was not solved ({st})")
        # variables (u, v): min ||v||^2 + rho ||u - u_prev||^2_{M^-1}  s.t. C u + v >= d, kept rows
        rho = self.rho * _scale(row.A)
        N = n + m
        H = np.zeros((N, N))
        H[:n, :n] = rho * Minv
        H[n:, n:] = np.eye(m)
        g = np.zeros(N)
        g[:n] = -rho * (Minv @ u)
        A_eq = np.hstack([Eq, np.zeros((Eq.shape[0], m))])
        Cs = np.vstack([np.hstack([In, np.zeros((In.shape[0], m))]), np.hstack([row.A, np.eye(m)])])
        x, st = self._qp(("slack", k), N, A_eq.shape[0], Cs.shape[0]).solve(
            H, g, A_eq, eq_b, Cs, d, np.full(Cs.shape[0], np.inf),
            np.concatenate([lbox, np.zeros(m)]), np.concatenate([ubox, np.full(m, np.inf)]))
        if st != "solved":
            raise QPError(f"hqp: the slack QP of level {k + 1} was not solved ({st})")
        return x[:n], np.maximum(x[n:], 0.0)


__all__ = ["ACTIVE_TOL", "EPS_ABS", "HQP", "QPError", "Row", "Solution", "barrier_row", "task_row"]
