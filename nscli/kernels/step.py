"""Small compiled pieces of every control step: Cholesky factor, state checks, saturation.

Each replaces a handful of numpy calls whose overhead (1-4 us each) is larger than their
arithmetic on a 7-vector or a 7 x 7 matrix; the reference versions are the numpy lines
in :mod:`nscli.state` and :mod:`nscli.runner`.
"""

from __future__ import annotations

import numpy as np

from . import njit


@njit
def cholesky_inverse(M):
    """(L, L^-1) with M = L L^T, L lower triangular (Cholesky-Banachiewicz, then forward
    substitution); ok=False when M is not numerically positive definite."""
    n = M.shape[0]
    L = np.zeros((n, n))
    Linv = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not s > 0.0:
                    return L, Linv, False
                L[i, i] = np.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    for j in range(n):  # column j of L^-1: L x = e_j, x[:j] = 0
        Linv[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * Linv[k, j]
            Linv[i, j] = s / L[i, i]
    return L, Linv, True


@njit
def check_state(q, v, vmax):
    """0 if q, v are finite and max |v| <= vmax; 1 if not finite; 2 if too fast. Also max |v|."""
    fastest = 0.0
    for i in range(q.shape[0]):
        if not (np.isfinite(q[i]) and np.isfinite(v[i])):
            return 1, np.nan
        a = abs(v[i])
        if a > fastest:
            fastest = a
    return (2 if fastest > vmax else 0), fastest


@njit
def saturate(tau, effort, out):
    """out = clip(tau, -effort, effort); True if any element was clipped."""
    clipped = False
    for i in range(tau.shape[0]):
        x = tau[i]
        e = effort[i]
        if x > e:
            x = e
            clipped = True
        elif x < -e:
            x = -e
            clipped = True
        out[i] = x
    return clipped


@njit
def compliance_force(K, D, err, xdot_err):
    """(F, V) = (-K err - D xdot_err, 1/2 err^T K err) for diagonal K, D (2013 eq. (20)-(21))."""
    m = err.shape[0]
    F = np.empty(m)
    V = 0.0
    for i in range(m):
        ke = K[i] * err[i]
        F[i] = -ke - D[i] * xdot_err[i]
        V += err[i] * ke
    return F, 0.5 * V


@njit
def all_finite(x):
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return False
    return True


@njit
def joint_compliance(q, v, idx, ref_x, ref_v, K, D):
    """(err, F, V) of a joint compliance on joints ``idx``: err = q[idx] - x_d, F = -K err - D (q'[idx] - x'_d)."""
    m = idx.shape[0]
    err = np.empty(m)
    F = np.empty(m)
    V = 0.0
    for i in range(m):
        j = idx[i]
        e = q[j] - ref_x[i]
        ke = K[i] * e
        err[i] = e
        F[i] = -ke - D[i] * (v[j] - ref_v[i])
        V += e * ke
    return err, F, 0.5 * V


@njit
def sum_levels(tau_levels, g, with_g):
    """sum_i tau_i (+ g): the commanded torque of 2013 eq. (19) before tau_mu (rows summed in order)."""
    r, n = tau_levels.shape
    out = np.zeros(n)
    for i in range(r):
        for c in range(n):
            out[c] += tau_levels[i, c]
    if with_g:
        for c in range(n):
            out[c] = out[c] + g[c]
    return out
