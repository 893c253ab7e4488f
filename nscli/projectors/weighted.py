"""``weighted``: one QP with soft priorities (the TSID / Pink / mink formulation).

With the task rows and constraint barriers of :mod:`nscli.projectors.qp` (each
compliance as the task acceleration it produces alone, each unilateral constraint as a
damped barrier on its acceleration, torque limits as bounds):

.. math::  \\min_u \\sum_i w_i \\lVert A_i u - b_i \\rVert^2 + \\rho\\, s\\, u^T M^{-1} u
           \\quad \\text{s.t.}\\quad C_c u \\ge d_c \\ \\forall c, \\qquad lo \\le u \\le hi,

where every constraint is hard (whatever its level), s the mean diagonal of the cost's
Hessian and rho = ``qp_regularization``. Where the hard constraints cannot all be met
(torque bounds against barriers), they are relaxed by slacks weighted 1e6 and the step is
counted in ``metrics.method.infeasible_steps``.

**Weights** (``weights: {task: w}``, else by level): the step's regular levels ranked from
the highest (rank 1; under a schedule the stack of the step, so a swap or move swaps the
weights), w = ``weight_ratio`` ** (rank - 1); tasks sharing a level keep their own weights with ``weight_ratio`` 1e-3 by
default: 1, 1e-3, 1e-6, ... (TSID's examples weigh the posture 1e-3 below the end
effector). Measured (docs/findings.md): with 0.1 the Panda's posture task, whose
accelerations on the light wrist joints are large, wins over the TCP task on panda_table
(TCP error 0.32 m of 0.3 m commanded, the arm runs into joint 4's end stop); 1e-3 tracks
(0.066 m), 1e-5 is indistinguishable from ``hqp``. Equal weights across task units
(m/s^2 vs rad/s^2) are what TSID's users write too.

**Level torques and leaks** (for the metrics): a weighted QP has no level torques of its
own. The torque of level k is defined as u_{<=k} - u_{<=k-1}, with u_{<=k} the solution of
the same QP keeping only the regular levels down to k (every constraint kept), so that the
leak of level k, J_k M^-1 (u - u_{<=k}), is exactly what the lower-weighted tasks do to its
acceleration. These extra solves (one per regular level) are diagnostics: with
``diagnostics: false`` they are skipped (leaks then nan, every torque on the first task);
``nscli bench`` times both.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from ..reader import Reader
from ..state import State
from ..tasks.base import TaskEval
from .base import LevelsOut, Method, Problem, Resolver
from .hierarchy import _pinv_t_times
from .qp import (
    EPS_ABS,
    SOLVERS,
    BoundChanges,
    LevelQP,
    QPError,
    QPStep,
    Row,
    active_changes,
    barrier_refusal,
    bounds,
    effort_bound,
    entry_rows,
)

#: weight of the slacks where the hard constraints are infeasible
SLACK_WEIGHT = 1e6


class WeightedQP(Method):
    name = "weighted"
    description = "one QP, tasks as weighted costs (w = weight_ratio^(rank-1), 1e-3), constraints as hard barriers"
    keys = frozenset({"qp_regularization", "qp_solver", "weights", "weight_ratio", "diagnostics"})
    diagnostics = frozenset({"leak_acc", "leak_force"})
    blends_schedule = False

    def __init__(self, regularization: float = 1e-9, weights: dict[str, float] | None = None,
                 weight_ratio: float = 1e-3, diagnostics: bool = True, solver: str = "daqp") -> None:
        self.regularization = float(regularization)
        self.weights = dict(weights or {})
        self.weight_ratio = float(weight_ratio)
        self.with_diagnostics = bool(diagnostics)
        self.solver = solver

    @classmethod
    def from_node(cls, node: dict, rd: Reader, path: str, shape: str) -> WeightedQP:
        return cls(rd.number(node, "qp_regularization", path, 1e-9, positive=True), parse_weights(node, rd, path),
                   rd.number(node, "weight_ratio", path, 1e-3, positive=True),
                   rd.boolean(node, "diagnostics", path, True),
                   rd.choice(node, "qp_solver", path, list(SOLVERS), "daqp"))

    @property
    def splits_torque(self) -> bool:
        return self.with_diagnostics  # the prefix solves split it; without them all is on one row

    def refusal(self, sc) -> tuple[str, str] | None:
        return unknown_weight(self.weights, sc) or barrier_refusal(self.name, sc)

    def resolver(self, problem: Problem) -> WeightedResolver:
        return WeightedResolver(problem, self)  # weights' task names checked at load (refusal)


def parse_weights(node: dict, rd: Reader, path: str) -> dict[str, float]:
    """``weights: {task: w}`` of a ``projector:`` node (positive numbers), {} by default."""
    raw = rd.get(node, "weights", path, {})
    wpath = f"{path}.weights"
    if not isinstance(raw, dict):
        rd.fail(wpath, f"must be a mapping of task names to positive weights, not {type(raw).__name__}")
    return {str(k): rd.number(raw, k, wpath, positive=True) for k in raw}


def unknown_weight(weights: dict[str, float], sc) -> tuple[str, str] | None:
    """(key path, why) for a weight naming no task of ``sc``, else None."""
    names = [t.name for t in sc.tasks]
    for k in weights:
        if k not in names:
            return "projector.weights", f"{k!r} is not a task; tasks: {', '.join(names)}"
    return None


class TaskWeighting(Protocol):
    """The weights of a method that weighs its tasks (weighted, tsid)."""

    weights: dict[str, float]  # task name -> w
    weight_ratio: float  # w of the regular levels below the first: weight_ratio ** rank


def task_weights(problem: Problem, method: TaskWeighting) -> np.ndarray:
    """w_i of every task (constraints: 0, they are hard)."""
    reg_levels = sorted({lv for t, lv in zip(problem.tasks, problem.levels) if not t.is_constraint})
    rank = {lv: k for k, lv in enumerate(reg_levels)}
    w = np.zeros(len(problem.tasks))
    for i, (t, lv) in enumerate(zip(problem.tasks, problem.levels)):
        if not t.is_constraint:
            w[i] = method.weights.get(t.name, method.weight_ratio ** rank[lv])
    return w


class WeightedResolver(Resolver):
    def __init__(self, problem: Problem, method: WeightedQP) -> None:
        self.p = problem
        self.tasks = problem.tasks
        self.n = problem.robot.nv
        self.rho = method.regularization
        self.method = method
        self.w = task_weights(problem, method)  # of the fixed stack (metrics.method.weights)
        self.bounds_seen = BoundChanges(self.n)
        self.diag = method.with_diagnostics
        self.solver = SOLVERS[method.solver]
        self.step = QPStep(problem)
        self.effort = effort_bound(problem)
        self._qps: dict[tuple, LevelQP] = {}
        self.prev_active: np.ndarray | None = None
        self.changes = np.zeros(len(self.tasks), dtype=np.int64)
        self.active_steps = np.zeros(len(self.tasks), dtype=np.int64)
        self.steps = 0
        self.qp_steps = 0
        self.infeasible = 0

    def _solve(self, key, costs: list[tuple[float, Row]], cons: list[Row], Minv, lo, hi) -> tuple[np.ndarray, bool]:
        """argmin of the weighted costs under the hard constraints; (u, used a QP)."""
        n = self.n
        H = np.zeros((n, n))
        g = np.zeros(n)
        for w, row in costs:
            H += w * (row.A.T @ row.A)
            g -= w * (row.A.T @ row.b)
        s = float(np.trace(H)) / n if costs else 1.0
        H += self.rho * (s if s > 0 else 1.0) * Minv
        u = np.linalg.solve(H, -g)
        ok = all(np.all(c.A @ u >= c.b) for c in cons)
        if ok and (lo is None or (np.all(u >= lo) and np.all(u <= hi))):
            return u, False
        C = np.vstack([c.A for c in cons]) if cons else np.zeros((0, n))
        d = np.concatenate([c.b for c in cons]) if cons else np.zeros(0)
        lbox = lo if lo is not None else np.full(n, -np.inf)
        ubox = hi if hi is not None else np.full(n, np.inf)
        qp = self._qp(key, n, C.shape[0])
        x, st = qp.solve(H, g, np.zeros((0, n)), np.zeros(0), C, d, np.full(C.shape[0], np.inf), lbox, ubox)
        if st == "solved":
            return x, True
        if st != "infeasible":
            raise QPError(f"weighted: the QP was not solved ({st})")
        # slack version: C u + v >= d, v >= 0, SLACK_WEIGHT ||v||^2
        m = C.shape[0]
        N = n + m
        Hs = np.zeros((N, N))
        Hs[:n, :n] = H
        Hs[n:, n:] = SLACK_WEIGHT * np.eye(m)
        gs = np.concatenate([g, np.zeros(m)])
        Cs = np.hstack([C, np.eye(m)])
        x, st = self._qp(key + ("slack",), N, m).solve(
            Hs, gs, np.zeros((0, N)), np.zeros(0), Cs, d, np.full(m, np.inf),
            np.concatenate([lbox, np.zeros(m)]), np.concatenate([ubox, np.full(m, np.inf)]))
        if st != "solved":
            raise QPError(f"weighted: the slack QP was not solved ({st})")
        if key == ("main",):
            self.infeasible += 1
        return x[:n], True

    def _qp(self, key, n, n_in):
        qp = self._qps.get(key)
        if qp is None or (qp.n, qp.n_in) != (n, n_in):
            qp = self._qps[key] = self.solver(n, 0, n_in)
        return qp

    def _step_costs(self, rows, evals) -> list[tuple[Sequence[int], list[tuple[float, Row]]]]:
        """Per regular level of the step (priority order): its tasks and one weighted cost row
        block per task (tasks sharing a level keep their own weights). The rank, and so the
        default weight, is the level's place among the step's regular levels: under a
        schedule a swap or move changes it."""
        out: list[tuple[Sequence[int], list[tuple[float, Row]]]] = []
        for rank, (row, ts) in enumerate((r, t) for r, t in rows if not r.inequality):
            costs, a = [], 0
            for i in ts:
                m = evals[i].J.shape[0]
                w = self.method.weights.get(self.tasks[i].name, self.method.weight_ratio ** rank)
                costs.append((float(w), Row(row.A[a:a + m], row.b[a:a + m], False)))
                a += m
            out.append((list(ts), costs))
        return out

    def solve(self, state: State, evals: list[TaskEval], stack, out: LevelsOut) -> LevelsOut:
        rows = entry_rows(self.step, state, evals, stack, self.p.levels)
        Minv = self.step.Minv
        lo, hi = bounds(self.p, state, self.effort)
        cons = [row for row, _ in rows if row.inequality]
        levels = self._step_costs(rows, evals)
        costs = [c for _, cs in levels for c in cs]
        u, used = self._solve(("main",), costs, cons, Minv, lo, hi)
        self.steps += 1
        self.qp_steps += used
        tau, raw = out.tau, out.tau_raw
        tau[...] = 0.0
        for i, ev in enumerate(evals):
            raw[i] = ev.J.T @ ev.F
        if self.diag and levels:
            prev = np.zeros(self.n)
            upto: list[tuple[float, Row]] = []
            for k, (ts, cs) in enumerate(levels):
                upto = upto + cs
                uk = u if k == len(levels) - 1 else self._solve(("prefix", k), upto, cons, Minv, lo, hi)[0]
                tau[ts[0]] += uk - prev
                below = u - uk
                for i in ts:
                    J = evals[i].J
                    out.leak_acc[i] = float(np.linalg.norm(J @ (Minv @ below)))
                    out.leak_force[i] = float(np.linalg.norm(_pinv_t_times(J, below)))
                prev = uk
        else:
            tau[levels[0][0][0] if levels else 0] += u
            out.leak_acc[...] = np.nan
            out.leak_force[...] = np.nan
        for row, ts in rows:  # constraints: no torque of their own, no leak (hard rows)
            if row.inequality:
                for i in ts:
                    out.leak_acc[i] = np.nan
                    out.leak_force[i] = np.nan
        active = np.zeros(len(self.tasks), dtype=bool)
        for row, ts in rows:
            if row.inequality:
                s = row.A @ u - row.b
                scale = np.sqrt(np.einsum("ij,ij->i", row.A, row.A)) * (np.abs(u).max() + 1.0)
                for j, i in enumerate(ts):
                    active[i] = bool(s[j] <= 1e-7 * scale[j])
        self.prev_active = active_changes(self.prev_active, active, self.changes, self.active_steps)
        self.bounds_seen.update(u, lo, hi)
        return out

    def summary(self) -> dict[str, Any]:
        names = [t.name for t in self.tasks]
        cons = [i for i, t in enumerate(self.tasks) if t.is_constraint]
        out = {
            "weights": {names[i]: float(self.w[i]) for i in range(len(names)) if not self.tasks[i].is_constraint},
            "active_set_changes": int(self.changes[cons].sum()) if cons else None,
            "active_set_changes_per_constraint": {names[i]: int(self.changes[i]) for i in cons},
            "time_active_steps": {names[i]: int(self.active_steps[i]) for i in cons},
            **self.bounds_seen.summary(),
            "qp_steps_fraction": self.qp_steps / max(1, self.steps),
            "infeasible_steps": int(self.infeasible),
        }
        if self.method.solver == "proxsuite":
            out["eps_abs"] = EPS_ABS
        return out


__all__ = ["WeightedQP", "WeightedResolver", "parse_weights", "task_weights", "unknown_weight"]
