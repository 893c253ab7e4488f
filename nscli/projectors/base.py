"""The method interface: what the control loop needs from a method, whatever its algebra.

A *method* (``projector.method`` of a scenario, ``--method``) turns the task evaluations
of one control step into the torque of each level. The loop (:mod:`nscli.runner`) knows
only this interface:

1. :class:`Method` - the method's parameters, parsed and validated from the scenario's
   ``projector:`` node by :meth:`Method.from_node` (its own keys, key-path errors); its
   ``name`` and ``description`` (``nscli list methods``).
2. :meth:`Method.resolver` - called once per run with the :class:`Problem` (tasks,
   levels, weighting, kernel mode, robot, dt, schedule); returns a :class:`Resolver`,
   which holds whatever the method keeps between steps.
3. :meth:`Resolver.solve` - called every step with the :class:`~nscli.state.State`
   (q, q', M, L, L^-1, g, h = C q' + g, Jacobians) and one
   :class:`~nscli.tasks.base.TaskEval` per task (J, F, x - x_d, V, z, z'), and the
   stack of the step (task index, presence) under a schedule; writes the
   :class:`LevelsOut` of the step.

The shipped methods are *activation rules* inside one resolver, the multi-level
hierarchy of :mod:`nscli.projectors.hierarchy` (2012/2013); a method may instead be a
whole resolver of its own (a QP hierarchy, a user's controller). ``diagnostics`` says
which of the per-level diagnostics it computes; the others are recorded as nan and the
metrics derived from them are null ("not defined for this method"), never 0.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from ..reader import Reader
    from ..robot import RobotModel
    from ..scenario import Scenario
    from ..schedule import Schedule
    from ..state import State
    from ..tasks.base import Task, TaskEval

#: the per-level diagnostics of LevelsOut besides the torques
DIAGNOSTICS = frozenset({"gate", "act_min", "leak_acc", "leak_force"})


class LevelsOut(NamedTuple):
    """Per-task results of one control step (arrays of length r, or (r, n)); rows of the run's series.

    A task standing twice in the stack (during a schedule's move or swap) sums its entries.
    """

    tau: np.ndarray  # (r, n) torque of each task's level, as applied [Nm]
    tau_raw: np.ndarray  # (r, n) unprojected J_i^T F_i [Nm]
    gate: np.ndarray  # (r,) constraint activation used, in [0, 1] (1 for regular tasks)
    act_min: np.ndarray  # (r,) smallest activation of the level's directions, in [0, 1]
    leak_acc: np.ndarray  # (r,) ||J_i M^-1 sum_{k>i} tau_k|| [m/s^2 or rad/s^2]: the lower levels' effect on it
    leak_force: np.ndarray  # (r,) ||J_i^{+T} sum_{k>i} tau_k|| [N or Nm], 2012 Fig. 6


class Problem(NamedTuple):
    """What a method's resolver is built for: one run's structure (fixed during the run).

    ``tasks[i]`` gives each task's parameters: ``is_constraint``, ``dim``, ``K`` and ``D``
    (regular tasks: (m,) diagonal gains; constraints: scalars), ``activation`` (start, full,
    shape) of a constraint, and ``jacobian(state)`` / ``drift(state)`` (J' q') on demand.
    """

    tasks: list[Task]
    levels: list[int]  # level of each task, non-decreasing from 1; equal numbers share a level
    dynamic: bool  # projector.weighting: dynamic (W = M) or identity (W = I)
    kernels: str  # "compiled" | "numpy": the run's kernel mode
    robot: RobotModel
    dt: float  # [s] control step
    schedule: Schedule | None = None  # timed/triggered events (the stack per step comes with solve)
    torque_limits: bool = True  # sim.torque_limits: the plant saturates at the robot's effort limits
    gravity_compensation: bool = True  # controller.gravity_compensation: the runner adds g(q) to the levels' sum

    @property
    def regular(self) -> list[int]:
        """Indices of the regular tasks (compliances)."""
        return [i for i, t in enumerate(self.tasks) if not t.is_constraint]

    @property
    def constraints(self) -> list[int]:
        """Indices of the unilateral constraints."""
        return [i for i, t in enumerate(self.tasks) if t.is_constraint]

    def stack(self, stack: list[tuple[int, float]] | None) -> list[tuple[int, float, int]]:
        """(task index, presence, level) of a step's stack: the fixed hierarchy for None (every
        task at its level, p = 1), else each entry of a schedule's stack a level of its own."""
        if stack is None:
            return [(i, 1.0, lv) for i, lv in enumerate(self.levels)]
        return [(i, p, e + 1) for e, (i, p) in enumerate(stack)]


class Resolver(ABC):
    """A method's per-run object: one ``solve`` per control step."""

    @abstractmethod
    def solve(self, state: State, evals: list[TaskEval], stack: list[tuple[int, float]] | None,
              out: LevelsOut) -> LevelsOut:
        """Write the step's torques and diagnostics into ``out`` (and return it).

        ``stack``: None for the fixed hierarchy (every task once, presence 1, at its level),
        else (task index, presence p in [0, 1]) from the highest level down under a schedule;
        an entry's torque and the activations it takes from the levels below are scaled by p.
        Fill ``out.tau`` and ``out.tau_raw`` always, and the diagnostics the method declares.
        """

    def summary(self) -> dict[str, Any]:
        """Method-specific metrics of the finished run (``metrics.method``), e.g. active-set changes."""
        return {}


class Method(ABC):
    """A method: its parameters (from the ``projector:`` node) and a factory of resolvers."""

    #: ``projector.method`` / ``--method`` name (unique among shipped and plugin methods)
    name: ClassVar[str] = ""
    #: one line for ``nscli list methods``
    description: ClassVar[str] = ""
    #: the method's own keys of the ``projector:`` node (besides method, weighting, shape)
    keys: ClassVar[frozenset[str]] = frozenset()
    #: per-level diagnostics of LevelsOut it computes (others are recorded as nan: undefined)
    diagnostics: ClassVar[frozenset[str]] = DIAGNOSTICS
    #: schedule transitions blended over their window (True) or switched at their start (False)
    blends_schedule: ClassVar[bool] = False
    #: its torques already compensate C(q, q') q' (an inverse dynamics): the runner adds no tau_mu
    compensates_coriolis: ClassVar[bool] = False
    #: run by ``compare``, ``sweep`` and suite entries that name no methods (the default set);
    #: False: only when named (a method that needs something beyond nscli's own install, as
    #: ``tsid`` its separate environment). Only shipped methods are in the default set: a
    #: plugin method runs when named, whatever it says here (installing a plugin must not
    #: change the runs of a suite or the columns of a comparison)
    in_default_set: ClassVar[bool] = True

    @classmethod
    @abstractmethod
    def from_node(cls, node: dict[str, Any], rd: Reader, path: str, shape: str) -> Method:
        """Parse and validate the method's keys of the ``projector:`` node at ``path``.

        Every method parses the node (with defaults for all its keys), not only the chosen
        one: ``compare`` runs each method on the same file, so each method's keys are
        checked and resolved whichever is selected. ``shape``: projector.shape.
        """

    @classmethod
    def unavailable(cls) -> str | None:
        """Why this method cannot run on this machine, in one short line, else None.

        For a method that needs something beyond nscli's own install that may be absent
        (``tsid``: its separate environment): ``nscli check`` reports the suite's runs of such
        a method as *skipped* with this reason instead of running them (and failing). Only
        the absence of what it needs belongs here, cheaply detected; a broken or
        misconfigured installation is an error of the run. Default: None (always available).
        """
        return None

    def refusal(self, scenario: Scenario) -> tuple[str, str] | None:
        """What of the loaded ``scenario`` this method cannot run: (key path, why), else None.

        Called by the scenario loader for the chosen method, so that ``validate`` and ``run``
        refuse alike (a one-paragraph error naming the file and the key path). Default: None.
        """
        return None

    @property
    def splits_torque(self) -> bool:
        """Whether ``out.tau`` holds each level's own share of the torque (the projected
        torques of a hierarchy). False for a method that solves for the whole torque at
        once and writes it on one row (tsid, weighted without diagnostics): the metrics of
        the split (``projected_torque_rate_max``, ``feasibility_ratio_min``) are then null,
        never the 0 that the empty rows would give."""
        return True

    @abstractmethod
    def resolver(self, problem: Problem) -> Resolver:
        """The per-run resolver of ``problem``."""


__all__ = ["DIAGNOSTICS", "LevelsOut", "Method", "Problem", "Resolver"]
