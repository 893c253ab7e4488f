"""Cartesian compliances of a frame: position, orientation and pose (axis subsets).

Coordinates are expressed in the world frame: the position of the frame origin, and
for orientation the rotation vector e = log3(R R_d^T) (so that e' equals the world
angular velocity for small errors). The Jacobian rows are those of the
LOCAL_WORLD_ALIGNED frame Jacobian [linear; angular] selected by ``axes``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..state import State
from .base import Compliance, TaskEval

AXES = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
POSITION_AXES = ("x", "y", "z")
ORIENTATION_AXES = ("rx", "ry", "rz")


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF convention R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return pin.rpy.rpyToMatrix(float(rpy[0]), float(rpy[1]), float(rpy[2]))


class CartesianTask(Compliance):
    """Position and/or orientation compliance of one frame (2013, eq. (20)-(21)).

    ``rows`` index into the 6 coordinates [x, y, z, rx, ry, rz]; the reference gives the
    position part in [m] and the orientation part as roll-pitch-yaw [rad].
    """

    def __init__(self, name, kind, frame_id, rows, K, D, reference) -> None:
        super().__init__(name, len(rows), K, D, reference)
        self.kind = kind
        self.frame_id = frame_id
        self.rows = np.asarray(rows, dtype=int)
        self.lin = self.rows[self.rows < 3]
        self.ang = self.rows[self.rows >= 3] - 3
        self.has_rot = len(self.ang) > 0

    def jacobian(self, state: State) -> np.ndarray:
        return state.frame_jacobian(self.frame_id)[self.rows]

    def evaluate(self, state: State) -> TaskEval:
        ref_x, ref_v = self.reference(state.t)
        J = self.jacobian(state)
        nl = len(self.lin)
        err = np.empty(self.dim)
        err[:nl] = state.frame_position(self.frame_id)[self.lin] - ref_x[:nl]
        vdes = np.zeros(self.dim)
        vdes[:nl] = ref_v[:nl]
        if self.has_rot:
            full = self.reference_rpy(ref_x)
            Rd = rpy_matrix(full)
            e = pin.log3(state.frame_rotation(self.frame_id) @ Rd.T)
            err[nl:] = e[self.ang]
            if np.any(ref_v[nl:]):
                h = 1e-6
                Rd2 = rpy_matrix(full + h * self.reference_rpy(ref_v))
                vdes[nl:] = (pin.log3(Rd2 @ Rd.T) / h)[self.ang]
        xdot = J @ state.v
        F, V = self.force(err, xdot - vdes)
        return TaskEval(J, F, err, V)

    def reference_rpy(self, ref: np.ndarray) -> np.ndarray:
        """The full rpy triple; the reference holds all three angles after the position part."""
        nl = len(self.lin)
        return np.asarray(ref[nl:nl + 3], dtype=float)
