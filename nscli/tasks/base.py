"""Task and constraint base classes.

Every level of the hierarchy is a *compliance* (Dietrich et al. 2013, Sec. II, item 2):
a potential V_i(x~_i) on task coordinates x_i = f_i(q) with Jacobian J_i, and damping D_i,
giving the task force

.. math::  F_i = -K_i \\tilde x_i - D_i (\\dot x_i - \\dot x_{i,d}) \\qquad (2013,\\ eq.\\ (20)-(21))

whose joint torque J_i^T F_i the hierarchy then projects. A *unilateral constraint*
(2012, Sec. III) is a 1-D task with an activation variable z: its repulsive potential acts
only once z is past ``start``, and the projector method decides how strongly its
direction is locked for the lower levels (fully at ``full`` for the continuous method).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from .. import kernels
from ..activation import Activation
from ..kernels.step import compliance_force
from ..state import State


class TaskEval(NamedTuple):
    """What a task hands to the hierarchy at one step.

    Attributes:
        J: task Jacobian, (m, n).
        F: task force, (m,) [N, Nm]: the torque of the level is J^T F before projection.
        error: x - x_d, (m,); for a constraint, how far z is past ``start`` (0 if not).
        potential: V(x~) [J].
        z: activation variable (nan for regular tasks).
    """

    J: np.ndarray
    F: np.ndarray
    error: np.ndarray
    potential: float
    z: float = float("nan")
    points: np.ndarray | None = None  # (2, 3) nearest points [robot, other] of distance constraints
    distance: float = float("nan")  # true minimum distance of distance constraints [m]


class Task(ABC):
    """A task of the stack. Parameters are validated by the scenario loader."""

    kind: str = ""
    #: unilateral constraints carry an :class:`Activation`; regular tasks have None.
    activation: Activation | None = None

    def __init__(self, name: str, dim: int) -> None:
        self.name = name
        self.dim = dim

    @property
    def is_constraint(self) -> bool:
        return self.activation is not None

    @abstractmethod
    def evaluate(self, state: State) -> TaskEval:
        """Evaluate the task at ``state`` (kinematics already updated)."""


class Compliance(Task):
    """A regular task with a quadratic potential: F = -K x~ - D (x' - x'_d)."""

    def __init__(self, name: str, dim: int, K: np.ndarray, D: np.ndarray, reference) -> None:
        super().__init__(name, dim)
        self.K = np.asarray(K, dtype=float)  # (m,) diagonal stiffness
        self.D = np.asarray(D, dtype=float)  # (m,) diagonal damping
        self.reference = reference
        self._compiled = kernels.compiled()

    def force(self, err: np.ndarray, xdot_err: np.ndarray) -> tuple[np.ndarray, float]:
        if self._compiled:
            return compliance_force(self.K, self.D, err, xdot_err)
        F = -self.K * err - self.D * xdot_err
        return F, 0.5 * float(err @ (self.K * err))


class UnilateralConstraint(Task):
    """A 1-D constraint with activation variable z and a repulsive spring past ``start``.

    F = -K (z - z_start) - D_eff z'  once z is past start, else 0, where the damping
    ramps in linearly over the transition interval (D_eff = D * s, s in [0, 1] the
    normalized position in [start, full]) so that switching the potential on does not make
    the constraint's own torque jump. The same force law is used under every projector
    method, so a comparison isolates the projector.
    """

    def __init__(self, name: str, activation: Activation, K: float, D: float) -> None:
        super().__init__(name, 1)
        self.activation = activation
        self.K = float(K)
        self.D = float(D)

    def constraint_eval(self, J: np.ndarray, z: float, zdot: float) -> TaskEval:
        act = self.activation
        assert act is not None
        if act.engaged(z):
            dz = z - act.start
            F = -self.K * dz - self.D * act.progress(z) * zdot
            return TaskEval(J, np.array([F]), np.array([dz]), 0.5 * self.K * dz * dz, z)
        return TaskEval(J, np.zeros(1), np.zeros(1), 0.0, z)
