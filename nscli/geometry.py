"""Collision geometry and signed distances.

Robot bodies are spheres, capsules and boxes attached to links (a sphere is a capsule
with a zero-length segment; a URDF cylinder becomes a capsule of the same radius and
length). World obstacles are boxes, spheres, capsules, cylinders and meshes.

Distances are exact closed forms wherever both shapes are sphere/capsule/box and at
least one is a sphere or capsule (segment-segment and segment-box closest points,
minus the radii); a pair with a mesh (its convex hull) or a cylinder on either side goes
to coal (GJK/EPA on the exact shapes, :func:`coal_distance`); the rest (box-box, a
capsule axis inside a box) to python-fcl with signed distance. Every query returns the
signed distance d, the nearest points
p_a, p_b (world frame) and the unit normal n pointing from b to a, so that
dd/dq = n^T (J_pa - J_pb).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any, NamedTuple

import numpy as np

EPS = 1e-12


class Hit(NamedTuple):
    d: float  # signed distance [m] (negative: penetration)
    pa: np.ndarray  # nearest point on a (world) (3,)
    pb: np.ndarray  # nearest point on b (world) (3,)
    n: np.ndarray  # unit normal from b to a (3,)


@dataclass(frozen=True)
class Shape:
    """A primitive in its own frame. kind: capsule (sphere: p0 == p1), box, cylinder, mesh
    (the convex hull of a mesh file's vertices, scaled by ``scale``)."""

    kind: str
    radius: float = 0.0
    p0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    p1: tuple[float, float, float] = (0.0, 0.0, 0.0)
    half: tuple[float, float, float] = (0.0, 0.0, 0.0)  # box half extents; cylinder (r, r, h/2)
    mesh: str | None = None  # mesh file (an obstacle, or a robot body with `geometry: convex`)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)  # of the mesh's vertices

    @cached_property
    def bound(self) -> float:
        """Radius of a sphere around the frame origin that holds the shape."""
        if self.kind == "capsule":
            return float(max(np.linalg.norm(self.p0), np.linalg.norm(self.p1)) + self.radius)
        if self.kind == "mesh":
            return float(np.linalg.norm(mesh_hull(self.mesh, self.scale)[0], axis=1).max())
        return float(np.linalg.norm(self.half))

    @cached_property
    def a0(self) -> np.ndarray:
        return np.array(self.p0)

    @cached_property
    def a1(self) -> np.ndarray:
        return np.array(self.p1)

    @cached_property
    def h(self) -> np.ndarray:
        return np.array(self.half)


def vec3(values: Iterable[Any]) -> tuple[float, float, float]:
    """Three numbers as a tuple of floats (a point, half extents, a scale)."""
    x, y, z = values
    return float(x), float(y), float(z)


def sphere(radius: float, center: Iterable[float] = (0.0, 0.0, 0.0)) -> Shape:
    c = vec3(center)
    return Shape("capsule", float(radius), c, c)


def capsule(radius: float, p0: Iterable[float], p1: Iterable[float]) -> Shape:
    return Shape("capsule", float(radius), vec3(p0), vec3(p1))


def box(size: Iterable[float]) -> Shape:
    return Shape("box", half=vec3(0.5 * float(s) for s in size))


# --- exact closed forms --------------------------------------------------------------

def closest_segment_segment(p1, q1, p2, q2) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of segments [p1, q1] and [p2, q2] (Ericson, RTCD 5.1.9)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = float(d1 @ d1)
    e = float(d2 @ d2)
    f = float(d2 @ r)
    if a <= EPS and e <= EPS:
        return p1.copy(), p2.copy()
    if a <= EPS:
        s, t = 0.0, min(max(f / e, 0.0), 1.0)
    else:
        c = float(d1 @ r)
        if e <= EPS:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        else:
            b = float(d1 @ d2)
            den = a * e - b * b
            s = min(max((b * f - c * e) / den, 0.0), 1.0) if den > EPS else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t, s = 0.0, min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    return p1 + d1 * s, p2 + d2 * t


@lru_cache(maxsize=64)
def _box_edges_cached(h: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    return _box_edges_build(np.array(h))


def _box_edges(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _box_edges_cached(tuple(float(x) for x in h))


def _box_edges_build(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 12 edges of a box of half extents h, in its frame: (starts, ends), (12, 3)."""
    starts, ends = [], []
    for ax in range(3):
        o = [i for i in range(3) if i != ax]
        for s0 in (-1.0, 1.0):
            for s1 in (-1.0, 1.0):
                a = np.zeros(3)
                a[o[0]], a[o[1]] = s0 * h[o[0]], s1 * h[o[1]]
                b = a.copy()
                a[ax], b[ax] = -h[ax], h[ax]
                starts.append(a)
                ends.append(b)
    return np.array(starts), np.array(ends)


def segment_box(p: np.ndarray, q: np.ndarray, h: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
    """Distance of segment [p, q] to a box (half extents h) in the box frame.

    Returns (distance, point on segment, point on box), or None when the segment touches
    or enters the box (then the distance is not positive and the caller falls back).
    Fast exact path: both endpoints in the slab region of one face (outside along a single
    axis, same side): the distance to the box is the distance to that face's plane, linear
    along the segment, so the nearer endpoint is closest. Otherwise the closest pair is an
    endpoint against the box or the segment against one of the 12 edges.
    """
    op, oq = np.abs(p) > h, np.abs(q) > h
    if op.sum() == 1 and np.array_equal(op, oq):
        ax = int(np.argmax(op))
        if p[ax] * q[ax] > 0:
            x = p if abs(p[ax]) <= abs(q[ax]) else q
            c = x.copy()
            c[ax] = np.sign(x[ax]) * h[ax]
            return float(abs(x[ax]) - h[ax]), x, c
    if _segment_hits_box(p, q, h):
        return None
    best = (np.inf, p, p)
    for x in (p, q):
        c = np.clip(x, -h, h)
        dd = float(np.linalg.norm(x - c))
        if dd < best[0]:
            best = (dd, x, c)
    starts, ends = _box_edges(h)
    for a, b in zip(starts, ends):
        s, _ = closest_segment_segment(p, q, a, b)
        c = np.clip(s, -h, h)  # the closest box point to that segment point
        dd = float(np.linalg.norm(s - c))
        if dd < best[0]:
            best = (dd, s, c)
    if best[0] <= 1e-12:
        return None
    return best


def _segment_hits_box(p: np.ndarray, q: np.ndarray, h: np.ndarray) -> bool:
    """Does segment [p, q] touch the box |x| <= h? (Liang-Barsky clipping against the slabs.)"""
    t0, t1 = 0.0, 1.0
    d = q - p
    for ax in range(3):
        if abs(d[ax]) < 1e-300:
            if abs(p[ax]) > h[ax]:
                return False
            continue
        ta = (-h[ax] - p[ax]) / d[ax]
        tb = (h[ax] - p[ax]) / d[ax]
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return False
    return True


def capsule_capsule(a0, a1, ra, b0, b1, rb) -> Hit:
    pa, pb = closest_segment_segment(a0, a1, b0, b1)
    v = pa - pb
    dist = float(np.linalg.norm(v))
    n = v / dist if dist > EPS else np.array([0.0, 0.0, 1.0])
    return Hit(dist - ra - rb, pa - ra * n, pb + rb * n, n)


def capsule_box(a0, a1, ra, R: np.ndarray, t: np.ndarray, h: np.ndarray) -> Hit | None:
    """Capsule (world segment a0-a1, radius ra) against a box with pose (R, t)."""
    p = R.T @ (a0 - t)
    q = R.T @ (a1 - t)
    res = segment_box(p, q, h)
    if res is None:
        return None
    dist, s, c = res
    sw = R @ s + t
    cw = R @ c + t
    n = (sw - cw) / dist
    return Hit(dist - ra, sw - ra * n, cw, n)


# --- python-fcl fallback ------------------------------------------------------------

class FclObject:
    """A python-fcl collision object of a Shape, posed per query."""

    def __init__(self, shape: Shape) -> None:
        import fcl

        self.fcl = fcl
        if shape.kind == "box":
            geom = fcl.Box(*[2 * x for x in shape.half])
            self.offset = np.zeros(3)
            self.axis_R = np.eye(3)
        elif shape.kind == "cylinder":
            geom = fcl.Cylinder(shape.half[0], 2 * shape.half[2])
            self.offset = np.zeros(3)
            self.axis_R = np.eye(3)
        elif shape.kind == "capsule":
            p0, p1 = np.array(shape.p0), np.array(shape.p1)
            L = float(np.linalg.norm(p1 - p0))
            if L <= EPS:
                geom = fcl.Sphere(shape.radius)
                self.axis_R = np.eye(3)
            else:
                geom = fcl.Capsule(shape.radius, L)
                self.axis_R = _rotation_z_to(p1 - p0)
            self.offset = 0.5 * (p0 + p1)
        elif shape.kind == "mesh":  # pairs with a mesh go to coal (coal_distance), never here
            geom = fcl.Sphere(shape.bound)
            self.offset = np.zeros(3)
            self.axis_R = np.eye(3)
        else:  # pragma: no cover - validated before
            raise ValueError(shape.kind)
        self.obj = fcl.CollisionObject(geom, fcl.Transform())
        self.request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)

    def pose(self, R: np.ndarray, t: np.ndarray) -> None:
        self.obj.setRotation(R @ self.axis_R)
        self.obj.setTranslation(R @ self.offset + t)

    def distance(self, other: FclObject) -> Hit:
        res = self.fcl.DistanceResult()  # a new result per query (a reused one keeps its minimum)
        d = float(self.fcl.distance(self.obj, other.obj, self.request, res))
        pa, pb = np.array(res.nearest_points[0]), np.array(res.nearest_points[1])
        v = pa - pb
        nv = float(np.linalg.norm(v))
        if nv > EPS:
            n = v / nv if d >= 0 else -v / nv
        else:
            n = np.array([0.0, 0.0, 1.0])
        return Hit(d, pa, pb, n)


def _rotation_z_to(v: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis onto direction v."""
    z = v / np.linalg.norm(v)
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def load_mesh_hull(path: str, scale=(1.0, 1.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of the convex hull of a mesh file (through coal/assimp, qhull)."""
    return mesh_hull(str(path), tuple(float(x) for x in scale))


@lru_cache(maxsize=128)
def mesh_convex(path: str | None, scale: tuple[float, float, float]):
    """coal's convex hull (qhull) of a mesh file's vertices (read by assimp), once per file."""
    import coal

    if path is None:
        raise ValueError("mesh shape without a file")
    bvh = coal.MeshLoader().load(str(path), np.array(scale, dtype=float))
    solid_points(np.array(bvh.vertices(), dtype=float).reshape(-1, 3))
    bvh.buildConvexHull(True, "Qt")
    return bvh.convex


def solid_points(V: np.ndarray, rel: float = 1e-6) -> None:
    """Refuse vertices without a solid hull (fewer than 4, or all on a plane or a line: their
    spread across the thinnest direction below ``rel`` of the widest). qhull through coal
    does not raise on such input: it crashes the process (segmentation fault; measured on a
    0.1 m plate with one corner raised 1e-9 m, singular value ratio ~5e-9; 1e-8 m works).
    Below 1e-6 the thickness is at the float32 vertices' rounding anyway."""
    if len(V) < 4:
        raise ValueError(f"the mesh has {len(V)} vertices; a solid needs at least 4")
    sv = np.linalg.svd(V - V.mean(axis=0), compute_uv=False)
    if not sv[0] > 0.0 or sv[2] <= rel * sv[0]:
        raise ValueError("flat: its vertices lie on a plane or a line")


@lru_cache(maxsize=128)
def mesh_hull(path: str | None, scale: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (k, 3) and triangles (m, 3) of :func:`mesh_convex` (read-only arrays)."""
    hull = mesh_convex(path, scale)
    verts = np.array(hull.points(), dtype=float).reshape(-1, 3)
    tris = np.array([[hull.polygons(i)[j] for j in range(3)] for i in range(hull.num_polygons)])
    verts.setflags(write=False)
    tris.setflags(write=False)
    return verts, tris


# --- coal: meshes (convex hulls) and cylinders ---------------------------------------------
#
# python-fcl 0.7's GJK on fcl.Convex was measured wrong by up to 76 mm (10 % of random
# sphere positions around a 48-vertex cylinder hull off by more than 1e-6 m; brute-force
# point-triangle distances as the reference, docs/findings.md); coal (the collision library
# Pinocchio ships and loads the URDF geometry with) agrees with the reference to 1e-16 there.

@lru_cache(maxsize=256)
def coal_geometry(shape: Shape):
    """(coal geometry, rotation, offset) of a shape: the geometry sits at R_s x + t_s in the
    shape's frame (a capsule's axis along its segment)."""
    import coal

    R, t = np.eye(3), np.zeros(3)
    if shape.kind == "mesh":
        geom = mesh_convex(shape.mesh, shape.scale)
    elif shape.kind == "box":
        geom = coal.Box(*[2.0 * x for x in shape.half])
    elif shape.kind == "cylinder":
        geom = coal.Cylinder(shape.half[0], 2.0 * shape.half[2])
    elif shape.kind == "capsule":
        p0, p1 = shape.a0, shape.a1
        L = float(np.linalg.norm(p1 - p0))
        if L <= EPS:
            geom = coal.Sphere(shape.radius)
        else:
            geom = coal.Capsule(shape.radius, L)
            R = _rotation_z_to(p1 - p0)
        t = 0.5 * (p0 + p1)
    else:  # pragma: no cover - validated before
        raise ValueError(shape.kind)
    return geom, R, t


@lru_cache(maxsize=1)
def _coal_request():
    import coal

    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = 1e-10  # [m] GJK convergence (default 1e-6): witnesses exact enough for finite differences
    return req


def coal_distance(sa: Shape, Ra, ta, sb: Shape, Rb, tb) -> Hit:
    """Signed distance of two posed shapes through coal: GJK (EPA in penetration) on the
    exact shapes, nearest points p_a, p_b and coal's normal (from a to b; n = -normal)."""
    import coal

    ga, Rsa, tsa = coal_geometry(sa)
    gb, Rsb, tsb = coal_geometry(sb)
    res = coal.DistanceResult()
    d = float(coal.distance(ga, coal.Transform3s(Ra @ Rsa, Ra @ tsa + ta),
                            gb, coal.Transform3s(Rb @ Rsb, Rb @ tsb + tb), _coal_request(), res))
    n = -np.array(res.normal, dtype=float)
    nn = float(np.linalg.norm(n))
    n = n / nn if nn > EPS else np.array([0.0, 0.0, 1.0])
    return Hit(d, np.array(res.getNearestPoint1(), dtype=float), np.array(res.getNearestPoint2(), dtype=float), n)


# --- the posed pair query ---------------------------------------------------------------

_COAL = ("mesh", "cylinder")  # kinds whose pairs go to coal

def pair_distance(sa: Shape, Ra, ta, fa: FclObject | None, sb: Shape, Rb, tb, fb: FclObject | None) -> Hit:
    """Signed distance between shape a at pose (Ra, ta) and shape b at (Rb, tb)."""
    if sa.kind in _COAL or sb.kind in _COAL:
        return coal_distance(sa, Ra, ta, sb, Rb, tb)
    if sa.kind == "capsule" and sb.kind == "capsule":
        return capsule_capsule(Ra @ sa.a0 + ta, Ra @ sa.a1 + ta, sa.radius, Rb @ sb.a0 + tb, Rb @ sb.a1 + tb, sb.radius)
    if sa.kind == "capsule" and sb.kind == "box":
        hit = capsule_box(Ra @ sa.a0 + ta, Ra @ sa.a1 + ta, sa.radius, Rb, tb, sb.h)
        if hit is not None:
            return hit
    elif sa.kind == "box" and sb.kind == "capsule":
        hit = capsule_box(Rb @ sb.a0 + tb, Rb @ sb.a1 + tb, sb.radius, Ra, ta, sa.h)
        if hit is not None:
            return Hit(hit.d, hit.pb, hit.pa, -hit.n)
    fa = fa or FclObject(sa)
    fb = fb or FclObject(sb)
    fa.pose(Ra, ta)
    fb.pose(Rb, tb)
    return fa.distance(fb)


def capsules_box_batch(A0: np.ndarray, A1: np.ndarray, radii: np.ndarray, R: np.ndarray, t: np.ndarray,
                       h: np.ndarray):
    """Vectorized fast path of :func:`segment_box` for k capsules against one box.

    A0, A1: (k, 3) world segment ends. Returns (d, pa, pb, n, ok): ok[i] is False where
    the segment is not inside one face's slab region (call :func:`pair_distance` there).
    """
    P = (A0 - t) @ R  # (k, 3) in the box frame
    Q = (A1 - t) @ R
    op, oq = np.abs(P) > h, np.abs(Q) > h
    one = (op.sum(axis=1) == 1) & np.all(op == oq, axis=1)
    ax = np.argmax(op, axis=1)
    rows = np.arange(len(P))
    pa_ax, qa_ax = P[rows, ax], Q[rows, ax]
    ok = one & (pa_ax * qa_ax > 0)
    use_p = np.abs(pa_ax) <= np.abs(qa_ax)
    X = np.where(use_p[:, None], P, Q)
    xa = X[rows, ax]
    dist = np.abs(xa) - h[ax]
    C = X.copy()
    C[rows, ax] = np.sign(xa) * h[ax]
    nl = np.zeros_like(X)
    nl[rows, ax] = np.sign(xa)
    n = nl @ R.T
    Xw = X @ R.T + t
    Cw = C @ R.T + t
    return dist - radii, Xw - radii[:, None] * n, Cw, n, ok


# --- smooth witnesses near parallel (continuous distance gradient) ---------------------
#
# The distance of a segment A to a convex set B is d = min_s g(s), g(s) = dist(A(s), B).
# Where the minimizer is not unique (A parallel to a face of B, or to a segment B with
# overlap) d has a kink: the witness point jumps from one end of the minimizer set to the
# other and with it the gradient, while d itself is continuous. The ends of that set are
# "features": A's end points against B, and for a box its corners against A (for a
# segment B its end points against A). Each feature distance g_i >= d is C^1, and at a
# kink two of them equal d. With u_i = g_i - d >= 0, sigma = u_(1) + u_(2) (the two
# smallest) and h = max(0, 1 - sigma / delta), the smooth distance
#
#     d_delta = d - delta/4 h^2
#
# has the gradient (1 - h) grad d + h/2 (grad g_(1) + grad g_(2)): continuous across the
# kink (both sides give (grad g_(1) + grad g_(2)) / 2 there), equal to the quadratic
# smooth minimum of the two end features on a face, exact (d_delta = d, bit for bit)
# where sigma >= delta, and never more than delta/4 below d. Three features within delta
# of d at once (two parallel segments of equal length side by side) keep a smaller jump
# of h/2 (grad g_(2) - grad g_(3)) where the second and third exchange.

def _point_segment(x: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The point of segment [p, q] closest to x."""
    d = q - p
    a = float(d @ d)
    if a <= EPS:
        return p.copy()
    return p + d * min(max(float((x - p) @ d) / a, 0.0), 1.0)


def capsule_box_features(a0, a1, R: np.ndarray, t: np.ndarray, h: np.ndarray) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Features of segment a0-a1 (world) against a box (R, t, half extents h): its two ends
    against the box, then the 8 corners against the segment (none for a sphere); (g, point
    on the axis, point on the box), world frame."""
    p = R.T @ (a0 - t)
    q = R.T @ (a1 - t)
    out = []
    if float((q - p) @ (q - p)) <= EPS:
        return []  # a sphere: the distance of a point to a convex set is C^1 already
    for x in (p, q):
        c = np.clip(x, -h, h)
        out.append((float(np.linalg.norm(x - c)), x, c))
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            for sz in (-1.0, 1.0):
                c = np.array([sx * h[0], sy * h[1], sz * h[2]])
                s = _point_segment(c, p, q)
                out.append((float(np.linalg.norm(s - c)), s, c))
    return [(gi, R @ x + t, R @ c + t) for gi, x, c in out]


def capsule_capsule_features(a0, a1, b0, b1) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Features of segments A = a0-a1 and B = b0-b1: A's ends against B, B's ends against
    A; (g, point on A's axis, point on B's axis)."""
    if float((a1 - a0) @ (a1 - a0)) <= EPS or float((b1 - b0) @ (b1 - b0)) <= EPS:
        return []  # a sphere: point-segment distance is C^1 already
    out = []
    for x in (a0, a1):
        c = _point_segment(x, b0, b1)
        out.append((float(np.linalg.norm(x - c)), x, c))
    for x in (b0, b1):
        c = _point_segment(x, a0, a1)
        out.append((float(np.linalg.norm(c - x)), c, x))
    return out


class Blend(NamedTuple):
    h: float  # weight of the features: 0 = the exact witness alone
    shift: float  # d - d_delta = delta/4 h^2 [m]
    pa: np.ndarray  # (2, 3) the two features' points on a's surface
    pb: np.ndarray  # (2, 3) on b's surface
    n: np.ndarray  # (2, 3) their unit normals (b to a)


def blend(dseg: float, feats, delta: float, ra: float, rb: float) -> Blend | None:
    """The smooth witnesses of one pair (section comment above) from its exact segment-level
    distance ``dseg`` and its features; None where the exact witness stands alone (h = 0)."""
    if delta <= 0.0 or dseg <= EPS or len(feats) < 2:
        return None
    i1, i2 = -1, -1
    u1, u2 = np.inf, np.inf
    for i, f in enumerate(feats):  # the two smallest, the first of equal ones
        u = max(f[0] - dseg, 0.0)
        if u < u1:
            i2, u2 = i1, u1
            i1, u1 = i, u
        elif u < u2:
            i2, u2 = i, u
    hh = 1.0 - (u1 + u2) / delta
    if hh <= 0.0 or feats[i1][0] <= EPS or feats[i2][0] <= EPS:
        return None
    pa, pb, n = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3))
    for r, i in enumerate((i1, i2)):
        gi, xa, xb = feats[i]
        ni = (xa - xb) / gi
        pa[r], pb[r], n[r] = xa - ra * ni, xb + rb * ni, ni
    return Blend(hh, 0.25 * delta * hh * hh, pa, pb, n)


def pair_blend(sa: Shape, Ra, ta, sb: Shape, Rb, tb, hit: Hit, delta: float) -> Blend | None:
    """:func:`blend` of a posed pair whose ``hit`` came from :func:`pair_distance`: for the
    closed forms with a segment on both sides (capsule-capsule, capsule-box); None for the
    rest (spheres, python-fcl pairs, a capsule axis touching a box)."""
    if delta <= 0.0:
        return None
    if sa.kind == "capsule" and sb.kind == "capsule":
        a0, a1, b0, b1 = Ra @ sa.a0 + ta, Ra @ sa.a1 + ta, Rb @ sb.a0 + tb, Rb @ sb.a1 + tb
        return blend(hit.d + sa.radius + sb.radius, capsule_capsule_features(a0, a1, b0, b1), delta,
                     sa.radius, sb.radius)
    if sa.kind == "capsule" and sb.kind == "box":
        a0, a1 = Ra @ sa.a0 + ta, Ra @ sa.a1 + ta
        if _segment_hits_box(Rb.T @ (a0 - tb), Rb.T @ (a1 - tb), sb.h):
            return None
        return blend(hit.d + sa.radius, capsule_box_features(a0, a1, Rb, tb, sb.h), delta, sa.radius, 0.0)
    if sa.kind == "box" and sb.kind == "capsule":
        b0, b1 = Rb @ sb.a0 + tb, Rb @ sb.a1 + tb
        if _segment_hits_box(Ra.T @ (b0 - ta), Ra.T @ (b1 - ta), sa.h):
            return None
        bl = blend(hit.d + sb.radius, capsule_box_features(b0, b1, Ra, ta, sa.h), delta, sb.radius, 0.0)
        return None if bl is None else bl._replace(pa=bl.pb, pb=bl.pa, n=-bl.n)
    return None


# --- capsules fitted to mesh vertices (robot collision bodies from a URDF) ----------------

def fit_capsule(vertices: np.ndarray) -> Shape:
    """The capsule around a link's mesh vertices (its frame): axis along the principal
    direction of the vertices (PCA through their centroid), radius the largest distance
    of a vertex from that axis, and the shortest segment on the axis whose capsule still
    holds every vertex (vertex i at axial t_i and distance rho_i is inside when the segment
    reaches t_i -+ sqrt(r^2 - rho_i^2)). Conservative: it holds the mesh, never cuts it."""
    V = np.asarray(vertices, dtype=float).reshape(-1, 3)
    c = V.mean(axis=0)
    X = V - c
    _, _, Vt = np.linalg.svd(X, full_matrices=False)
    a = Vt[0]
    t = X @ a
    rho = np.linalg.norm(X - np.outer(t, a), axis=1)
    r = float(rho.max())
    s = np.sqrt(np.maximum(r * r - rho * rho, 0.0))
    t0, t1 = float(np.min(t + s)), float(np.max(t - s))
    if t0 > t1:  # a sphere holds them all
        t0 = t1 = 0.5 * (t0 + t1)
    return capsule(r, c + t0 * a, c + t1 * a)
