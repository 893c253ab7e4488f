"""The tables of a distance constraint for :mod:`nscli.kernels.distance` (its data layout).

:class:`Plan` holds what does not change during a run (elements, pairs, the joints whose
placements the kernel reads), built once when a compiled collision or self-collision
constraint is built; :class:`PlanData` the per-State buffers (joint placements W, a view
of Pinocchio's ``data.oMi`` where its memory allows, obstacle rows, support masks), one per
:class:`~nscli.state.State` (the constraint's data, :mod:`nscli.tasks.collision`).
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..geometry import Shape
from ..kernels import lazy
from ..robot import Body
from ..state import State
from ..world import Obstacle

kd = lazy("distance")  # nscli.kernels.distance (its constants name the layout), imported at its first use


class Plan:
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

    def finish(self) -> Plan:
        self.ei = np.array(self._ei, dtype=np.int64).reshape(-1, 4)
        self.ef = np.array(self._ef, dtype=float).reshape(-1, kd.NF)
        self.pairs = np.array(self._pairs, dtype=np.int64).reshape(-1, 5)
        self.fallback = bool(np.any(self.pairs[:, 2] == kd.FALLBACK))  # some pair always needs python-fcl
        return self

    @classmethod
    def collision(cls, bodies: list[Body], obstacles: list[Obstacle]) -> Plan:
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
    def self_collision(cls, pairs: list[tuple[Body, Body]]) -> Plan:
        P = cls(sorted({b.joint for ab in pairs for b in ab}), [], by_lower=True)
        eb: dict[int, int] = {}
        for a, b in pairs:
            for x in (a, b):
                if id(x) not in eb:
                    eb[id(x)] = P.body(x)
            P.pair(eb[id(a)], eb[id(b)], 0, 0, (a, b))
        return P.finish()


class PlanData:
    """The per-State buffers of a :class:`Plan`: joint placements W, obstacle rows Ob, support masks."""

    def __init__(self, plan: Plan) -> None:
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
        :func:`oMi_rows`) W is a view of it, current after every ``State.update`` at no
        cost; otherwise the slots' rows are copied each step.
        """
        data = state.data
        if data is not self._data:
            self._data = data  # held: W may view its memory
            self._W = oMi_rows(data)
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


def oMi_rows(data) -> np.ndarray | None:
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
    # a ctypes array has the buffer protocol, which numpy's frombuffer stub does not list
    W = np.frombuffer((ctypes.c_double * (12 * nj)).from_address(base),  # type: ignore[call-overload]
                      dtype=np.float64).reshape(nj, 12)
    for j in range(nj):
        if not (np.array_equal(W[j, :9], oMi[j].rotation.ravel(order="F"))
                and np.array_equal(W[j, 9:], oMi[j].translation)):
            return None
    return W
