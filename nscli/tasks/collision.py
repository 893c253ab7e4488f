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
the Jacobian (:class:`_Plan` holds its tables); pairs without a closed form still go
through python-fcl here, and the kernel's soft minimum takes them in the same order.

Model and data: the constraint holds its bodies, obstacles and the kernel's static tables
(:class:`_Plan`); the python-fcl objects (posed per query) and the kernel's per-State
buffers (views of ``data.oMi``, obstacle rows, support masks) are its data
(:class:`_Data`, one per :class:`~nscli.state.State`).
"""

from __future__ import annotations

import ctypes

import numpy as np
import pinocchio as pin

from ..errors import did_you_mean
from ..geometry import FclObject, Shape, capsules_box_batch, pair_distance
from ..kernels import distance as kd
from ..robot import Body
from ..state import State
from ..world import Obstacle
from .base import Context, TaskEval, UnilateralConstraint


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

    keys = frozenset({"links", "activation", "smoothing"})
    unit, force_unit = "m", "N"
    reports_distance = True
    default_direction = "decreasing"

    def __init__(self, name, activation, K, D, smoothing: float, *, kernels: str = "compiled") -> None:
        super().__init__(name, activation, K, D, kernels=kernels)
        self.kappa = float(smoothing)
        self._plan: _Plan | None = None  # set by subclasses when the kernels are compiled

    @classmethod
    def common(cls, node: dict, ctx: Context) -> tuple:
        """(activation, K, D, smoothing, bodies on ``links``) of a distance constraint node."""
        activation, K, D = cls.spring(node, ctx)
        kappa = ctx.rd.number(node, "smoothing", ctx.path, 0.001, nonneg=True)
        return activation, K, D, kappa, bodies_on(node, "links", ctx)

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
                                                    J, masks, v)
        if not ok:  # pairs for python-fcl: the closed forms in the kernel, the rest here
            d, pa, pb, n, good, fast, lower = kd.pair_hits(W, Ob, P.ei, P.ef, P.pairs)
            dmin = float(d[good].min()) if good.any() else np.inf
            cut = 20.0 * self.kappa
            keep = []
            for k in kd.candidate_order(P.pairs, fast, lower, P.by_lower):
                if not good[k]:
                    if P.by_lower and lower[k] > dmin + cut:
                        continue  # culled: it cannot be within the cut (as _hits)
                    hit = self._fcl_hit(state, data, int(k))
                    d[k], pa[k], pb[k], n[k] = hit.d, hit.pa, hit.pb, hit.n
                    dmin = min(dmin, hit.d)
                keep.append(k)
            ja, jb, vb = kd.pair_sides(P.ei, P.pairs, Ob)
            z, dmin, zdot, Jd, pts = kd.soft_min(d, pa, pb, n, vb, ja, jb, np.array(keep, dtype=np.int64),
                                                 self.kappa, J, kd.origins(W, P.slots), masks, v)
        ev = self.constraint_eval(Jd, z, zdot)
        return ev._replace(points=pts, distance=dmin)

    def _fcl_hit(self, state: State, data: _Data, k: int):
        """Pair k of the plan through geometry.pair_distance (shapes without a closed form)."""
        raise NotImplementedError

    def _hits(self, state: State, pairs):
        hits = []
        dmin = np.inf
        cut = 20.0 * self.kappa
        order = []
        for item in pairs:
            a, _, (Rb, tb), sb, _, _, _ = item
            Ra, ta = body_pose(state, a)
            lower = float(np.linalg.norm(ta - tb)) - a.shape.bound - sb.bound
            order.append((lower, Ra, ta, item))
        order.sort(key=lambda x: x[0])
        for lower, Ra, ta, (a, fa, (Rb, tb), sb, fb, b_joint, vb) in order:
            if lower > dmin + cut:
                break
            hit = pair_distance(a.shape, Ra, ta, fa, sb, Rb, tb, fb)
            dmin = min(dmin, hit.d)
            hits.append((hit, a, b_joint, vb))
        return [h for h in hits if h[0].d <= dmin + cut], dmin

    def _eval(self, state: State, pairs) -> TaskEval:
        hits, _ = self._hits(state, pairs)
        return self._eval_hits(state, hits)

    def _eval_hits(self, state: State, hits) -> TaskEval:
        """Soft minimum of a list of (Hit, body a, joint of b or None, velocity of b)."""
        zero = np.zeros(3)
        return self._eval_arrays(
            state,
            np.array([h[0].d for h in hits]), np.array([h[0].pa for h in hits]), np.array([h[0].pb for h in hits]),
            np.array([h[0].n for h in hits]), [h[1].joint for h in hits], [h[2] for h in hits],
            np.array([h[3] if h[3] is not None else zero for h in hits]))

    def _eval_arrays(self, state: State, d, pa, pb, n, ja, jb, vb) -> TaskEval:
        """The soft minimum (class doc) of k candidate pairs given as arrays."""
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
        for wp, i in zip(w, sel):
            for joint, point, sign in ((ja[i], pa[i], 1.0), (jb[i], pb[i], -1.0)):
                if joint is None:
                    continue
                wn = (sign * wp) * n[i]
                lin[joint] = lin.get(joint, 0.0) + wn
                ang[joint] = ang.get(joint, 0.0) + _cross3(wn, point - oMi[joint].translation)
        Jd = np.zeros(state.n)
        for joint in lin:
            J = pin.getJointJacobian(state.model, state.data, joint, pin.LOCAL_WORLD_ALIGNED)
            Jd += lin[joint] @ J[:3] - ang[joint] @ J[3:]
        zdot_obs = float(w @ np.einsum("ij,ij->i", n[sel], vb[sel]))
        zdot = float(Jd @ state.v) - zdot_obs
        ev = self.constraint_eval(Jd[None, :], float(z), zdot)
        return ev._replace(points=np.vstack([pa[k0], pb[k0]]), distance=dmin)


class Collision(_DistanceConstraint):
    """Robot bodies on ``links`` against world ``obstacles``."""

    kind = "collision"
    description = "unilateral: robot links vs world obstacles, z = min signed distance [m]"
    keys = _DistanceConstraint.keys | {"obstacles"}

    def __init__(self, name, bodies: list[Body], obstacles: list[Obstacle], activation, K, D, smoothing=0.0, *,
                 kernels: str = "compiled") -> None:
        super().__init__(name, activation, K, D, smoothing, kernels=kernels)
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
            self._plan = _Plan.collision(bodies, obstacles)

    @classmethod
    def from_node(cls, node: dict, ctx: Context) -> Collision:
        rd, path = ctx.rd, ctx.path
        activation, K, D, kappa, bodies = cls.common(node, ctx)
        names = [o.name for o in ctx.world]
        wanted = rd.get(node, "obstacles", path, list(names))
        if not isinstance(wanted, list) or not wanted:
            rd.fail(f"{path}.obstacles", f"must be a non-empty list of world obstacle names; world has {names or ['<none>']}")
        for j, w in enumerate(wanted):
            if w not in names:
                rd.fail(f"{path}.obstacles[{j}]", f"{w!r} is not in `world`; {did_you_mean(str(w), names or ['<none>'])}")
        return cls(ctx.name, bodies, [o for o in ctx.world if o.name in wanted], activation, K, D, kappa,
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
                    chunks.append((d[idx], pa[idx], pb[idx], n[idx], ja, [None] * idx.size,
                                   np.broadcast_to(v, (idx.size, 3))))
                todo += [caps[i] for i in np.nonzero(~ok)[0]]
            else:
                todo += caps
            for a in todo:
                Ra, ta = body_pose(state, a)
                h = pair_distance(a.shape, Ra, ta, fa[id(a)], ob.shape, R, p, fa[id(ob)])
                chunks.append((np.array([h.d]), h.pa[None], h.pb[None], h.n[None], [a.joint], [None], v[None]))
        return self._eval_arrays(
            state, np.concatenate([c[0] for c in chunks]), np.concatenate([c[1] for c in chunks]),
            np.concatenate([c[2] for c in chunks]), np.concatenate([c[3] for c in chunks]),
            [j for c in chunks for j in c[4]], [j for c in chunks for j in c[5]],
            np.concatenate([c[6] for c in chunks]))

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

    def __init__(self, name, pairs: list[tuple[Body, Body]], activation, K, D, smoothing=0.0, *,
                 kernels: str = "compiled") -> None:
        super().__init__(name, activation, K, D, smoothing, kernels=kernels)
        self.pairs = pairs
        if self.kernels == "compiled":
            self._plan = _Plan.self_collision(pairs)

    @classmethod
    def from_node(cls, node: dict, ctx: Context) -> SelfCollision:
        activation, K, D, kappa, bodies = cls.common(node, ctx)
        robot = ctx.robot
        other = bodies_on(node, "other", ctx)
        pairs = [(a, b) for a in bodies for b in other
                 if a is not b and a.link != b.link and frozenset((a.link, b.link)) not in robot.disabled_pairs]
        if not pairs:
            ctx.rd.fail(f"{ctx.path}.other", "no body pair left to check (same links, or all pairs disabled in the SRDF)")
        return cls(ctx.name, pairs, activation, K, D, kappa, kernels=ctx.kernels)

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


def bodies_on(node: dict, key: str, ctx: Context) -> list[Body]:
    """The collision bodies on the links listed under ``key`` (each must carry one)."""
    rd, path, robot = ctx.rd, ctx.path, ctx.robot
    links = rd.get(node, key, path)
    with_bodies = sorted({b.link for b in robot.bodies})
    if not isinstance(links, list) or not links:
        rd.fail(f"{path}.{key}", f"must be a non-empty list of links; links with collision bodies: {with_bodies or ['<none>']}")
    out = []
    for j, ln in enumerate(links):
        bs = [b for b in robot.bodies if b.link == ln]
        if not bs:
            rd.fail(f"{path}.{key}[{j}]", f"{ln!r} has no collision body in {robot.name}; "
                                          f"{did_you_mean(str(ln), with_bodies or ['<none>'])}")
        out += bs
    return out


class _Data:
    """Per-State data of a distance constraint: python-fcl objects (body/obstacle id -> object),
    and the kernel's buffers (:class:`_PlanData`) when it is compiled."""

    def __init__(self, fcl: dict[int, FclObject], plan: _Plan | None, state: State) -> None:
        self.fcl = fcl
        self.plan = _PlanData(plan) if plan is not None else None


class _Plan:
    """The tables of one distance constraint for :mod:`nscli.kernels.distance` (its layout).

    Pairs are listed per obstacle as the reference visits them (box obstacles: capsules,
    then the other bodies; others: the other bodies, then capsules); ``sides[k]`` keeps
    the Python objects of pair k for python-fcl.
    """

    def __init__(self, joints: list[int], obstacles: list[Obstacle], by_lower: bool) -> None:
        self.joints = joints  # the slots' joint ids
        self.slots = np.array(joints, dtype=np.int64)
        self.u = len(joints)
        self.obstacles = obstacles
        self.by_lower = by_lower
        self._ei: list[tuple[int, int, int, int]] = []
        self._ef: list[np.ndarray] = []
        self._pairs: list[tuple[int, int, int, int, int]] = []
        self.sides: list[tuple] = []

    def element(self, shape: Shape, source: int, index: int, slot: int, R: np.ndarray, t: np.ndarray) -> int:
        """Add a shape placed at (R, t) in joint ``index`` (source JOINT) or obstacle ``index``."""
        ef = np.zeros(kd.NF)
        if shape.kind == "capsule":
            kind = kd.CAPSULE
            ef[kd.C0:kd.C0 + 3] = R @ shape.a0 + t
            ef[kd.C1:kd.C1 + 3] = R @ shape.a1 + t
            ef[kd.RAD] = shape.radius
        elif shape.kind == "box":
            kind = kd.BOX
            ef[kd.BR:kd.BR + 9] = R.ravel()
            ef[kd.BT:kd.BT + 3] = t
            ef[kd.HALF:kd.HALF + 3] = shape.h
        else:
            kind = -1  # no closed form
        ef[kd.CEN:kd.CEN + 3] = t
        ef[kd.BOUND] = shape.bound
        self._ei.append((kind, source, index, slot))
        self._ef.append(ef)
        return len(self._ei) - 1

    def body(self, b: Body) -> int:
        return self.element(b.shape, kd.JOINT, b.joint, self.joints.index(b.joint), b.R, b.t)

    def pair(self, a: int, b: int, block: int, group: int, sides: tuple) -> None:
        ka, kb = self._ei[a][0], self._ei[b][0]
        typ = {(kd.CAPSULE, kd.CAPSULE): kd.CC, (kd.CAPSULE, kd.BOX): kd.CB,
               (kd.BOX, kd.CAPSULE): kd.BC}.get((ka, kb), kd.FALLBACK)
        self._pairs.append((a, b, typ, block, group))
        self.sides.append(sides)

    def finish(self) -> _Plan:
        self.ei = np.array(self._ei, dtype=np.int64).reshape(-1, 4)
        self.ef = np.array(self._ef, dtype=float).reshape(-1, kd.NF)
        self.pairs = np.array(self._pairs, dtype=np.int64).reshape(-1, 5)
        self.fallback = bool(np.any(self.pairs[:, 2] == kd.FALLBACK))  # some pair always needs python-fcl
        return self

    @classmethod
    def collision(cls, bodies: list[Body], obstacles: list[Obstacle]) -> _Plan:
        P = cls(sorted({b.joint for b in bodies}), obstacles, by_lower=False)
        caps = [b for b in bodies if b.shape.kind == "capsule"]
        other = [b for b in bodies if b.shape.kind != "capsule"]
        eb = {id(b): P.body(b) for b in caps + other}
        for i, ob in enumerate(obstacles):
            eo = P.element(ob.shape, kd.OBSTACLE, i, -1, np.eye(3), np.zeros(3))
            if ob.shape.kind == "box":  # group -1: 0 on the batch fast path, else 2 (after the others)
                for b in caps:
                    P.pair(eb[id(b)], eo, i, -1, (b, i))
                for b in other:
                    P.pair(eb[id(b)], eo, i, 1, (b, i))
            else:
                for b in other + caps:
                    P.pair(eb[id(b)], eo, i, 0, (b, i))
        return P.finish()

    @classmethod
    def self_collision(cls, pairs: list[tuple[Body, Body]]) -> _Plan:
        P = cls(sorted({b.joint for ab in pairs for b in ab}), [], by_lower=True)
        eb: dict[int, int] = {}
        for a, b in pairs:
            for x in (a, b):
                if id(x) not in eb:
                    eb[id(x)] = P.body(x)
            P.pair(eb[id(a)], eb[id(b)], 0, 0, (a, b))
        return P.finish()


class _PlanData:
    """The per-State buffers of a :class:`_Plan`: joint placements W, obstacle rows Ob, support masks."""

    def __init__(self, plan: _Plan) -> None:
        self.p = plan
        self.Ob = np.zeros((max(len(plan.obstacles), 1), 15))
        self._fixed: list[tuple | None] = [None] * len(plan.obstacles)
        self._data = None  # the Pinocchio data W reads, and W
        self._W: np.ndarray | None = None
        self._view = False
        self._masks: np.ndarray | None = None

    def placements(self, state: State) -> np.ndarray:
        """W: the joints' world placements as rows (rotation column-major, translation).

        Where Pinocchio's ``data.oMi`` lies in memory as exactly such rows (checked, see
        :func:`_oMi_rows`) W is a view of it, current after every ``State.update`` at no
        cost; otherwise the slots' rows are copied each step.
        """
        data = state.data
        if data is not self._data:
            self._data = data  # held: W may view its memory
            self._W = _oMi_rows(data)
            self._view = self._W is not None
            if self._W is None:
                self._W = np.zeros((state.model.njoints, 12))
        W = self._W
        assert W is not None
        if not self._view:
            oMi = data.oMi
            for j in self.p.joints:
                M = oMi[j]
                W[j, :9] = M.rotation.ravel(order="F")
                W[j, 9:] = M.translation
        return W

    def obstacle_rows(self, t: float) -> np.ndarray:
        """Ob: the obstacles' placements and velocities at time t (fixed ones written once:
        their orientation is fixed and a constant Reference is frozen)."""
        Ob = self.Ob
        for i, ob in enumerate(self.p.obstacles):
            key = self._fixed[i]
            if key is not None and key[0] is ob.R and key[1] is ob.position:
                continue
            R, p, v = ob.pose(t)
            Ob[i, :9] = R.ravel(order="F")
            Ob[i, 9:12] = p
            Ob[i, 12:] = v
            self._fixed[i] = (ob.R, ob.position) if ob.position.kind == "constant" else None
        return Ob

    def support(self, state: State) -> np.ndarray:
        """(u, n) bool: the columns of each slot's joint Jacobian (its supporting joints)."""
        if self._masks is None or self._masks.shape[1] != state.n:
            m = state.model
            masks = np.zeros((self.p.u, m.nv), dtype=bool)
            for s, j in enumerate(self.p.joints):
                for k in m.supports[j]:
                    if k > 0:
                        masks[s, m.idx_vs[k]:m.idx_vs[k] + m.nvs[k]] = True
            self._masks = masks
        return self._masks


def _oMi_rows(data) -> np.ndarray | None:
    """A (njoints, 12) view of ``data.oMi`` (rotation column-major, translation per row), or
    None unless its memory is laid out so: the rotation and translation arrays Pinocchio
    hands out are views (no copies) at 96-byte strides, translation 72 bytes after rotation."""
    oMi = data.oMi
    nj = len(oMi)

    def addr(x: np.ndarray) -> int:
        return int(x.__array_interface__["data"][0])

    base = addr(oMi[0].rotation)
    for j in range(nj):
        R, t = oMi[j].rotation, oMi[j].translation
        if (R.flags.owndata or t.flags.owndata or R.dtype != np.float64 or R.strides != (8, 24)
                or t.strides != (8,) or addr(R) != base + 96 * j or addr(t) != base + 96 * j + 72
                or addr(oMi[j].rotation) != addr(R)):
            return None
    W = np.frombuffer((ctypes.c_double * (12 * nj)).from_address(base), dtype=np.float64).reshape(nj, 12)
    for j in range(nj):
        if not (np.array_equal(W[j, :9], oMi[j].rotation.ravel(order="F"))
                and np.array_equal(W[j, 9:], oMi[j].translation)):
            return None
    return W
