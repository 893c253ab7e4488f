"""Collision and self-collision avoidance: z is the minimum signed distance.

The activation variable is d = min over body pairs (a, b) of their signed distance
(:mod:`nscli.geometry`); with nearest points p_a on the robot body and p_b on the
obstacle (or the other robot body) and the unit normal n from b to a, the constraint
Jacobian is the distance gradient (Dietrich et al. 2012, Sec. IV-B; reference notes)

.. math::  J_d = \\partial d / \\partial q = n^T (J_{p_a} - J_{p_b})

with point Jacobians J_p = J_v - [p - o]_x J_w of the carrying joints (J_{p_b} = 0 for
an obstacle). A moving obstacle adds -n^T p_b' to d'. The repulsive potential acts below
``start`` (the activation decreases toward ``full``, closer to contact).

Where the closest pair changes, the direction n jumps: the constraint's Jacobian is
continuous only while one pair stays the closest (a limitation of min-distance
constraints, shared by the papers' self-collision avoidance).

The numpy code below is the definition. With compiled kernels (``kernels="compiled"``,
a parameter of the constraint) one call of
:func:`nscli.kernels.distance.evaluate` does the closed-form pairs, the soft minimum and
the Jacobian (:class:`Plan` holds its tables); pairs without a closed form still go
through python-fcl here, and the kernel's soft minimum takes them in the same order.

Model and data: the constraint holds its bodies, obstacles and the kernel's static tables
(:class:`Plan`); the python-fcl objects (posed per query) and the kernel's per-State
buffers (views of ``data.oMi``, obstacle rows, support masks) are its data
(:class:`_Data`, one per :class:`~nscli.state.State`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..bodies import Body
from ..errors import NscliError, did_you_mean, short
from ..geometry import (
    Blend,
    FclObject,
    blend,
    capsule_box_features,
    capsules_box_batch,
    mesh_hull,
    pair_blend,
    pair_distance,
)
from ..kernels import lazy
from ..state import State
from ..world import Obstacle
from .base import Context, TaskEval, UnilateralConstraint
from .distance_plan import Plan, PlanData

kd = lazy("distance")  # nscli.kernels.distance, imported at its first use

WITNESS_BAND = 0.01  # default delta [m] of the smooth witnesses (nscli.geometry.blend): bias <= delta/4


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (np.cross costs ~10x more for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def body_pose(state: State, b: Body) -> tuple[np.ndarray, np.ndarray]:
    M = state.data.oMi[b.joint]
    R = M.rotation
    return R @ b.R, R @ b.t + M.translation


class _DistanceConstraint(UnilateralConstraint):
    r"""Shared algebra: a smooth minimum over body pairs, with bounding-sphere culling.

    With several pairs at (nearly) the same distance, e.g. two fingertips above a
    table, the hard minimum flips between them from step to step and its gradient jumps.
    We use the soft minimum (smoothing length kappa [m])

    .. math::  z = d_{min} - \kappa \log \sum_p e^{-(d_p - d_{min})/\kappa},\qquad
               J = \sum_p w_p J_p,\ w_p = e^{-(d_p - d_{min})/\kappa} / \sum e^{...}

    which is smooth, never above the true minimum (by at most kappa log(#pairs)), and
    equal to it when one pair is much closer than the others. kappa = 0 is the hard min.
    Pairs whose bounding spheres are farther than d_min + 20 kappa are skipped.
    """

    keys = frozenset({"links", "activation", "smoothing", "witness_band", "geometry"})
    unit, force_unit = "m", "N"
    reports_distance = True
    default_direction = "decreasing"

    def __init__(self, name, activation, K, D, smoothing: float, witness_band: float = 0.0, *,
                 kernels: str = "compiled") -> None:
        super().__init__(name, activation, K, D, kernels=kernels)
        self.kappa = float(smoothing)
        self.delta = float(witness_band)  # delta of nscli.geometry.blend [m] (0: exact witnesses)
        self._plan: Plan | None = None  # set by subclasses when the kernels are compiled

    @classmethod
    def common(cls, node: dict, ctx: Context) -> tuple:
        """(activation, K, D, (smoothing, witness_band), bodies on ``links``) of a distance
        constraint node; a reversed band (full >= start) is refused. ``geometry`` (read by
        :func:`bodies_on`) picks the robot's bodies: ``primitives`` or ``convex``."""
        activation, K, D = cls.spring(node, ctx)
        if not activation.full < activation.start:
            ctx.rd.fail(f"{ctx.path}.activation",
                        f"a distance band needs full < start (it activates as the distance shrinks), got "
                        f"start={activation.start:g}, full={activation.full:g}: reversed, the potential would "
                        "pull toward contact")
        kappa = ctx.rd.number(node, "smoothing", ctx.path, 0.001, nonneg=True)
        delta = ctx.rd.number(node, "witness_band", ctx.path, WITNESS_BAND, nonneg=True)
        return activation, K, D, (kappa, delta), bodies_on(node, "links", ctx)

    def _fcl_objects(self) -> dict[int, FclObject]:
        """One python-fcl object per body (id -> object), for the data."""
        raise NotImplementedError

    def create_data(self, state: State) -> _Data:
        return _Data(self._fcl_objects(), self._plan, state)

    def _evaluate_compiled(self, state: State) -> TaskEval:
        """The kernel path (same result as the numpy path up to rounding)."""
        P = self._plan
        assert P is not None
        data = state.task_data(self)
        B = data.plan
        W, Ob = B.placements(state), B.obstacle_rows(t=state.t)
        J, v, masks = state.data.J, state.v, B.support(state)
        ok = False
        if not P.fallback:
            ok, z, dmin, zdot, Jd, pts = kd.evaluate(W, Ob, P.ei, P.ef, P.pairs, P.slots, P.by_lower, self.kappa,
                                                    self.delta, J, masks, v)
        if not ok:  # pairs for python-fcl: the closed forms in the kernel, the rest here
            d, dt, pa, pb, n, good, fast, lower, hb, fpa, fpb, fn = kd.pair_hits(W, Ob, P.ei, P.ef, P.pairs, self.delta)
            dmin = float(d[good].min()) if good.any() else np.inf
            cull = 20.0 * self.kappa + 0.25 * self.delta
            keep = []
            for k in kd.candidate_order(P.pairs, fast, lower, P.by_lower):
                if not good[k]:
                    if P.by_lower and lower[k] > dmin + cull:
                        continue  # culled: it cannot be within the cut (as _hits)
                    hit = self._fcl_hit(state, data, int(k))
                    d[k], dt[k], pa[k], pb[k], n[k] = hit.d, hit.d, hit.pa, hit.pb, hit.n
                    dmin = min(dmin, hit.d)
                keep.append(k)
            ja, jb, vb = kd.pair_sides(P.ei, P.pairs, Ob)
            z, dmin, zdot, Jd, pts = kd.soft_min(d, dt, pa, pb, n, hb, fpa, fpb, fn, vb, ja, jb,
                                                 np.array(keep, dtype=np.int64), self.kappa, J,
                                                 kd.origins(W, P.slots), masks, v)
        ev = self.constraint_eval(Jd, z, zdot)
        return ev._replace(points=pts, distance=dmin)

    def _fcl_hit(self, state: State, data: _Data, k: int):
        """Pair k of the plan through geometry.pair_distance (shapes without a closed form)."""
        raise NotImplementedError

    def _hits(self, state: State, pairs):
        hits = []
        dmin = np.inf
        cut = 20.0 * self.kappa
        cull = cut + 0.25 * self.delta  # a smooth distance is at most delta/4 below the true one
        order = []
        for item in pairs:
            a, _, (Rb, tb), sb, _, _, _ = item
            Ra, ta = body_pose(state, a)
            lower = float(np.linalg.norm(ta - tb)) - a.shape.bound - sb.bound
            order.append((lower, Ra, ta, item))
        order.sort(key=lambda x: x[0])
        for lower, Ra, ta, (a, fa, (Rb, tb), sb, fb, b_joint, vb) in order:
            if lower > dmin + cull:
                break
            hit = pair_distance(a.shape, Ra, ta, fa, sb, Rb, tb, fb)
            bl = pair_blend(a.shape, Ra, ta, sb, Rb, tb, hit, self.delta)
            ds = hit.d - bl.shift if bl is not None else hit.d
            dmin = min(dmin, ds)
            hits.append((hit, a, b_joint, vb, bl, ds))
        dtrue = min((h[0].d for h in hits), default=np.inf)
        return [h for h in hits if h[5] <= dmin + cut or h[0].d <= dtrue], dmin

    def _eval(self, state: State, pairs) -> TaskEval:
        hits, _ = self._hits(state, pairs)
        return self._eval_hits(state, hits)

    def _eval_hits(self, state: State, hits) -> TaskEval:
        """Soft minimum of a list of (Hit, body a, joint of b or None, velocity of b, Blend or None,
        smooth distance)."""
        zero = np.zeros(3)
        return self._eval_arrays(
            state,
            np.array([h[5] for h in hits]), np.array([h[0].pa for h in hits]), np.array([h[0].pb for h in hits]),
            np.array([h[0].n for h in hits]), [h[1].joint for h in hits], [h[2] for h in hits],
            np.array([h[3] if h[3] is not None else zero for h in hits]),
            np.array([h[0].d for h in hits]), [h[4] for h in hits])

    def _eval_arrays(self, state: State, d, pa, pb, n, ja, jb, vb, dtrue=None, blends=None) -> TaskEval:
        """The soft minimum (class doc) of k candidate pairs given as arrays: d the pairs'
        smooth distances, dtrue the true ones (default d), blends their smooth witnesses
        (:func:`nscli.geometry.blend`; None: the exact witness pa, pb, n alone)."""
        if dtrue is None:
            dtrue = d
        if blends is None:
            blends = [None] * len(d)
        k0 = int(np.argmin(d))
        dmin = float(d[k0])
        if self.kappa > 0.0 and len(d) > 1:
            sel = np.nonzero(d <= dmin + 20.0 * self.kappa)[0]
            w = np.exp(-(d[sel] - dmin) / self.kappa)
            S = float(w.sum())
            z = dmin - self.kappa * float(np.log(S))
            w /= S
        else:
            sel = np.array([k0])
            w = np.ones(1)
            z = dmin
        # sum_i w_i n_i^T (J_pa,i - J_pb,i), one joint Jacobian per carrying joint:
        # n^T J_p = n^T J_v - (n x (p - o))^T J_w  for a point p on a joint with origin o
        lin: dict[int, np.ndarray] = {}
        ang: dict[int, np.ndarray] = {}
        oMi = state.data.oMi
        nvb = np.einsum("ij,ij->i", n[sel], vb[sel])
        for r, (wp, i) in enumerate(zip(w, sel)):
            bl: Blend | None = blends[i]
            wits: tuple[tuple[float, np.ndarray, np.ndarray, np.ndarray], ...]  # (weight, p_a, p_b, n)
            if bl is None:
                wits = ((1.0, pa[i], pb[i], n[i]),)
            else:  # (1 - h) the exact witness, h/2 each feature
                hh = 0.5 * bl.h
                wits = ((1.0 - bl.h, pa[i], pb[i], n[i]), (hh, bl.pa[0], bl.pb[0], bl.n[0]),
                        (hh, bl.pa[1], bl.pb[1], bl.n[1]))
                nvb[r] = sum(om * float(nk @ vb[i]) for om, _, _, nk in wits)
            for om, wpa, wpb, wnk in wits:
                for joint, point, sign in ((ja[i], wpa, 1.0), (jb[i], wpb, -1.0)):
                    if joint is None:
                        continue
                    wn = (sign * wp) * wnk if bl is None else (sign * wp * om) * wnk
                    lin[joint] = lin.get(joint, 0.0) + wn
                    ang[joint] = ang.get(joint, 0.0) + _cross3(wn, point - oMi[joint].translation)
        Jd = np.zeros(state.n)
        for joint in lin:
            J = pin.getJointJacobian(state.model, state.data, joint, pin.LOCAL_WORLD_ALIGNED)
            Jd += lin[joint] @ J[:3] - ang[joint] @ J[3:]
        zdot_obs = float(w @ nvb)
        zdot = float(Jd @ state.v) - zdot_obs
        ev = self.constraint_eval(Jd[None, :], float(z), zdot)
        return ev._replace(points=np.vstack([pa[k0], pb[k0]]), distance=float(np.min(dtrue)))


class Collision(_DistanceConstraint):
    """Robot bodies on ``links`` against world ``obstacles``."""

    kind = "collision"
    description = "unilateral: robot links vs world obstacles, z = min signed distance [m]"
    keys = _DistanceConstraint.keys | {"obstacles"}

    def __init__(self, name, bodies: list[Body], obstacles: list[Obstacle], activation, K, D, smoothing=0.0,
                 witness_band=0.0, *, kernels: str = "compiled") -> None:
        super().__init__(name, activation, K, D, smoothing, witness_band, kernels=kernels)
        self.bodies = bodies
        self.obstacles = obstacles
        # capsules grouped by carrying joint: segment ends in the joint frames, (k, 3)
        self._caps = [a for a in bodies if a.shape.kind == "capsule"]
        self._other = [a for a in bodies if a.shape.kind != "capsule"]
        self._joints = sorted({a.joint for a in self._caps})
        self._jidx = np.array([self._joints.index(a.joint) for a in self._caps], dtype=int)
        self._l0 = np.array([a.R @ a.shape.a0 + a.t for a in self._caps]).reshape(-1, 3)
        self._l1 = np.array([a.R @ a.shape.a1 + a.t for a in self._caps]).reshape(-1, 3)
        self._radii = np.array([a.shape.radius for a in self._caps])
        if self.kernels == "compiled":
            self._plan = Plan.collision(bodies, obstacles)

    @classmethod
    def from_node(cls, node: dict, ctx: Context) -> Collision:
        rd, path = ctx.rd, ctx.path
        activation, K, D, (kappa, delta), bodies = cls.common(node, ctx)
        names = [o.name for o in ctx.world]
        wanted = rd.get(node, "obstacles", path, list(names))
        if not isinstance(wanted, list) or not wanted:
            rd.fail(f"{path}.obstacles", f"must be a non-empty list of world obstacle names; world has {names or ['<none>']}")
        for j, w in enumerate(wanted):
            if w not in names:
                rd.fail(f"{path}.obstacles[{j}]", f"{w!r} is not in `world`; {did_you_mean(str(w), names or ['<none>'])}")
        return cls(ctx.name, bodies, [o for o in ctx.world if o.name in wanted], activation, K, D, kappa, delta,
                   kernels=ctx.kernels)

    def _fcl_objects(self) -> dict[int, FclObject]:
        out = {id(b): FclObject(b.shape) for b in self.bodies}
        out.update({id(ob): FclObject(ob.shape) for ob in self.obstacles})
        return out

    def evaluate(self, state: State) -> TaskEval:
        if self._plan is not None:
            return self._evaluate_compiled(state)
        fa = state.task_data(self).fcl
        poses = [ob.pose(state.t) for ob in self.obstacles]
        chunks = []
        caps, other = self._caps, self._other
        if caps:
            Rs = np.array([state.data.oMi[j].rotation for j in self._joints])  # (u, 3, 3)
            ps = np.array([state.data.oMi[j].translation for j in self._joints])  # (u, 3)
            Rk, pk = Rs[self._jidx], ps[self._jidx]
            A0 = np.einsum("kij,kj->ki", Rk, self._l0) + pk  # segment ends in the world
            A1 = np.einsum("kij,kj->ki", Rk, self._l1) + pk
        for ob, (R, p, v) in zip(self.obstacles, poses):
            todo = list(other)
            if caps and ob.shape.kind == "box":  # batch fast path (exact), the rest pair by pair
                d, pa, pb, n, ok = capsules_box_batch(A0, A1, self._radii, R, p, ob.shape.h)
                idx = np.nonzero(ok)[0]
                if idx.size:
                    ja = [caps[i].joint for i in idx]
                    bls = [blend(float(d[i]) + float(self._radii[i]), capsule_box_features(A0[i], A1[i], R, p, ob.shape.h),
                                 self.delta, float(self._radii[i]), 0.0) if self.delta > 0.0 else None for i in idx]
                    chunks.append((d[idx], pa[idx], pb[idx], n[idx], ja, [None] * idx.size,
                                   np.broadcast_to(v, (idx.size, 3)), bls))
                todo += [caps[i] for i in np.nonzero(~ok)[0]]
            else:
                todo += caps
            for a in todo:
                Ra, ta = body_pose(state, a)
                h = pair_distance(a.shape, Ra, ta, fa[id(a)], ob.shape, R, p, fa[id(ob)])
                bl = pair_blend(a.shape, Ra, ta, ob.shape, R, p, h, self.delta)
                chunks.append((np.array([h.d]), h.pa[None], h.pb[None], h.n[None], [a.joint], [None], v[None], [bl]))
        dtrue = np.concatenate([c[0] for c in chunks])
        blends = [b for c in chunks for b in c[7]]
        ds = np.array([x - b.shift if b is not None else x for x, b in zip(dtrue, blends)])
        return self._eval_arrays(
            state, ds, np.concatenate([c[1] for c in chunks]),
            np.concatenate([c[2] for c in chunks]), np.concatenate([c[3] for c in chunks]),
            [j for c in chunks for j in c[4]], [j for c in chunks for j in c[5]],
            np.concatenate([c[6] for c in chunks]), dtrue, blends)

    def _fcl_hit(self, state: State, data: _Data, k: int):
        assert self._plan is not None
        a, i = self._plan.sides[k]
        ob = self.obstacles[i]
        R, p, _ = ob.pose(state.t)
        Ra, ta = body_pose(state, a)
        return pair_distance(a.shape, Ra, ta, data.fcl[id(a)], ob.shape, R, p, data.fcl[id(ob)])


class SelfCollision(_DistanceConstraint):
    """Robot bodies on ``links`` against robot bodies on ``other`` (SRDF-disabled pairs removed)."""

    kind = "self_collision"
    description = "unilateral: robot links vs other robot links, z = min signed distance [m]"
    keys = _DistanceConstraint.keys | {"other"}

    def __init__(self, name, pairs: list[tuple[Body, Body]], activation, K, D, smoothing=0.0,
                 witness_band=0.0, *, kernels: str = "compiled") -> None:
        super().__init__(name, activation, K, D, smoothing, witness_band, kernels=kernels)
        self.pairs = pairs
        if self.kernels == "compiled":
            self._plan = Plan.self_collision(pairs)

    @classmethod
    def from_node(cls, node: dict, ctx: Context) -> SelfCollision:
        activation, K, D, (kappa, delta), bodies = cls.common(node, ctx)
        robot = ctx.robot
        other = bodies_on(node, "other", ctx)
        pairs = [(a, b) for a in bodies for b in other
                 if a is not b and a.link != b.link and frozenset((a.link, b.link)) not in robot.disabled_pairs]
        if not pairs:
            ctx.rd.fail(f"{ctx.path}.other", "no body pair left to check (same links, or all pairs disabled in the SRDF)")
        return cls(ctx.name, pairs, activation, K, D, kappa, delta, kernels=ctx.kernels)

    def _fcl_objects(self) -> dict[int, FclObject]:
        out: dict[int, FclObject] = {}
        for a, b in self.pairs:
            out.setdefault(id(a), FclObject(a.shape))
            out.setdefault(id(b), FclObject(b.shape))
        return out

    def evaluate(self, state: State) -> TaskEval:
        if self._plan is not None:
            return self._evaluate_compiled(state)
        f = state.task_data(self).fcl
        zero = np.zeros(3)
        pairs = [(a, f[id(a)], body_pose(state, b), b.shape, f[id(b)], b.joint, zero) for a, b in self.pairs]
        return self._eval(state, pairs)

    def _fcl_hit(self, state: State, data: _Data, k: int):
        assert self._plan is not None
        a, b = self._plan.sides[k]
        Ra, ta = body_pose(state, a)
        Rb, tb = body_pose(state, b)
        return pair_distance(a.shape, Ra, ta, data.fcl[id(a)], b.shape, Rb, tb, data.fcl[id(b)])


GEOMETRIES = ("primitives", "convex")


def bodies_on(node: dict, key: str, ctx: Context) -> list[Body]:
    """The collision bodies on the links listed under ``key`` (each must carry one): with
    ``geometry: primitives`` (default) the robot's bodies (spheres, capsules, boxes: written
    in its description or fitted to its URDF meshes), with ``geometry: convex`` the URDF's
    collision geometry as it is, meshes as their convex hulls (:meth:`RobotModel.convex_bodies`)."""
    rd, path, robot = ctx.rd, ctx.path, ctx.robot
    # read without filling the default in (the resolved scenarios of the baselines stay as they were)
    geometry = rd.choice(node, "geometry", path, GEOMETRIES) if node.get("geometry") is not None else "primitives"
    links = rd.get(node, key, path)
    if geometry == "convex":
        try:
            pool = robot.convex_bodies()
        except NscliError as exc:
            rd.fail(f"{path}.geometry", f"`convex` needs the URDF's collision geometry: {exc}")
        what = "URDF collision geometry"
    else:
        pool = robot.bodies
        what = "collision body"
    with_bodies = sorted({b.link for b in pool})
    if not isinstance(links, list) or not links:
        rd.fail(f"{path}.{key}", f"must be a non-empty list of links; links with a {what}: {with_bodies or ['<none>']}")
    out = []
    for j, ln in enumerate(links):
        bs = [b for b in pool if b.link == ln]
        if not bs:
            rd.fail(f"{path}.{key}[{j}]", f"{ln!r} has no {what} in {robot.name}"
                    + (" (`geometry: convex` uses the URDF's <collision> elements)" if geometry == "convex" else "")
                    + f"; {did_you_mean(str(ln), with_bodies or ['<none>'])}")
        for b in bs:
            if b.shape.kind == "mesh":
                try:
                    mesh_hull(b.shape.mesh, b.shape.scale)
                except Exception as exc:  # coal/assimp/qhull, or a flat mesh (geometry.solid_points)
                    rd.fail(f"{path}.{key}[{j}]", f"the collision mesh of {ln!r} ({Path(str(b.shape.mesh)).name}) in "
                            f"{robot.spec.urdf.name} has no convex hull for `geometry: convex`: {short(str(exc), 200)}")
        out += bs
    return out


class _Data:
    """Per-State data of a distance constraint: python-fcl objects (body/obstacle id -> object),
    and the kernel's buffers (:class:`~nscli.tasks.distance_plan.PlanData`) when it is compiled."""

    def __init__(self, fcl: dict[int, FclObject], plan: Plan | None, state: State) -> None:
        self.fcl = fcl
        self.plan = PlanData(plan) if plan is not None else None
