"""Distance constraints in one compiled call: closed-form pair distances, soft minimum, gradient.

The reference definitions are :mod:`nscli.geometry` (the closed forms: segment-segment
closest points, :func:`~nscli.geometry.segment_box` with its one-slab fast path, slab
test and 12 edges) and :meth:`nscli.tasks.collision._DistanceConstraint._eval_arrays`
(the soft minimum and the distance Jacobian). The kernels repeat that arithmetic step
by step, on scalars, without numpy's per-call overhead; pairs without a closed form
(box-box, cylinders, meshes) and capsules whose axis touches a box are reported back as
not ``ok`` and stay with python-fcl in :mod:`nscli.tasks.collision`.

Layout (built once per constraint by :class:`nscli.tasks.collision._Plan`):

- placements: ``W`` (joints, 12), row j = joint j's world placement ``data.oMi[j]`` as
  its rotation column-major then its translation (the memory layout of ``oMi`` itself,
  so that W can be a view of it); ``Ob`` (obstacles, 15): the same for each obstacle,
  then its velocity;
- elements ``e`` (one per shape): ``ei[e] = (kind, source, index, slot)``, placed by
  joint ``index`` of W (source 0, a robot body, ``slot`` its joint's entry in
  ``slots``) or obstacle ``index`` of Ob (source 1, slot -1); ``ef[e]`` is the shape in
  that frame: capsule ends ``C0``, ``C1`` and ``RAD`` (a sphere has C0 == C1); box
  rotation ``BR`` (row-major), translation ``BT`` and half extents ``HALF``; the shape
  frame origin ``CEN`` and the bounding radius ``BOUND`` (the reference's culling order);
- pairs ``k``: ``pairs[k] = (element a, element b, type, block, group)``, a always a
  robot body; block and group give the reference's candidate order (:func:`candidate_order`);
- ``slots`` (u,): the joints whose Jacobians enter, ``masks`` (u, n) their supports.

The Jacobian comes from Pinocchio's world-frame joint Jacobian ``data.J`` (filled by
``computeJointJacobians`` in :meth:`nscli.state.State.update`): the column c of joint
j's LOCAL_WORLD_ALIGNED Jacobian is ``[v_c - o_j x w_c; w_c]`` for c on j's support
(``masks[j, c]``) and zero elsewhere, which is what ``pin.getJointJacobian`` returns.
"""

from __future__ import annotations

import math

import numpy as np

from . import njit

EPS = 1e-12  # nscli.geometry.EPS

# element kinds and pair types
CAPSULE, BOX = 0, 1
CC, CB, BC, FALLBACK = 0, 1, 2, 3  # capsule-capsule, capsule-box, box-capsule, python-fcl
JOINT, OBSTACLE = 0, 1  # sources of an element's placement
# columns of ef
C0, C1, RAD, BR, BT, HALF, CEN, BOUND = 0, 3, 6, 7, 16, 19, 22, 25
NF = 26
# columns of the placement rows W, Ob
ROT, POS, VEL = 0, 9, 12


# --- 3-vectors as tuples (no allocation) ---------------------------------------------

@njit
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit
def _scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@njit
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit
def _norm(a):
    return math.sqrt(_dot(a, a))


@njit
def _row(A, i):
    return (A[i, 0], A[i, 1], A[i, 2])


@njit
def _mv(R, x):
    """R x for a (3, 3) array R."""
    return (R[0, 0] * x[0] + R[0, 1] * x[1] + R[0, 2] * x[2],
            R[1, 0] * x[0] + R[1, 1] * x[1] + R[1, 2] * x[2],
            R[2, 0] * x[0] + R[2, 1] * x[1] + R[2, 2] * x[2])


@njit
def _place(g, x):
    """R x + t for a placement row g (R column-major at ROT, t at POS)."""
    return (g[0] * x[0] + g[3] * x[1] + g[6] * x[2] + g[9],
            g[1] * x[0] + g[4] * x[1] + g[7] * x[2] + g[10],
            g[2] * x[0] + g[5] * x[1] + g[8] * x[2] + g[11])


@njit
def _mtv(R, x):
    """R^T x."""
    return (R[0, 0] * x[0] + R[1, 0] * x[1] + R[2, 0] * x[2],
            R[0, 1] * x[0] + R[1, 1] * x[1] + R[2, 1] * x[2],
            R[0, 2] * x[0] + R[1, 2] * x[1] + R[2, 2] * x[2])


@njit
def _clamp01(x):
    return min(max(x, 0.0), 1.0)


@njit
def _clip(x, h):
    """np.clip(x, -h, h)."""
    return (min(max(x[0], -h[0]), h[0]), min(max(x[1], -h[1]), h[1]), min(max(x[2], -h[2]), h[2]))


@njit
def _with(x, i, val):
    """x with component i replaced by val."""
    return (val if i == 0 else x[0], val if i == 1 else x[1], val if i == 2 else x[2])


# --- closed forms (nscli.geometry) -------------------------------------------------------

@njit
def segment_params(p1, q1, p2, q2):
    """(s, t) of the closest points p1 + s (q1 - p1), p2 + t (q2 - p2): geometry.closest_segment_segment."""
    d1 = _sub(q1, p1)
    d2 = _sub(q2, p2)
    r = _sub(p1, p2)
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    if a <= EPS and e <= EPS:
        return 0.0, 0.0
    if a <= EPS:
        return 0.0, _clamp01(f / e)
    c = _dot(d1, r)
    if e <= EPS:
        return _clamp01(-c / a), 0.0
    b = _dot(d1, d2)
    den = a * e - b * b
    s = _clamp01((b * f - c * e) / den) if den > EPS else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, _clamp01(-c / a)
    elif t > 1.0:
        t, s = 1.0, _clamp01((b - c) / a)
    return s, t


@njit
def _segment_hits_box(p, q, h):
    """geometry._segment_hits_box: does [p, q] touch the box |x| <= h (Liang-Barsky)?"""
    t0, t1 = 0.0, 1.0
    for ax in range(3):
        dax = q[ax] - p[ax]
        if abs(dax) < 1e-300:
            if abs(p[ax]) > h[ax]:
                return False
            continue
        ta = (-h[ax] - p[ax]) / dax
        tb = (h[ax] - p[ax]) / dax
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return False
    return True


@njit
def segment_box(p, q, h):
    """geometry.segment_box in the box frame: (status, distance, point on segment, point on box, axis, sign).

    status 0: the segment touches or enters the box (the caller falls back to python-fcl);
    1: both ends in one face's slab region (the fast path; axis and sign of that face);
    2: closest pair from the ends and the 12 edges.
    """
    o0, o1, o2 = abs(p[0]) > h[0], abs(p[1]) > h[1], abs(p[2]) > h[2]
    if (int(o0) + int(o1) + int(o2) == 1 and o0 == (abs(q[0]) > h[0]) and o1 == (abs(q[1]) > h[1])
            and o2 == (abs(q[2]) > h[2])):
        ax = 0 if o0 else (1 if o1 else 2)
        if p[ax] * q[ax] > 0:
            x = p if abs(p[ax]) <= abs(q[ax]) else q
            sg = 1.0 if x[ax] > 0.0 else -1.0  # x[ax] != 0: outside the slab |x| <= h
            return 1, abs(x[ax]) - h[ax], x, _with(x, ax, sg * h[ax]), ax, sg
    if _segment_hits_box(p, q, h):
        return 0, 0.0, p, p, -1, 0.0
    best, bs, bc = np.inf, p, p
    c = _clip(p, h)
    dd = _norm(_sub(p, c))
    if dd < best:
        best, bs, bc = dd, p, c
    c = _clip(q, h)
    dd = _norm(_sub(q, c))
    if dd < best:
        best, bs, bc = dd, q, c
    d1 = _sub(q, p)
    for ax in range(3):  # the 12 edges in geometry._box_edges_build's order
        i0 = 1 if ax == 0 else 0
        i1 = 1 if ax == 2 else 2
        for s0 in (-1.0, 1.0):
            for s1 in (-1.0, 1.0):
                a = _with(_with((0.0, 0.0, 0.0), i0, s0 * h[i0]), i1, s1 * h[i1])
                s, _t = segment_params(p, q, _with(a, ax, -h[ax]), _with(a, ax, h[ax]))
                sp = _add(p, _scale(d1, s))
                c = _clip(sp, h)
                dd = _norm(_sub(sp, c))
                if dd < best:
                    best, bs, bc = dd, sp, c
    if best <= 1e-12:
        return 0, 0.0, p, p, -1, 0.0
    return 2, best, bs, bc, -1, 0.0


@njit
def capsule_capsule(a0, a1, ra, b0, b1, rb):
    """geometry.capsule_capsule: (d, pa, pb, n)."""
    s, t = segment_params(a0, a1, b0, b1)
    pa = _add(a0, _scale(_sub(a1, a0), s))
    pb = _add(b0, _scale(_sub(b1, b0), t))
    v = _sub(pa, pb)
    dist = _norm(v)
    n = (v[0] / dist, v[1] / dist, v[2] / dist) if dist > EPS else (0.0, 0.0, 1.0)
    return dist - ra - rb, _sub(pa, _scale(n, ra)), _add(pb, _scale(n, rb)), n


@njit
def capsule_box(a0, a1, ra, R, t, h):
    """geometry.capsule_box: (ok, fast, d, pa, pb, n); not ok where the axis touches the box.

    On the one-slab fast path the normal is the face normal R[:, axis] sign, as in
    geometry.capsules_box_batch (the reference's batch path).
    """
    p = _mtv(R, _sub(a0, t))
    q = _mtv(R, _sub(a1, t))
    status, dist, s, c, ax, sg = segment_box(p, q, h)
    if status == 0:
        z = (0.0, 0.0, 0.0)
        return False, False, 0.0, z, z, z
    sw = _add(_mv(R, s), t)
    cw = _add(_mv(R, c), t)
    if status == 1:
        n = (sg * R[0, ax], sg * R[1, ax], sg * R[2, ax])
    else:
        v = _sub(sw, cw)
        n = (v[0] / dist, v[1] / dist, v[2] / dist)
    return True, status == 1, dist - ra, _sub(sw, _scale(n, ra)), cw, n


# --- smooth witnesses near parallel (nscli.geometry.blend) --------------------------------------

@njit
def _point_segment(x, p, q):
    """geometry._point_segment: the point of [p, q] closest to x."""
    dd = _sub(q, p)
    a = _dot(dd, dd)
    if a <= EPS:
        return p
    return _add(p, _scale(dd, _clamp01(_dot(_sub(x, p), dd) / a)))


@njit
def _blend(dseg, fg, fa, fb, m, delta, ra, rb):
    """geometry.blend of m features (fg distances, fa, fb points on the axes): (h, shift,
    pa (2, 3), pb (2, 3), n (2, 3)); h = 0 where the exact witness stands alone."""
    pa = np.zeros((2, 3))
    pb = np.zeros((2, 3))
    n = np.zeros((2, 3))
    if delta <= 0.0 or dseg <= EPS or m < 2:
        return 0.0, 0.0, pa, pb, n
    i1, i2 = -1, -1
    u1, u2 = np.inf, np.inf
    for i in range(m):
        u = max(fg[i] - dseg, 0.0)
        if u < u1:
            i2, u2 = i1, u1
            i1, u1 = i, u
        elif u < u2:
            i2, u2 = i, u
    hh = 1.0 - (u1 + u2) / delta
    if hh <= 0.0 or fg[i1] <= EPS or fg[i2] <= EPS:
        return 0.0, 0.0, pa, pb, n
    for r in range(2):
        i = i1 if r == 0 else i2
        for c in range(3):
            nc = (fa[i, c] - fb[i, c]) / fg[i]
            n[r, c] = nc
            pa[r, c] = fa[i, c] - ra * nc
            pb[r, c] = fb[i, c] + rb * nc
    return hh, 0.25 * delta * hh * hh, pa, pb, n


@njit
def capsule_capsule_blend(a0, a1, ra, b0, b1, rb, dseg, delta):
    """geometry.capsule_capsule_features + blend."""
    fg = np.empty(4)
    fa = np.empty((4, 3))
    fb = np.empty((4, 3))
    da, db = _sub(a1, a0), _sub(b1, b0)
    if _dot(da, da) <= EPS or _dot(db, db) <= EPS:
        return _blend(dseg, fg, fa, fb, 0, delta, ra, rb)
    for i in range(4):
        if i < 2:
            x = a0 if i == 0 else a1
            c = _point_segment(x, b0, b1)
            xa, xb = x, c
        else:
            x = b0 if i == 2 else b1
            c = _point_segment(x, a0, a1)
            xa, xb = c, x
        fg[i] = _norm(_sub(xa, xb))
        for k in range(3):
            fa[i, k] = xa[k]
            fb[i, k] = xb[k]
    return _blend(dseg, fg, fa, fb, 4, delta, ra, rb)


@njit
def capsule_box_blend(a0, a1, ra, R, t, h, dseg, delta):
    """geometry.capsule_box_features + blend (a the capsule, b the box)."""
    fg = np.empty(10)
    fa = np.empty((10, 3))
    fb = np.empty((10, 3))
    p = _mtv(R, _sub(a0, t))
    q = _mtv(R, _sub(a1, t))
    dd = _sub(q, p)
    if _dot(dd, dd) <= EPS:
        return _blend(dseg, fg, fa, fb, 0, delta, ra, 0.0)
    m = 0
    for i in range(10):
        if i < 2:
            x = p if i == 0 else q
            c = _clip(x, h)
        else:
            j = i - 2  # corners in the order of geometry.capsule_box_features: x slowest
            c = ((2.0 * (j // 4) - 1.0) * h[0], (2.0 * ((j // 2) % 2) - 1.0) * h[1], (2.0 * (j % 2) - 1.0) * h[2])
            x = _point_segment(c, p, q)
        fg[m] = _norm(_sub(x, c))
        xw = _add(_mv(R, x), t)
        cw = _add(_mv(R, c), t)
        for k in range(3):
            fa[m, k] = xw[k]
            fb[m, k] = cw[k]
        m += 1
    return _blend(dseg, fg, fa, fb, m, delta, ra, 0.0)


# --- all pairs of a constraint --------------------------------------------------------------

@njit
def pair_hits(W, Ob, ei, ef, pairs, delta):
    """Signed distance, nearest points, normal (b to a) and culling lower bound of every pair,
    and its smooth witnesses (geometry.pair_blend, band delta).

    Returns d (k,) the smooth distances, dt (k,) the true ones, pa, pb, n (k, 3), ok (k,),
    fast (k,), lower (k,), hb (k,) the blends' h (0: none), fpa, fpb, fn (k, 2, 3) their
    feature witnesses; rows with ok False (type FALLBACK, or a capsule axis touching a
    box) are for python-fcl; fast: a capsule-box pair on the one-slab fast path.
    """
    E = ei.shape[0]
    ends = np.empty((E, 2, 3))  # capsule ends in the world
    bR = np.empty((E, 3, 3))  # box rotations and centers in the world
    bt = np.empty((E, 3))
    cen = np.empty((E, 3))  # shape frame origins (bounding sphere centers)
    for e in range(E):
        pl = W[ei[e, 2]] if ei[e, 1] == JOINT else Ob[ei[e, 2]]
        g = ef[e]
        c = _place(pl, (g[CEN], g[CEN + 1], g[CEN + 2]))
        for i in range(3):
            cen[e, i] = c[i]
        if ei[e, 0] == CAPSULE:
            x0 = _place(pl, (g[C0], g[C0 + 1], g[C0 + 2]))
            x1 = _place(pl, (g[C1], g[C1 + 1], g[C1 + 2]))
            for i in range(3):
                ends[e, 0, i] = x0[i]
                ends[e, 1, i] = x1[i]
        elif ei[e, 0] == BOX:
            for i in range(3):  # (R BR)[i, j], R[i, m] = pl[3 m + i]
                for j in range(3):
                    bR[e, i, j] = pl[i] * g[BR + j] + pl[3 + i] * g[BR + 3 + j] + pl[6 + i] * g[BR + 6 + j]
            x = _place(pl, (g[BT], g[BT + 1], g[BT + 2]))
            for i in range(3):
                bt[e, i] = x[i]
    K = pairs.shape[0]
    d = np.zeros(K)
    dt = np.zeros(K)
    hb = np.zeros(K)
    fpa = np.zeros((K, 2, 3))
    fpb = np.zeros((K, 2, 3))
    fn = np.zeros((K, 2, 3))
    pa = np.zeros((K, 3))
    pb = np.zeros((K, 3))
    n = np.zeros((K, 3))
    ok = np.zeros(K, dtype=np.bool_)
    fast = np.zeros(K, dtype=np.bool_)
    lower = np.empty(K)
    none = np.zeros((2, 3))
    for k in range(K):
        a, b, typ = pairs[k, 0], pairs[k, 1], pairs[k, 2]
        ba, bb, bn = none, none, none
        lower[k] = _norm(_sub(_row(cen, a), _row(cen, b))) - ef[a, BOUND] - ef[b, BOUND]
        bh, shift = 0.0, 0.0
        if typ == CC:
            dk, xa, xb, nk = capsule_capsule(_row(ends[a], 0), _row(ends[a], 1), ef[a, RAD],
                                             _row(ends[b], 0), _row(ends[b], 1), ef[b, RAD])
            good, quick = True, False
            if delta > 0.0:
                bh, shift, ba, bb, bn = capsule_capsule_blend(_row(ends[a], 0), _row(ends[a], 1), ef[a, RAD],
                                                              _row(ends[b], 0), _row(ends[b], 1), ef[b, RAD],
                                                              dk + ef[a, RAD] + ef[b, RAD], delta)
        elif typ == CB:
            hb_ = (ef[b, HALF], ef[b, HALF + 1], ef[b, HALF + 2])
            good, quick, dk, xa, xb, nk = capsule_box(_row(ends[a], 0), _row(ends[a], 1), ef[a, RAD], bR[b], _row(bt, b),
                                                      hb_)
            if good and delta > 0.0:
                bh, shift, ba, bb, bn = capsule_box_blend(_row(ends[a], 0), _row(ends[a], 1), ef[a, RAD], bR[b],
                                                          _row(bt, b), hb_, dk + ef[a, RAD], delta)
        elif typ == BC:  # the capsule is b: swap back (geometry.pair_distance)
            ha_ = (ef[a, HALF], ef[a, HALF + 1], ef[a, HALF + 2])
            good, quick, dk, xb, xa, nk = capsule_box(_row(ends[b], 0), _row(ends[b], 1), ef[b, RAD], bR[a], _row(bt, a),
                                                      ha_)
            nk = (-nk[0], -nk[1], -nk[2])
            if good and delta > 0.0:
                bh, shift, bb, ba, bn = capsule_box_blend(_row(ends[b], 0), _row(ends[b], 1), ef[b, RAD], bR[a],
                                                          _row(bt, a), ha_, dk + ef[b, RAD], delta)
                bn = -bn
        else:
            continue
        if good:
            ok[k] = True
            fast[k] = quick
            dt[k] = dk
            d[k] = dk - shift if bh > 0.0 else dk
            for i in range(3):
                pa[k, i] = xa[i]
                pb[k, i] = xb[i]
                n[k, i] = nk[i]
            if bh > 0.0:
                hb[k] = bh
                for r in range(2):
                    for i in range(3):
                        fpa[k, r, i] = ba[r, i]
                        fpb[k, r, i] = bb[r, i]
                        fn[k, r, i] = bn[r, i]
    return d, dt, pa, pb, n, ok, fast, lower, hb, fpa, fpb, fn


@njit
def candidate_order(pairs, fast, lower, by_lower):
    """The order in which the reference lists its candidates (it decides among equal
    distances, and the rounding of the sums).

    by_lower (SelfCollision): ascending culling lower bound, ties in pair order.
    Otherwise (Collision) per obstacle (block): capsules on the batch fast path, the
    other bodies, the remaining capsules (group -1: 0 if fast, else 2).
    """
    K = pairs.shape[0]
    key = np.empty(K)
    for k in range(K):
        if by_lower:
            key[k] = lower[k]
        else:
            g = pairs[k, 4]
            if g < 0:
                g = 0 if fast[k] else 2
            key[k] = 3.0 * pairs[k, 3] + g
    return np.argsort(key, kind="mergesort")


@njit
def pair_sides(ei, pairs, Ob):
    """Joint slots of each pair's sides (-1: obstacle) and the velocity of side b (an obstacle's, else 0)."""
    K = pairs.shape[0]
    ja = np.empty(K, dtype=np.int64)
    jb = np.empty(K, dtype=np.int64)
    vb = np.zeros((K, 3))
    for k in range(K):
        a, b = pairs[k, 0], pairs[k, 1]
        ja[k] = ei[a, 3]
        jb[k] = ei[b, 3]
        if ei[b, 1] == OBSTACLE:
            for i in range(3):
                vb[k, i] = Ob[ei[b, 2], VEL + i]
    return ja, jb, vb


@njit
def origins(W, slots):
    """(u, 3): the world origins of the slots' joints."""
    o = np.empty((slots.shape[0], 3))
    for s in range(slots.shape[0]):
        for i in range(3):
            o[s, i] = W[slots[s], POS + i]
    return o


# --- soft minimum and its gradient (_DistanceConstraint._eval_arrays) -------------------------

@njit
def _block_sum(w, lo, m):
    """numpy's pairwise_sum on a block of m <= 128 values (8 accumulators)."""
    if m < 8:
        res = 0.0
        for i in range(lo, lo + m):
            res += w[i]
        return res
    r0, r1, r2, r3 = w[lo], w[lo + 1], w[lo + 2], w[lo + 3]
    r4, r5, r6, r7 = w[lo + 4], w[lo + 5], w[lo + 6], w[lo + 7]
    i = 8
    while i < m - (m % 8):
        b = lo + i
        r0 += w[b]
        r1 += w[b + 1]
        r2 += w[b + 2]
        r3 += w[b + 3]
        r4 += w[b + 4]
        r5 += w[b + 5]
        r6 += w[b + 6]
        r7 += w[b + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < m:
        res += w[lo + i]
        i += 1
    return res


@njit
def _pairwise_sum(w, m):
    """w[:m].sum() with numpy's rounding: blocks of <= 128, halves (multiple of 8) above.

    numpy recurses; this walks the same tree with explicit stacks (a recursive numba
    function does not survive the on-disk cache).
    """
    if m <= 128:
        return _block_sum(w, 0, m)
    nodes = np.empty((128, 3), dtype=np.int64)  # (lo, m, children done)
    vals = np.empty(128)
    top, nval = 1, 0
    nodes[0, 0], nodes[0, 1], nodes[0, 2] = 0, m, 0
    while top > 0:
        top -= 1
        lo, mm, done = nodes[top, 0], nodes[top, 1], nodes[top, 2]
        if mm <= 128:
            vals[nval] = _block_sum(w, lo, mm)
            nval += 1
        elif done:
            nval -= 1
            vals[nval - 1] = vals[nval - 1] + vals[nval]
        else:
            m2 = mm // 2
            m2 -= m2 % 8
            nodes[top, 0], nodes[top, 1], nodes[top, 2] = lo, mm, 1
            nodes[top + 1, 0], nodes[top + 1, 1], nodes[top + 1, 2] = lo + m2, mm - m2, 0
            nodes[top + 2, 0], nodes[top + 2, 1], nodes[top + 2, 2] = lo, m2, 0
            top += 3
    return vals[0]


@njit
def soft_min(d, dt, pa, pb, n, hb, fpa, fpb, fn, vb, ja, jb, order, kappa, J, origins, masks, v):
    """The soft minimum over the candidates ``order`` (indices into the pair arrays, in the
    reference's order) and its gradient.

    d, dt: smooth and true distances; hb, fpa, fpb, fn: the smooth witnesses (pair_hits);
    ja, jb: joint slot of each pair's sides (-1: an obstacle); origins (u, 3): the slots'
    joint origins; J: data.J (6, n), world frame; masks (u, n): support of each slot.
    Returns z, the true minimum distance, z', J_d (1, n), points (2, 3) = nearest points
    of the closest pair.
    """
    m = order.shape[0]
    k0 = order[0]
    dmin = d[k0]
    dtrue = dt[k0]
    for i in range(1, m):  # np.argmin: the first of equal minima
        if d[order[i]] < dmin:
            k0 = order[i]
            dmin = d[k0]
        if dt[order[i]] < dtrue:
            dtrue = dt[order[i]]
    sel = np.empty(m, dtype=np.int64)
    w = np.empty(m)
    if kappa > 0.0 and m > 1:
        ns = 0
        lim = dmin + 20.0 * kappa
        for i in range(m):
            k = order[i]
            if d[k] <= lim:
                sel[ns] = k
                w[ns] = math.exp(-(d[k] - dmin) / kappa)
                ns += 1
        S = _pairwise_sum(w, ns)
        z = dmin - kappa * math.log(S)
        for i in range(ns):
            w[i] /= S
    else:
        ns = 1
        sel[0] = k0
        w[0] = 1.0
        z = dmin
    # sum_i w_i n_i^T (J_pa,i - J_pb,i) through one LWA joint Jacobian per joint slot
    u = origins.shape[0]
    lin = np.zeros((u, 3))
    ang = np.zeros((u, 3))
    seq = np.empty(u, dtype=np.int64)  # slots in order of first use (the reference's dict order)
    used = np.zeros(u, dtype=np.bool_)
    nu = 0
    for i in range(ns):
        k = sel[i]
        nw = 1 if hb[k] <= 0.0 else 3  # the exact witness, then the blend's two features
        for r in range(nw):
            om = 1.0 if r == 0 and nw == 1 else (1.0 - hb[k] if r == 0 else 0.5 * hb[k])
            for side in range(2):
                j = ja[k] if side == 0 else jb[k]
                if j < 0:
                    continue
                sign = 1.0 if side == 0 else -1.0
                if r == 0:
                    pt = _row(pa, k) if side == 0 else _row(pb, k)
                    nk = _row(n, k)
                else:
                    pt = _row(fpa[k], r - 1) if side == 0 else _row(fpb[k], r - 1)
                    nk = _row(fn[k], r - 1)
                wn = _scale(nk, sign * w[i]) if nw == 1 else _scale(nk, sign * w[i] * om)
                cr = _cross(wn, _sub(pt, _row(origins, j)))
                for c in range(3):
                    lin[j, c] += wn[c]
                    ang[j, c] += cr[c]
                if not used[j]:
                    used[j] = True
                    seq[nu] = j
                    nu += 1
    nv = J.shape[1]
    Jd = np.zeros((1, nv))
    for ii in range(nu):
        j = seq[ii]
        o = _row(origins, j)
        lj = _row(lin, j)
        aj = _row(ang, j)
        for c in range(nv):
            if masks[j, c]:
                wc = (J[3, c], J[4, c], J[5, c])
                vc = _sub((J[0, c], J[1, c], J[2, c]), _cross(o, wc))
                Jd[0, c] += _dot(lj, vc) - _dot(aj, wc)
    zobs = 0.0
    for i in range(ns):
        k = sel[i]
        vk = _row(vb, k)
        if hb[k] <= 0.0:
            nv_k = _dot(_row(n, k), vk)
        else:  # the reference's sum over its three witnesses, in order
            nv_k = 0.0
            nv_k += (1.0 - hb[k]) * _dot(_row(n, k), vk)
            nv_k += (0.5 * hb[k]) * _dot(_row(fn[k], 0), vk)
            nv_k += (0.5 * hb[k]) * _dot(_row(fn[k], 1), vk)
        zobs += w[i] * nv_k
    zdot = 0.0
    for c in range(nv):
        zdot += Jd[0, c] * v[c]
    zdot -= zobs
    pts = np.empty((2, 3))
    for i in range(3):
        pts[0, i] = pa[k0, i]
        pts[1, i] = pb[k0, i]
    return z, dtrue, zdot, Jd, pts


@njit
def evaluate(W, Ob, ei, ef, pairs, slots, by_lower, kappa, delta, J, masks, v):
    """pair_hits, candidate_order and soft_min, for constraints whose pairs all have closed
    forms. Returns (ok, z, d_min, z', J_d, points); ok is False when a capsule axis
    touches a box (then nothing else is valid: evaluate those pairs with python-fcl).
    """
    d, dt, pa, pb, n, ok, fast, lower, hb, fpa, fpb, fn = pair_hits(W, Ob, ei, ef, pairs, delta)
    nv = J.shape[1]
    for k in range(pairs.shape[0]):
        if not ok[k]:
            return False, 0.0, 0.0, 0.0, np.zeros((1, nv)), np.zeros((2, 3))
    order = candidate_order(pairs, fast, lower, by_lower)
    ja, jb, vb = pair_sides(ei, pairs, Ob)
    z, dmin, zdot, Jd, pts = soft_min(d, dt, pa, pb, n, hb, fpa, fpb, fn, vb, ja, jb, order, kappa, J,
                                      origins(W, slots), masks, v)
    return True, z, dmin, zdot, Jd, pts
