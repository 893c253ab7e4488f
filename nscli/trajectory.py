r"""Reference trajectories of task coordinates.

A reference is constant, or interpolated between waypoints ``(t_k, x_k)``:

- ``linear``; ``min_jerk`` (rest to rest per segment, s(u) = 10u^3 - 15u^4 + 6u^5: it
  stops at every waypoint);
- ``spline``: through the waypoints without stopping, a piecewise quintic with
  continuous position, velocity, acceleration, jerk and snap at the inner waypoints
  (C^4) and rest (zero velocity and acceleration) at the first and the last, so that it
  joins the holds before and after C^2; with two waypoints it is ``min_jerk``;
- ``circle`` (positions): center c, radius r, a plane spanned by unit e1, e2, period T,
  from t0 and start angle phi0: x = c + r (cos th e1 + sin th e2), with the angular speed
  ramped in from rest over ``ramp`` seconds by a minimum-jerk speed profile (C^2).

Orientation parts given as roll-pitch-yaw may be interpolated on SO(3) (``rotation:
slerp``): R(t) = R_k Exp(s(u) Log(R_k^T R_k+1)) with the segment's time profile s of
``linear`` or ``min_jerk``, the angular velocity R_k s'(u) Log(...) (world frame) turned
into rpy rates through the inverse rpy Jacobian (Pinocchio); the rpy values are
Pinocchio's matrixToRpy of R(t). With ``spline`` the orientation is the cumulative form
of the same C^4 spline on SO(3) (Kim, Kim and Shin 1995, "A general construction scheme
for unit quaternion curves with simple high order derivatives"):

.. math::  R(t) = R_0 \prod_{j=1}^{k-1} \mathrm{Exp}(c_j(t)\, \omega_j),\qquad
           \omega_j = \mathrm{Log}(R_{j-1}^T R_j)

where c_j is the scalar spline through the step data (0 at the knots before j, 1 from
knot j on): the spline is linear in its data, so a vector spline is exactly
x_0 + sum_j c_j (x_j - x_{j-1}), and on SO(3) R(t_m) = R_m at every knot. R(t) is as
smooth as the c_j (C^4 inside, C^2 with the holds), and its world angular velocity is
sum_j c_j'(t) P_{j-1} omega_j with P_{j-1} = R_0 Exp(c_1 omega_1) ... Exp(c_{j-1} omega_{j-1}).

Before the first waypoint the reference holds the first value, after the last the last.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

KINDS = ("constant", "linear", "min_jerk", "spline", "circle")
PLANES = {"xy": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)), "yz": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
          "zx": ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)), "xz": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))}


def _quintic(p0, v0, a0, p1, v1, a1, T: float) -> np.ndarray:
    """Coefficients c0..c5 in u = (t - t0) / T of the quintic with the given position,
    velocity and acceleration at both ends (rows: coefficient, columns: dimensions)."""
    dp = p1 - p0
    return np.array([
        p0, v0 * T, 0.5 * a0 * T * T,
        10.0 * dp - (6.0 * v0 + 4.0 * v1) * T - (1.5 * a0 - 0.5 * a1) * T * T,
        -15.0 * dp + (8.0 * v0 + 7.0 * v1) * T + (1.5 * a0 - a1) * T * T,
        6.0 * dp - 3.0 * (v0 + v1) * T - 0.5 * (a0 - a1) * T * T,
    ])


def spline_coefficients(times, values: np.ndarray) -> np.ndarray:
    """(k-1, 6, m): the quintic pieces of the C^4 spline through (times, values) with zero
    velocity and acceleration at both ends. The inner knots' velocities and accelerations
    solve the linear conditions jerk and snap continuous (built by superposition: the
    pieces are linear in the knot data)."""
    t = np.asarray(times, dtype=float)
    P = np.asarray(values, dtype=float)
    k, m = P.shape
    T = np.diff(t)
    ni = k - 2  # inner knots: unknowns v_i, a_i
    if ni <= 0:
        z = np.zeros(m)
        return np.array([_quintic(P[0], z, z, P[1], z, z, T[0])])

    def pieces(V, A, Pk):
        return [_quintic(Pk[i], V[i], A[i], Pk[i + 1], V[i + 1], A[i + 1], T[i]) for i in range(k - 1)]

    def mismatch(V, A, Pk):
        """Jerk and snap jumps at the inner knots, (2 ni, m)."""
        cs = pieces(V, A, Pk)
        out = []
        for i in range(1, k - 1):
            c, d = cs[i - 1], cs[i]
            T0, T1 = T[i - 1], T[i]
            jerk_end = (6.0 * c[3] + 24.0 * c[4] + 60.0 * c[5]) / T0 ** 3
            snap_end = (24.0 * c[4] + 120.0 * c[5]) / T0 ** 4
            out += [jerk_end - 6.0 * d[3] / T1 ** 3, snap_end - 24.0 * d[4] / T1 ** 4]
        return np.array(out)

    Z = np.zeros((k, m))
    b = -mismatch(Z, Z, P)  # the affine part
    M = np.zeros((2 * ni, 2 * ni))
    P0 = np.zeros((k, m))
    for j in range(2 * ni):  # the linear part, column by column (one dimension suffices)
        V, A = np.zeros((k, 1)), np.zeros((k, 1))
        (V if j % 2 == 0 else A)[1 + j // 2, 0] = 1.0
        M[:, j] = mismatch(V, A, P0[:, :1])[:, 0]
    x = np.linalg.solve(M, b)
    V, A = np.zeros((k, m)), np.zeros((k, m))
    V[1:-1], A[1:-1] = x[0::2], x[1::2]
    return np.array(pieces(V, A, P))


@dataclass(frozen=True)
class Circle:
    center: np.ndarray
    radius: float
    e1: np.ndarray
    e2: np.ndarray
    period: float
    t0: float = 0.0
    phase: float = 0.0
    ramp: float = 0.0

    def angle(self, t: float) -> tuple[float, float]:
        """(theta, theta'): speed w = 2 pi / T reached from rest over ``ramp`` with
        w(t) = w s(u), s the minimum-jerk profile, theta its integral."""
        w = 2.0 * math.pi / self.period
        tau = t - self.t0
        if tau <= 0.0:
            return self.phase, 0.0
        R = self.ramp
        if R > 0.0 and tau < R:
            u = tau / R
            return (self.phase + w * R * u ** 4 * (2.5 - 3.0 * u + u * u),
                    w * u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u))
        return self.phase + w * (0.5 * R + (tau - R)), w  # the ramp's integral is R / 2


@dataclass(frozen=True)
class Reference:
    """x_d(t) and its time derivative; ``times`` strictly increasing.

    ``rotation``: index of an rpy triple in the values interpolated on SO(3) (slerp), or
    None; ``circle``: the circle of a ``circle`` reference (the values hold its start
    point and the fixed rest: an rpy triple of a pose task)."""

    kind: str
    times: tuple[float, ...]
    values: np.ndarray  # (k, m)
    rotation: int | None = None
    circle: Circle | None = None
    _coef: np.ndarray | None = field(default=None, compare=False, repr=False)

    _steps: np.ndarray | None = field(default=None, compare=False, repr=False)  # c_j's pieces (spline + rotation)
    _omega: np.ndarray | None = field(default=None, compare=False, repr=False)  # (k-1, 3) Log(R_{j-1}^T R_j)

    def __post_init__(self) -> None:
        if self.kind == "spline":
            object.__setattr__(self, "_coef", spline_coefficients(self.times, self.values))
            if self.rotation is not None:  # the cumulative SO(3) spline (module doc)
                import pinocchio as pin

                k = len(self.times)
                step = (np.arange(k)[:, None] >= np.arange(1, k)[None, :]).astype(float)  # (k, k-1): [i >= j]
                object.__setattr__(self, "_steps", spline_coefficients(self.times, step))
                r = self.rotation
                Rs = [pin.rpy.rpyToMatrix(*map(float, v[r:r + 3])) for v in self.values]
                object.__setattr__(self, "_omega", np.array([pin.log3(Rs[j - 1].T @ Rs[j]) for j in range(1, k)]))

    @classmethod
    def constant(cls, value: np.ndarray) -> Reference:
        return cls("constant", (0.0,), np.atleast_2d(np.asarray(value, dtype=float)))

    @property
    def dim(self) -> int:
        return int(self.values.shape[1])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(x_d(t), xdot_d(t)); arrays of shape (m,)."""
        vals = self.values
        if self.kind == "circle":
            return self._circle(t)
        if self.kind == "constant" or t <= self.times[0]:
            return vals[0], np.zeros(self.dim)
        if t >= self.times[-1]:
            return vals[-1], np.zeros(self.dim)
        k = bisect.bisect_right(self.times, t) - 1
        t0, t1 = self.times[k], self.times[k + 1]
        T = t1 - t0
        u = (t - t0) / T
        if self.kind == "spline":
            assert self._coef is not None  # made by __post_init__ for a spline
            c = self._coef[k]
            x = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))))
            xd = (c[1] + u * (2.0 * c[2] + u * (3.0 * c[3] + u * (4.0 * c[4] + u * 5.0 * c[5])))) / T
            if self.rotation is not None:
                assert self._steps is not None and self._omega is not None  # __post_init__: a rotation spline
                c = self._steps[k]
                cj = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))))
                cjd = (c[1] + u * (2.0 * c[2] + u * (3.0 * c[3] + u * (4.0 * c[4] + u * 5.0 * c[5])))) / T
                r = self.rotation
                x[r:r + 3], xd[r:r + 3] = spline_rpy(vals[0, r:r + 3], self._omega, cj, cjd)
            return x, xd
        dx = vals[k + 1] - vals[k]
        if self.kind == "linear":
            s, ds = u, 1.0 / T
        else:
            s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
            ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / T
        x, xd = vals[k] + s * dx, ds * dx
        if self.rotation is not None:
            x, xd = x.copy(), xd.copy()
            r = self.rotation
            x[r:r + 3], xd[r:r + 3] = slerp_rpy(vals[k, r:r + 3], vals[k + 1, r:r + 3], s, ds)
        return x, xd

    def _circle(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        c = self.circle
        assert c is not None
        th, thd = c.angle(t)
        x = self.values[0].copy()
        xd = np.zeros(self.dim)
        x[:3] = c.center + c.radius * (math.cos(th) * c.e1 + math.sin(th) * c.e2)
        xd[:3] = c.radius * thd * (-math.sin(th) * c.e1 + math.cos(th) * c.e2)
        return x, xd


def slerp_rpy(rpy0: np.ndarray, rpy1: np.ndarray, s: float, ds: float) -> tuple[np.ndarray, np.ndarray]:
    """rpy of R0 Exp(s Log(R0^T R1)) and its rate for s' = ds (section doc)."""
    import pinocchio as pin

    R0 = pin.rpy.rpyToMatrix(*map(float, rpy0))
    R1 = pin.rpy.rpyToMatrix(*map(float, rpy1))
    w = pin.log3(R0.T @ R1)
    R = R0 @ pin.exp3(s * w)
    rpy = pin.rpy.matrixToRpy(R)
    omega = R0 @ (ds * w)  # world frame
    return rpy, pin.rpy.computeRpyJacobianInverse(rpy, pin.WORLD) @ omega


def spline_rpy(rpy0: np.ndarray, omega: np.ndarray, c: np.ndarray, cd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """rpy of R_0 prod_j Exp(c_j omega_j) and its rate for c' = cd (module doc)."""
    import pinocchio as pin

    P = pin.rpy.rpyToMatrix(*map(float, rpy0))
    w = np.zeros(3)
    for j in range(len(c)):
        w += cd[j] * (P @ omega[j])  # world frame: P_{j-1} omega_j
        P = P @ pin.exp3(c[j] * omega[j])
    rpy = pin.rpy.matrixToRpy(P)
    return rpy, pin.rpy.computeRpyJacobianInverse(rpy, pin.WORLD) @ w


# --- the `trajectory:` node of a scenario --------------------------------------------------

def parse_trajectory(rd, node, p: str, dim: int, what: str, rpy_at: int | None = None) -> Reference:
    """A Reference from a scenario's ``trajectory`` node at key path p, read with the
    scenario's :class:`~nscli.reader.Reader` rd (errors name the file and key path)."""
    tr = rd.mapping(node, p, {"kind", "waypoints", "rotation", "center", "radius", "plane", "period", "start",
                              "phase", "ramp", "rpy"})
    kind = rd.choice(tr, "kind", p, ["linear", "min_jerk", "spline", "circle"], "min_jerk")
    if kind == "circle":
        return _parse_circle(rd, tr, p, dim, rpy_at)
    for key in ("center", "radius", "plane", "period", "start", "phase", "ramp", "rpy"):
        if key in tr:
            rd.fail(f"{p}.{key}", f"belongs to `kind: circle`, not {kind!r}")
    rotation = rd.choice(tr, "rotation", p, ["rpy", "slerp"], "rpy")
    if rotation == "slerp" and rpy_at is None:
        rd.fail(f"{p}.rotation", "slerp interpolates an orientation: only for tasks with roll, pitch, yaw values")
    wps = rd.get(tr, "waypoints", p)
    if not isinstance(wps, list) or len(wps) < 2:
        rd.fail(f"{p}.waypoints", "must be a list of at least two {t, value} entries")
    times: list[float] = []
    values: list[np.ndarray] = []
    for k, wp in enumerate(wps):
        wpath = f"{p}.waypoints[{k}]"
        rd.mapping(wp, wpath, {"t", "value"})
        t = rd.number(wp, "t", wpath, nonneg=True)
        if times and t <= times[-1]:
            rd.fail(f"{wpath}.t", f"times must increase strictly ({t} after {times[-1]})")
        times.append(t)
        values.append(rd.vector(wp, "value", wpath, dim, what=what))
    return Reference(kind, tuple(times), np.array(values), rotation=rpy_at if rotation == "slerp" else None)


def _parse_circle(rd, tr: dict, p: str, dim: int, rpy_at: int | None) -> Reference:
    """kind: circle: center, radius, plane (xy|yz|zx|xz), period, start, phase, ramp; rpy for a pose task."""
    if dim not in (3, 6) or (dim == 6 and rpy_at != 3):
        rd.fail(f"{p}.kind", "a circle is a path of positions: for x, y, z references (all three position axes, "
                             "and `rpy` for a pose task)")
    if "waypoints" in tr or "rotation" in tr:
        rd.fail(p, "a circle takes center, radius, plane, period (and start, phase, ramp), no waypoints or rotation")
    if dim == 3 and "rpy" in tr:
        rd.fail(f"{p}.rpy", "only for a pose task (x, y, z and roll, pitch, yaw)")
    center = rd.vector(tr, "center", p, 3)
    radius = rd.number(tr, "radius", p, positive=True)
    plane = rd.choice(tr, "plane", p, list(PLANES), "xy")
    period = rd.number(tr, "period", p, positive=True)
    circ = Circle(center, radius, np.array(PLANES[plane][0]), np.array(PLANES[plane][1]), period,
                  rd.number(tr, "start", p, 0.0, nonneg=True), rd.number(tr, "phase", p, 0.0),
                  rd.number(tr, "ramp", p, 0.25 * period, nonneg=True))
    rest = rd.vector(tr, "rpy", p, 3) if dim == 6 else np.zeros(0)
    x0 = np.concatenate([center + radius * (np.cos(circ.phase) * circ.e1 + np.sin(circ.phase) * circ.e2), rest])
    return Reference("circle", (circ.t0,), x0[None, :], circle=circ)
