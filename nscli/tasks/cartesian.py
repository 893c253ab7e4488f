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
The numpy/Pinocchio code below (``kernels="numpy"``) is the definition.

Three kinds share this algebra: ``cartesian_position`` (axes x y z [m]),
``cartesian_orientation`` (rx ry rz [rad]) and ``cartesian_pose`` (both).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import did_you_mean, short
from ..kernels import lazy
from ..state import State
from .base import Compliance, Context, TaskEval

AXES = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
kr = lazy("rotation")  # nscli.kernels.rotation, imported at its first use
_H = 1e-6  # step of the omega_d finite difference of a moving rpy reference
POSITION_AXES = ("x", "y", "z")
ORIENTATION_AXES = ("rx", "ry", "rz")


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF convention R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return pin.rpy.rpyToMatrix(float(rpy[0]), float(rpy[1]), float(rpy[2]))


class _Data:
    """Per-State buffers of a Cartesian task: R_d of the reference and views of ``data.oMf``."""

    def __init__(self, state: State, frame_id: int) -> None:
        self.rd_key: tuple | None = None
        self.rd = np.eye(3)
        # compiled path: [rpy_d; R_d; R_dh] converted in _convert (rpy_d nan: none yet)
        self.rdbuf = np.full((7, 3), np.nan)
        # Pinocchio hands out views of data.oMf: held if they are views (checked once: the same
        # memory on a second read), current after every State.update; else read anew each time
        M = state.data.oMf[frame_id]
        R, p = M.rotation, M.translation
        again = state.data.oMf[frame_id]
        self.views = (R, p) if _same_memory(R, again.rotation) and _same_memory(p, again.translation) else None


class CartesianTask(Compliance):
    """Position and/or orientation compliance of one frame (2013, eq. (20)-(21)).

    ``rows`` index into the 6 coordinates [x, y, z, rx, ry, rz]; the reference gives the
    position part in [m] and the orientation part as roll-pitch-yaw [rad].
    """

    keys = frozenset({"frame", "axes", "target", "trajectory"})
    #: the coordinates the kind's ``axes`` may choose from
    allowed_axes: tuple[str, ...] = POSITION_AXES + ORIENTATION_AXES

    def __init__(self, name, kind, frame_id, rows, K, D, reference, *, kernels: str = "compiled") -> None:
        super().__init__(name, len(rows), K, D, reference, kernels=kernels)
        self.kind = kind  # type: ignore[misc]  # the three kinds share the class (and this constructor)
        self.frame_id = frame_id
        self.rows = np.asarray(rows, dtype=int)
        self.lin = self.rows[self.rows < 3]
        self.ang = self.rows[self.rows >= 3] - 3
        self.has_rot = len(self.ang) > 0

    @classmethod
    def from_node(cls, node: dict, ctx: Context) -> CartesianTask:
        rd, path, robot = ctx.rd, ctx.path, ctx.robot
        frame = rd.string(node, "frame", path)
        if frame not in robot.frames:
            rd.fail(f"{path}.frame", f"{frame!r} is not a frame of {robot.name}; {did_you_mean(frame, robot.user_frames())}")
        allowed = cls.allowed_axes
        axes = rd.get(node, "axes", path, list(allowed))
        if not isinstance(axes, list) or not axes or not all(isinstance(a, str) for a in axes) \
                or len(set(axes)) != len(axes) or any(a not in allowed for a in axes):
            rd.fail(f"{path}.axes", f"must be a non-empty list of distinct axes from {list(allowed)}, got {short(axes)}")
        rows = sorted(AXES[a] for a in axes)
        npos = sum(r < 3 for r in rows)
        ref_dim = npos + (3 if any(r >= 3 for r in rows) else 0)
        parts = [f"{npos} position value(s) for {[a for a in POSITION_AXES if a in axes]} [m]"] if npos else []
        parts += ["roll, pitch, yaw [rad]"] if ref_dim > npos else []
        what = " (" + " + ".join(parts) + ")"
        ref = rd.reference(node, path, ref_dim, what, npos if ref_dim > npos else None)
        K = rd.gains(node, "stiffness", path, len(rows), what=f" (one per axis {axes})")
        D = rd.gains(node, "damping", path, len(rows), what=f" (one per axis {axes})")
        return cls(ctx.name, cls.kind, robot.frame_id(frame), rows, K, D, ref, kernels=ctx.kernels)

    def create_data(self, state: State) -> _Data:
        return _Data(state, self.frame_id)

    def target_point(self, data, t: float) -> np.ndarray | None:
        """The frame's reference position (axes the task leaves free: the frame's own
        position); None without position axes (cartesian_orientation)."""
        if not len(self.lin):
            return None
        p = data.oMf[self.frame_id].translation.copy()
        p[self.lin] = self.reference(t)[0][: len(self.lin)]
        return p

    def geometric_jacobian(self, state: State) -> np.ndarray:
        """Rows of the LOCAL_WORLD_ALIGNED frame Jacobian [v; omega] for ``axes``."""
        return state.frame_jacobian(self.frame_id)[self.rows]

    def _rd_of(self, data: _Data, ref_x: np.ndarray) -> np.ndarray:
        """R_d of the rpy part of the reference ref_x (converted once while it holds still)."""
        nl = len(self.lin)
        key = tuple(ref_x[nl:nl + 3].tolist())
        if key != data.rd_key:  # references hold still most of the time: convert once
            data.rd_key, data.rd = key, rpy_matrix(self.reference_rpy(ref_x))
        return data.rd

    def _orientation(self, state: State, ref_x: np.ndarray):
        """(E = R R_d^T, e = log3(E), J_l^{-1}(e)) at the reference ref_x."""
        E = state.frame_rotation(self.frame_id) @ self._rd_of(state.task_data(self), ref_x).T
        return E, pin.log3(E), pin.Jlog3(E.T)

    def _jacobian(self, state: State, Ainv: np.ndarray | None) -> np.ndarray:
        """The task Jacobian from J_l^-1 (None: no orientation rows), numpy definition."""
        J6 = state.frame_jacobian(self.frame_id)
        if Ainv is None:
            return J6[self.rows]
        return np.vstack([J6[self.lin], (Ainv @ J6[3:])[self.ang]])

    def jacobian(self, state: State) -> np.ndarray:
        """The task Jacobian: d x / d q of the task coordinates (orientation rows J_e)."""
        if self.compiled:
            J6 = state.frame_jacobian(self.frame_id)
            if not self.has_rot:
                return J6[self.rows]
            data = state.task_data(self)
            R = self._frame(state, data)[0]
            ref_x = self.reference(state.t)[0]
            J = np.empty((self.dim, J6.shape[1]))
            if not kr.cartesian_jacobian(R, J6, ref_x, data.rdbuf, self.lin, self.ang, J):
                self._convert(data, ref_x, None)
                kr.cartesian_jacobian(R, J6, ref_x, data.rdbuf, self.lin, self.ang, J)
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
        if self.compiled:  # the same in one call (nscli.kernels.rotation.cartesian_jacobian_rate)
            data = state.task_data(self)
            J6, R = state.frame_jacobian(self.frame_id), self._frame(state, data)[0]
            ref_x = self.reference(state.t)[0]
            out = np.empty((self.dim, J6.shape[1]))
            if not kr.cartesian_jacobian_rate(R, J6, J6d, state.v, ref_x, data.rdbuf, self.lin, self.ang, h, out):
                self._convert(data, ref_x, None)
                kr.cartesian_jacobian_rate(R, J6, J6d, state.v, ref_x, data.rdbuf, self.lin, self.ang, h, out)
            return out
        speed = float(np.sqrt(state.v.dot(state.v)))
        if speed == 0.0:
            return np.zeros((self.dim, J6d.shape[1]))
        s = h / speed
        J6 = state.frame_jacobian(self.frame_id)
        R = state.frame_rotation(self.frame_id)
        ref_x = self.reference(state.t)[0]
        w = J6[3:] @ state.v
        data = state.task_data(self)
        Jp = self._jacobian_at(data, pin.exp3(s * w) @ R, J6 + s * J6d, ref_x)
        Jm = self._jacobian_at(data, pin.exp3(-s * w) @ R, J6 - s * J6d, ref_x)
        out = (Jp - Jm) / (2.0 * s)
        nl = len(self.lin)
        out[:nl] = J6d[self.lin]
        return out

    def _jacobian_at(self, data, R: np.ndarray, J6: np.ndarray, ref_x: np.ndarray) -> np.ndarray:
        """The task Jacobian for a frame rotation R and LWA frame Jacobian J6, numpy definition."""
        Ainv = pin.Jlog3((R @ self._rd_of(data, ref_x).T).T)
        return np.vstack([J6[self.lin], (Ainv @ J6[3:])[self.ang]])

    def evaluate(self, state: State) -> TaskEval:
        ref_x, ref_v = self.reference(state.t)
        if self.compiled:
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
        data = state.task_data(self)
        R, p = self._frame(state, data)
        J6 = state.frame_jacobian(self.frame_id)
        m = self.dim
        J, F, err = np.empty((m, J6.shape[1])), np.empty(m), np.empty(m)
        V, status = kr.cartesian_eval(R, p, J6, state.v, ref_x, ref_v, data.rdbuf, -1.0, self.lin, self.ang,
                                   self.K, self.D, J, F, err)
        if status:
            V = kr.cartesian_eval(R, p, J6, state.v, ref_x, ref_v, data.rdbuf, self._convert(data, ref_x, ref_v),
                               self.lin, self.ang, self.K, self.D, J, F, err)[0]
        return TaskEval(J, F, err, V)

    def _convert(self, data: _Data, ref_x: np.ndarray, ref_v: np.ndarray | None) -> float:
        """Fill the compiled path's [rpy_d; R_d; R_dh] for ref_x; the finite-difference step h of
        omega_d if the rpy reference moves (R_dh = rpy(rpy_d + h rpy'_d)), else 0."""
        buf = data.rdbuf
        buf[1:4] = self._rd_of(data, ref_x)
        buf[0] = self.reference_rpy(ref_x)
        nl = len(self.lin)
        if ref_v is not None and ref_v[nl:].any():
            buf[4:7] = rpy_matrix(self.reference_rpy(ref_x) + _H * self.reference_rpy(ref_v))
            return _H
        return 0.0

    @staticmethod
    def _frame_of(state: State, frame_id: int) -> tuple[np.ndarray, np.ndarray]:
        M = state.data.oMf[frame_id]
        return M.rotation, M.translation

    def _frame(self, state: State, data: _Data) -> tuple[np.ndarray, np.ndarray]:
        """(R, p) of the frame at ``state``: the held views of ``data.oMf``, else fresh copies."""
        return data.views if data.views is not None else self._frame_of(state, self.frame_id)

    def reference_rpy(self, ref: np.ndarray) -> np.ndarray:
        """The full rpy triple; the reference holds all three angles after the position part."""
        nl = len(self.lin)
        return np.asarray(ref[nl:nl + 3], dtype=float)


class CartesianPosition(CartesianTask):
    kind = "cartesian_position"
    description = "position of a frame origin, world axes subset [m]"
    unit, force_unit = "m", "N"
    allowed_axes = POSITION_AXES


class CartesianOrientation(CartesianTask):
    kind = "cartesian_orientation"
    description = "orientation of a frame, rotation vector log3(R Rd^T), axes rx/ry/rz [rad]"
    unit, force_unit = "rad", "Nm"
    allowed_axes = ORIENTATION_AXES


class CartesianPose(CartesianTask):
    kind = "cartesian_pose"
    description = "position and orientation of a frame, axes x y z rx ry rz"
    unit, force_unit = "m | rad", "N | Nm"
    allowed_axes = POSITION_AXES + ORIENTATION_AXES


def _same_memory(a: np.ndarray, b: np.ndarray) -> bool:
    """a and b (both alive) view the same memory: neither is a fresh copy."""
    return (not a.flags.owndata and a.__array_interface__["data"][0] == b.__array_interface__["data"][0]
            and a.strides == b.strides and a.shape == b.shape)
