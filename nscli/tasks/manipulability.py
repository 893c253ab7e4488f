"""Singularity avoidance: z is the manipulability of another task's Jacobian.

Dietrich et al. 2012, Sec. IV-A: a repulsive potential on the kinematic manipulability

.. math::  w(q) = \\sqrt{\\det(J_t J_t^T)}

of the Jacobian J_t of a Cartesian task t, active when w falls below ``start``. Its
Jacobian is the gradient

.. math::  \\partial w / \\partial q_k = w \\, \\mathrm{tr}\\big((J_t J_t^T)^{-1} J_t (\\partial J_t/\\partial q_k)^T\\big)

with the analytic Jacobian derivative of :meth:`State.frame_jacobian_derivative`.
"""

from __future__ import annotations

import numpy as np

from ..errors import did_you_mean
from ..kernels import lazy
from ..state import State
from .base import Context, TaskEval, UnilateralConstraint
from .cartesian import CartesianTask

kk = lazy("kinematics")  # nscli.kernels.kinematics, imported at its first use


class Manipulability(UnilateralConstraint):
    """z = w(q) of the Cartesian task ``of`` (built after the others: it refers to one)."""

    kind = "manipulability"
    description = "unilateral: singularity avoidance, z = sqrt(det(J J^T)) of another task"
    keys = frozenset({"of", "activation"})
    unit, force_unit = "-", "-"
    after_others = True
    default_direction = "decreasing"

    def __init__(self, name, of: CartesianTask, activation, K, D, *, kernels: str = "compiled") -> None:
        super().__init__(name, activation, K, D, kernels=kernels)
        self.of = of

    @classmethod
    def from_node(cls, node: dict, ctx: Context) -> Manipulability:
        rd, path = ctx.rd, ctx.path
        activation, K, D = cls.spring(node, ctx)
        of = rd.string(node, "of", path)
        cart = {n: t for n, t in ctx.tasks.items() if isinstance(t, CartesianTask)}
        if of not in cart:
            rd.fail(f"{path}.of", f"{of!r} is not a Cartesian task of this scenario; {did_you_mean(of, list(cart) or ['<none>'])}")
        return cls(ctx.name, cart[of], activation, K, D, kernels=ctx.kernels)

    def measure(self, state: State) -> tuple[float, np.ndarray]:
        """(w, dw/dq) at ``state`` (compiled: :func:`nscli.kernels.kinematics.manipulability`)."""
        if self.compiled:
            return kk.manipulability(state.frame_jacobian(self.of.frame_id), self.of.rows)
        return self.measure_reference(state)

    def measure_reference(self, state: State) -> tuple[float, np.ndarray]:
        """The numpy definition of :meth:`measure`."""
        Jt = self.of.geometric_jacobian(state)  # (m, n), the rows its Hessian below differentiates
        A = Jt @ Jt.T
        det = float(np.linalg.det(A))
        w = float(np.sqrt(max(det, 0.0)))
        H = state.frame_jacobian_derivative(self.of.frame_id)[self.of.rows]  # (m, n, n)
        if w == 0.0:
            return 0.0, np.zeros(state.n)
        G = np.linalg.solve(A, Jt)  # (m, n): A^{-1} J
        grad = w * np.einsum("ij,ijk->k", G, H)
        return w, grad

    def evaluate(self, state: State) -> TaskEval:
        w, grad = self.measure(state)
        return self.constraint_eval(grad[None, :], w, float(grad @ state.v))
