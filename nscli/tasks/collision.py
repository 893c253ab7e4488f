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
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..geometry import FclObject, Hit, capsules_box_batch, pair_distance
from ..robot import Body
from ..state import State
from ..world import Obstacle
from .base import TaskEval, UnilateralConstraint


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def point_jacobian(state: State, joint: int, p: np.ndarray) -> np.ndarray:
    """3 x n Jacobian of a world point p rigidly attached to ``joint``."""
    J = pin.getJointJacobian(state.model, state.data, joint, pin.LOCAL_WORLD_ALIGNED)
    o = state.data.oMi[joint].translation
    return J[:3] - _skew(p - o) @ J[3:]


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

    def __init__(self, name, activation, K, D, smoothing: float) -> None:
        super().__init__(name, activation, K, D)
        self.kappa = float(smoothing)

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
        dmin = min(h[0].d for h in hits)
        hits = [h for h in hits if h[0].d <= dmin + 20.0 * self.kappa]
        if self.kappa > 0.0 and len(hits) > 1:
            w = np.exp(-(np.array([h[0].d for h in hits]) - dmin) / self.kappa)
            S = float(w.sum())
            z = dmin - self.kappa * np.log(S)
            w /= S
        else:
            hits = [min(hits, key=lambda h: h[0].d)]
            w = np.ones(1)
            z = dmin
        Jd = np.zeros(state.n)
        zdot_obs = 0.0
        for wp, (hit, a, b_joint, vb) in zip(w, hits):
            J = point_jacobian(state, a.joint, hit.pa)
            if b_joint is not None:
                J = J - point_jacobian(state, b_joint, hit.pb)
            Jd += wp * (hit.n @ J)
            zdot_obs += wp * float(hit.n @ vb)
        closest = min(hits, key=lambda h: h[0].d)[0]
        zdot = float(Jd @ state.v) - zdot_obs
        ev = self.constraint_eval(Jd[None, :], float(z), zdot)
        return ev._replace(points=np.vstack([closest.pa, closest.pb]), distance=float(dmin))


class Collision(_DistanceConstraint):
    """Robot bodies on ``links`` against world ``obstacles``."""

    kind = "collision"

    def __init__(self, name, bodies: list[Body], obstacles: list[Obstacle], activation, K, D, smoothing=0.0) -> None:
        super().__init__(name, activation, K, D, smoothing)
        self.bodies = bodies
        self.obstacles = obstacles
        self._fa = {id(b): FclObject(b.shape) for b in bodies}
        for ob in obstacles:
            if ob.fcl is None:
                ob.fcl = FclObject(ob.shape)

    def evaluate(self, state: State) -> TaskEval:
        poses = [ob.pose(state.t) for ob in self.obstacles]
        return self._eval_hits(state, self._all_hits(state, poses))

    def _all_hits(self, state: State, poses):
        """Every (body, obstacle) hit; capsules against a box go through the batch fast path."""
        caps = [a for a in self.bodies if a.shape.kind == "capsule"]
        other = [a for a in self.bodies if a.shape.kind != "capsule"]
        if caps:
            ends = []
            for a in caps:
                R, t = body_pose(state, a)
                ends.append((R @ a.shape.a0 + t, R @ a.shape.a1 + t))
            A0 = np.array([e[0] for e in ends])
            A1 = np.array([e[1] for e in ends])
            radii = np.array([a.shape.radius for a in caps])
        hits = []
        for ob, (R, p, v) in zip(self.obstacles, poses):
            todo = list(other)
            if caps and ob.shape.kind == "box":
                d, pa, pb, n, ok = capsules_box_batch(A0, A1, radii, R, p, ob.shape.h)
                for i, a in enumerate(caps):
                    if ok[i]:
                        hits.append((Hit(float(d[i]), pa[i], pb[i], n[i]), a, None, v))
                    else:
                        todo.append(a)
            else:
                todo += caps
            for a in todo:
                Ra, ta = body_pose(state, a)
                hits.append((pair_distance(a.shape, Ra, ta, self._fa[id(a)], ob.shape, R, p, ob.fcl), a, None, v))
        return hits


class SelfCollision(_DistanceConstraint):
    """Robot bodies on ``links`` against robot bodies on ``other`` (SRDF-disabled pairs removed)."""

    kind = "self_collision"

    def __init__(self, name, pairs: list[tuple[Body, Body]], activation, K, D, smoothing=0.0) -> None:
        super().__init__(name, activation, K, D, smoothing)
        self.pairs = pairs
        self._f = {}
        for a, b in pairs:
            self._f.setdefault(id(a), FclObject(a.shape))
            self._f.setdefault(id(b), FclObject(b.shape))

    def evaluate(self, state: State) -> TaskEval:
        zero = np.zeros(3)
        pairs = [(a, self._f[id(a)], body_pose(state, b), b.shape, self._f[id(b)], b.joint, zero) for a, b in self.pairs]
        return self._eval(state, pairs)
