"""One state object per control step.

:class:`State` owns the Pinocchio data of a run. ``update(t, q, v)`` computes, once per
step, everything downstream code reads: frame placements and Jacobians, the inertia
matrix M and its Cholesky factor, gravity torques, and (when asked) the Coriolis matrix.
Tasks and methods accept only a State, so nothing recomputes kinematics on its own.

A State is also the evaluation context of the tasks: it holds each task's per-run data
(:meth:`State.task_data`, made by ``Task.create_data``), the way a Pinocchio ``Data``
belongs to one ``Model``. Its ``kernels`` mode (compiled | numpy) is a parameter.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from .kernels import check_mode, lazy
from .robot import RobotModel

if TYPE_CHECKING:
    from .tasks.base import Task

LWA = pin.LOCAL_WORLD_ALIGNED
ks = lazy("step")  # nscli.kernels.step, imported at its first use


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (3), broadcasting; np.cross without its axis handling cost."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


class State:
    """Kinematics and dynamics at (t, q, v).

    Attributes:
        t: simulation time [s].
        q, v: joint positions [rad or m] and velocities, shape (n,).
        M: joint-space inertia matrix, (n, n).
        L: lower Cholesky factor of M (M = L L^T), (n, n).
        Linv: inverse of L, (n, n); the dynamically consistent metric is ``J Linv^T``.
        g: gravity torques g(q), (n,).
        C: Coriolis/centrifugal matrix with Mdot - 2C skew (only if ``need_coriolis``).
        h: nonlinear effects C(q, q') q' + g(q), (n,) (computed on first read per step).
        kernels: "compiled" or "numpy" (Cholesky here; the tasks' data follow their own mode).
    """

    # set by update() (q, v and t also by __init__); qp: Pinocchio's configuration of q
    qp: np.ndarray
    M: np.ndarray
    g: np.ndarray
    L: np.ndarray
    Linv: np.ndarray
    C: np.ndarray

    def __init__(self, robot: RobotModel, gravity: npt.ArrayLike, need_coriolis: bool = False, *,
                 kernels: str = "compiled") -> None:
        self.robot = robot
        self.model = robot.model.copy()
        self.model.gravity.linear = np.asarray(gravity, dtype=float)
        self.data = self.model.createData()
        self.n = robot.nv
        self.need_coriolis = need_coriolis
        self.t = 0.0
        self.q = np.zeros(self.n)
        self.v = np.zeros(self.n)
        self._jac: dict[int, np.ndarray] = {}
        self._jac_rate: dict[int, np.ndarray] = {}
        self._data_rate: Any = None  # pinocchio Data of computeJointJacobiansTimeVariation (frame_jacobian_rate)
        self._rate_ready = False
        self._full_M: bool | None = None
        self.kernels = check_mode(kernels)
        self._compiled = self.kernels == "compiled"
        self._task_data: dict[Task, Any] = {}  # task -> its data for this State (Task.create_data)
        self._h: np.ndarray | None = None

    def update(self, t: float, q: np.ndarray, v: np.ndarray, kinematics_only: bool = False) -> None:
        """Recompute everything at (t, q, v); ``kinematics_only``: Jacobians and M only."""
        m, d = self.model, self.data
        self.t = t
        self.q = q  # joint angles (nv,); Pinocchio's configuration qp differs for continuous joints
        self.v = v
        q = self.robot.to_pin(q)
        self.qp = q
        pin.computeJointJacobians(m, d, q)  # also forward kinematics
        pin.updateFramePlacements(m, d)
        M = pin.crba(m, d, q)
        if self._full_M is None:  # does this binding fill the lower triangle? (Pinocchio 4 does)
            self._full_M = bool(np.array_equal(M, M.T))
        self.M = M if self._full_M else np.triu(M) + np.triu(M, 1).T
        self._jac.clear()
        self._jac_rate.clear()
        self._rate_ready = False
        self._h = None
        if kinematics_only:
            return
        self.g = pin.computeGeneralizedGravity(m, d, q).copy()
        if self._compiled:
            self.L, self.Linv, ok = ks.cholesky_inverse(self.M)
            if not ok:
                raise np.linalg.LinAlgError("the inertia matrix is not positive definite")
        else:
            self.L = np.linalg.cholesky(self.M)
            self.Linv = np.linalg.inv(self.L)
        if self.need_coriolis:
            self.C = pin.computeCoriolisMatrix(m, d, q, v).copy()

    def task_data(self, task: Task) -> Any:
        """The per-State data of ``task`` (``task.create_data(self)`` on first use)."""
        d = self._task_data.get(task, self)
        if d is self:
            d = self._task_data[task] = task.create_data(self)
        return d

    @property
    def h(self) -> np.ndarray:
        """Nonlinear effects C(q, q') q' + g(q) [Nm] (Pinocchio's nonLinearEffects, once per step)."""
        if self._h is None:
            self._h = pin.nonLinearEffects(self.model, self.data, self.qp, self.v).copy()
        return self._h

    # --- kinematics -------------------------------------------------------------------
    def frame_jacobian(self, fid: int) -> np.ndarray:
        """6 x n frame Jacobian [linear; angular] in LOCAL_WORLD_ALIGNED, cached per step."""
        J = self._jac.get(fid)
        if J is None:
            J = pin.getFrameJacobian(self.model, self.data, fid, LWA)
            if J.ndim == 1:  # Pinocchio returns a 6-vector for a 1-DOF model
                J = J.reshape(6, 1)
            self._jac[fid] = J
        return J

    def frame_jacobian_rate(self, fid: int) -> np.ndarray:
        """dJ/dt (along q', at this q) of :meth:`frame_jacobian`, 6 x n, cached per step:
        Pinocchio's analytic ``getFrameJacobianTimeVariation`` after one
        ``computeJointJacobiansTimeVariation`` per step, in a Data of its own (so the
        placements and Jacobians the step has read stay untouched)."""
        Jd = self._jac_rate.get(fid)
        if Jd is None:
            if not self._rate_ready:
                if self._data_rate is None:
                    self._data_rate = self.model.createData()
                pin.computeJointJacobiansTimeVariation(self.model, self._data_rate, self.qp, self.v)
                self._rate_ready = True
            Jd = pin.getFrameJacobianTimeVariation(self.model, self._data_rate, fid, LWA)
            if Jd.ndim == 1:  # 1-DOF model: a 6-vector
                Jd = Jd.reshape(6, 1)
            self._jac_rate[fid] = Jd
        return Jd

    def frame_position(self, fid: int) -> np.ndarray:
        return self.data.oMf[fid].translation

    def frame_rotation(self, fid: int) -> np.ndarray:
        return self.data.oMf[fid].rotation

    def frame_jacobian_derivative(self, fid: int) -> np.ndarray:
        """dJ/dq of the LWA frame Jacobian, shape (6, n, n) with [:, :, k] = dJ/dq_k.

        For joints j, k on the chain to the frame, with J_k = [v_k; w_k]:
        dJ_j/dq_k = [w_k x v_j; w_k x w_j] if k is an ancestor of j, else [w_j x v_k; 0]
        (the geometric Jacobian derivative; tested against finite differences).
        """
        J = self.frame_jacobian(fid)
        n = self.n
        vl, w = J[:3].T, J[3:].T  # (n, 3) columns as rows
        below = np.tri(n, n, -1, dtype=bool)[:, :, None]  # [j, k]: k < j
        lin = np.where(below, _cross(w[None, :, :], vl[:, None, :]), _cross(w[:, None, :], vl[None, :, :]))
        ang = np.where(below, _cross(w[None, :, :], w[:, None, :]), 0.0)
        H = np.empty((6, n, n))
        H[:3] = lin.transpose(2, 0, 1)
        H[3:] = ang.transpose(2, 0, 1)
        return H

    # --- metric -----------------------------------------------------------------------
    def tilde(self, J: np.ndarray) -> np.ndarray:
        """J L^{-T}: the Jacobian in coordinates where the metric M^{-1} is the identity."""
        return J @ self.Linv.T

    def minv_times(self, x: np.ndarray) -> np.ndarray:
        """M^{-1} x through the Cholesky factor."""
        return self.Linv.T @ (self.Linv @ x)
