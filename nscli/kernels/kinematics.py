"""Compiled manipulability gradient (reference: :class:`nscli.tasks.manipulability.Manipulability`
with :meth:`nscli.state.State.frame_jacobian_derivative`).

w = sqrt(det(J J^T)) for the rows ``rows`` of a LOCAL_WORLD_ALIGNED frame Jacobian J6
(2012 Sec. IV-A) and dw/dq_k = w tr((J J^T)^-1 J (dJ/dq_k)^T), with the geometric
Jacobian derivative dJ_j/dq_k = [w_k x v_j; w_k x w_j] for k < j, else [w_j x v_k; 0].
The determinant and (J J^T)^-1 J come from one Gaussian elimination with partial
pivoting (as LAPACK getrf, which numpy's det and solve use).
"""

from __future__ import annotations

import numpy as np

from . import njit


@njit
def _column_derivative(J6, j, k, out):
    """d(column j of J6)/dq_k into out (6,)."""
    if k < j:
        a0, a1, a2 = J6[3, k], J6[4, k], J6[5, k]  # w_k
        v0, v1, v2 = J6[0, j], J6[1, j], J6[2, j]
        u0, u1, u2 = J6[3, j], J6[4, j], J6[5, j]
        out[3] = a1 * u2 - a2 * u1
        out[4] = a2 * u0 - a0 * u2
        out[5] = a0 * u1 - a1 * u0
    else:
        a0, a1, a2 = J6[3, j], J6[4, j], J6[5, j]  # w_j
        v0, v1, v2 = J6[0, k], J6[1, k], J6[2, k]
        out[3] = 0.0
        out[4] = 0.0
        out[5] = 0.0
    out[0] = a1 * v2 - a2 * v1
    out[1] = a2 * v0 - a0 * v2
    out[2] = a0 * v1 - a1 * v0


@njit
def manipulability(J6, rows):
    """(w, dw/dq) for the rows ``rows`` of J6 (6, n)."""
    n = J6.shape[1]
    m = rows.shape[0]
    J = np.empty((m, n))
    for i in range(m):
        J[i] = J6[rows[i]]
    A = np.zeros((m, m))
    for i in range(m):
        for j in range(m):
            s = 0.0
            for c in range(n):
                s += J[i, c] * J[j, c]
            A[i, j] = s
    # LU with partial pivoting of A, applied to the right-hand sides J: G = A^-1 J
    G = J.copy()
    det = 1.0
    for col in range(m):
        piv = col
        big = abs(A[col, col])
        for r in range(col + 1, m):
            if abs(A[r, col]) > big:
                big = abs(A[r, col])
                piv = r
        if big == 0.0:
            return 0.0, np.zeros(n)
        if piv != col:
            det = -det
            for c in range(m):
                t = A[col, c]
                A[col, c] = A[piv, c]
                A[piv, c] = t
            for c in range(n):
                t = G[col, c]
                G[col, c] = G[piv, c]
                G[piv, c] = t
        det *= A[col, col]
        for r in range(col + 1, m):
            f = A[r, col] / A[col, col]
            if f != 0.0:
                for c in range(col, m):
                    A[r, c] -= f * A[col, c]
                for c in range(n):
                    G[r, c] -= f * G[col, c]
    w = np.sqrt(det) if det > 0.0 else 0.0
    if w == 0.0:
        return 0.0, np.zeros(n)
    for col in range(m - 1, -1, -1):
        for c in range(n):
            s = G[col, c]
            for k in range(col + 1, m):
                s -= A[col, k] * G[k, c]
            G[col, c] = s / A[col, col]
    grad = np.zeros(n)
    d = np.empty(6)
    for j in range(n):
        for k in range(n):
            _column_derivative(J6, j, k, d)
            s = 0.0
            for i in range(m):
                s += G[i, j] * d[rows[i]]
            grad[k] += s
    for k in range(n):
        grad[k] *= w
    return w, grad

