"""``hqp``: a strict hierarchy of quadratic programs on the scenario's own stack.

The formulation (task rows, constraint barriers, torque bounds, the lexicographic levels
and their regularization) is in :mod:`nscli.projectors.qp`; this module maps a scenario's
stack onto it and reports what the metrics need.

- Levels are the scenario's levels (tasks with equal ``level`` share one: their rows are
  stacked; the level's torque is reported on its first task). A level holding both
  constraints and regular tasks is solved as two consecutive levels, the inequalities first.
- Under a schedule, classical stacks switch at an event's start (``blends_schedule`` is
  False): entries of presence 0 are left out, the others are levels of their own.
- Diagnostics: the leak of each level, J_i M^-1 sum_{k below} tau_k, and its force form
  J_i^{+T} sum_{k below} tau_k, as for the projectors, from the level torques
  tau_k = u_k - u_{k-1}. There is no activation a(z) (gate, act_min: recorded as nan,
  their metrics null); in its place ``metrics.method`` reports the active-set changes of
  each constraint (steps where its barrier starts or stops binding), the leak of each
  constraint while it binds (not zero: an inequality level is strict one way only, the
  lower levels may move z to its feasible side but never past the bound) and the QP effort.
- ``coriolis_compensation`` (tau_mu) is added by the runner on top, as for every method.

Scenario keys (``projector:``): ``qp_regularization`` rho (default 1e-9, relative to each
level's scale), see :mod:`nscli.projectors.qp`; ``qp_solver``: ``daqp`` (default; dual
active set, exact at the optimum) or ``proxsuite`` (needs the ``qp`` extra; measured
less accurate here: it stops at its iteration limit at rho = 1e-9 and agrees with DAQP
to 4e-4 relative at rho = 1e-6, tests/test_peer_methods.py).

References: Kanoun, Lamiraux, Wieber, "Kinematic control of redundant manipulators:
generalizing the task-priority framework to inequality tasks", IEEE T-RO 2011; Escande,
Mansard, Wieber, "Hierarchical quadratic programming: fast online humanoid-robot motion
generation", IJRR 2014.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..reader import Reader
from ..state import State
from ..tasks.base import TaskEval
from .base import LevelsOut, Method, Problem, Resolver
from .hierarchy import _pinv_t_times
from .qp import HQP, SOLVERS, BoundChanges, barrier_refusal, QPStep, active_changes, bounds, effort_bound, entry_rows


class HierarchicalQP(Method):
    name = "hqp"
    description = "strict hierarchy of QPs (DAQP): compliances as task accelerations, constraints as barriers"
    keys = frozenset({"qp_regularization", "qp_solver"})
    diagnostics = frozenset({"leak_acc", "leak_force"})
    blends_schedule = False

    def __init__(self, regularization: float = 1e-9, solver: str = "daqp") -> None:
        self.regularization = float(regularization)
        self.solver = solver

    @classmethod
    def from_node(cls, node: dict, rd: Reader, path: str, shape: str) -> HierarchicalQP:
        return cls(rd.number(node, "qp_regularization", path, 1e-9, positive=True),
                   rd.choice(node, "qp_solver", path, list(SOLVERS), "daqp"))

    def refusal(self, sc) -> tuple[str, str] | None:
        return barrier_refusal(self.name, sc)

    def resolver(self, problem: Problem) -> HQPResolver:
        return HQPResolver(problem, self.regularization, self.solver)


class HQPResolver(Resolver):
    def __init__(self, problem: Problem, regularization: float, solver: str = "daqp") -> None:
        self.p = problem
        self.tasks = problem.tasks
        self.n = problem.robot.nv
        self.hqp = HQP(self.n, regularization, solver)
        self.step = QPStep(problem)
        self.effort = effort_bound(problem)
        self.prev_active: np.ndarray | None = None
        self.changes = np.zeros(len(self.tasks), dtype=np.int64)
        self.active_steps = np.zeros(len(self.tasks), dtype=np.int64)
        self.solves: list[int] = []
        self.bounds_seen = BoundChanges(self.n)
        self.leak_active = np.zeros(len(self.tasks))  # max leak of a constraint while its barrier binds

    def solve(self, state: State, evals: list[TaskEval], stack, out: LevelsOut) -> LevelsOut:
        rows = entry_rows(self.step, state, evals, stack, self.p.levels)
        Minv = self.step.Minv
        lo, hi = bounds(self.p, state, self.effort)
        sol = self.hqp.solve([r for r, _ in rows], Minv, lo, hi, state.L)
        self.solves.append(sol.qp_solves)
        r = len(self.tasks)
        tau, raw = out.tau, out.tau_raw
        tau[...] = 0.0
        for i, ev in enumerate(evals):
            raw[i] = ev.J.T @ ev.F
        active = np.zeros(r, dtype=bool)
        for k, (_, tasks_k) in enumerate(rows):
            tau[tasks_k[0]] += sol.levels[k]
            if sol.active[k]:
                active[list(tasks_k)] = True
        # leaks: what the levels below do to each level
        below = np.cumsum(sol.levels[::-1], axis=0)[::-1]
        out.leak_acc[...] = 0.0
        out.leak_force[...] = 0.0
        for k, (_, tasks_k) in enumerate(rows):
            if k + 1 >= len(rows):
                continue
            b = below[k + 1]
            for i in tasks_k:
                J = evals[i].J
                out.leak_acc[i] = float(np.linalg.norm(J @ (Minv @ b)))
                out.leak_force[i] = float(np.linalg.norm(_pinv_t_times(J, b)))
        self.bounds_seen.update(sol.u, lo, hi)
        binding = active & np.isfinite(out.leak_acc)
        self.leak_active[binding] = np.maximum(self.leak_active[binding], out.leak_acc[binding])
        self.prev_active = active_changes(self.prev_active, active, self.changes, self.active_steps)
        return out

    def summary(self) -> dict[str, Any]:
        names = [t.name for t in self.tasks]
        cons = [i for i, t in enumerate(self.tasks) if t.is_constraint]
        s = np.array(self.solves) if self.solves else np.zeros(1)
        return {
            "active_set_changes": int(self.changes[cons].sum()) if cons else None,
            "active_set_changes_per_constraint": {names[i]: int(self.changes[i]) for i in cons},
            "time_active_steps": {names[i]: int(self.active_steps[i]) for i in cons},
            "priority_leak_max_active": {names[i]: float(self.leak_active[i]) for i in cons
                                         if self.active_steps[i] > 0},
            **self.bounds_seen.summary(),
            "qp_solves_per_step_mean": float(s.mean()),
            "qp_steps_fraction": float(np.mean(s > 0)),
        }


__all__ = ["HQPResolver", "HierarchicalQP"]
