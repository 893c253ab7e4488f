"""Compiled SO(3) log and its Jacobian (reference: Pinocchio's ``pin.log3`` / ``pin.Jlog3``).

The arithmetic is that of Pinocchio 3/4 (``src/spatial/log.hxx``), step by step and in
the same order, so that on the same input the results agree to rounding (tested:
tests/test_kernel_cartesian.py; ~1e-15, except where Pinocchio's formula is itself
ill-conditioned: for pi - theta in (3.5e-3, 0.1) a last-bit difference of the trace (the
Pinocchio binary contracts its cross products to FMAs, numba here is IEEE without
contraction) becomes a relative ~eps / (pi - theta)^2 of log, <= ~1e-10):

- log3: renormalize R (columns 0, 1 normalized, 2 = 0 x 1, 0 = 1 x 2); with
  cos = (tr - 1) / 2, theta = acos(cos) (sqrt(2 (1 - cos) + eps^2) once tr > 3 - eps^(1/3))
  and log = theta / sin(theta) * unskew(R), with the series 1 + |a|^2/6 + 3|a|^4/40 of
  theta / sin(theta) in |a| = sin(theta) when theta < eps^(1/3). Once cos < -1 + eps^(1/3)
  (theta within ~3.5e-3 of pi, where unskew(R) ~ sin(theta) loses the axis) the axis comes
  from the symmetric part: the largest of 2 R_ii - tr + 1 (= 4 a_i^2 sin^2(theta/2))
  picks the component i0 that is computed by a square root, the others from R_ij + R_ji,
  the angle 2 atan2(|axis|, w) with w from R_ij - R_ji.
- Jlog3(theta, log) = alpha log log^T + d I + [log]_x / 2 with
  d = theta sin(theta) / (2 (1 - cos(theta))), alpha = 1/theta^2 - sin / (2 theta (1 - cos)),
  and the series alpha = 1/12 + theta^2/720, d = 1 - theta^2/12 below theta = eps^(1/4).

Jlog3(R) is Pinocchio's *right* Jacobian of log3 at R; for e = log3(E),
J_l^{-1}(e) = Jlog3(E^T) (see :mod:`nscli.tasks.cartesian`).

The helpers work on scalars (temporary arrays only in the branch near pi) and are not recursive.
"""

from __future__ import annotations

import math

import numpy as np

from . import njit

EPS = float(np.finfo(np.float64).eps)
#: TaylorSeriesExpansion<double>::precision<2>() and <3>(): eps^(1/3), eps^(1/4)
PREC2 = math.pow(EPS, 1.0 / 3.0)
PREC3 = math.pow(EPS, 1.0 / 4.0)


@njit
def _axis_from_symmetric(i0, val, R):
    """internal::compute_theta_axis<i0>: (angle, a0, a1, a2) from the symmetric part of R."""
    i1 = (i0 + 1) % 3
    i2 = (i0 + 2) % 3
    sign = 1.0 if R[i2, i1] >= R[i1, i2] else -1.0
    s = math.sqrt(val + EPS + EPS * EPS) * sign
    f = 1.0 / (2.0 * s)
    a = np.empty(3)  # in index order i0, i1, i2 -> written to component slots below
    x0 = s / 2.0
    x1 = f * (R[i1, i0] + R[i0, i1])
    x2 = f * (R[i2, i0] + R[i0, i2])
    w = f * (R[i2, i1] - R[i1, i2])
    a[i0] = x0
    a[i1] = x1
    a[i2] = x2
    norm = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    angle = 2.0 * math.atan2(norm, w)
    return angle, a[0] / norm, a[1] / norm, a[2] / norm


@njit
def log3_parts(R):
    """(w0, w1, w2, theta): w = log3(R) and theta = |w| in [0, pi], as Pinocchio's log3."""
    # renormalize_rotation_matrix
    n0 = math.sqrt(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0] + R[2, 0] * R[2, 0])
    n1 = math.sqrt(R[0, 1] * R[0, 1] + R[1, 1] * R[1, 1] + R[2, 1] * R[2, 1])
    c00, c10, c20 = R[0, 0] / n0, R[1, 0] / n0, R[2, 0] / n0
    c01, c11, c21 = R[0, 1] / n1, R[1, 1] / n1, R[2, 1] / n1
    c02 = c10 * c21 - c20 * c11  # col2 = col0 x col1
    c12 = c20 * c01 - c00 * c21
    c22 = c00 * c11 - c10 * c01
    c00 = c11 * c22 - c21 * c12  # col0 = col1 x col2
    c10 = c21 * c02 - c01 * c22
    c20 = c01 * c12 - c11 * c02

    tr = c00 + c11 + c22
    cos_value = (tr - 1.0) / 2.0
    if cos_value >= -1.0 + PREC2:
        if tr <= 3.0 - PREC2:
            theta = math.acos(cos_value)  # tr >= -1 + prec holds here
        else:
            theta = math.sqrt(2.0 * (1.0 - cos_value) + EPS * EPS)
        a0 = 0.5 * (c21 - c12)
        a1 = 0.5 * (c02 - c20)
        a2 = 0.5 * (c10 - c01)
        if theta >= PREC2:
            t = theta / math.sin(theta)
        else:
            n2 = a0 * a0 + a1 * a1 + a2 * a2
            t = 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0
        return t * a0, t * a1, t * a2, theta
    # theta near pi: the axis from the symmetric part (the branch Pinocchio selects)
    Rn = np.empty((3, 3))
    Rn[0, 0], Rn[1, 0], Rn[2, 0] = c00, c10, c20
    Rn[0, 1], Rn[1, 1], Rn[2, 1] = c01, c11, c21
    Rn[0, 2], Rn[1, 2], Rn[2, 2] = c02, c12, c22
    v0 = 2.0 * c00 - tr + 1.0
    v1 = 2.0 * c11 - tr + 1.0
    v2 = 2.0 * c22 - tr + 1.0
    if v0 >= v1:
        if v0 >= v2:
            i0, val = 0, v0
        else:
            i0, val = 2, v2
    elif v1 >= v2:
        i0, val = 1, v1
    else:
        i0, val = 2, v2
    theta, x0, x1, x2 = _axis_from_symmetric(i0, val, Rn)
    return theta * x0, theta * x1, theta * x2, theta


@njit
def jlog3_into(theta, w0, w1, w2, out):
    """out (3, 3) = Jlog3(theta, w) as Pinocchio's Jlog3_impl."""
    st = math.sin(theta)
    ct = math.cos(theta)
    st_1mct = st / (1.0 - ct)
    if theta < PREC3:
        alpha = 1.0 / 12.0 + theta * theta / 720.0
        d = 0.5 * (2.0 - theta * theta / 6.0)
    else:
        alpha = 1.0 / (theta * theta) - st_1mct / (2.0 * theta)
        d = 0.5 * (theta * st_1mct)
    b0, b1, b2 = alpha * w0, alpha * w1, alpha * w2
    out[0, 0] = b0 * w0 + d
    out[0, 1] = b0 * w1
    out[0, 2] = b0 * w2
    out[1, 0] = b1 * w0
    out[1, 1] = b1 * w1 + d
    out[1, 2] = b1 * w2
    out[2, 0] = b2 * w0
    out[2, 1] = b2 * w1
    out[2, 2] = b2 * w2 + d
    h0, h1, h2 = 0.5 * w0, 0.5 * w1, 0.5 * w2  # addSkew(log / 2)
    out[0, 1] -= h2
    out[0, 2] += h1
    out[1, 0] += h2
    out[1, 2] -= h0
    out[2, 0] -= h1
    out[2, 1] += h0


@njit
def log3(R):
    """(log3(R), theta) as arrays/float: Pinocchio's ``pin.log3(R)``."""
    w0, w1, w2, theta = log3_parts(R)
    w = np.empty(3)
    w[0], w[1], w[2] = w0, w1, w2
    return w, theta


@njit
def jlog3(R):
    """Pinocchio's ``pin.Jlog3(R)``: Jlog3(theta, log3(R))."""
    w0, w1, w2, theta = log3_parts(R)
    out = np.empty((3, 3))
    jlog3_into(theta, w0, w1, w2, out)
    return out


# --- Cartesian tasks (reference: nscli.tasks.cartesian.CartesianTask, numpy path) --------------
# Kept in this module with log3/Jlog3: numba's cache does not notice edits of callees that
# live in another module.


@njit
def _orientation(R, Rd, E, A):
    """E = R Rd^T and A = J_l^-1(e) = Jlog3(E^T) in place; returns e = log3(E) as scalars."""
    for i in range(3):
        for j in range(3):
            E[i, j] = R[i, 0] * Rd[j, 0] + R[i, 1] * Rd[j, 1] + R[i, 2] * Rd[j, 2]
    e0, e1, e2, _ = log3_parts(E)
    u0, u1, u2, th = log3_parts(E.T)
    jlog3_into(th, u0, u1, u2, A)
    return e0, e1, e2


@njit
def _rows(J6, A, lin, ang, J):
    """J = [J6[lin]; (A J6[3:])[ang]]: position rows of J6, orientation rows through A = J_l^-1(e)."""
    n = J6.shape[1]
    nl = lin.shape[0]
    for i in range(nl):
        for c in range(n):
            J[i, c] = J6[lin[i], c]
    for i in range(ang.shape[0]):
        r = ang[i]
        a0, a1, a2 = A[r, 0], A[r, 1], A[r, 2]
        for c in range(n):
            J[nl + i, c] = a0 * J6[3, c] + a1 * J6[4, c] + a2 * J6[5, c]


@njit
def _stale(ref_x, nl, Rd):
    """True unless Rd[0] holds the rpy part ref_x[nl:nl + 3] that Rd[1:4] was converted from."""
    return ref_x[nl] != Rd[0, 0] or ref_x[nl + 1] != Rd[0, 1] or ref_x[nl + 2] != Rd[0, 2]


@njit
def cartesian_jacobian(R, J6, ref_x, Rd, lin, ang, J):
    """J (m, n) of a Cartesian task: rows ``lin`` of J6[:3], then rows ``ang`` of J_l^-1(e) J6[3:]
    with e = log3(R R_d^T). ``Rd`` (7, 3): [rpy_d; R_d; (unused here)]; returns False and
    leaves J untouched if Rd[0] is not the rpy part of ref_x (the caller converts, calls again)."""
    A = np.empty((3, 3))
    if ang.shape[0] > 0:
        if _stale(ref_x, lin.shape[0], Rd):
            return False
        E = np.empty((3, 3))
        _orientation(R, Rd[1:4], E, A)
    _rows(J6, A, lin, ang, J)
    return True


@njit
def cartesian_eval(R, p, J6, v, ref_x, ref_v, Rd, h, lin, ang, K, D, J, F, err):
    """A Cartesian compliance (CartesianTask.evaluate): fills J (m, n), F (m,), err (m,), returns (V, status).

    err = [p[lin] - x_d; log3(R R_d^T)[ang]], J as :func:`cartesian_jacobian`,
    e' = J v - [x'_d; (J_l^-1 E w_d)[ang]], F = -K err - D e', V = 1/2 err^T K err.
    ``Rd`` (7, 3) holds [rpy_d; R_d; R_dh], converted by the caller (Pinocchio's rpyToMatrix):
    the rotation rate of the rpy reference is the finite difference w_d = log3(R_dh R_d^T) / h,
    R_dh = rpy(rpy_d + h rpy'_d). With h < 0 nothing is computed and status is 1 if Rd[0] is not
    the rpy part of ref_x, or 2 if that part moves (rpy'_d != 0); with h = 0 the reference is
    taken at rest, with h > 0 as moving. Status 0: J, F, err and V are filled.
    """
    n = J6.shape[1]
    nl = lin.shape[0]
    na = ang.shape[0]
    m = nl + na
    if na > 0 and h < 0.0:
        if _stale(ref_x, nl, Rd):
            return 0.0, 1
        if ref_v[nl] != 0.0 or ref_v[nl + 1] != 0.0 or ref_v[nl + 2] != 0.0:
            return 0.0, 2
    for i in range(nl):
        err[i] = p[lin[i]] - ref_x[i]
    E = np.empty((3, 3))
    A = np.empty((3, 3))
    if na > 0:
        e0, e1, e2 = _orientation(R, Rd[1:4], E, A)
        for i in range(na):
            r = ang[i]
            err[nl + i] = e0 if r == 0 else (e1 if r == 1 else e2)
    _rows(J6, A, lin, ang, J)
    xd = np.empty(m)
    for i in range(m):
        s = 0.0
        for c in range(n):
            s += J[i, c] * v[c]
        xd[i] = s
    for i in range(nl):
        xd[i] -= ref_v[i]
    if na > 0 and h > 0.0:
        W = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                W[i, j] = Rd[4 + i, 0] * Rd[1 + j, 0] + Rd[4 + i, 1] * Rd[1 + j, 1] + Rd[4 + i, 2] * Rd[1 + j, 2]
        w0, w1, w2, _ = log3_parts(W)
        w0, w1, w2 = w0 / h, w1 / h, w2 / h
        g0 = E[0, 0] * w0 + E[0, 1] * w1 + E[0, 2] * w2
        g1 = E[1, 0] * w0 + E[1, 1] * w1 + E[1, 2] * w2
        g2 = E[2, 0] * w0 + E[2, 1] * w1 + E[2, 2] * w2
        for i in range(na):
            r = ang[i]
            xd[nl + i] -= A[r, 0] * g0 + A[r, 1] * g1 + A[r, 2] * g2
    V = 0.0
    for i in range(m):  # as step.compliance_force
        ke = K[i] * err[i]
        F[i] = -ke - D[i] * xd[i]
        V += err[i] * ke
    return 0.5 * V, 0


@njit
def _rotate(phi0, phi1, phi2, R, out):
    """out = exp3(phi) R (Rodrigues; for |phi| < 1e-3 its series to the 4th order)."""
    th2 = phi0 * phi0 + phi1 * phi1 + phi2 * phi2
    if th2 < 1e-6:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = np.sqrt(th2)
        a, b = np.sin(th) / th, (1.0 - np.cos(th)) / th2
    P = np.array(((0.0, -phi2, phi1), (phi2, 0.0, -phi0), (-phi1, phi0, 0.0)))
    X = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            X[i, j] = (1.0 if i == j else 0.0) + a * P[i, j] + b * (P[i, 0] * P[0, j] + P[i, 1] * P[1, j] + P[i, 2] * P[2, j])
    for i in range(3):
        for j in range(3):
            out[i, j] = X[i, 0] * R[0, j] + X[i, 1] * R[1, j] + X[i, 2] * R[2, j]


@njit
def cartesian_jacobian_rate(R, J6, J6d, v, ref_x, Rd, lin, ang, h, Jd):
    """Jd (m, n) = dJ/dt along v of :func:`cartesian_jacobian` (reference held): rows ``lin``
    of J6d exactly; rows ``ang`` by the central difference of cartesian_jacobian over
    s = h / |v| along R -> exp3(+-s w) R (w = J6[3:] v), J6 -> J6 +- s J6d. Returns False and
    leaves Jd untouched if Rd is stale (as cartesian_jacobian)."""
    n = J6.shape[1]
    nl = lin.shape[0]
    for i in range(nl):
        for c in range(n):
            Jd[i, c] = J6d[lin[i], c]
    if ang.shape[0] == 0:
        return True
    if _stale(ref_x, nl, Rd):
        return False
    speed = 0.0
    for c in range(n):
        speed += v[c] * v[c]
    speed = np.sqrt(speed)
    if speed == 0.0:
        for i in range(nl, Jd.shape[0]):
            for c in range(n):
                Jd[i, c] = 0.0
        return True
    s = h / speed
    w = np.zeros(3)
    for k in range(3):
        t = 0.0
        for c in range(n):
            t += J6[3 + k, c] * v[c]
        w[k] = t
    m = nl + ang.shape[0]
    Rs, E, A = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    J6s = np.empty(J6.shape)
    Jp, Jm = np.empty((m, n)), np.empty((m, n))
    for sign in (1.0, -1.0):
        _rotate(sign * s * w[0], sign * s * w[1], sign * s * w[2], R, Rs)
        for i in range(6):
            for c in range(n):
                J6s[i, c] = J6[i, c] + sign * s * J6d[i, c]
        _orientation(Rs, Rd[1:4], E, A)
        _rows(J6s, A, lin, ang, Jp if sign > 0 else Jm)
    for i in range(nl, m):
        for c in range(n):
            Jd[i, c] = (Jp[i, c] - Jm[i, c]) / (2.0 * s)
    return True
