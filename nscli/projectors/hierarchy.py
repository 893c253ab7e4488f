"""The task hierarchy with shaped activations: the resolver of every activation-rule method.

An :class:`ActivationRule` is a :class:`~nscli.projectors.base.Method` whose whole
difference from the others is the rule for the activations a_k below (continuous,
discontinuous, dls); its resolver is :class:`Hierarchy`.

Notation: n joints, levels i = 1..r in priority order, task Jacobians J_i (m_i x n),
task forces F_i, inertia M = L L^T.

**Dynamically consistent case (weighting: dynamic, W = M).** In the coordinates
tau~ = L^-1 tau, J~ = J L^-T the metric M^-1 becomes the identity: the acceleration a
torque causes in task i is J_i M^-1 tau = J~_i tau~, and the classical dynamically
consistent projector N_i = I - J_aug^T (J_aug^{M+})^T (2013, eq. (10)-(11)) becomes the
orthogonal projector P~_i = L^-1 N_i L onto the null space of J~_aug,i-1 (2013, eq. (6)).
With ``weighting: identity`` (W = I, 2012 eq. (1)) L = I.

**Activations in a multi-level stack (the papers leave this open; our choice).** We
keep P~_i = B_i B_i^T with a factor B_i (n x n), B_1 = I, and for each level i

1. restrict the level to what the higher levels leave free:  J^_i = J~_i B_i;
2. decompose  J^_i = U S V^T  (thin SVD; for m_i = 1 simply V = J^_i^T / |J^_i|,
   the SVD-free form of 2012 eq. (22));
3. give each singular direction k an activation a_k in [0, 1] by the projector method
   (times the constraint activation a(z) of a unilateral constraint), i.e. the diagonal
   of A_des in N = I - V A_des V^T (2012, eq. (21), (23));
4. lock those directions for the lower levels:
   B_{i+1} = B_i (I - V diag(1 - sqrt(1 - a_k)) V^T),
   so that P~_{i+1} = B_i (I - V A_des V^T) B_i^T.

The torque of level i is tau_i = L P~_i J~_i^T F_i = N_i J_i^T F_i (2013, eq. (12), (21)).
Properties (tested): with all a_k in {0, 1} this is exactly the classical augmented
projector (idempotent, J_aug N_i^T = 0, M^-1 N_i symmetric); P~ stays symmetric with
eigenvalues in [0, 1] for any activations; a level whose directions are all fully
active (a_k = 1) is never disturbed by any lower level, whatever the activations of the
others (J~_i B_j = 0 for all j > i); and P~ is continuous in z and sigma when the
activations are.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Iterator

import numpy as np

from ..kernels import check_mode, lazy
from ..state import State
from ..tasks.base import Task, TaskEval
from .base import LevelsOut, Method, Problem, Resolver

compiled_hierarchy = lazy("hierarchy")  # nscli.kernels.hierarchy, imported at its first use


class ActivationRule(Method):
    """A method that is a rule for the activations a_k of a level's singular directions.

    Every rule shares the algebra of :class:`Hierarchy`; the rules differ only in a_k:

    - ``discontinuous``: a_k = 1 if sigma_k >= epsilon else 0 (2012 eq. (12)); a constraint
      enters the hierarchy (a = 1) as soon as its potential is active.
    - ``dls``: a_k = sigma_k^2 / (sigma_k^2 + lambda), the damped inverse
      J* = J^T (J J^T + lambda I)^-1 of 2012 eq. (7) written as N = I - J^T J*^T;
      constraints switched as in ``discontinuous``.
    - ``continuous``: a_k = a_sigma(sigma_k) * a_z(z), both shaped (2012 eq. (18)-(19), or
      linear): a_z(z) = 1 - N_des(z) for a unilateral constraint (eq. (15), (22)), a_sigma
      for the singular directions of any level (Sec. III-E, A_des(sigma)).
    """

    @abstractmethod
    def gate(self, task: Task, ev: TaskEval) -> float:
        """Activation of a unilateral constraint's direction from z (1 for regular tasks)."""

    @abstractmethod
    def direction_activation(self, sigma: np.ndarray) -> np.ndarray:
        """a_k for singular values ``sigma`` (>= 0) of a restricted Jacobian."""

    @abstractmethod
    def kernel_rule(self) -> tuple[int, tuple[float, ...]]:
        """(code, parameters) of this rule for the compiled hierarchy: a code of
        :mod:`nscli.kernels.hierarchy` (CONTINUOUS, DISCONTINUOUS, DLS) and up to 3 numbers.
        A rule without a code returns (-1, ()): its runs use the numpy hierarchy."""

    def resolver(self, problem: Problem) -> Hierarchy:
        return Hierarchy(problem.tasks, self, problem.dynamic, problem.levels, kernels=problem.kernels)


#: the former name of ActivationRule
Projector = ActivationRule


def binary_gate(task: Task, ev: TaskEval) -> float:
    """1 once a constraint's potential is active (z past ``start``), else 0."""
    act = task.activation
    if act is None:
        return 1.0
    return 1.0 if act.engaged(ev.z) else 0.0


def _directions(Jhat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sigma, V) of a restricted Jacobian; V has one column per singular value."""
    if Jhat.shape[0] == 1:
        s = float(np.sqrt(Jhat[0] @ Jhat[0]))
        if s == 0.0:
            return np.zeros(1), np.zeros((Jhat.shape[1], 1))
        return np.array([s]), (Jhat[0] / s)[:, None]
    _, S, Vt = np.linalg.svd(Jhat, full_matrices=False)
    return S, Vt.T


def _row_offsets(dims: list[int]) -> np.ndarray:
    """Row offsets (int64, len(dims) + 1) of Jacobians with ``dims`` rows stacked in order."""
    return np.concatenate(([0], np.cumsum(dims))).astype(np.int64)


def _pinv_t_times(J: np.ndarray, x: np.ndarray) -> np.ndarray:
    """J^{+T} x = (J J^T)^-1 J x for full row rank J (least squares where it is not)."""
    A = J @ J.T
    b = J @ x
    if A.shape[0] == 1:
        return b / A[0, 0] if A[0, 0] > 1e-300 else np.zeros(1)
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(A, b, rcond=None)[0]


class Hierarchy(Resolver):
    """A prioritized stack of tasks under an activation rule (`levels`: tasks with equal numbers share a level).

    ``kernels``: "compiled" (:mod:`nscli.kernels.hierarchy`) or "numpy" (:meth:`compute_reference`).
    """

    def __init__(self, tasks: list[Task], projector: ActivationRule, dynamic: bool = True,
                 levels: list[int] | None = None, *, kernels: str = "compiled") -> None:
        self.tasks = tasks
        self.projector = projector
        self.dynamic = dynamic
        self.r = len(tasks)
        #: level of each task (non-decreasing); tasks with equal numbers share a level
        self.levels = list(range(1, self.r + 1)) if levels is None else list(levels)
        compiled = check_mode(kernels) == "compiled"
        code, prm = projector.kernel_rule() if compiled else (-1, ())  # the numpy path needs no rule code
        #: compute() runs the compiled kernel (:mod:`nscli.kernels.hierarchy`) unless kernels="numpy"
        self.compiled = compiled and code >= 0
        self._rule = (code, np.array(prm + (0.0,) * (3 - len(prm)), dtype=float))
        self._fixed = (np.arange(self.r), np.ones(self.r), np.array(self.levels))
        self._off = _row_offsets([t.dim for t in tasks])
        self._constraints = [i for i, t in enumerate(tasks) if t.activation is not None]

    def evaluate(self, state: State) -> list[TaskEval]:
        return [t.evaluate(state) for t in self.tasks]

    def _metric(self, state: State) -> tuple[np.ndarray | None, np.ndarray | None]:
        return (state.L, state.Linv) if self.dynamic else (None, None)

    def full_stack(self) -> list[tuple[int, float]]:
        return [(i, 1.0) for i in range(self.r)]

    def _entry_levels(self, stack: list[tuple[int, float]] | None) -> list[int]:
        """Level of each stack entry: the tasks' levels for the fixed stack; under a schedule
        every entry is a level of its own (shared levels and schedules are not combined)."""
        return list(self.levels) if stack is None else list(range(len(stack)))

    def factors(self, state: State, evals: list[TaskEval], stack: list[tuple[int, float]] | None = None
                ) -> Iterator[tuple[int, int, float, np.ndarray, np.ndarray, float, np.ndarray]]:
        """Yield (entry, task index, presence, B, J~, gate, a) per stack entry (the algorithm above).

        ``stack`` lists (task index, presence p) from the highest level down (default: every
        task once, p = 1); an entry's direction activations are p a_k (:mod:`nscli.schedule`).
        Tasks that share a level are projected by the same B (that of the level's start:
        they do not project each other); their directions are locked one task after the
        other, so the levels below see the span of all of them.
        """
        n = state.n
        L, Linv = self._metric(state)
        B = np.eye(n)
        B_level = B
        prev_level = None
        lv = self._entry_levels(stack)
        stack = self.full_stack() if stack is None else stack
        last = len(stack) - 1
        for e, (i, p) in enumerate(stack):
            task, ev = self.tasks[i], evals[i]
            if lv[e] != prev_level:
                B_level, prev_level = B, lv[e]
            Jt = ev.J if Linv is None else ev.J @ Linv.T
            gate = self.projector.gate(task, ev)
            if e == last:  # nothing below: its directions lock nothing, no decomposition needed
                yield e, i, p, B_level, Jt, gate, np.full(ev.J.shape[0], gate)
                break
            sigma, V = _directions(Jt @ B)
            a = self.projector.direction_activation(sigma) * gate
            a[sigma == 0.0] = 0.0
            yield e, i, p, B_level, Jt, gate, a
            c = 1.0 - np.sqrt(np.clip(1.0 - p * a, 0.0, 1.0))
            if np.any(c):
                B = B - ((B @ V) * c) @ V.T

    def compute(self, state: State, evals: list[TaskEval], stack: list[tuple[int, float]] | None = None,
                out: LevelsOut | None = None) -> LevelsOut:
        """Torques and diagnostics per *task* (a task standing twice in the stack sums).

        ``out``: arrays to write the result into (e.g. rows of a run's time series); the
        compiled kernel writes in place, the reference copies.
        """
        if self.compiled:
            return self._compute_compiled(state, evals, stack, out)
        res = self.compute_reference(state, evals, stack)
        if out is None:
            return res
        for dst, src in zip(out, res):
            dst[...] = src
        return out

    solve = compute  # the Resolver interface (same call, no extra frame per step)

    def _compute_compiled(self, state: State, evals: list[TaskEval], stack: list[tuple[int, float]] | None,
                          out: LevelsOut | None) -> LevelsOut:
        r, n = self.r, state.n
        J = np.concatenate([ev.J for ev in evals])
        F = np.concatenate([ev.F for ev in evals])
        off = self._off
        if J.shape[0] != off[-1]:  # a task's J is (dim, n) by contract; recover if one is not
            off = _row_offsets([ev.J.shape[0] for ev in evals])
        gates = np.ones(r)  # regular tasks: 1 under every projector
        proj = self.projector
        for i in self._constraints:
            gates[i] = proj.gate(self.tasks[i], evals[i])
        if stack is None:
            st = self._fixed
        else:
            st = (np.array([i for i, _ in stack], dtype=np.int64), np.array([p for _, p in stack], dtype=float),
                  np.arange(len(stack)))
        if out is None:
            out = LevelsOut(np.empty((r, n)), np.empty((r, n)), np.empty(r), np.empty(r), np.empty(r), np.empty(r))
        compiled_hierarchy.levels(J, off, F, gates, st[0], st[1], st[2], state.L, state.Linv, self.dynamic,
                                  self._rule[0], self._rule[1], *out)
        return out

    def compute_reference(self, state: State, evals: list[TaskEval],
                          stack: list[tuple[int, float]] | None = None) -> LevelsOut:
        """The numpy definition of :meth:`compute` (kernels="numpy")."""
        r, n = self.r, state.n
        L, _ = self._metric(state)
        given = stack
        stack = self.full_stack() if stack is None else stack
        m = len(stack)
        ent_t = np.zeros((m, n))  # per stack entry, tilde coordinates
        Jts: dict[int, np.ndarray] = {}
        gate = np.zeros(r)
        act_min = np.zeros(r)
        raw = np.zeros((r, n))
        primary: dict[int, tuple[int, float]] = {}
        for e, i, p, B, Jt, g, a in self.factors(state, evals, given):
            f = Jt.T @ evals[i].F
            ent_t[e] = p * (B @ (B.T @ f))
            Jts[i] = Jt
            if i not in primary or p > primary[i][1]:
                primary[i] = (e, p)
                gate[i] = g
                act_min[i] = p * (float(a.min()) if a.size else 1.0)
            raw[i] = evals[i].J.T @ evals[i].F
        ent = ent_t if L is None else ent_t @ L.T
        tau_t = np.zeros((r, n))
        tau = np.zeros((r, n))
        for e, (i, _) in enumerate(stack):
            tau_t[i] += ent_t[e]
            tau[i] += ent[e]
        # leaks: what the entries of *other* tasks below a task's (primary) entry do to it
        below_t = np.cumsum(ent_t[::-1], axis=0)[::-1]  # below_t[e] = sum of entries e..m-1
        below = np.cumsum(ent[::-1], axis=0)[::-1]
        leak_acc = np.zeros(r)
        leak_force = np.zeros(r)
        lv = self._entry_levels(given)
        for i, (e, _) in primary.items():
            f0 = e + 1  # first entry on a lower level
            while f0 < m and lv[f0] == lv[e]:
                f0 += 1
            if f0 >= m:
                continue
            J = evals[i].J
            bt, bq = below_t[f0], below[f0]
            own = [f for f in range(f0, m) if stack[f][0] == i]  # its other copy (during a move)
            if own:
                bt = bt - ent_t[own].sum(axis=0)
                bq = bq - ent[own].sum(axis=0)
            leak_acc[i] = float(np.linalg.norm(Jts[i] @ bt if L is not None else J @ state.minv_times(bq)))
            leak_force[i] = float(np.linalg.norm(_pinv_t_times(J, bq)))
        return LevelsOut(tau, raw, gate, act_min, leak_acc, leak_force)

    def projectors(self, state: State, evals: list[TaskEval],
                   stack: list[tuple[int, float]] | None = None) -> list[np.ndarray]:
        """The torque projectors N_e per stack entry (tau_e = p N_e J^T F), for tests and plots."""
        L, Linv = self._metric(state)
        out = []
        for _, _, _, B, _, _, _ in self.factors(state, evals, stack):
            P = B @ B.T
            out.append(P if L is None else L @ P @ Linv)
        return out
