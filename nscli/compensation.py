"""Hierarchical null space dynamics of Dietrich et al. 2013 (Sec. III-IV).

For the strict hierarchy of regular (always active, full-rank) levels this module
computes the extended Jacobian

.. math::  \\bar J = (\\bar J_1; \\dots; \\bar J_r),\\quad
           \\bar J^{-1} = (J_1^{M+}, Z_2^T, \\dots, Z_r^T)          \\quad (4), (8)

with Z_i = J_i M^-1 N_i for 2 <= i < r (eq. (13)), Z_r = V_{r-1}^T an orthonormal null
space basis of J_aug,r-1 (Sec. III-B), \\bar J_1 = J_1 and
\\bar J_i = (Z_i M Z_i^T)^-1 Z_i M (eq. (5)); the block-diagonal inertia
Lambda_i (eq. (18)); the null space velocities v_i = \\bar J_i q' (eq. (3)); the level
energies S_i = 1/2 v_i^T Lambda_i v_i + V_i (eq. (26), (28)); and the power-conserving
compensation of the off-diagonal Coriolis/centrifugal couplings

.. math::  \\tau_\\mu = \\sum_i \\bar J_i^T \\sum_{j \\ne i} \\mu_{i,j} v_j,\\quad
           \\mu = \\Lambda (\\bar J M^{-1} C - \\dot{\\bar J}) \\bar J^{-1}        \\quad (17), (22)

The time derivative of \\bar J is needed only through its off-diagonal blocks
(\\dot{\\bar J} \\bar J^{-1})_{ij} = -\\bar J_i \\dot X_j (X = \\bar J^{-1}, j < r) and
\\dot{\\bar J}_i X_r (j = r), which involve only quantities that do not depend on the
choice of the basis V_{r-1}; they are taken by a central difference along q'
(step 1e-6 rad), so tau_mu^T q' = 0 holds to the accuracy of that difference.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Decomposition(NamedTuple):
    X: list[np.ndarray]  # column blocks of Jbar^-1, each (n, k_i)
    Jbar: list[np.ndarray]  # row blocks of Jbar, each (k_i, n)
    Lam: list[np.ndarray]  # Lambda_i, each (k_i, k_i)


def decompose(M: np.ndarray, Js: list[np.ndarray]) -> Decomposition:
    """The 2013 coordinates for the level Jacobians ``Js`` (priority order) at inertia M.

    Works on one configuration (M (n, n), Js[i] (m_i, n)) or on a stack of B of them
    (M (B, n, n), Js[i] (B, m_i, n)); the rank of the last null space is taken from the
    first of the stack.
    """
    n = M.shape[-1]
    Minv = np.linalg.inv(M)
    r = len(Js)
    X: list[np.ndarray] = []
    Jb: list[np.ndarray] = []
    Lam: list[np.ndarray] = []
    for i in range(r):
        if i == 0:
            J1 = Js[0]
            Lam1 = np.linalg.inv(J1 @ Minv @ _T(J1))
            X.append(Minv @ _T(J1) @ Lam1)  # J_1^{M+}
            Jb.append(J1)
            Lam.append(Lam1)
            continue
        Ja = np.concatenate(Js[:i], axis=-2)
        if i < r - 1:
            Na = np.eye(n) - _T(Ja) @ np.linalg.solve(Ja @ Minv @ _T(Ja), Ja @ Minv)  # eq. (10)
            Z = Js[i] @ Minv @ Na  # eq. (13)
        else:
            _, S, Vt = np.linalg.svd(Ja)
            S0 = S.reshape(-1, S.shape[-1])[0]
            rank = int(np.sum(S0 > 1e-12 * max(S0.max(), 1.0)))
            Z = Vt[..., rank:, :]  # Z_r = V_{r-1}^T
        Li = Z @ M @ _T(Z)  # eq. (18)
        X.append(_T(Z))
        Jb.append(np.linalg.solve(Li, Z @ M))  # eq. (5)
        Lam.append(Li)
    return Decomposition(X, Jb, Lam)


def _T(A: np.ndarray) -> np.ndarray:
    return np.swapaxes(A, -1, -2)


def split(dec: Decomposition, k: int) -> Decomposition:
    """Configuration k of a stacked decomposition."""
    return Decomposition([x[k] for x in dec.X], [j[k] for j in dec.Jbar], [lam[k] for lam in dec.Lam])


def kinetic_energies(dec: Decomposition, v: np.ndarray) -> np.ndarray:
    """1/2 v_i^T Lambda_i v_i per level [J] (they sum to 1/2 q'^T M q')."""
    out = np.empty(len(dec.Jbar))
    for i, (Jb, Li) in enumerate(zip(dec.Jbar, dec.Lam)):
        vi = Jb @ v
        out[i] = 0.5 * float(vi @ Li @ vi)
    return out


def tau_mu(dec: Decomposition, dec_plus: Decomposition, dec_minus: Decomposition,
           h: float, M: np.ndarray, C: np.ndarray, v: np.ndarray) -> np.ndarray:
    """tau_mu of eq. (22); ``dec_plus/minus`` are the decompositions at q +- h q'/|q'|.

    The derivative along q' is |q'| (f(q + h u) - f(q - h u)) / (2 h), u = q'/|q'|.
    """
    r = len(dec.Jbar)
    speed = float(np.linalg.norm(v))
    if speed == 0.0 or r < 2:
        return np.zeros_like(v)
    scale = speed / (2.0 * h)
    Minv_C = np.linalg.solve(M, C)
    vs = [Jb @ v for Jb in dec.Jbar]
    tau = np.zeros_like(v)
    for i in range(r):
        Jb_i = dec.Jbar[i]
        acc = np.zeros(Jb_i.shape[0])
        for j in range(r):
            if j == i:
                continue
            Xj = dec.X[j]
            if j < r - 1:
                dXj = (dec_plus.X[j] - dec_minus.X[j]) * scale
                blk = Jb_i @ (Minv_C @ Xj + dXj)
            else:
                dJb = (dec_plus.Jbar[i] - dec_minus.Jbar[i]) * scale
                blk = Jb_i @ Minv_C @ Xj - dJb @ Xj
            acc += dec.Lam[i] @ (blk @ vs[j])
        tau += Jb_i.T @ acc
    return tau


def kinetic_energies_batch(M: np.ndarray, Js: list[np.ndarray], v: np.ndarray) -> np.ndarray:
    """The level kinetic energies 1/2 v_i^T Lambda_i v_i of :func:`kinetic_energies`
    for N steps at once: M (N, n, n), Js[i] (N, m_i, n), v (N, n) -> (N, r).

    With p_i = Z_i M q' the energy of level i >= 2 is 1/2 p_i^T (Z_i M Z_i^T)^-1 p_i; the
    lowest level's is the remainder 1/2 q'^T M q' - sum of the others (the energies of the
    block-diagonal Lambda add up to the total, eq. (16)), so no null space basis is needed.
    Steps where a level is singular give nan.
    """
    N, n, _ = M.shape
    r = len(Js)
    out = np.full((N, r), np.nan)
    with np.errstate(all="ignore"):
        try:
            Minv = np.linalg.inv(M)
        except np.linalg.LinAlgError:
            return out
        total = 0.5 * np.einsum("ki,kij,kj->k", v, M, v)
        Mv = np.einsum("kij,kj->ki", M, v)
        acc = np.zeros(N)
        for i in range(r - 1 if r > 1 else 1):
            J = Js[i]
            if i == 0:
                A = J @ Minv @ np.swapaxes(J, 1, 2)  # (N, m, m) = Lambda_1^-1
                x = np.einsum("kij,kj->ki", J, v)
            else:
                Ja = np.concatenate(Js[:i], axis=1)  # (N, ma, n)
                JaT = np.swapaxes(Ja, 1, 2)
                G = Ja @ Minv @ JaT
                Na = np.eye(n)[None] - JaT @ _bsolve(G, Ja @ Minv)  # eq. (10)
                Z = J @ Minv @ Na  # eq. (13)
                A = Z @ M @ np.swapaxes(Z, 1, 2)  # Lambda_i
                x = np.einsum("kij,kj->ki", Z, Mv)  # Z M q'
                A = _binv(A)  # the energy is 1/2 x^T Lambda_i^-1 x
            e = 0.5 * np.einsum("ki,ki->k", x, _bsolve(A, x[..., None])[..., 0]) if i == 0 else \
                0.5 * np.einsum("ki,kij,kj->k", x, A, x)
            out[:, i] = e
            acc += e
        if r > 1:
            out[:, r - 1] = total - acc
    return out


def _binv(A: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return np.full_like(A, np.nan)


def _bsolve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.solve(A, B)
    except np.linalg.LinAlgError:
        return np.full(np.broadcast_shapes(A.shape[:-1] + (B.shape[-1],), B.shape), np.nan)
