"""``tsid``: the scenario translated to TSID's own formulation, its torques applied to the plant.

TSID (Del Prete et al., stack-of-tasks/tsid) runs in its own Python environment, in a
worker process started once per run and driven over a pipe, one message per control step
(:mod:`nscli.tsid_env`, :mod:`nscli.tsid_worker`; ``nscli tsid setup`` makes the
environment). The worker builds TSID's ``RobotWrapper`` from the scenario robot's URDF
reduced to the joints nscli controls (the others locked where nscli locks them), an
``InverseDynamicsFormulationAccForce`` and TSID's ``SolverHQuadProgFast`` (eiquadprog),
and returns TSID's tau = M(q) q'' + h(q, q') of each step.

**Translation** (priority 1 of TSID is one weighted cost, priority 0 hard constraints;
HQuadProgFast solves no more levels, so nscli's strict levels become weights):

- ``cartesian_position`` / ``cartesian_orientation`` / ``cartesian_pose`` ->
  ``TaskSE3Equality`` on the task's frame in world axes (``useLocalFrame(False)``) with the
  task's axes as its mask. Its error is TSID's: position p_ref - p (exactly nscli's), and
  orientation R log3(R^T R_ref) = -log3(R R_ref^T), nscli's rotation vector e with the
  sign of TSID's convention; its rows are those of the geometric Jacobian (nscli's
  orientation rows are J_l^-1(e) J_omega, the same for small errors and for rotations about
  one axis, as on the planar arms).
- ``joint`` -> ``TaskJointPosture`` with the task's joints as its mask.
- ``joint_limit`` -> ``TaskJointPosVelAccBounds`` as a hard constraint (priority 0):
  position bound at the activation's ``full`` (lower for a decreasing activation, upper for
  an increasing one) with TSID's viability bound (Del Prete 2018), whose deceleration
  capacity is the acceleration the constraint's own spring reaches at ``full``,
  ddq_max = K |full - start| (M^-1)_jj at q0; the acceleration bound itself is not imposed.
- torque limits (``sim.torque_limits`` and finite effort limits) -> ``TaskActuationBounds``
  (priority 0).
- references: every step, the nscli task's reference value and velocity (target or
  trajectory); the acceleration feedforward is 0 (nscli's compliances have none).
- weights (``weights: {task: w}``, else by level): as ``weighted``, the regular levels
  ranked from the highest, w = ``weight_ratio`` ** (rank - 1), default 1, 1e-3, 1e-6;
  tasks sharing a level share its weight.

**Gains.** TSID's tasks are unit-mass: x'' = x''_ref - Kp e - Kd e' (a desired task
acceleration, tracked by the inverse dynamics whatever the inertia). nscli's compliances
are forces, Lambda(q) x'' + D e' + K e = 0 alone on the robot (Lambda = (J M^-1 J^T)^-1).
The scenario's K, D are mapped by the task's inverse inertia at q0,

.. math::  K_p = \\mathrm{diag}(J M^{-1} J^T)\\big|_{q_0} K, \\qquad
           K_d = \\mathrm{diag}(J M^{-1} J^T)\\big|_{q_0} D,

so that at q0 a 1-D task (or a task whose J M^-1 J^T is diagonal) starts with the
acceleration its compliance gives it: the same closed loop, stiffness and damping ratio,
at the start. TSID's Kp, Kd are per-axis vectors, so the off-diagonal terms of J M^-1 J^T
cannot be carried over, and they are constants while Lambda(q) changes along the motion:
that is the difference to the projectors and to ``weighted`` (whose task rows keep the
force form, :mod:`nscli.projectors.qp`), measured in tests/test_tsid.py and
docs/findings.md.

**Torques.** TSID's tau contains g(q) and the Coriolis/centrifugal torque: the level
torque returned is tau - g (the runner adds g under gravity compensation), all on the top
regular task; the runner adds no tau_mu (``compensates_coriolis``: TSID's inverse dynamics
already compensates C(q, q') q' entirely). No per-level diagnostics are defined (leaks
null). ``metrics.method``: TSID's solver status counts, the weights and gains used, the
active-set changes of the joint bounds (steps where a bound's acceleration bound starts or
stops binding at TSID's solution: the QP's counterpart of activation switches), the
versions of the TSID environment. Where TSID's QP is not solved (a status other than
optimal), the step's torque is not finite and the run ends as diverged, as TSID's own
examples stop.

**Refused** (``validate`` and ``run``, naming the task): ``collision``,
``self_collision`` and ``manipulability`` tasks and any kind TSID has no counterpart of,
a ``schedule``, ``controller.gravity_compensation: false`` (TSID's inverse dynamics
always contains g), and ``joint_limit`` on a robot with continuous joints (TSID 1.7.1's
TaskJointPosVelAccBounds reads the joint positions as the last n entries of the
configuration, ``q.tail(na)`` in computeAccLimits, which are not the angles where a
continuous joint takes two entries, cos and sin).

**Continuous joints** (nq != nv): the worker turns nscli's joint angles into Pinocchio's
configuration (cos, sin) for TSID, and the posture references likewise; TSID's posture
error is then Pinocchio's difference, the short way round, where nscli's ``joint`` task
takes the plain angle difference: the two agree while |q - q_ref| < pi on those joints.
"""

from __future__ import annotations

import os
import weakref
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..reader import Reader
from ..state import State
from ..tasks.base import TaskEval
from ..tasks.cartesian import CartesianTask
from ..tasks.joint import JointTask
from ..tasks.joint_limit import JointLimit
from .base import LevelsOut, Method, Problem, Resolver
from .qp import BOUND_MARGIN, active_changes
from .weighted import parse_weights, task_weights, unknown_weight

if TYPE_CHECKING:
    from ..scenario import Scenario
    from ..tsid_env import Worker

#: bound TSID's joint-bounds task uses for "no bound"
NO_BOUND = 1e10
#: TSID's HQP status codes (tsid/solvers/solver-HQP-output.hpp)
STATUS = {0: "optimal", 1: "infeasible", 2: "unbounded", 3: "max_iter_reached", 4: "error"}
#: why a kind cannot be translated
WHY = {
    "collision": "TSID 1.7.1 has no distance task or constraint between robot bodies and obstacles (its tasks: SE3, "
                 "posture, CoM, angular momentum, joint and actuation bounds, contacts)",
    "self_collision": "TSID 1.7.1 has no distance task or constraint between robot bodies (its tasks: SE3, posture, "
                      "CoM, angular momentum, joint and actuation bounds, contacts)",
    "manipulability": "TSID 1.7.1 has no manipulability task or constraint",
}
EXPRESSIBLE = ("cartesian_position", "cartesian_orientation", "cartesian_pose", "joint", "joint_limit")
#: the rows of TSID's SE3 task (its mask), as nscli's Cartesian axes
SE3_AXES = ("x", "y", "z", "rx", "ry", "rz")
#: the reason ``nscli check`` skips tsid's runs where no TSID environment is found
UNAVAILABLE = "no TSID environment (nscli tsid setup)"


class Tsid(Method):
    name = "tsid"
    description = ("TSID's own formulation (InverseDynamicsFormulationAccForce, SE3/posture/joint-bounds tasks, "
                   "eiquadprog) in its environment (nscli tsid setup)")
    keys = frozenset({"weights", "weight_ratio"})
    diagnostics = frozenset()
    blends_schedule = False
    compensates_coriolis = True
    #: only when named (`--methods ...,tsid`, `methods: [tsid]`): it needs its own environment
    #: (`nscli tsid setup`) and cannot express most shipped scenarios' constraints
    in_default_set = False

    def __init__(self, weights: dict[str, float] | None = None, weight_ratio: float = 1e-3) -> None:
        self.weights = dict(weights or {})
        self.weight_ratio = float(weight_ratio)

    @classmethod
    def from_node(cls, node: dict, rd: Reader, path: str, shape: str) -> Tsid:
        return cls(parse_weights(node, rd, path), rd.number(node, "weight_ratio", path, 1e-3, positive=True))

    @property
    def splits_torque(self) -> bool:
        return False  # one inverse dynamics QP: the torque is not split by level

    @classmethod
    def unavailable(cls) -> str | None:
        """No TSID environment: ``NSCLI_TSID_PYTHON`` unset and none in the default folder.

        ``NSCLI_TSID_PYTHON`` set counts as available: a variable pointing nowhere is a
        misconfiguration, which the run reports (exit 5), not a reason to skip."""
        from ..tsid_env import PYTHON_ENV, TsidUnavailable, find_python

        if os.environ.get(PYTHON_ENV):
            return None
        try:
            find_python()
        except TsidUnavailable:
            return UNAVAILABLE
        return None

    def refusal(self, sc: Scenario) -> tuple[str, str] | None:
        for i, t in enumerate(sc.tasks):
            if t.kind not in EXPRESSIBLE:
                why = WHY.get(t.kind, f"TSID has no counterpart of kind {t.kind!r} (method tsid translates "
                                      f"{', '.join(EXPRESSIBLE)})")
                return f"tasks[{i}]", f"method tsid cannot express task {t.name!r} ({t.kind}): {why}; run it with " \
                                      "hqp or weighted instead"
        if sc.robot.nq != sc.robot.nv:
            cont = [j for j, c in zip(sc.robot.joint_names, sc.robot.continuous) if c]
            for i, t in enumerate(sc.tasks):
                if t.kind == "joint_limit":
                    return f"tasks[{i}]", (f"method tsid cannot bound joints of a robot with continuous joints "
                                           f"({', '.join(cont)}): TSID 1.7.1's joint-bounds task reads the joint "
                                           "positions as the configuration's last entries (q.tail(na)), which are "
                                           "not the angles where a continuous joint takes two (cos, sin); run it "
                                           "with hqp or weighted instead")
        if sc.schedule is not None:
            return "schedule", ("method tsid cannot express a schedule: nscli's events blend or switch tasks and "
                                "levels during the run, which the TSID translation (a fixed set of weighted tasks) "
                                "does not; run it with hqp or weighted instead")
        if not sc.controller.gravity_compensation:
            return "controller.gravity_compensation", ("false cannot be expressed by method tsid: TSID's inverse "
                                                       "dynamics tau = M q'' + h always contains g(q)")
        return unknown_weight(self.weights, sc)

    def resolver(self, problem: Problem) -> TsidResolver:
        from ..errors import ScenarioError
        from ..tsid_env import find_python

        if problem.schedule is not None:
            raise ScenarioError("<scenario>", "schedule", "method tsid cannot express a schedule")
        for t in problem.tasks:
            if t.kind not in EXPRESSIBLE:
                raise ScenarioError("<scenario>", "tasks", f"method tsid cannot express task {t.name!r} ({t.kind})")
        return TsidResolver(problem, self, find_python())


def inverse_inertia_diag(J: np.ndarray, Minv: np.ndarray) -> np.ndarray:
    """diag(J M^-1 J^T): each task row's inverse inertia, the factor of the gain mapping."""
    return np.einsum("ij,jk,ik->i", J, Minv, J)


class TsidResolver(Resolver):
    def __init__(self, problem: Problem, method: Tsid, python: Path) -> None:
        self.p = problem
        self.tasks = problem.tasks
        self.n = problem.robot.nv
        self.python = python
        self.w = task_weights(problem, method)
        reg = [i for i, t in enumerate(self.tasks) if not t.is_constraint]
        self.top = reg[0] if reg else 0
        self.worker: Worker | None = None
        self.spec: dict | None = None
        self.status = np.zeros(len(STATUS) + 1, dtype=np.int64)
        self.failed_at: float | None = None
        self.last: np.ndarray | None = None  # the worker's last reply [status, tau, dv, active]
        self._x: np.ndarray | None = None
        self.bound_tasks = [i for i, t in enumerate(self.tasks) if t.kind == "joint_limit"]
        self.prev_active: np.ndarray | None = None
        self.changes = np.zeros(len(self.tasks), dtype=np.int64)
        self.active_steps = np.zeros(len(self.tasks), dtype=np.int64)

    # --- the translation ---------------------------------------------------------

    def problem_spec(self, state: State) -> dict:
        """The worker's problem (plain data) for the run starting at ``state`` (q0: the gain mapping)."""
        robot = self.p.robot
        n = self.n
        Minv = state.Linv.T @ state.Linv
        out = []
        for i, t in enumerate(self.tasks):
            if isinstance(t, JointLimit):
                act = t.activation
                lower, upper = np.full(n, -NO_BOUND), np.full(n, NO_BOUND)
                acc = np.full(n, NO_BOUND)
                if act.full > act.start:
                    upper[t.j] = act.full
                else:
                    lower[t.j] = act.full
                acc[t.j] = t.K * abs(act.full - act.start) * Minv[t.j, t.j]
                out.append({"kind": "bounds", "name": t.name, "lower": lower.tolist(), "upper": upper.tolist(),
                            "acc": acc.tolist()})
            elif isinstance(t, JointTask):
                lam = inverse_inertia_diag(t.J, Minv)
                mask, kp, kd = np.zeros(n), np.zeros(n), np.zeros(n)
                mask[t.idx] = 1.0
                kp[t.idx] = lam * t.K
                kd[t.idx] = lam * t.D
                out.append({"kind": "posture", "name": t.name, "mask": mask.tolist(), "kp": kp.tolist(),
                            "kd": kd.tolist(), "weight": float(self.w[i])})
            else:
                assert isinstance(t, CartesianTask)  # the kinds of EXPRESSIBLE (refusal)
                J = state.frame_jacobian(t.frame_id)[t.rows]  # TSID's rows: the geometric Jacobian
                lam = inverse_inertia_diag(J, Minv)
                mask, kp, kd = np.zeros(6), np.zeros(6), np.zeros(6)
                mask[t.rows] = 1.0
                kp[t.rows] = lam * t.K
                kd[t.rows] = lam * t.D
                out.append({"kind": "se3", "name": t.name, "frame": robot.model.frames[t.frame_id].name,
                            "mask": mask.tolist(), "kp": kp.tolist(), "kd": kd.tolist(), "weight": float(self.w[i])})
        effort = None
        eff = np.asarray(robot.effort, dtype=float)
        if self.p.torque_limits and np.all(np.isfinite(eff)) and np.all(eff > 0):
            effort = (eff - BOUND_MARGIN).tolist()
        return {"urdf": str(robot.spec.urdf), "controlled": list(robot.joint_names),
                "locked": dict(robot.spec.locked_joints), "gravity": state.model.gravity.linear.tolist(),
                "dt": self.p.dt, "effort": effort, "tasks": out}

    def step_message(self, state: State) -> np.ndarray:
        """[t, q, v, references of every task] (see :mod:`nscli.tsid_worker`)."""
        n = self.n
        x = self._x
        assert x is not None  # made by _start
        x[0] = state.t
        x[1:1 + n] = state.q
        x[1 + n:1 + 2 * n] = state.v
        k = 1 + 2 * n
        for t in self.tasks:
            if isinstance(t, JointLimit):
                continue
            assert isinstance(t, (JointTask, CartesianTask))  # the kinds of EXPRESSIBLE (refusal)
            ref_x, ref_v = t.reference(state.t)
            if isinstance(t, JointTask):
                x[k:k + n] = state.q
                x[k + n:k + 2 * n] = 0.0
                x[k + t.idx] = ref_x
                x[k + n + t.idx] = ref_v
                k += 2 * n
                continue
            nl = len(t.lin)
            p = np.array(state.frame_position(t.frame_id), dtype=float)
            p[t.lin] = ref_x[:nl]
            v6 = np.zeros(6)
            v6[t.lin] = ref_v[:nl]
            if t.has_rot:
                rpy = t.reference_rpy(ref_x)
                R = _rpy(rpy)
                rpy_v = t.reference_rpy(ref_v)
                if rpy_v.any():  # omega_d in world axes, as nscli's orientation task computes it
                    h = 1e-6
                    v6[3:] = pin.log3(_rpy(rpy + h * rpy_v) @ R.T) / h
            else:
                R = state.frame_rotation(t.frame_id)
            x[k:k + 3] = p
            x[k + 3:k + 12] = np.asarray(R, dtype=float).ravel()
            x[k + 12:k + 18] = v6
            k += 18
        return x

    def _start(self, state: State) -> Worker:
        from .. import tsid_worker
        from ..tsid_env import Worker

        self.spec = self.problem_spec(state)
        self._x = np.zeros(tsid_worker.step_size(self.spec))
        self.worker = Worker(self.spec, self.python)
        weakref.finalize(self, self.worker.close)  # a resolver dropped without summary() still ends its worker
        return self.worker

    # --- the step -------------------------------------------------------------------

    def solve(self, state: State, evals: list[TaskEval], stack, out: LevelsOut) -> LevelsOut:
        assert stack is None, "method tsid refuses schedules"
        worker = self.worker if self.worker is not None else self._start(state)
        r = worker.step(self.step_message(state))
        self.last = r
        st = int(r[0])
        self.status[st if 0 <= st < len(STATUS) else len(STATUS)] += 1
        n = self.n
        tau, raw = out.tau, out.tau_raw
        tau[...] = 0.0
        for i, ev in enumerate(evals):
            raw[i] = ev.J.T @ ev.F
        if st == 0:
            tau[self.top] = r[1:1 + n] - state.g
            active = np.zeros(len(self.tasks), dtype=bool)
            active[self.bound_tasks] = r[1 + 2 * n:] > 0.5
            self.prev_active = active_changes(self.prev_active, active, self.changes, self.active_steps)
        else:  # TSID's QP was not solved: the run ends here (as TSID's examples stop)
            tau[self.top] = np.nan
            if self.failed_at is None:
                self.failed_at = float(state.t)
        return out

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()

    def summary(self) -> dict[str, Any]:
        self.close()  # the run is over: end the worker
        names = [t.name for t in self.tasks]
        counts = {STATUS.get(k, "other"): int(c) for k, c in enumerate(self.status) if c}
        s: dict[str, Any] = {
            "weights": {names[i]: float(self.w[i]) for i in range(len(names)) if not self.tasks[i].is_constraint},
            "solver_status": counts,
            "qp_failed_at": self.failed_at,
            # steps where a joint bound's acceleration bound starts or stops binding (TSID's active set)
            "active_set_changes": int(self.changes[self.bound_tasks].sum()),
            "active_set_changes_per_constraint": {names[i]: int(self.changes[i]) for i in self.bound_tasks},
            "time_active_steps": {names[i]: int(self.active_steps[i]) for i in self.bound_tasks},
            "coriolis_compensation": "by TSID's inverse dynamics (tau = M q'' + h); tau_mu is not added",
        }
        if self.spec is not None:
            # by axis (x .. rz) or joint name: numbers, which `nscli check` compares one by one
            joints = list(self.p.robot.joint_names)
            s["gains"] = {t["name"]: {g: {(SE3_AXES[k] if t["kind"] == "se3" else joints[k]): v
                                          for k, (v, m) in enumerate(zip(t[g], t["mask"])) if m}
                                      for g in ("kp", "kd")}
                          for t in self.spec["tasks"] if "kp" in t}
            s["joint_bounds_ddq_max"] = {t["name"]: max(a for a in t["acc"] if a < NO_BOUND)
                                         for t in self.spec["tasks"] if t["kind"] == "bounds"}
        if self.worker is not None:
            s["environment"] = {k: self.worker.info[k] for k in ("tsid", "pinocchio", "numpy", "python")
                                if k in self.worker.info}
        return s


def _rpy(rpy: np.ndarray) -> np.ndarray:
    return pin.rpy.rpyToMatrix(float(rpy[0]), float(rpy[1]), float(rpy[2]))


__all__ = ["EXPRESSIBLE", "UNAVAILABLE", "Tsid", "TsidResolver", "inverse_inertia_diag"]
