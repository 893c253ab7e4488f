r"""Cartesian compliances of a frame: position, orientation and pose (axis subsets).

Coordinates are expressed in the world frame: the position of the frame origin, and
for orientation the rotation vector e = log3(R R_d^T). Position rows are those of the
LOCAL_WORLD_ALIGNED frame Jacobian; orientation rows are the exact derivative of e,

.. math::  \dot e = J_l^{-1}(e)\,(\omega - R R_d^T \omega_d),\qquad J_e = J_l^{-1}(e) J_\omega

(J_l^{-1}(e) = Jlog3(exp3(-e)), tested against finite differences), so that F = -K e - D e'
is the force of the potential V = 1/2 e^T K e for any K and axis subset (with J_omega
alone that holds only for small errors or isotropic K).

With compiled kernels (the default, :mod:`nscli.kernels`) everything after reading the
reference and the frame's placement and Jacobian is one call of
:func:`nscli.kernels.rotation.cartesian_eval` (log3 and Jlog3 as Pinocchio computes them,
rows, the omega_d term and the force); R_d = rpy(x_d) and, for a moving rpy reference,
rpy(x_d + h x'_d) are still Pinocchio's rpyToMatrix, converted here only when they change.
The numpy/Pinocchio code below (NSCLI_KERNELS=numpy) is the reference definition.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..kernels.rotation import cartesian_eval, cartesian_jacobian, cartesian_jacobian_rate
from ..state import State
from .base import Compliance, TaskEval

AXES = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
_H = 1e-6  # step of the omega_d finite difference of a moving rpy reference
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
        self._rd_key: tuple | None = None
        self._rd = np.eye(3)
        # compiled path: [rpy_d; R_d; R_dh] converted in _convert (rpy_d nan: none yet)
        self._rdbuf = np.full((7, 3), np.nan)
        self._views: dict[int, tuple] = {}  # id(state.data) -> (data, R, p): views of data.oMf[frame_id]

    def __getstate__(self) -> dict:
        """Copies and pickles hold no views of another State's Data (nor share the R_d buffer)."""
        d = self.__dict__.copy()
        d["_views"] = {}
        d["_rdbuf"] = self._rdbuf.copy()
        return d

    def geometric_jacobian(self, state: State) -> np.ndarray:
        """Rows of the LOCAL_WORLD_ALIGNED frame Jacobian [v; omega] for ``axes``."""
        return state.frame_jacobian(self.frame_id)[self.rows]

    def _rd_of(self, ref_x: np.ndarray) -> np.ndarray:
        """R_d of the rpy part of the reference ref_x (converted once while it holds still)."""
        nl = len(self.lin)
        key = tuple(ref_x[nl:nl + 3].tolist())
        if key != self._rd_key:  # references hold still most of the time: convert once
            self._rd_key, self._rd = key, rpy_matrix(self.reference_rpy(ref_x))
        return self._rd

    def _orientation(self, state: State, ref_x: np.ndarray):
        """(E = R R_d^T, e = log3(E), J_l^{-1}(e)) at the reference ref_x."""
        E = state.frame_rotation(self.frame_id) @ self._rd_of(ref_x).T
        return E, pin.log3(E), pin.Jlog3(E.T)

    def _jacobian(self, state: State, Ainv: np.ndarray | None) -> np.ndarray:
        """The task Jacobian from J_l^-1 (None: no orientation rows), numpy reference."""
        J6 = state.frame_jacobian(self.frame_id)
        if Ainv is None:
            return J6[self.rows]
        return np.vstack([J6[self.lin], (Ainv @ J6[3:])[self.ang]])

    def jacobian(self, state: State) -> np.ndarray:
        """The task Jacobian: d x / d q of the task coordinates (orientation rows J_e)."""
        if self._compiled:
            J6 = state.frame_jacobian(self.frame_id)
            if not self.has_rot:
                return J6[self.rows]
            R = self._frame(state)[0]
            ref_x = self.reference(state.t)[0]
            J = np.empty((self.dim, J6.shape[1]))
            if not cartesian_jacobian(R, J6, ref_x, self._rdbuf, self.lin, self.ang, J):
                self._convert(ref_x, None)
                cartesian_jacobian(R, J6, ref_x, self._rdbuf, self.lin, self.ang, J)
            return J
        Ainv = self._orientation(state, self.reference(state.t)[0])[2] if self.has_rot else None
        return self._jacobian(state, Ainv)

    def jacobian_rate(self, state: State, h: float = 1e-6) -> np.ndarray:
        """dJ/dt along q' with the reference held at t (what tau_mu, 2013 eq. (22), needs),
        without kinematics at other configurations. Position rows: Pinocchio's analytic
        frame Jacobian time variation J6'. Orientation rows J_e = J_l^-1(e) J_omega: a
        central difference of this task's own Jacobian along the motion of (R, J6) over
        s = h / |q'| (R -> exp3(+-s omega) R with omega = J_omega q', J6 -> J6 +- s J6'),
        the rotation |omega| s ~ h rad as in a step h along q'/|q'|."""
        J6d = state.frame_jacobian_rate(self.frame_id)
        if not self.has_rot:
            return J6d[self.rows]
        if self._compiled:  # the same in one call (nscli.kernels.rotation.cartesian_jacobian_rate)
            J6, R = state.frame_jacobian(self.frame_id), self._frame(state)[0]
            ref_x = self.reference(state.t)[0]
            out = np.empty((self.dim, J6.shape[1]))
            if not cartesian_jacobian_rate(R, J6, J6d, state.v, ref_x, self._rdbuf, self.lin, self.ang, h, out):
                self._convert(ref_x, None)
                cartesian_jacobian_rate(R, J6, J6d, state.v, ref_x, self._rdbuf, self.lin, self.ang, h, out)
            return out
        speed = float(np.sqrt(state.v.dot(state.v)))
        if speed == 0.0:
            return np.zeros((self.dim, J6d.shape[1]))
        s = h / speed
        J6 = state.frame_jacobian(self.frame_id)
        R = state.frame_rotation(self.frame_id)
        ref_x = self.reference(state.t)[0]
        w = J6[3:] @ state.v
        Jp = self._jacobian_at(pin.exp3(s * w) @ R, J6 + s * J6d, ref_x)
        Jm = self._jacobian_at(pin.exp3(-s * w) @ R, J6 - s * J6d, ref_x)
        out = (Jp - Jm) / (2.0 * s)
        nl = len(self.lin)
        out[:nl] = J6d[self.lin]
        return out

    def _jacobian_at(self, R: np.ndarray, J6: np.ndarray, ref_x: np.ndarray) -> np.ndarray:
        """The task Jacobian for a frame rotation R and LWA frame Jacobian J6 (both modes)."""
        if self._compiled:
            J = np.empty((self.dim, J6.shape[1]))
            if not cartesian_jacobian(R, J6, ref_x, self._rdbuf, self.lin, self.ang, J):
                self._convert(ref_x, None)
                cartesian_jacobian(R, J6, ref_x, self._rdbuf, self.lin, self.ang, J)
            return J
        Ainv = pin.Jlog3((R @ self._rd_of(ref_x).T).T)
        return np.vstack([J6[self.lin], (Ainv @ J6[3:])[self.ang]])

    def evaluate(self, state: State) -> TaskEval:
        ref_x, ref_v = self.reference(state.t)
        if self._compiled:
            return self._evaluate_compiled(state, ref_x, ref_v)
        nl = len(self.lin)
        err = np.empty(self.dim)
        err[:nl] = state.frame_position(self.frame_id)[self.lin] - ref_x[:nl]
        Ainv = None
        if self.has_rot:
            E, e, Ainv = self._orientation(state, ref_x)
            err[nl:] = e[self.ang]
        J = self._jacobian(state, Ainv)
        xdot_err = J @ state.v
        xdot_err[:nl] -= ref_v[:nl]
        if self.has_rot and ref_v[nl:].any():  # omega_d of the rpy reference, world frame
            full = self.reference_rpy(ref_x)
            w_d = pin.log3(rpy_matrix(full + _H * self.reference_rpy(ref_v)) @ rpy_matrix(full).T) / _H
            xdot_err[nl:] -= (Ainv @ (E @ w_d))[self.ang]
        F, V = self.force(err, xdot_err)
        return TaskEval(J, F, err, V)

    def _evaluate_compiled(self, state: State, ref_x: np.ndarray, ref_v: np.ndarray) -> TaskEval:
        """evaluate() in one compiled call (nscli.kernels.rotation.cartesian_eval); only the rpy ->
        matrix conversions of the reference are done here (Pinocchio's rpyToMatrix), when it has
        changed or moves, followed by a second call."""
        R, p = self._frame(state)
        J6 = state.frame_jacobian(self.frame_id)
        m = self.dim
        J, F, err = np.empty((m, J6.shape[1])), np.empty(m), np.empty(m)
        V, status = cartesian_eval(R, p, J6, state.v, ref_x, ref_v, self._rdbuf, -1.0, self.lin, self.ang,
                                   self.K, self.D, J, F, err)
        if status:
            V = cartesian_eval(R, p, J6, state.v, ref_x, ref_v, self._rdbuf, self._convert(ref_x, ref_v),
                               self.lin, self.ang, self.K, self.D, J, F, err)[0]
        return TaskEval(J, F, err, V)

    def _convert(self, ref_x: np.ndarray, ref_v: np.ndarray | None) -> float:
        """Fill the compiled path's [rpy_d; R_d; R_dh] for ref_x; the finite-difference step h of
        omega_d if the rpy reference moves (R_dh = rpy(rpy_d + h rpy'_d)), else 0."""
        buf = self._rdbuf
        buf[1:4] = self._rd_of(ref_x)
        buf[0] = self.reference_rpy(ref_x)
        nl = len(self.lin)
        if ref_v is not None and ref_v[nl:].any():
            buf[4:7] = rpy_matrix(self.reference_rpy(ref_x) + _H * self.reference_rpy(ref_v))
            return _H
        return 0.0

    def _frame(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """(R, p) of the frame at ``state``. Pinocchio hands out views of ``data.oMf``: held per
        Data object (checked once: the same memory on a second read), they are current after
        every ``State.update`` without a call; copies are read anew each time."""
        data = state.data
        hit = self._views.get(id(data))
        if hit is not None and hit[0] is data:
            return hit[1], hit[2]
        M = data.oMf[self.frame_id]
        R, p = M.rotation, M.translation
        again = data.oMf[self.frame_id]
        if _same_memory(R, again.rotation) and _same_memory(p, again.translation):
            if len(self._views) >= 8:
                self._views.clear()
            self._views[id(data)] = (data, R, p)
        return R, p

    def reference_rpy(self, ref: np.ndarray) -> np.ndarray:
        """The full rpy triple; the reference holds all three angles after the position part."""
        nl = len(self.lin)
        return np.asarray(ref[nl:nl + 3], dtype=float)


def _same_memory(a: np.ndarray, b: np.ndarray) -> bool:
    """a and b (both alive) view the same memory: neither is a fresh copy."""
    return (not a.flags.owndata and a.__array_interface__["data"][0] == b.__array_interface__["data"][0]
            and a.strides == b.strides and a.shape == b.shape)
