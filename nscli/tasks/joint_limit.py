"""Joint end stop as a unilateral constraint: z is the joint angle (2012, Sec. III-C)."""

from __future__ import annotations

import numpy as np

from ..errors import did_you_mean
from ..state import State
from .base import Context, ScenarioContext, TaskEval, UnilateralConstraint
from .joint import joint_units


class JointLimit(UnilateralConstraint):
    """z = q_j; J = e_j^T (already normalized, so sigma = 1 and eq. (22) applies)."""

    kind = "joint_limit"
    description = "unilateral: joint end stop, z = joint position"
    keys = frozenset({"joint", "activation"})

    def __init__(self, name, n, joint_index, activation, K, D, *, kernels: str = "compiled") -> None:
        super().__init__(name, activation, K, D, kernels=kernels)
        self.j = int(joint_index)
        self.J = np.zeros((1, n))
        self.J[0, self.j] = 1.0

    @classmethod
    def from_node(cls, node: dict, ctx: Context) -> JointLimit:
        rd, path, robot = ctx.rd, ctx.path, ctx.robot
        activation, K, D = cls.spring(node, ctx)
        jn = rd.string(node, "joint", path)
        if jn not in robot.joint_names:
            rd.fail(f"{path}.joint", f"{jn!r} is not a controlled joint of {robot.name}; {did_you_mean(jn, robot.joint_names)}")
        return cls(ctx.name, robot.nv, robot.joint_names.index(jn), activation, K, D, kernels=ctx.kernels)

    def validate_in_scenario(self, ctx: ScenarioContext) -> None:
        """Refuse end stops that turn around (issue 14): a stop lies on the side of the
        limit it guards, between the initial posture and that limit: an upper stop (start <
        full) with q0 < full <= the upper limit, a lower stop (full < start) with the lower
        limit <= full < q0 (a reversed band would start the run past full, the stop pushing
        toward the limit). Distance bands are checked by their kind (full < start)."""
        rd, robot, p, act = ctx.rd, ctx.robot, f"{ctx.path}.activation", self.activation
        assert act is not None
        s, f = act.start, act.full
        j = self.j
        lo, hi, qj, jn = float(robot.lower[j]), float(robot.upper[j]), float(ctx.q0[j]), robot.joint_names[j]
        if f > s:  # an upper end stop
            if f > hi:
                rd.fail(p, f"an upper end stop (start < full) must reach full by the upper limit of {jn} "
                           f"({hi:g}), got full={f:g}")
            if qj >= f:
                rd.fail(p, f"an upper end stop (start < full) must lie between the initial posture of {jn} "
                           f"(q0 = {qj:g}) and its upper limit, got start={s:g}, full={f:g} (the run would "
                           "start past full); for a lower stop give full < start")
        else:  # a lower end stop
            if f < lo:
                rd.fail(p, f"a lower end stop (full < start) must reach full by the lower limit of {jn} "
                           f"({lo:g}), got full={f:g}")
            if qj <= f:
                rd.fail(p, f"a lower end stop (full < start) must lie between the lower limit of {jn} and its "
                           f"initial posture (q0 = {qj:g}), got start={s:g}, full={f:g} (the run would start "
                           "past full); for an upper stop give start < full")

    def units(self, robot) -> tuple[str, str]:
        return joint_units(robot, [self.j])

    def jacobian(self, state: State) -> np.ndarray:
        return self.J

    def drift(self, state: State) -> np.ndarray:
        return np.zeros(1)

    def evaluate(self, state: State) -> TaskEval:
        return self.constraint_eval(self.J, float(state.q[self.j]), float(state.v[self.j]))
