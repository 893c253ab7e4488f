"""The simulation loop: PyBullet plant, Pinocchio controller, buffered time series.

One control step k (t_k = k dt):

1. read q, q' from PyBullet;
2. ``State.update`` (kinematics, M, its Cholesky factor, g);
3. every task gives (J_i, F_i) (:mod:`nscli.tasks`);
4. the method's resolver turns them into level torques (:mod:`nscli.projectors.base`; the
   shipped methods: the hierarchy of :mod:`nscli.projectors.hierarchy`);
5. tau = sum_i tau_i + tau_mu + g (2013, eq. (19)); tau_mu of eq. (22) if enabled;
6. the step is recorded into preallocated arrays and tau is applied for one step.

Divergence (non-finite values, or a joint faster than ``sim.max_joint_velocity``) ends
the run; what was recorded up to then is kept.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import compensation
from .kernels import lazy
from .plant import Plant
from .projectors.base import DIAGNOSTICS, LevelsOut, Problem
from .scenario import Scenario
from .state import State
from .tasks.base import JacobianRate
from .world import physical

compiled_compensation = lazy("compensation")  # nscli.kernels.*, imported at their first use
step_kernels = lazy("step")
FD_STEP = 1e-6  # [rad] central difference along q' for tau_mu (compensation.tau_mu; Controller.tau_mu)
#: phases of a step, timed every step (``Series.phase_ns``; ``nscli bench`` reports them)
PHASES = ("state", "model", "tasks", "distances", "projection", "compensation", "recording", "plant")
#: a run has diverged when a task's error exceeds this many times (1 + its initial error
#: + the span of its reference) [m, rad, units of z]: errors of a run that means anything
#: stay below their initial error plus what the reference asks (README, "Time step and accuracy")
ERROR_BOUND = 10.0


@dataclass
class Series:
    """Time series of a run, arrays with the step index first."""

    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, n)
    v: np.ndarray  # (N, n)
    tau: np.ndarray  # (N, n) commanded torque
    tau_levels: np.ndarray  # (N, r, n) projected torque per level
    tau_raw: np.ndarray  # (N, r, n) unprojected J_i^T F_i
    tau_mu: np.ndarray  # (N, n)
    gravity: np.ndarray  # (N, n)
    error: np.ndarray  # (N, r) ||x_i - x_i,d|| (constraints: how far z is past start)
    potential: np.ndarray  # (N, r) V_i
    kinetic: np.ndarray  # (N, r) 1/2 v_i^T Lambda_i v_i (nan where not defined)
    gate: np.ndarray  # (N, r) constraint activation a(z) used by the method (1: regular; nan: not defined by it)
    act_min: np.ndarray  # (N, r) smallest direction activation of the level (nan: not defined by the method)
    z: np.ndarray  # (N, r) activation variable (nan: regular task)
    leak_acc: np.ndarray  # (N, r)
    leak_force: np.ndarray  # (N, r)
    step_ns: np.ndarray  # (N,) controller compute per step [ns]
    points: np.ndarray  # (N, r, 2, 3) nearest points [robot, other] of distance constraints (nan otherwise)
    saturated: np.ndarray  # (N,) bool: the applied torque was clipped at an effort limit
    distance: np.ndarray  # (N, r) true minimum distance of distance constraints (nan otherwise)
    phase_ns: np.ndarray  # (N, len(PHASES)) wall time per phase of the step [ns]
    top: np.ndarray  # (N,) index of the task on level 1 (changes only under a schedule)
    #: per physical obstacle (scenario order of :func:`nscli.world.physical`): summed normal
    #: force of the plant's contacts during the step [N] and deepest penetration [m]; (N, 0) without
    contact_force: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    contact_depth: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def truncate(self, k: int) -> Series:
        return Series(**{name: getattr(self, name)[:k] for name in self.__dataclass_fields__})


@dataclass
class RunResult:
    scenario: Scenario
    series: Series
    diverged: bool = False
    diverged_at: float | None = None
    diverged_reason: str | None = None
    wall_s: float = 0.0
    post_ns: int = 0  # after the loop: the level energies of all steps (recording, amortized by nscli bench)
    info: dict = field(default_factory=dict)


def _alloc(N: int, n: int, r: int, physical: int = 0) -> Series:
    z = np.zeros
    return Series(
        t=z(N), q=z((N, n)), v=z((N, n)), tau=z((N, n)), tau_levels=z((N, r, n)), tau_raw=z((N, r, n)),
        tau_mu=z((N, n)), gravity=z((N, n)), error=z((N, r)), potential=z((N, r)), kinetic=np.full((N, r), np.nan),
        gate=z((N, r)), act_min=z((N, r)), z=z((N, r)), leak_acc=z((N, r)), leak_force=z((N, r)),
        step_ns=np.zeros(N, dtype=np.int64), points=np.full((N, r, 2, 3), np.nan),
        saturated=np.zeros(N, dtype=bool), distance=np.full((N, r), np.nan),
        phase_ns=np.zeros((N, len(PHASES)), dtype=np.int64), top=np.zeros(N, dtype=np.int64),
        contact_force=z((N, physical)), contact_depth=z((N, physical)),
    )


class Controller:
    """Computes tau from a State: the method's level torques plus gravity and tau_mu (2013, eq. (19)).

    Everything runs in the scenario's kernel mode (``sc.kernels``, fixed when it was loaded),
    so a run never mixes compiled and numpy code.
    """

    def __init__(self, sc: Scenario) -> None:
        self.sc = sc
        self.kernels = sc.kernels
        self.compiled = self.kernels == "compiled"
        self.method = sc.projector.build()
        self.problem = Problem(sc.tasks, list(sc.levels) or list(range(1, len(sc.tasks) + 1)),
                               sc.projector.weighting == "dynamic", self.kernels, sc.robot, sc.sim.dt, sc.schedule,
                               sc.sim.torque_limits, sc.controller.gravity_compensation)
        self.resolver = self.method.resolver(self.problem)
        #: the per-level diagnostics the method does not define (recorded as nan)
        self.undefined = sorted(DIAGNOSTICS - type(self.method).diagnostics)
        self.regular = [i for i, t in enumerate(sc.tasks) if not t.is_constraint]
        self.energies = len(self.regular) >= 1 and sc.schedule is None  # 2013 energies need a fixed stack
        # tau_mu, unless the method's torques already compensate C(q, q') q' (e.g. tsid's inverse dynamics)
        self.comp = sc.controller.coriolis_compensation and not type(self.method).compensates_coriolis
        if self.comp:
            self.state_p: State | None = None  # States at q +- h u, built if fd_configurations
            self.state_m: State | None = None
            # the regular tasks with a jacobian_rate (all of them, in order, unless fd_configurations)
            self._rated = [t for i in self.regular if isinstance(t := sc.tasks[i], JacobianRate)]
            #: tau_mu's outer configurations by kinematics at q +- h u (the former way) instead of
            #: first order from C and the tasks' jacobian_rate: for kinds without one, and tests
            self.fd_configurations = len(self._rated) < len(self.regular)
            n = sc.robot.nv
            dims = [sc.tasks[i].dim for i in self.regular]
            self._off = np.concatenate(([0], np.cumsum(dims))).astype(np.int64)  # level row offsets
            #: (task index, its rows of the stacked Jacobians) per regular level, for tau_mu's stacking
            self._rows = [(i, slice(int(a), int(b))) for i, a, b in zip(self.regular, self._off[:-1], self._off[1:])]
            self._M3 = np.zeros((3, n, n))
            self._J3 = np.zeros((3, sum(dims), n))
            self._Jd = np.zeros((sum(dims), n))

    @property
    def hierarchy(self):
        """The resolver (the :class:`~nscli.projectors.hierarchy.Hierarchy` of the shipped methods)."""
        return self.resolver

    def tau_mu(self, state: State, evals: list | None = None) -> np.ndarray:
        """tau_mu of 2013 eq. (22); the decompositions at q and q +- h q'/|q'| in one stacked call.

        The two outer configurations are first-order: M +- s M' and J_i +- s J_i' with
        s = h / |q'|, M' = C + C^T (Pinocchio's C, M' - 2C skew) and J_i' the tasks'
        ``jacobian_rate`` (analytic where Pinocchio has it), so no kinematics run at
        other configurations; the kernel's central difference of the decomposition is then
        its derivative along q' (``fd_configurations`` keeps the former difference of
        M(q +- h u), J(q +- h u), the check of this one, and serves task kinds without a
        ``jacobian_rate``). ``evals`` (this step's task evaluations) saves recomputing the
        Jacobians at q.
        Raises LinAlgError where a level is singular (2013 assumes full-rank levels; the
        compiled kernel where its pivot is at rounding level, see
        :mod:`nscli.kernels.compensation`).
        """
        v = state.v
        speed = math.sqrt(v.dot(v))
        if speed == 0.0:
            return np.zeros(state.n)
        tasks = self.sc.tasks
        # M and the level Jacobians at q, q+, q-, stacked (the kernel reads them as they are)
        M3, J3, off = self._M3, self._J3, self._off
        J0 = J3[0]
        for i, rows in self._rows:
            J0[rows] = tasks[i].jacobian(state) if evals is None else evals[i].J
        if self.compiled and not self.fd_configurations:  # the first-order configurations in the kernel
            Jd = self._Jd
            for (_, rows), task in zip(self._rows, self._rated):
                Jd[rows] = task.jacobian_rate(state)
            return compiled_compensation.tau_mu_first_order(state.M, state.C, J0, Jd, off, v, FD_STEP)
        M3[0] = state.M
        if self.fd_configurations:
            self._configurations_fd(state, v / speed)
        else:
            s = FD_STEP / speed
            Md = state.C + state.C.T
            np.add(state.M, s * Md, out=M3[1])
            np.subtract(state.M, s * Md, out=M3[2])
            for j, task in enumerate(self._rated):
                a, b = off[j], off[j + 1]
                Jd = s * task.jacobian_rate(state)
                np.add(J3[0, a:b], Jd, out=J3[1, a:b])
                np.subtract(J3[0, a:b], Jd, out=J3[2, a:b])
        if self.compiled:
            return compiled_compensation.tau_mu_stacked(M3, J3, off, state.C, v, FD_STEP)
        dec = compensation.decompose(M3, [J3[:, off[j]:off[j + 1]] for j in range(len(self.regular))])
        return compensation.tau_mu(compensation.split(dec, 0), compensation.split(dec, 1), compensation.split(dec, 2),
                                   FD_STEP, state.M, state.C, state.v)

    def _configurations_fd(self, state: State, u: np.ndarray) -> None:
        """M3[1:], J3[1:] at q +- h u from kinematics there (two extra passes)."""
        if self.state_p is None or self.state_m is None:
            g = self.sc.sim.gravity
            self.state_p = State(self.sc.robot, g, kernels=self.kernels)
            self.state_m = State(self.sc.robot, g, kernels=self.kernels)
        sp, sm = self.state_p, self.state_m
        sp.update(state.t, state.q + FD_STEP * u, state.v, kinematics_only=True)
        sm.update(state.t, state.q - FD_STEP * u, state.v, kinematics_only=True)
        self._M3[1], self._M3[2] = sp.M, sm.M
        tasks, off = self.sc.tasks, self._off
        for j, i in enumerate(self.regular):
            self._J3[1, off[j]:off[j + 1]] = tasks[i].jacobian(sp)
            self._J3[2, off[j]:off[j + 1]] = tasks[i].jacobian(sm)


def simulate(sc: Scenario, progress=None) -> RunResult:
    """Run ``sc`` to its end (or divergence) and return its time series.

    ``progress(k, N)``, if given, is called about every 1 % of the steps.
    """
    n, r = sc.robot.nv, len(sc.tasks)
    N = sc.sim.steps
    dt = sc.sim.dt
    wall0 = time.perf_counter()
    phys = tuple(physical(sc.world))  # obstacles the plant collides with (none: the robot loads without geometry)
    ser = _alloc(N, n, r, len(phys))
    ctl = Controller(sc)
    state = State(sc.robot, np.array(sc.sim.gravity), need_coriolis=ctl.comp, kernels=ctl.kernels)
    for name in ctl.undefined:  # diagnostics the method does not define: nan, never a made-up 0
        getattr(ser, name)[...] = np.nan
    if sc.controller.coriolis_compensation and not ctl.comp:  # the method compensates C q' itself: no tau_mu
        ser.tau_mu[...] = np.nan
    regular = ctl.regular
    sched = sc.schedule
    if sched is not None:
        sched.reset()
    gcomp = sc.controller.gravity_compensation
    vmax = sc.sim.max_joint_velocity
    effort = sc.robot.effort if sc.sim.torque_limits else None
    result = RunResult(sc, ser, info={"kernels": ctl.kernels, "splits_torque": ctl.method.splits_torque})
    energies = None
    if ctl.energies:  # M and the regular levels' Jacobians per step, for the 2013 level energies
        energies = (np.zeros((N, n, n)), [np.zeros((N, sc.tasks[i].dim, n)) for i in regular])
    perf = time.perf_counter_ns
    check, saturate, finite, sum_levels = (
        (_diverged_compiled, step_kernels.saturate, step_kernels.all_finite, step_kernels.sum_levels)
        if ctl.compiled else (_diverged, _saturate, _all_finite, _sum_levels))
    applied = np.zeros(n)
    spans = [reference_span(t) for t in sc.tasks]
    err_bound = [math.inf] * r
    with Plant(sc.robot, dt, sc.sim.gravity, sc.q0, obstacles=phys) as plant:
        k = 0
        tasks = sc.tasks
        is_dist = [t.reports_distance for t in tasks]
        solve = ctl.resolver.solve
        ph = ser.phase_ns
        every = max(1, N // 100)
        for k in range(N):
            t = k * dt
            if progress is not None and k % every == 0:
                progress(k, N)
            c0 = perf()
            q, v = plant.read()
            reason = check(q, v, vmax)
            if reason:
                result.diverged, result.diverged_at, result.diverged_reason = True, t, reason
                break
            t0 = perf()
            state.update(t, q, v)
            stack = None
            if sched is not None:
                if k > 0:  # triggers see the previous step (causal)
                    sched.observe(t, ser.gate[k - 1], ser.z[k - 1])
                sched.apply_parameters(t)
                stack = sched.stack(t)
            c1 = perf()
            evals = []
            dist_ns = 0
            for i, task in enumerate(tasks):
                if is_dist[i]:
                    d0 = perf()
                    evals.append(task.evaluate(state))
                    dist_ns += perf() - d0
                else:
                    evals.append(task.evaluate(state))
            c2 = perf()
            out = solve(state, evals, stack, LevelsOut(
                ser.tau_levels[k], ser.tau_raw[k], ser.gate[k], ser.act_min[k], ser.leak_acc[k], ser.leak_force[k]))
            tau = sum_levels(out.tau, state.g, gcomp)
            c3 = perf()
            if ctl.comp:
                try:
                    tmu = ctl.tau_mu(state, evals)
                except np.linalg.LinAlgError:
                    result.diverged, result.diverged_at = True, t
                    result.diverged_reason = "tau_mu needs full-rank levels (2013, Sec. V); a level Jacobian is singular"
                    break
                tau = tau + tmu
                ser.tau_mu[k] = tmu
            c4 = perf()
            ser.step_ns[k] = c4 - t0  # controller compute
            if not finite(tau):
                result.diverged, result.diverged_at, result.diverged_reason = True, t, "non-finite commanded torque"
                break
            ser.t[k] = t
            ser.q[k] = q
            ser.v[k] = v
            ser.tau[k] = tau
            if stack:
                ser.top[k] = stack[0][0]
            ser.gravity[k] = state.g
            err_k, pot_k, z_k = ser.error[k], ser.potential[k], ser.z[k]
            beyond = -1
            for i, ev in enumerate(evals):
                e = ev.error
                err_k[i] = ei = math.sqrt(e.dot(e))
                if ei > err_bound[i]:
                    beyond = i
                pot_k[i] = ev.potential
                z_k[i] = ev.z
                if ev.points is not None:
                    ser.points[k, i] = ev.points
                    ser.distance[k, i] = ev.distance
            if k == 0:
                err_bound = [ERROR_BOUND * (1.0 + float(err_k[i]) + spans[i]) for i in range(len(tasks))]
            elif beyond >= 0:
                result.diverged, result.diverged_at = True, t
                result.diverged_reason = (f"the error of {tasks[beyond].name} grew to {err_k[beyond]:.4g}, more than "
                                          f"{ERROR_BOUND:g} (1 + initial error + reference span) = {err_bound[beyond]:.4g}")
                break
            if energies is not None:  # the level energies are computed after the loop, all steps at once
                energies[0][k] = state.M
                for j, i in enumerate(regular):
                    energies[1][j][k] = evals[i].J
            c5 = perf()
            if phys:
                plant.move_obstacles(t)
            if effort is not None:
                ser.saturated[k] = saturate(tau, effort, applied)
                plant.step(applied)
            else:
                plant.step(tau)
            if phys:
                plant.contacts(ser.contact_force[k], ser.contact_depth[k])
            c6 = perf()
            ph[k] = (t0 - c0, c1 - t0, c2 - c1 - dist_ns, dist_ns, c3 - c2, c4 - c3, c5 - c4, c6 - c5)
        else:
            k = N
    method_metrics = ctl.resolver.summary()
    if method_metrics:
        result.info["method_metrics"] = method_metrics
    if energies is not None and k > 0:
        p0 = perf()
        ser.kinetic[:k, regular] = compensation.kinetic_energies_batch(
            energies[0][:k], [J[:k] for J in energies[1]], ser.v[:k])
        result.post_ns = perf() - p0
    result.wall_s = time.perf_counter() - wall0
    if k < N:
        result.series = ser.truncate(k)
    return result


def reference_span(task) -> float:
    """How far the task's reference moves (the norm of its range over the waypoints); 0 for constraints."""
    ref = getattr(task, "reference", None)
    if ref is None:
        return 0.0
    vals = np.asarray(ref.values, dtype=float)
    circle = getattr(ref, "circle", None)  # a circle reference: its values hold only the start
    extra = 2.0 * float(getattr(circle, "radius", 0.0) or 0.0) if circle is not None else 0.0
    return float(np.linalg.norm(vals.max(axis=0) - vals.min(axis=0))) + extra


def _sum_levels(tau_levels: np.ndarray, g: np.ndarray, with_g: bool) -> np.ndarray:
    tau = tau_levels.sum(axis=0)
    return tau + g if with_g else tau


def _all_finite(x: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(x)))


def _saturate(tau: np.ndarray, effort: np.ndarray, out: np.ndarray) -> bool:
    """out = tau clipped at the effort limits; True if any was clipped (reference of kernels.step.saturate)."""
    out[:] = np.clip(tau, -effort, effort)
    return bool(np.any(out != tau))


def _diverged_compiled(q: np.ndarray, v: np.ndarray, vmax: float) -> str | None:
    code, _ = step_kernels.check_state(q, v, vmax)
    if code == 0:
        return None
    return _diverged(q, v, vmax)  # the message


def _diverged(q: np.ndarray, v: np.ndarray, vmax: float) -> str | None:
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        return "non-finite joint state"
    fastest = float(np.max(np.abs(v))) if v.size else 0.0
    if fastest > vmax:
        return f"joint velocity {fastest:.3g} rad/s exceeds sim.max_joint_velocity = {vmax:g}"
    return None


__all__ = ["PHASES", "Controller", "RunResult", "Series", "simulate"]
