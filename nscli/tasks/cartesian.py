r"""Cartesian compliances of a frame: position, orientation and pose (axis subsets).

Coordinates are expressed in the world frame: the position of the frame origin, and
for orientation the rotation vector e = log3(R R_d^T). Position rows are those of the
LOCAL_WORLD_ALIGNED frame Jacobian; orientation rows are the exact derivative of e,

.. math::  \dot e = J_l^{-1}(e)\,(\omega - R R_d^T \omega_d),\qquad J_e = J_l^{-1}(e) J_\omega

(J_l^{-1}(e) = Jlog3(exp3(-e)), tested against finite differences), so that F = -K e - D e'
is the force of the potential V = 1/2 e^T K e for any K and axis subset (with J_omega
alone that holds only for small errors or isotropic K).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..kernels.kinematics import task_rows
from ..state import State
from .base import Compliance, TaskEval

AXES = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
_EYE3 = np.eye(3)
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
        self._full = bool(np.array_equal(self.rows, np.arange(6)))  # pose: no row selection needed
        self._rd_key: tuple | None = None
        self._rd = np.eye(3)

    def geometric_jacobian(self, state: State) -> np.ndarray:
        """Rows of the LOCAL_WORLD_ALIGNED frame Jacobian [v; omega] for ``axes``."""
        return state.frame_jacobian(self.frame_id)[self.rows]

    def _orientation(self, state: State, ref_x: np.ndarray):
        """(E = R R_d^T, e = log3(E), J_l^{-1}(e)) at the reference ref_x."""
        rpy = self.reference_rpy(ref_x)
        key = (rpy[0], rpy[1], rpy[2])
        if key != self._rd_key:  # references hold still most of the time: convert once
            self._rd_key, self._rd = key, rpy_matrix(rpy)
        Rd = self._rd
        E = state.frame_rotation(self.frame_id) @ Rd.T
        return E, pin.log3(E), pin.Jlog3(E.T)

    def _jacobian(self, state: State, Ainv: np.ndarray | None) -> np.ndarray:
        if self._compiled:
            return self._rows(state, Ainv)[0]
        J6 = state.frame_jacobian(self.frame_id)
        if Ainv is None:
            return J6[self.rows]
        if self._full:
            J = np.empty(J6.shape)
            J[:3] = J6[:3]
            np.matmul(Ainv, J6[3:], out=J[3:])
            return J
        return np.vstack([J6[self.lin], (Ainv @ J6[3:])[self.ang]])

    def _rows(self, state: State, Ainv: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(J, J q') by the compiled kernel."""
        return task_rows(state.frame_jacobian(self.frame_id), _EYE3 if Ainv is None else Ainv, self.lin, self.ang,
                         state.v)

    def jacobian(self, state: State) -> np.ndarray:
        """The task Jacobian: d x / d q of the task coordinates (orientation rows J_e)."""
        Ainv = self._orientation(state, self.reference(state.t)[0])[2] if self.has_rot else None
        return self._jacobian(state, Ainv)

    def evaluate(self, state: State) -> TaskEval:
        ref_x, ref_v = self.reference(state.t)
        nl = len(self.lin)
        err = np.empty(self.dim)
        err[:nl] = state.frame_position(self.frame_id)[self.lin] - ref_x[:nl]
        Ainv = None
        if self.has_rot:
            E, e, Ainv = self._orientation(state, ref_x)
            err[nl:] = e[self.ang]
        if self._compiled:
            J, xdot_err = self._rows(state, Ainv)
        else:
            J = self._jacobian(state, Ainv)
            xdot_err = J @ state.v
        xdot_err[:nl] -= ref_v[:nl]
        if self.has_rot and ref_v[nl:].any():  # omega_d of the rpy reference, world frame
            full = self.reference_rpy(ref_x)
            h = 1e-6
            w_d = pin.log3(rpy_matrix(full + h * self.reference_rpy(ref_v)) @ rpy_matrix(full).T) / h
            xdot_err[nl:] -= (Ainv @ (E @ w_d))[self.ang]
        F, V = self.force(err, xdot_err)
        return TaskEval(J, F, err, V)

    def reference_rpy(self, ref: np.ndarray) -> np.ndarray:
        """The full rpy triple; the reference holds all three angles after the position part."""
        nl = len(self.lin)
        return np.asarray(ref[nl:nl + 3], dtype=float)
