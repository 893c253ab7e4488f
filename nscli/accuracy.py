r"""Is the time step fine enough for the scenario? An estimate of the closed loop's fastest mode.

Linearized at the initial posture q0 (at rest), every level is a spring-damper on its
coordinates whose torque the hierarchy projects, so the robot near q0 behaves as

.. math::  M \ddot q + D_q \dot q + K_q q = 0,\quad K_q = \sum_i P_i J_i^T K_i J_i,\quad D_q = \sum_i P_i J_i^T D_i J_i

over all levels, unilateral constraints included (their springs act once they engage),
with P_i = I - J^T (J W J^T)^+ J W the torque projector of the regular levels above i
fully active (J their stacked Jacobians; W = M^-1 for ``weighting: dynamic``, I for
``identity``). Engaged constraints would lock more; leaving them out of P_i keeps the
estimate on the fast side. Its eigenvalues are those of
A = [[0, I], [-M^{-1} K_q, -M^{-1} D_q]]; ``h = max |lambda| dt`` is the fastest mode's
angle per step.

PyBullet steps semi-implicit Euler with the torque held over the step (computed from the
state at the step's start), which for the linear model is the map
v+ = v + dt M^{-1}(-K_q q - D_q v), q+ = q + dt v+. Its spectral radius ``rho`` is exact for
the linearization: ``rho > 1`` means the *discretization* grows where the model decays
(for an undamped mode exactly h > 2).

The rule (README, "Time step and accuracy"):

- ``unstable``: rho > 1 + 1e-6 (:data:`RHO_TOL`);
- ``coarse``: h > :data:`H_COARSE` = 0.5, fewer than 4 pi = 12.6 steps per period of the
  fastest mode: semi-implicit Euler's frequency error is h^2/24 = 1 % there and the
  per-step error of a damped mode's decay, |(1 - h) - e^{-h}|, 11 % of e^{-h};
- ``ok`` otherwise.

A ``coarse`` or ``unstable`` scenario is refused when it is loaded (the message gives
h, rho, the fastest mode and the largest dt that would be ``ok``) unless ``sim.allow_coarse``
is true (``--allow-coarse``); then the run goes ahead with a warning and ``accuracy`` in
metrics.json says so.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .scenario import Scenario

#: the largest fastest-mode angle per step that counts as accurate (see the module doc)
H_COARSE = 0.5
#: spectral radius above 1 by more than this: the discrete loop grows. A direction with
#: neither stiffness nor damping is a defective eigenvalue 1 of the step (a Jordan block),
#: which LAPACK computes only to about sqrt(eps) = 1.5e-8 times the conditioning; 1e-6 is
#: above that, and a genuinely unstable step is far above it (undamped, h = 2.01: rho = 1.221)
RHO_TOL = 1e-6


@dataclass(frozen=True)
class Accuracy:
    """The estimate for one scenario (stored as ``accuracy`` in metrics.json)."""

    status: str  # ok | coarse | unstable
    dt: float  # [s]
    fastest_mode: float  # max |lambda| of the linearized closed loop [1/s]
    h: float  # fastest_mode * dt [rad per step]
    rho: float  # spectral radius of the linearized discrete step
    dt_ok: float  # the largest dt with h <= H_COARSE [s]
    h_limit: float = H_COARSE

    def as_dict(self) -> dict[str, Any]:
        """For JSON: infinities (no stiffness at all) as null."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}

    def warning(self) -> str | None:
        """The warning line of a run that is not ``ok``, or None."""
        if self.status == "ok":
            return None
        return f"warning: {self.describe()}; its metrics are flagged with accuracy.status = {self.status!r}"

    def describe(self) -> str:
        what = {"ok": "accurate", "coarse": "coarse", "unstable": "numerically unstable"}[self.status]
        return (f"sim.dt = {self.dt:g} s is {what} for this scenario: its fastest closed-loop mode at q0 "
                f"(|lambda| = {self.fastest_mode:.4g} 1/s, from the stiffness and damping of every level through "
                f"M^-1) gives h = |lambda| dt = {self.h:.3g} per step (accurate: h <= {self.h_limit:g}), and the "
                f"linearized step's spectral radius is {self.rho:.9g}{' > 1' if self.status == 'unstable' else ''}; "
                f"dt <= {self.dt_ok:.3g} s would be accurate")


def linear_model(sc: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, K_q and D_q at q0 (at rest, t = 0), each level's spring-damper projected as the
    hierarchy projects its torque with all regular levels fully active."""
    from .state import State

    n = sc.robot.nv
    state = State(sc.robot, np.array(sc.sim.gravity), kernels=getattr(sc, "kernels", "compiled"))
    state.update(0.0, np.array(sc.q0, dtype=float), np.zeros(n))
    M = np.array(state.M, dtype=float)
    W = np.linalg.inv(M) if getattr(sc.projector, "weighting", "dynamic") == "dynamic" else np.eye(n)
    Kq, Dq = np.zeros((n, n)), np.zeros((n, n))
    above = np.zeros((0, n))  # Jacobians of the regular levels above (constraints lock nothing at rest)
    levels = list(getattr(sc, "levels", []) or range(len(sc.tasks)))
    for i, task in enumerate(sc.tasks):
        gain_K, gain_D = getattr(task, "K", None), getattr(task, "D", None)
        if gain_K is None or gain_D is None:
            continue  # a plugin task without diagonal gains: not part of the estimate
        J = np.asarray(task.evaluate(state).J, dtype=float).reshape(-1, n)
        K = np.broadcast_to(np.asarray(gain_K, dtype=float), (J.shape[0],))
        D = np.broadcast_to(np.asarray(gain_D, dtype=float), (J.shape[0],))
        higher = [j for j in range(i) if levels[j] < levels[i] and not sc.tasks[j].is_constraint]
        Jbar = np.vstack([np.asarray(sc.tasks[j].evaluate(state).J, dtype=float).reshape(-1, n) for j in higher]) \
            if higher else above
        P = np.eye(n) - Jbar.T @ np.linalg.pinv(Jbar @ W @ Jbar.T, rcond=1e-10) @ Jbar @ W if len(Jbar) else np.eye(n)
        Kq += P @ J.T @ (K[:, None] * J)
        Dq += P @ J.T @ (D[:, None] * J)
    return M, Kq, Dq


def estimate(M: np.ndarray, Kq: np.ndarray, Dq: np.ndarray, dt: float) -> Accuracy:
    """The rule of the module doc for given M, K_q, D_q and dt."""
    n = M.shape[0]
    with np.errstate(all="ignore"):
        Minv = np.linalg.inv(M)
        Om, De = Minv @ Kq, Minv @ Dq
    if not (np.all(np.isfinite(Om)) and np.all(np.isfinite(De))):  # stiffness beyond floating point: no step is fine enough
        return Accuracy("unstable", float(dt), math.inf, math.inf, math.inf, 0.0)
    eye = np.eye(n)
    Ac = np.block([[np.zeros((n, n)), eye], [-Om, -De]])
    lam = float(np.max(np.abs(np.linalg.eigvals(Ac)))) if n else 0.0
    with np.errstate(all="ignore"):
        Ad = np.block([[eye - dt * dt * Om, dt * (eye - dt * De)], [-dt * Om, eye - dt * De]])
    if not np.all(np.isfinite(Ad)):
        return Accuracy("unstable", float(dt), lam, lam * dt, math.inf, H_COARSE / lam if lam > 0 else math.inf)
    rho = float(np.max(np.abs(np.linalg.eigvals(Ad)))) if n else 0.0
    h = lam * dt
    status = "unstable" if rho > 1 + RHO_TOL else "coarse" if h > H_COARSE else "ok"
    dt_ok = H_COARSE / lam if lam > 0 else math.inf
    return Accuracy(status, float(dt), lam, h, rho, dt_ok)


def assess(sc: Scenario) -> Accuracy:
    """The estimate for a loaded scenario."""
    M, Kq, Dq = linear_model(sc)
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(Kq)) and np.all(np.isfinite(Dq))):
        return Accuracy("unstable", sc.sim.dt, math.inf, math.inf, math.inf, 0.0)
    return estimate(M, Kq, Dq, sc.sim.dt)


__all__ = ["H_COARSE", "Accuracy", "assess", "estimate", "linear_model"]
