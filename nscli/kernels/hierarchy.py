"""Compiled form of :meth:`nscli.hierarchy.Hierarchy.compute` (one call per control step).

The algorithm is the one written out in :mod:`nscli.hierarchy` (the reference, in numpy):
restrict each level to what the levels above leave free, J^_i = J~_i B_i, decompose it
into singular directions, give each direction its activation a_k by the projector rule,
lock them with B_{i+1} = B_i (I - V diag(1 - sqrt(1 - p a_k)) V^T), and project the level's
torque tau_i = L B_i B_i^T J~_i^T F_i (2013 eq. (12), (21); 2012 eq. (21)-(23)).

Differences in arithmetic only, not in mathematics:

- the thin SVD of J^_i is a one-sided (Hestenes) Jacobi SVD of J^_i^T: it orthogonalizes
  the columns of J^_i^T by plane rotations, after which sigma_k = |a_k| and V_k = a_k / |a_k|.
  Jacobi is accurate to working precision relative to each singular value, including small
  ones, which is what the shaping near a singularity needs. Only V and sigma enter the
  result, through V diag(c(sigma)) V^T, which does not depend on the basis chosen within a
  repeated singular value, so the result equals LAPACK's up to rounding;
- (1 x n) levels use the closed form of 2012 eq. (22), as the reference does;
- the leak's (J J^T)^-1 J x is solved by Gaussian elimination with partial pivoting (as
  LAPACK gesv), with a pseudo-inverse where the matrix is exactly singular.

Projector rules by code: 0 continuous (prm = start, width, linear), 1 discontinuous
(prm = epsilon), 2 dls (prm = damping); see :mod:`nscli.projectors`.
"""

from __future__ import annotations

import numpy as np

from . import njit

CONTINUOUS, DISCONTINUOUS, DLS = 0, 1, 2
_JACOBI_TOL = 1e-15
_JACOBI_SWEEPS = 40


@njit
def mm(A, B):
    """A @ B by loops (numba's @ needs SciPy's BLAS; at these sizes loops are as fast)."""
    n, k = A.shape
    m = B.shape[1]
    C = np.zeros((n, m))
    for i in range(n):
        for j in range(k):
            a = A[i, j]
            if a != 0.0:
                for c in range(m):
                    C[i, c] += a * B[j, c]
    return C


@njit
def _sub_abt(B, A, V):
    """B -= A V^T in place (the sums in the order of mm)."""
    n, k = A.shape
    m = V.shape[0]
    for i in range(n):
        for c in range(m):
            t = 0.0
            for j in range(k):
                t += A[i, j] * V[c, j]
            B[i, c] -= t


@njit
def mv(A, x):
    """A @ x by loops."""
    n, k = A.shape
    y = np.zeros(n)
    for i in range(n):
        s = 0.0
        for j in range(k):
            s += A[i, j] * x[j]
        y[i] = s
    return y



@njit
def jacobi_columns(A, W):
    """Orthogonalize the columns of A (n x m) in place by plane rotations (one-sided Jacobi).

    Afterwards A = A_0 W with W orthogonal (accumulated into ``W``, which must enter as
    the identity), so the column norms are the singular values of A_0 and the normalized
    columns its left singular vectors. Returns the number of sweeps used.
    """
    n, m = A.shape
    for sweep in range(_JACOBI_SWEEPS):
        rotated = False
        for p in range(m - 1):
            for q in range(p + 1, m):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for k in range(n):
                    ap = A[k, p]
                    aq = A[k, q]
                    alpha += ap * ap
                    beta += aq * aq
                    gamma += ap * aq
                if gamma == 0.0 or abs(gamma) <= _JACOBI_TOL * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = 1.0 / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                if zeta < 0.0:
                    t = -t
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                for k in range(n):
                    ap = A[k, p]
                    aq = A[k, q]
                    A[k, p] = c * ap - s * aq
                    A[k, q] = s * ap + c * aq
                for k in range(m):
                    wp = W[k, p]
                    wq = W[k, q]
                    W[k, p] = c * wp - s * wq
                    W[k, q] = s * wp + c * wq
        if not rotated:
            return sweep + 1
    return _JACOBI_SWEEPS


@njit
def directions(Jhat, sigma, V):
    """sigma (k,) descending and V (n, k), k = min(m, n), of Jhat (m x n): Jhat = U S V^T."""
    m, n = Jhat.shape
    k = min(m, n)
    if m == 1:
        s = 0.0
        for c in range(n):
            s += Jhat[0, c] * Jhat[0, c]
        s = np.sqrt(s)
        sigma[0] = s
        for c in range(n):
            V[c, 0] = Jhat[0, c] / s if s != 0.0 else 0.0
        return
    A = Jhat.T.copy()  # (n, m): its columns become V S
    W = np.eye(m)
    jacobi_columns(A, W)
    norms = np.empty(m)
    for j in range(m):
        s = 0.0
        for c in range(n):
            s += A[c, j] * A[c, j]
        norms[j] = np.sqrt(s)
    order = np.argsort(-norms, kind="mergesort")
    for j in range(k):
        col = order[j]
        s = norms[col]
        sigma[j] = s
        for c in range(n):
            V[c, j] = A[c, col] / s if s != 0.0 else 0.0


@njit
def _activation(method, prm, sigma, gate, a):
    for j in range(sigma.shape[0]):
        s = sigma[j]
        if s == 0.0:
            a[j] = 0.0
            continue
        if method == CONTINUOUS:
            x = (s - prm[0]) / prm[1]
            x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
            v = x if prm[2] != 0.0 else x * x * (3.0 - 2.0 * x)
        elif method == DISCONTINUOUS:
            v = 1.0 if s >= prm[0] else 0.0
        else:
            s2 = s * s
            v = s2 / (s2 + prm[0])
        a[j] = v * gate


@njit
def _solve(A, b):
    """x with A x = b by Gaussian elimination with partial pivoting; ok=False if a pivot is 0."""
    m = A.shape[0]
    U = A.copy()
    x = b.copy()
    for col in range(m):
        piv = col
        big = abs(U[col, col])
        for r in range(col + 1, m):
            if abs(U[r, col]) > big:
                big = abs(U[r, col])
                piv = r
        if big == 0.0:
            return x, False
        if piv != col:
            for c in range(m):
                tmp = U[col, c]
                U[col, c] = U[piv, c]
                U[piv, c] = tmp
            tmp = x[col]
            x[col] = x[piv]
            x[piv] = tmp
        for r in range(col + 1, m):
            f = U[r, col] / U[col, col]
            if f != 0.0:
                for c in range(col, m):
                    U[r, c] -= f * U[col, c]
                x[r] -= f * x[col]
    for col in range(m - 1, -1, -1):
        s = x[col]
        for c in range(col + 1, m):
            s -= U[col, c] * x[c]
        x[col] = s / U[col, col]
    return x, True


@njit
def _lstsq(A, b):
    """Minimum-norm least squares A^+ b, singular values below eps * m * s_max cut (numpy's rcond=None)."""
    m = A.shape[0]
    U = A.copy()
    W = np.eye(m)
    jacobi_columns(U, W)  # A W = U: A = U W^T, columns of U = u_k s_k
    s = np.empty(m)
    smax = 0.0
    for j in range(m):
        t = 0.0
        for r in range(m):
            t += U[r, j] * U[r, j]
        s[j] = np.sqrt(t)
        smax = max(smax, s[j])
    cut = 2.220446049250313e-16 * m * smax
    x = np.zeros(m)
    for j in range(m):
        if s[j] <= cut or s[j] == 0.0:
            continue
        ub = 0.0
        for r in range(m):
            ub += U[r, j] * b[r]
        ub /= s[j] * s[j]  # (u_k . b) / s_k with u_k = U[:, j] / s_k
        for r in range(m):
            x[r] += W[r, j] * ub
    return x


@njit
def _pinv_t_norm(J, x):
    """|J^{+T} x| = |(J J^T)^-1 J x| for full row rank J (least squares where it is not)."""
    m = J.shape[0]
    A = mm(J, J.T)
    b = mv(J, x)
    if m == 1:
        return abs(b[0] / A[0, 0]) if A[0, 0] > 1e-300 else 0.0
    y, ok = _solve(A, b)
    if not ok:
        y = _lstsq(A, b)
    return np.sqrt(np.sum(y * y))


@njit
def levels(J, off, F, gate_in, st_task, st_p, st_level, L, Linv, dynamic, method, prm,
           tau, raw, gate, act_min, leak_acc, leak_force):
    """One step of the hierarchy; the outputs (r, n) / (r,) are written in place.

    J (R, n): the tasks' Jacobians stacked, task i in rows off[i]:off[i+1]; F (R,) their
    forces; gate_in (r,) the projector's constraint activations a(z); the stack as arrays
    (task index, presence p, level number) from the highest entry down.
    """
    r = off.shape[0] - 1
    n = J.shape[1]
    ne = st_task.shape[0]
    Jt = np.empty_like(J)  # J L^-T (the metric M^-1 becomes the identity), or J for W = I
    if dynamic:
        for row in range(J.shape[0]):
            for c in range(n):
                s = 0.0
                for k in range(c + 1):  # Linv is lower triangular: (Linv^T)[k, c] = Linv[c, k], k <= c
                    s += J[row, k] * Linv[c, k]
                Jt[row, c] = s
    else:
        Jt[:, :] = J
    tau[:, :] = 0.0
    raw[:, :] = 0.0
    gate[:] = 0.0
    act_min[:] = 0.0
    leak_acc[:] = 0.0
    leak_force[:] = 0.0
    ent_t = np.zeros((ne, n))
    primary_e = np.full(r, -1)
    primary_p = np.zeros(r)
    B = np.eye(n)
    B_level = B.copy()
    prev_level = -1
    f = np.empty(n)
    for e in range(ne):
        i = st_task[e]
        p = st_p[e]
        r0, r1 = off[i], off[i + 1]
        mi = r1 - r0
        if st_level[e] != prev_level:
            B_level[:, :] = B
            prev_level = st_level[e]
        g = gate_in[i]
        last = e == ne - 1
        kk = min(mi, n)
        a = np.empty(kk)
        V = np.zeros((n, kk))
        if last:  # nothing below: its directions lock nothing, no decomposition needed
            a = np.full(mi, g)
        else:
            Jhat = mm(Jt[r0:r1], B)
            sigma = np.empty(kk)
            directions(Jhat, sigma, V)
            _activation(method, prm, sigma, g, a)
        # torque of the entry, in tilde coordinates: p B_l B_l^T J~^T F
        for c in range(n):
            s = 0.0
            for row in range(r0, r1):
                s += Jt[row, c] * F[row]
            f[c] = s
        ent_t[e] = p * mv(B_level, mv(B_level.T, f))
        if primary_e[i] < 0 or p > primary_p[i]:
            primary_e[i] = e
            primary_p[i] = p
            gate[i] = g
            act_min[i] = p * (a.min() if a.size else 1.0)
        for c in range(n):
            s = 0.0
            for row in range(r0, r1):
                s += J[row, c] * F[row]
            raw[i, c] = s
        if not last:
            any_c = False
            cvec = np.empty(kk)
            for j in range(kk):
                x = 1.0 - p * a[j]
                x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
                cvec[j] = 1.0 - np.sqrt(x)
                if cvec[j] != 0.0:
                    any_c = True
            if any_c:
                BV = mm(B, V)
                for j in range(kk):
                    BV[:, j] *= cvec[j]
                _sub_abt(B, BV, V)  # B -= BV V^T, in place
    if dynamic:  # ent = ent_t L^T: the entries' torques in joint coordinates
        ent = np.zeros((ne, n))
        for e in range(ne):
            for c in range(n):
                t = 0.0
                for k in range(c + 1):  # L is lower triangular
                    t += ent_t[e, k] * L[c, k]
                ent[e, c] = t
    else:
        ent = ent_t
    for e in range(ne):
        i = st_task[e]
        for c in range(n):
            tau[i, c] += ent[e, c]
    # leaks: what the entries of *other* tasks below a task's primary entry do to it
    bt = np.empty(n)
    bq = np.empty(n)
    for i in range(r):
        e = primary_e[i]
        if e < 0:
            continue
        f0 = e + 1
        while f0 < ne and st_level[f0] == st_level[e]:
            f0 += 1
        if f0 >= ne:
            continue
        bt[:] = 0.0
        bq[:] = 0.0
        for h in range(f0, ne):
            if st_task[h] != i:
                bt += ent_t[h]
                bq += ent[h]
        r0, r1 = off[i], off[i + 1]
        if dynamic:
            v = mv(Jt[r0:r1], bt)
        else:
            v = mv(J[r0:r1], mv(Linv.T, mv(Linv, bq)))
        leak_acc[i] = np.sqrt(np.sum(v * v))
        leak_force[i] = _pinv_t_norm(J[r0:r1], bq)
