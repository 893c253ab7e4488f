"""Compiled tau_mu of Dietrich et al. 2013, eq. (22): the kernel of :func:`nscli.compensation.tau_mu`.

:func:`tau_mu` returns what the reference

    dec = compensation.decompose(M3, Js)
    compensation.tau_mu(split(dec, 0), split(dec, 1), split(dec, 2), h, M3[0], C, v)

returns, for the three configurations q, q + h u, q - h u (u = q'/|q'|) stacked in M3 and
in each level's Jacobian stack Js[i] (3, m_i, n), with the same arithmetic per level:
M^-1 by Cholesky; Lambda_1 = (J_1 M^-1 J_1^T)^-1, X_1 = M^-1 J_1^T Lambda_1, Jbar_1 = J_1;
for 2 <= i < r the augmented null space N_i = I - J_a^T (J_a M^-1 J_a^T)^-1 J_a M^-1
(eq. (10)), Z_i = J_i M^-1 N_i (eq. (13)), Lambda_i = Z_i M Z_i^T, X_i = Z_i^T,
Jbar_i = Lambda_i^-1 Z_i M (eq. (5)); then the sum of eq. (22) with the derivatives of X_j
(j < r) and Jbar_i (i < r) by the central difference along q'.

The last level. The reference takes Z_r = V_{r-1}^T, an orthonormal basis of the null
space of J_a,r-1 = (J_1; ...; J_r-1) from an SVD. In eq. (22) that level enters only

- at q (the derivative terms need X_j, Jbar_i at q +- h u only for j, i < r), and
- through X_r Jbar_r = P_r M and Jbar_r^T Lambda_r Jbar_r = M P_r M, where
  P_r = Z_r^T (Z_r M Z_r^T)^-1 Z_r; the rows of Z_r span null(J_a), so
  P_r = M^-1 - M^-1 J_a^T (J_a M^-1 J_a^T)^-1 J_a M^-1 = M^-1 N_r

for any basis. The kernel therefore uses P_r = M^-1 N_r (the same projector as the middle
levels') and no basis at all; with J_a of full row rank (which the levels above it being
regular implies) this is the reference's null space, rank n - rank(J_a).

Singular levels. Every inverse is a Cholesky factorisation of a Gram matrix; the one of
G = J_a M^-1 J_a^T (all rows above the last level) is computed once, its leading blocks
are the (J_1..J_i) Gram matrices of the levels. A pivot d of row p (level i) is the
Schur complement of the rows above it, i.e. Lambda_i's, and the factorisation is refused
when d <= :data:`SINGULAR_TOL` * (J M^-1 J^T)_pp (16 eps: the pivot is at the rounding
level of its diagonal, i.e. level i's rows lie within ~6e-8 rad, in the M^-1 metric, of
the span of the rows above them), or when M is not positive definite. The kernel returns
a status; :func:`tau_mu` turns it into ``np.linalg.LinAlgError`` (the runner's "tau_mu
needs full-rank levels"). The reference raises on exactly singular matrices (LU pivot 0);
closer than ~6e-8 rad both are rounding noise, and only there can the two differ in
whether they refuse.
"""

from __future__ import annotations

import numpy as np

from ..kernels import njit

SINGULAR_TOL = 16 * 2.220446049250313e-16  # relative Cholesky pivot at rounding level: the level is singular

OK = -1  # status: no singular level
M_SINGULAR = -2  # status: M is not positive definite


@njit
def _cholesky(A, k, scale, tol, L):
    """Lower L (leading k x k of L) with L L^T = A[:k, :k]; the first row whose pivot is
    <= tol * scale[row] (or not finite), or -1."""
    for j in range(k):
        s = A[j, j]
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not (s > tol * scale[j]) or not np.isfinite(s):
            return j
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, k):
            t = A[i, j]
            for p in range(j):
                t -= L[i, p] * L[j, p]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return -1


@njit
def _chol_solve(L, k, B):
    """B[:k] <- (L L^T)^-1 B[:k] for the leading k x k block of the lower factor L."""
    for c in range(B.shape[1]):
        for i in range(k):
            t = B[i, c]
            for p in range(i):
                t -= L[i, p] * B[p, c]
            B[i, c] = t / L[i, i]
        for i in range(k - 1, -1, -1):
            t = B[i, c]
            for p in range(i + 1, k):
                t -= L[p, i] * B[p, c]
            B[i, c] = t / L[i, i]


@njit
def _mm(A, B):
    """A B, each entry summed in the order of p (the order of every product in this module)."""
    m, k = A.shape
    n = B.shape[1]
    C = np.empty((m, n))
    for i in range(m):
        for j in range(n):
            t = 0.0
            for p in range(k):
                t += A[i, p] * B[p, j]
            C[i, j] = t
    return C


@njit
def _decompose(M, J, off, nreg, last, Minv, X, Jb, Lam, P):
    """The 2013 coordinates of one configuration for the levels 0..nreg-1 (X (n, ma),
    Jb (ma, n), Lam (ma, ma) block diagonal, ma = off[nreg]) and, if ``last``, the
    projector P = M^-1 N of the level nreg (the last one). Returns a status: OK,
    M_SINGULAR or the index of the singular level."""
    n = M.shape[0]
    ma = off[nreg]
    # M^-1 = L^-T L^-1
    L = np.zeros((n, n))
    dM = np.empty(n)
    for i in range(n):
        dM[i] = M[i, i]
    if _cholesky(M, n, dM, 0.0, L) >= 0:
        return M_SINGULAR
    Li = np.zeros((n, n))  # L^-1, lower
    for c in range(n):
        Li[c, c] = 1.0 / L[c, c]
        for i in range(c + 1, n):
            t = 0.0
            for p in range(c, i):
                t -= L[i, p] * Li[p, c]
            Li[i, c] = t / L[i, i]
    for i in range(n):
        for j in range(i + 1):
            t = 0.0
            for p in range(i, n):
                t += Li[p, i] * Li[p, j]
            Minv[i, j] = t
            Minv[j, i] = t
    # W = J_a M^-1, G = W J_a^T and its Cholesky factor (leading blocks: the levels' Gram matrices)
    W = _mm(J[:ma], Minv)
    G = np.empty((ma, ma))
    for i in range(ma):
        for j in range(i + 1):
            t = 0.0
            for p in range(n):
                t += W[i, p] * J[j, p]
            G[i, j] = t
            G[j, i] = t
    dG = np.empty(ma)
    for i in range(ma):
        dG[i] = G[i, i]
    LG = np.zeros((ma, ma))
    bad = _cholesky(G, ma, dG, SINGULAR_TOL, LG)
    if bad >= 0:
        for i in range(nreg):
            if bad < off[i + 1]:
                return i
        return nreg - 1
    # level 1: Lambda_1 = G_11^-1, X_1 = M^-1 J_1^T Lambda_1 = W_1^T Lambda_1, Jbar_1 = J_1
    k0 = off[1]
    E = np.zeros((k0, k0))
    for i in range(k0):
        E[i, i] = 1.0
    _chol_solve(LG, k0, E)
    for i in range(k0):
        for j in range(k0):
            Lam[i, j] = E[i, j]
    X[:, :k0] = _mm(W[:k0].T, E)
    for i in range(k0):
        for j in range(n):
            Jb[i, j] = J[i, j]
    top = nreg + 1 if last else nreg
    for lev in range(1, top):
        a = off[lev]
        # P = M^-1 N = M^-1 - W_a^T G_aa^-1 W_a (eq. (10))
        Y = W[:a].copy()
        _chol_solve(LG, a, Y)
        Pl = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                t = Minv[i, j]
                for p in range(a):
                    t -= W[p, i] * Y[p, j]
                Pl[i, j] = t
        if lev == nreg:  # the last level: its projector only
            for i in range(n):
                for j in range(n):
                    P[i, j] = Pl[i, j]
            break
        b = off[lev + 1]
        k = b - a
        Z = _mm(J[a:b], Pl)  # eq. (13)
        ZM = _mm(Z, M)
        Lz = _mm(ZM, Z.T)  # Lambda_i = Z M Z^T
        LL = np.zeros((k, k))
        sc = np.empty(k)
        for i in range(k):
            sc[i] = dG[a + i]
        if _cholesky(Lz, k, sc, SINGULAR_TOL, LL) >= 0:
            return lev
        B = ZM.copy()  # Jbar_i = Lambda_i^-1 Z M (eq. (5))
        _chol_solve(LL, k, B)
        for i in range(k):
            for j in range(k):
                Lam[a + i, a + j] = Lz[i, j]
            for j in range(n):
                Jb[a + i, j] = B[i, j]
                X[j, a + i] = Z[i, j]
    return OK


@njit
def _mv(A, x):
    """A x by rows, in the order the sums of this module use."""
    m, n = A.shape
    y = np.zeros(m)
    for i in range(m):
        t = 0.0
        for p in range(n):
            t += A[i, p] * x[p]
        y[i] = t
    return y


@njit
def tau_mu_kernel(M3, J3, off, C, v, h):
    """(tau_mu, status, configuration) of 2013 eq. (22).

    M3 (3, n, n): M at q, q + h u, q - h u; J3 (3, m, n): the regular levels' Jacobians
    concatenated row-wise (priority order) per configuration, level i in rows
    off[i]:off[i+1] (off int64, r + 1 entries, off[0] = 0, off[r] = m); C (n, n) and
    v (n,) at q; h the step along u = v/|v|. status OK, M_SINGULAR or the singular level;
    configuration 0, 1 or 2 where it failed; tau is zero unless status is OK.
    """
    n = M3.shape[1]
    r = off.shape[0] - 1
    nreg = r - 1 if r >= 2 else 1  # levels with their own Z_i (the first is always one)
    ma = off[nreg]
    Minv = np.zeros((3, n, n))
    X = np.zeros((3, n, ma))
    Jb = np.zeros((3, ma, n))
    Lam = np.zeros((3, ma, ma))
    P = np.zeros((n, n))
    tau = np.zeros(n)
    for c in range(3):
        st = _decompose(M3[c], J3[c], off, nreg, c == 0 and r >= 2, Minv[c], X[c], Jb[c], Lam[c], P)
        if st != OK:
            return tau, st, c
    speed = 0.0
    for i in range(n):
        speed += v[i] * v[i]
    speed = np.sqrt(speed)
    if speed == 0.0 or r < 2:
        return tau, OK, 0
    scale = speed / (2.0 * h)
    M = M3[0]
    Mi = Minv[0]
    MinvC = _mm(Mi, C)
    vel = _mv(Jb[0], v)  # v_j = Jbar_j q' (levels < r)
    # s_j = (M^-1 C X_j + dX_j) v_j for j < r (n-vectors)
    s = np.zeros((nreg, n))
    for j in range(nreg):
        a, b = off[j], off[j + 1]
        w = np.zeros(n)
        for i in range(n):
            t = 0.0
            dt = 0.0
            for p in range(a, b):
                t += X[0, i, p] * vel[p]
                dt += (X[1, i, p] - X[2, i, p]) * scale * vel[p]
            w[i] = t
            s[j, i] = dt
        cw = _mv(MinvC, w)
        for i in range(n):
            s[j, i] += cw[i]
    wr = _mv(P, _mv(M, v))  # the last level: X_r v_r = P M q'
    cwr = _mv(MinvC, wr)  # M^-1 C X_r v_r
    # levels i < r: Jbar_i^T Lambda_i (Jbar_i (sum_{j != i, j < r} s_j + M^-1 C X_r v_r) - dJbar_i X_r v_r)
    u = np.zeros(n)
    for lev in range(nreg):
        a, b = off[lev], off[lev + 1]
        k = b - a
        for i in range(n):
            t = 0.0
            for j in range(nreg):
                if j != lev:
                    t += s[j, i]
            u[i] = t + cwr[i]
        y = np.zeros(k)
        for i in range(k):
            t = 0.0
            dt = 0.0
            for p in range(n):
                t += Jb[0, a + i, p] * u[p]
                dt += (Jb[1, a + i, p] - Jb[2, a + i, p]) * scale * wr[p]
            y[i] = t - dt
        acc = np.zeros(k)
        for i in range(k):
            t = 0.0
            for p in range(k):
                t += Lam[0, a + i, a + p] * y[p]
            acc[i] = t
        for i in range(n):
            t = 0.0
            for p in range(k):
                t += Jb[0, a + p, i] * acc[p]
            tau[i] += t
    # the last level: Jbar_r^T Lambda_r Jbar_r sum_{j < r} s_j = M P M sum_j s_j
    for i in range(n):
        t = 0.0
        for j in range(nreg):
            t += s[j, i]
        u[i] = t
    last = _mv(M, _mv(P, _mv(M, u)))
    for i in range(n):
        tau[i] += last[i]
    return tau, OK, 0


@njit
def tau_mu_first_order_kernel(M, C, J, Jd, off, v, h):
    """:func:`tau_mu_kernel` with the outer configurations first-order in time: M3 = [M,
    M + s M', M - s M'] with M' = C + C^T, J3 = [J, J + s J', J - s J'], s = h / |q'|
    (the same difference quotient as M(q +- h u), J(q +- h u), without kinematics there)."""
    n = M.shape[0]
    m = J.shape[0]
    speed = 0.0
    for i in range(n):
        speed += v[i] * v[i]
    speed = np.sqrt(speed)
    s = h / speed if speed > 0.0 else 0.0
    M3 = np.empty((3, n, n))
    J3 = np.empty((3, m, n))
    for i in range(n):
        for j in range(n):
            d = s * (C[i, j] + C[j, i])
            M3[0, i, j] = M[i, j]
            M3[1, i, j] = M[i, j] + d
            M3[2, i, j] = M[i, j] - d
    for i in range(m):
        for j in range(n):
            d = s * Jd[i, j]
            J3[0, i, j] = J[i, j]
            J3[1, i, j] = J[i, j] + d
            J3[2, i, j] = J[i, j] - d
    return tau_mu_kernel(M3, J3, off, C, v, h)


_OFFSETS: dict[tuple[int, ...], np.ndarray] = {}
_CONFIG = ("q", "q + h u", "q - h u")


def offsets(dims) -> np.ndarray:
    """Row offsets (int64, len(dims) + 1) of levels with ``dims`` rows, cached per shape."""
    key = tuple(dims)
    off = _OFFSETS.get(key)
    if off is None:
        off = np.zeros(len(key) + 1, dtype=np.int64)
        off[1:] = np.cumsum(key)
        _OFFSETS[key] = off
    return off


def tau_mu(M3: np.ndarray, Js: list[np.ndarray], C: np.ndarray, v: np.ndarray, h: float) -> np.ndarray:
    """tau_mu of 2013 eq. (22) at q, compiled; what ``compensation.tau_mu`` returns.

    M3 (3, n, n) and Js[i] (3, m_i, n) (the regular levels in priority order) at q,
    q + h u and q - h u, u = v/|v|; C (n, n) and v (n,) at q. Raises
    ``np.linalg.LinAlgError`` when M or a level is singular (module docstring).
    """
    J3 = np.concatenate(Js, axis=1) if len(Js) > 1 else np.ascontiguousarray(Js[0], dtype=np.float64)
    return tau_mu_stacked(M3, J3, offsets([J.shape[1] for J in Js]), C, v, h)


def tau_mu_stacked(M3: np.ndarray, J3: np.ndarray, off: np.ndarray, C: np.ndarray, v: np.ndarray,
                   h: float) -> np.ndarray:
    """:func:`tau_mu` with the levels already stacked row-wise, J3 (3, sum m_i, n), rows off[i]:off[i+1]."""
    tau, status, cfg = tau_mu_kernel(M3, J3, off, C, v, float(h))
    if status != OK:
        what = "M is not positive definite" if status == M_SINGULAR else f"level {status + 1} is singular"
        raise np.linalg.LinAlgError(f"tau_mu: {what} at {_CONFIG[cfg]}")
    return tau


def tau_mu_first_order(M: np.ndarray, C: np.ndarray, J: np.ndarray, Jd: np.ndarray, off: np.ndarray,
                       v: np.ndarray, h: float) -> np.ndarray:
    """tau_mu from M, C and the stacked level Jacobians J and their rates Jd at q
    (:func:`tau_mu_first_order_kernel`); raises like :func:`tau_mu_stacked`."""
    tau, status, cfg = tau_mu_first_order_kernel(M, C, J, Jd, off, v, float(h))
    if status != OK:
        what = "M is not positive definite" if status == M_SINGULAR else f"level {status + 1} is singular"
        raise np.linalg.LinAlgError(f"tau_mu: {what} at {_CONFIG[cfg]}")
    return tau


__all__ = ["M_SINGULAR", "OK", "SINGULAR_TOL", "offsets", "tau_mu", "tau_mu_first_order", "tau_mu_first_order_kernel",
           "tau_mu_kernel", "tau_mu_stacked"]
