"""Task and constraint base classes: what a kind declares, and the shared algebra.

Every level of the hierarchy is a *compliance* (Dietrich et al. 2013, Sec. II, item 2):
a potential V_i(x~_i) on task coordinates x_i = f_i(q) with Jacobian J_i, and damping D_i,
giving the task force

.. math::  F_i = -K_i \\tilde x_i - D_i (\\dot x_i - \\dot x_{i,d}) \\qquad (2013,\\ eq.\\ (20)-(21))

whose joint torque J_i^T F_i the method then resolves. A *unilateral constraint*
(2012, Sec. III) is a 1-D task with an activation variable z: its repulsive potential acts
only once z is past ``start``, and the method decides how strongly its direction is
locked for the lower levels (fully at ``full`` for the continuous method).

**A kind's whole story is its class** (one module per kind, found by
:mod:`nscli.registry`): its ``kind`` name and ``description`` (``nscli list tasks``), its
scenario ``keys`` and :meth:`Task.from_node` (parsing and validation with key-path
errors), :meth:`Task.validate_in_scenario` (checks against the rest of the scenario, e.g.
the initial posture), its units, whether it ``reports_distance``, :meth:`Task.evaluate`,
:meth:`Task.jacobian` and :meth:`Task.target_point` (the recording's target marker).

**Model and data** (the Pinocchio pattern ``model.createData()``): a task object holds
only its parameters, fixed once it is built. Whatever an evaluation needs to keep between
steps (buffers, views of a Pinocchio ``Data``, converted references) lives in a data
object made by :meth:`Task.create_data` for one :class:`~nscli.state.State` and held by
that State (:meth:`State.task_data`). So one task evaluates on several States (tau_mu
evaluates at q and q +- h q'), and tasks copy and pickle to worker processes as plain
parameters.

**Kernel mode**: ``kernels`` ("compiled" or "numpy", :mod:`nscli.kernels`) is a
parameter of the task, chosen when it is built (the scenario loader passes the scenario's
mode); the numpy code beside each compiled call is the definition.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np

from .. import activation as act_mod
from ..activation import Activation
from ..kernels import check_mode, lazy
from ..reader import MISSING, Reader
from ..state import State

if TYPE_CHECKING:
    from ..robot import RobotModel
    from ..trajectory import Reference
    from ..world import Obstacle

#: keys every task node may have besides those of its kind
COMMON_KEYS = frozenset({"name", "kind", "stiffness", "damping", "level"})
FD_DRIFT = 1e-6  # [s] step of the default J' v (Task.drift)
ks = lazy("step")  # nscli.kernels.step, imported at its first use


class TaskEval(NamedTuple):
    """What a task hands to the method at one step.

    Attributes:
        J: task Jacobian, (m, n).
        F: task force, (m,) [N, Nm]: the torque of the level is J^T F before projection.
        error: x - x_d, (m,); for a constraint, how far z is past ``start`` (0 if not).
        potential: V(x~) [J].
        z: activation variable (nan for regular tasks).
        points: (2, 3) nearest points [robot, other] of distance constraints (else None).
        distance: true minimum distance of distance constraints [m] (else nan).
        zdot: z' = J q' (+ the obstacle term of moving obstacles) of a constraint (nan for regular tasks).
    """

    J: np.ndarray
    F: np.ndarray
    error: np.ndarray
    potential: float
    z: float = float("nan")
    points: np.ndarray | None = None
    distance: float = float("nan")
    zdot: float = float("nan")


class Context(NamedTuple):
    """What a kind's :meth:`Task.from_node` may read besides its own node."""

    rd: Reader  # raises ScenarioError with the file and the key path
    path: str  # key path of the node, e.g. "tasks[2]"
    name: str  # the task's name (validated, unique)
    robot: RobotModel
    shape: str  # default activation shape (projector.shape)
    world: list[Obstacle]
    tasks: dict[str, Task]  # tasks built so far (all others for kinds with after_others)
    kernels: str  # kernel mode of the scenario


class ScenarioContext(NamedTuple):
    """What a kind's :meth:`Task.validate_in_scenario` may read: the scenario once every task is built."""

    rd: Reader  # raises ScenarioError with the file and the key path
    path: str  # key path of the task's node, e.g. "tasks[2]"
    robot: RobotModel
    q0: np.ndarray  # initial posture (the scenario's robot.q0), one value per controlled joint
    world: list[Obstacle]
    tasks: dict[str, Task]  # every task of the scenario, by name


class Task(ABC):
    """A task kind of the stack. Parameters are validated by :meth:`from_node`."""

    #: the ``kind:`` of scenario files (unique among shipped and plugin kinds)
    kind: ClassVar[str] = ""
    #: one line for ``nscli list tasks``
    description: ClassVar[str] = ""
    #: the kind's scenario keys besides COMMON_KEYS
    keys: ClassVar[frozenset[str]] = frozenset()
    #: units of x (or z) and of F, e.g. ("m", "N"); see :meth:`units`
    unit: ClassVar[str] = ""
    force_unit: ClassVar[str] = ""
    #: the evaluation fills TaskEval.points and .distance (nearest points, minimum distance)
    reports_distance: ClassVar[bool] = False
    #: from_node refers to other tasks of the scenario and is called after all others are built
    after_others: ClassVar[bool] = False
    #: unilateral constraints carry an :class:`Activation`; regular tasks have None.
    activation: Activation | None = None

    def __init__(self, name: str, dim: int, *, kernels: str = "compiled") -> None:
        self.name = name
        self.dim = dim
        self.kernels = check_mode(kernels)
        #: True when this task evaluates through the compiled kernels (fixed with ``kernels``)
        self.compiled = self.kernels == "compiled"

    @property
    def is_constraint(self) -> bool:
        return self.activation is not None

    @classmethod
    def from_node(cls, node: dict[str, Any], ctx: Context) -> Task:
        """Build the task from its scenario node (keys already checked against COMMON_KEYS | keys).

        Every kind of a scenario defines it; a task built only in code (a test's fake) need not.
        """
        raise NotImplementedError(f"{cls.__name__} cannot be built from a scenario node")

    def validate_in_scenario(self, ctx: ScenarioContext) -> None:
        """Checks of this task against the rest of the scenario (the initial posture, the other
        tasks), made by the loader for every task once all are built; refuse with ``ctx.rd.fail``
        and a key path under ``ctx.path``. Default: none."""

    def target_point(self, data: Any, t: float) -> np.ndarray | None:
        """World position [m] of this task's target at time ``t``, drawn as a marker by the rerun
        recording; ``data``: a Pinocchio Data of the robot's model after
        ``framesForwardKinematics`` at the step's q. None (the default): the task has no marker;
        a task answers None at every step or at none."""
        return None

    def units(self, robot: RobotModel) -> tuple[str, str]:
        """(unit of x or z, unit of F) of this task on ``robot`` (default: the class's)."""
        return self.unit, self.force_unit

    def create_data(self, state: State) -> Any:
        """Per-State buffers of this task (None: it needs none); see the module docstring."""
        return None

    @abstractmethod
    def evaluate(self, state: State) -> TaskEval:
        """Evaluate the task at ``state`` (kinematics already updated)."""

    def jacobian(self, state: State) -> np.ndarray:
        """The task Jacobian d x / d q at ``state``, (dim, n) (tau_mu needs it at displaced States).

        Default: that of :meth:`evaluate`; kinds override it where J alone is cheaper.
        """
        return self.evaluate(state).J

    def drift(self, state: State) -> np.ndarray:
        """J' q' (dim,): the task acceleration at zero joint acceleration, x'' = J q'' + J' q'.

        Default: central difference of J along the motion, (J(q + h q') - J(q - h q')) / (2h) q',
        on two scratch States (h = 1e-6 s); kinds with an analytic drift override it.
        """
        h = FD_DRIFT
        sp, sm = State(state.robot, state.model.gravity.linear, kernels=state.kernels), \
            State(state.robot, state.model.gravity.linear, kernels=state.kernels)
        sp.update(state.t, state.q + h * state.v, state.v, kinematics_only=True)
        sm.update(state.t, state.q - h * state.v, state.v, kinematics_only=True)
        return (self.jacobian(sp) - self.jacobian(sm)) @ state.v / (2.0 * h)


@runtime_checkable
class JacobianRate(Protocol):
    """A kind that gives dJ/dt along q' (optional, for regular tasks): tau_mu (2013 eq. (22))
    then takes its configurations q +- h q' to first order, without kinematics there; if a
    regular task of the stack has none, the runner differences J at q +- h q'."""

    def jacobian_rate(self, state: State) -> np.ndarray:
        """dJ/dt (dim, n) at ``state``, along its q' (the reference held at t)."""
        ...


class Compliance(Task):
    """A regular task with a quadratic potential: F = -K x~ - D (x' - x'_d)."""

    def __init__(self, name: str, dim: int, K: np.ndarray, D: np.ndarray, reference: Reference, *,
                 kernels: str = "compiled") -> None:
        super().__init__(name, dim, kernels=kernels)
        self.K = np.asarray(K, dtype=float)  # (m,) diagonal stiffness
        self.D = np.asarray(D, dtype=float)  # (m,) diagonal damping
        self.reference = reference

    def force(self, err: np.ndarray, xdot_err: np.ndarray) -> tuple[np.ndarray, float]:
        if self.compiled:
            return ks.compliance_force(self.K, self.D, err, xdot_err)
        F = -self.K * err - self.D * xdot_err
        return F, 0.5 * float(err @ (self.K * err))


class UnilateralConstraint(Task):
    """A 1-D constraint with activation variable z and a repulsive spring past ``start``.

    F = -K (z - z_start) - D_eff z'  once z is past start, else 0, where the damping
    ramps in linearly over the transition interval (D_eff = D * s, s in [0, 1] the
    normalized position in [start, full]) so that switching the potential on does not make
    the constraint's own torque jump. The same force law is used under every method, so a
    comparison isolates the method.
    """

    #: direction of the activation when the node gives one end and a slope (None: required)
    default_direction: ClassVar[str | None] = None
    activation: Activation  # a constraint always has one (set by __init__)

    def __init__(self, name: str, activation: Activation, K: float, D: float, *, kernels: str = "compiled") -> None:
        super().__init__(name, 1, kernels=kernels)
        self.activation = activation
        self.K = float(K)
        self.D = float(D)

    def constraint_eval(self, J: np.ndarray, z: float, zdot: float) -> TaskEval:
        act = self.activation
        assert act is not None
        if act.engaged(z):
            dz = z - act.start
            F = -self.K * dz - self.D * act.progress(z) * zdot
            return TaskEval(J, np.array([F]), np.array([dz]), 0.5 * self.K * dz * dz, z, zdot=zdot)
        return TaskEval(J, np.zeros(1), np.zeros(1), 0.0, z, zdot=zdot)

    @classmethod
    def spring(cls, node: dict[str, Any], ctx: Context) -> tuple[Activation, float, float]:
        """(activation, K, D) of a constraint node: ``activation``, scalar ``stiffness`` and ``damping``."""
        rd, path = ctx.rd, ctx.path
        K = rd.number(node, "stiffness", path, nonneg=True)
        D = rd.number(node, "damping", path, nonneg=True)
        return cls.parse_activation(node, ctx), K, D

    @classmethod
    def parse_activation(cls, node: dict[str, Any], ctx: Context) -> Activation:
        """The ``activation`` node: {start, full}, or one end with n_max or the 2012 eq. (20) budget."""
        rd, path = ctx.rd, ctx.path
        p = f"{path}.activation"
        a = rd.mapping(rd.get(node, "activation", path), p,
                       {"start", "full", "n_max", "direction", "shape", "torque_rate_max", "z_rate_max", "tau_sec_max"})
        shape = rd.choice(a, "shape", p, list(act_mod.SHAPES), ctx.shape)
        has = {k for k in ("start", "full", "n_max", "torque_rate_max") if k in a}
        if has == {"start", "full"}:
            s, f = rd.number(a, "start", p), rd.number(a, "full", p)
            if s == f:
                rd.fail(f"{p}.full", "must differ from start")
            if "direction" in a:
                d = rd.choice(a, "direction", p, ["increasing", "decreasing"])
                if (d == "increasing") != (f > s):
                    rd.fail(f"{p}.direction", f"{d!r} contradicts start={s} and full={f}")
            return Activation(s, f, shape)
        one = has & {"start", "full"}
        rate = has & {"n_max", "torque_rate_max"}
        if len(one) != 1 or len(rate) != 1:
            rd.fail(p, "give {start, full}, or one of start/full with n_max (N'_max), or one of start/full with "
                       "torque_rate_max, z_rate_max and tau_sec_max (2012 eq. (20))")
        default_dir = MISSING if cls.default_direction is None else cls.default_direction
        direction = rd.choice(a, "direction", p, ["increasing", "decreasing"], default_dir)
        try:
            if "n_max" in rate:
                n_max = rd.number(a, "n_max", p, positive=True)
            else:
                n_max = act_mod.n_max_from_budget(
                    rd.number(a, "torque_rate_max", p, positive=True),
                    rd.number(a, "z_rate_max", p, positive=True),
                    rd.number(a, "tau_sec_max", p, positive=True),
                )
            end = rd.number(a, next(iter(one)), p)
            return act_mod.from_n_max(
                start=end if "start" in one else None, full=end if "full" in one else None,
                n_max=n_max, increasing=direction == "increasing", shape=shape,
            )
        except act_mod.ActivationError as exc:  # an interval floating point cannot resolve
            rd.fail(p, str(exc))
            raise
