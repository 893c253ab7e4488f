"""``soft_sum``: soft priorities, no projection: a whole resolver of its own.

Every task acts with its unprojected torque, scaled by a weight that falls by
``ratio`` per level,

.. math::  \\tau = \\sum_i w_i J_i^T F_i,\\qquad w_i = p_i\\, \\rho^{\\ell_i - 1}

(level l_i from 1, presence p_i under a schedule). It is the usual soft-priority baseline
(a weighted sum of task torques instead of a strict hierarchy), implemented on nscli's
method interface rather than as an activation rule: it defines the priority leak (what
the lower levels' torques do to a task, the same formula as the hierarchy's) but no
activations, so ``activation`` and ``activation_min`` are recorded as undefined (nan) and
the metrics derived from them are null.

Scenario key (``projector:``): ``ratio`` in (0, 1] (default 0.1).
"""

from __future__ import annotations

import numpy as np

from nscli.projectors.base import LevelsOut, Method, Problem, Resolver


class SoftSum(Method):
    name = "soft_sum"
    description = "soft priorities: tau = sum_i ratio^(level-1) J_i^T F_i, no projection (example plugin)"
    keys = frozenset({"ratio"})
    diagnostics = frozenset({"leak_acc", "leak_force"})

    def __init__(self, ratio: float = 0.1) -> None:
        self.ratio = float(ratio)

    @classmethod
    def from_node(cls, node, rd, path, shape):
        r = rd.number(node, "ratio", path, 0.1, positive=True)
        if r > 1.0:
            rd.fail(f"{path}.ratio", f"must be in (0, 1] (weight of a level relative to the one above), got {r!r}")
        return cls(r)

    def resolver(self, problem: Problem) -> Resolver:
        return _Weighted(problem, self.ratio)


class _Weighted(Resolver):
    def __init__(self, problem: Problem, ratio: float) -> None:
        self.problem = problem
        self.ratio = ratio
        self.r = len(problem.tasks)
        self.smallest = 1.0

    def solve(self, state, evals, stack, out: LevelsOut) -> LevelsOut:
        r = self.r
        entries = self.problem.stack(stack)  # (task, presence, level): fixed levels, or a schedule's stack
        level = [0] * r
        tau, raw = out.tau, out.tau_raw
        tau[...] = 0.0
        for i in range(r):
            raw[i] = evals[i].J.T @ evals[i].F
        for i, p, lv in entries:  # a task standing twice (a move) takes the level of its last entry
            level[i] = lv
            w = p * self.ratio ** (lv - 1)
            tau[i] += w * raw[i]
            self.smallest = min(self.smallest, w) if w > 0.0 else self.smallest
        present = {i for i, _, _ in entries}
        for i in range(r):  # leak: the torque of the tasks on lower levels, seen by task i
            below = sum((tau[k] for k in present if level[k] > level[i]), np.zeros(state.n))
            J = evals[i].J
            out.leak_acc[i] = float(np.linalg.norm(J @ state.minv_times(below))) if i in present else 0.0
            A = J @ J.T
            out.leak_force[i] = float(np.linalg.norm(np.linalg.lstsq(A, J @ below, rcond=None)[0])) if i in present else 0.0
        return out

    def summary(self):
        return {"weight_min": self.smallest}  # the smallest weight a present task had
