"""``plane_limit``: a frame origin kept on one side of a plane (a virtual wall or floor).

A unilateral constraint (Dietrich 2012, Sec. III) with activation variable the signed
distance of the frame origin p(q) to the plane through ``point`` with unit normal n,

.. math::  z = n^T (p(q) - p_0),\\qquad J = \\partial z / \\partial q = n^T J_v,\\qquad \\dot z = J \\dot q

(J_v: the position rows of the frame's LOCAL_WORLD_ALIGNED Jacobian). |n| = 1, so J is
already normalized as 2012 eq. (22) assumes for a distance. The repulsive potential acts
once z is below ``activation.start`` (direction decreasing by default).

Scenario keys: ``frame``, ``normal`` (3 numbers, any length > 0; normalized), ``point``
([m], default the world origin), ``activation``, ``stiffness`` [N/m], ``damping`` [Ns/m].
"""

from __future__ import annotations

import numpy as np

from nscli.errors import did_you_mean
from nscli.tasks.base import UnilateralConstraint


class PlaneLimit(UnilateralConstraint):
    kind = "plane_limit"
    description = "unilateral: frame origin vs a plane, z = n^T (p - p0) [m] (example plugin)"
    keys = frozenset({"frame", "normal", "point", "activation"})
    unit, force_unit = "m", "N"
    default_direction = "decreasing"

    def __init__(self, name, frame_id, normal, point, activation, K, D, *, kernels="compiled") -> None:
        super().__init__(name, activation, K, D, kernels=kernels)
        self.frame_id = int(frame_id)
        self.n = np.asarray(normal, dtype=float) / float(np.linalg.norm(normal))  # (3,) unit normal
        self.p0 = np.asarray(point, dtype=float)  # (3,) [m]

    @classmethod
    def from_node(cls, node, ctx):
        rd, path, robot = ctx.rd, ctx.path, ctx.robot
        activation, K, D = cls.spring(node, ctx)
        frame = rd.string(node, "frame", path)
        if frame not in robot.frames:
            rd.fail(f"{path}.frame", f"{frame!r} is not a frame of {robot.name}; {did_you_mean(frame, robot.user_frames())}")
        n = rd.vector(node, "normal", path, 3)
        if not np.linalg.norm(n) > 0.0:
            rd.fail(f"{path}.normal", "must not be the zero vector")
        p0 = rd.vector(node, "point", path, 3, [0.0, 0.0, 0.0])
        return cls(ctx.name, robot.frame_id(frame), n, p0, activation, K, D, kernels=ctx.kernels)

    def jacobian(self, state):
        return (self.n @ state.frame_jacobian(self.frame_id)[:3])[None, :]  # (1, n)

    def evaluate(self, state):
        J = self.jacobian(state)
        z = float(self.n @ (state.frame_position(self.frame_id) - self.p0))
        return self.constraint_eval(J, z, float(J[0] @ state.v))
