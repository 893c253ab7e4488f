"""Projector methods: how strongly each direction of a level is locked for lower levels.

All methods share one algebra (:mod:`nscli.hierarchy`): every level's restricted
Jacobian is decomposed into singular directions, and each direction k gets an
activation a_k in [0, 1] (the diagonal of A in N = I - V A V^T, 2012 eq. (10), (21)).
The methods differ only in the rule for a_k:

- ``discontinuous``: a_k = 1 if sigma_k >= epsilon else 0 (2012 eq. (12)); a constraint
  enters the hierarchy (a = 1) as soon as its potential is active.
- ``dls``: a_k = sigma_k^2 / (sigma_k^2 + lambda), the damped inverse
  J* = J^T (J J^T + lambda I)^-1 of 2012 eq. (7) written as N = I - J^T J*^T;
  constraints switched as in ``discontinuous``.
- ``continuous``: a_k = a_sigma(sigma_k) * a_z(z), both shaped (2012 eq. (18)-(19), or
  linear): a_z(z) = 1 - N_des(z) for a unilateral constraint (eq. (15), (22)), a_sigma
  for the singular directions of any level (Sec. III-E, A_des(sigma)).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..tasks.base import Task, TaskEval


class Projector(ABC):
    """A rule for the activations a_k of a level's singular directions."""

    name: str = ""

    @abstractmethod
    def gate(self, task: Task, ev: TaskEval) -> float:
        """Activation of a unilateral constraint's direction from z (1 for regular tasks)."""

    @abstractmethod
    def direction_activation(self, sigma: np.ndarray) -> np.ndarray:
        """a_k for singular values ``sigma`` (>= 0) of a restricted Jacobian."""

    @abstractmethod
    def kernel_rule(self) -> tuple[int, tuple[float, ...]]:
        """(code, parameters) of this rule for the compiled hierarchy (:mod:`nscli.kernels.hierarchy`)."""


def binary_gate(task: Task, ev: TaskEval) -> float:
    """1 once a constraint's potential is active (z past ``start``), else 0."""
    act = task.activation
    if act is None:
        return 1.0
    return 1.0 if act.engaged(ev.z) else 0.0
