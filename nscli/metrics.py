"""Metrics of a run, computed from its time series (formulas in README, "Metrics").

Everything in ``metrics`` is a deterministic function of the simulation; wall-clock
numbers live apart in ``timing`` so that the metrics of two runs of one scenario can be
compared bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .runner import RunResult

FULL = 1.0 - 1e-12  # activations at least this are "fully active"


def _f(x: float) -> float | None:
    """A JSON-safe float (None for nan/inf)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _max(a: np.ndarray) -> float | None:
    return _f(np.max(a)) if a.size else None


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metrics to flat keys: levels -> tcp -> x becomes ``levels.tcp.x``, the k-th
    entry of the events list ``events[k].y``.

    The one naming of metric keys used by reports, tables, suites and recordings.
    """
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                out.update(flatten(x, f"{prefix}{k}[{i}]."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def settling_time(t: np.ndarray, err: np.ndarray, tol: float) -> float | None:
    """First time after which ``err`` stays below ``tol`` (None if it ends above)."""
    if err.size == 0 or err[-1] >= tol:
        return None
    above = np.nonzero(err >= tol)[0]
    return 0.0 if above.size == 0 else float(t[above[-1] + 1])


def activation_switches(a: np.ndarray) -> int:
    """Transitions between inactive (a = 0) and fully active (a = 1), intermediate values ignored."""
    last = None
    count = 0
    for x in a:
        s = 0 if x <= 0.0 else (1 if x >= FULL else None)
        if s is None:
            continue
        if last is not None and s != last:
            count += 1
        last = s
    return count


def compute(res: RunResult) -> dict[str, Any]:
    sc = res.scenario
    s = res.series
    dt = sc.sim.dt
    N = len(s.t)
    out: dict[str, Any] = {"steps": N, "diverged": res.diverged}
    if res.diverged:
        out["diverged_at"] = res.diverged_at
        out["diverged_reason"] = res.diverged_reason
    dtau = np.abs(np.diff(s.tau, axis=0))  # (N-1, n)
    jump = dtau.max(axis=1) if N > 1 else np.zeros(0)
    out["torque_jump_max"] = _max(jump) or 0.0
    out["torque_rate_max"] = (out["torque_jump_max"] or 0.0) / dt
    out["torque_rate_violations"] = int(np.sum(jump / dt > sc.metrics.torque_rate_limit))
    out["torque_max"] = _max(np.abs(s.tau)) if N else None
    out["torque_saturation_steps"] = int(np.sum(s.saturated))
    lvl = sc.levels or list(range(1, len(sc.tasks) + 1))
    top_level = min(lvl)
    if sc.schedule is None:
        below1 = [i for i, lv in enumerate(lvl) if lv > top_level]
        lower = s.tau_levels[:, below1].sum(axis=1)  # (N, n) all levels below the first, projected
        raw_lower = s.tau_raw[:, below1].sum(axis=1)
    else:  # the task on level 1 changes: take it out step by step
        rows = np.arange(N)
        lower = s.tau_levels.sum(axis=1) - s.tau_levels[rows, s.top]
        raw_lower = s.tau_raw.sum(axis=1) - s.tau_raw[rows, s.top]
    split = res.info.get("splits_torque", True)  # False: the method wrote the whole torque on one row
    if split:
        out["projected_torque_rate_max"] = (_max(np.abs(np.diff(lower, axis=0))) or 0.0) / dt if N > 1 else 0.0
        nr = np.linalg.norm(raw_lower, axis=1)
        npj = np.linalg.norm(lower, axis=1)
        ok = nr > 1e-9 * max(float(nr.max()) if N else 0.0, 1e-300)
        out["feasibility_ratio_min"] = _f(np.min(npj[ok] / nr[ok])) if np.any(ok) else None
    else:  # no per-level torques: the split's metrics are undefined, not 0
        out["projected_torque_rate_max"] = out["feasibility_ratio_min"] = None
    if sc.controller.coriolis_compensation:
        power = np.abs(np.einsum("ij,ij->i", s.tau_mu, s.v))
        out["tau_mu_power_max"] = _max(power)
        out["tau_mu_max"] = _max(np.abs(s.tau_mu))
    levels: dict[str, Any] = {}
    for i, task in enumerate(sc.tasks):
        L: dict[str, Any] = {"level": lvl[i], "kind": task.kind}
        full = (s.act_min[:, i] >= FULL) & (s.gate[:, i] >= FULL)
        trans = (s.gate[:, i] > 0.0) & ~full
        if lvl[i] < max(lvl) or sc.schedule is not None:  # under a schedule any task may be above others
            L["priority_leak_max"] = _max(s.leak_acc[:, i])
            L["priority_leak_max_full"] = _max(s.leak_acc[full, i])
            L["priority_leak_max_transition"] = _max(s.leak_acc[trans, i])
            L["priority_leak_force_max"] = _max(s.leak_force[:, i])
            L["priority_leak_force_max_full"] = _max(s.leak_force[full, i])
            undefined = N and (np.isnan(s.act_min[:, i]).all() or np.isnan(s.gate[:, i]).all())
            L["time_fully_active"] = None if undefined else float(np.sum(full) * dt)
        if lvl[i] > top_level or sc.schedule is not None:
            raw = np.linalg.norm(s.tau_raw[:, i], axis=1)
            proj = np.linalg.norm(s.tau_levels[:, i], axis=1)
            good = raw > 1e-9 * max(float(raw.max()) if N else 0.0, 1e-300)
            L["feasibility_ratio_min"] = _f(np.min(proj[good] / raw[good])) if split and np.any(good) else None
        if task.is_constraint:
            a = s.gate[:, i]
            gated = not (N and np.isnan(a).all())  # nan: the method defines no constraint activation
            L["activation_switches"] = activation_switches(a) if gated else None
            L["time_active"] = float(np.sum(a > 0.0) * dt) if gated else None
            L["time_full"] = float(np.sum(a >= FULL) * dt) if gated else None
            L["z_max"] = _max(s.z[:, i])
            L["z_min"] = _f(np.min(s.z[:, i])) if N else None
            act = task.activation
            assert act is not None  # a constraint's
            engaged = (s.z[:, i] - act.start) / act.width > 0.0
            L["contact_episodes"] = int(np.sum(engaged[1:] & ~engaged[:-1]) + (1 if N and engaged[0] else 0))
            L["time_in_contact_zone"] = float(np.sum(engaged) * dt)
            if task.reports_distance:
                L["min_distance"] = _f(np.min(s.distance[:, i])) if N else None
                L["penetration_max"] = max(0.0, -(L["min_distance"] or 0.0))
        else:
            e = s.error[:, i]
            L["error_final"] = _f(e[-1]) if N else None
            L["error_max"] = _max(e)
            L["error_rms"] = _f(np.sqrt(np.mean(e * e))) if N else None
            L["settling_time"] = settling_time(s.t, e, sc.metrics.settle_tol)
            S = s.kinetic[:, i] + s.potential[:, i]
            L["energy_final"] = _f(S[-1]) if N else None
        levels[task.name] = L
    out["levels"] = levels
    out.update(contacts(res))
    if res.info.get("method_metrics"):  # the method's own metrics (Resolver.summary)
        out["method"] = res.info["method_metrics"]
    if sc.schedule is not None:
        out["events"] = _events(res, jump)
    return out


def contacts(res: RunResult) -> dict[str, Any]:
    """Contact metrics of the plant (README "Metrics"), only for scenarios with physical
    obstacles: a virtual world has no contact solver, so there is nothing measured (absent,
    not 0). Overall (the summed normal force of all physical obstacles per step) and per
    obstacle under ``obstacles.<name>``."""
    from .world import physical

    phys = physical(res.scenario.world)
    if not phys:
        return {}
    s = res.series
    dt = res.scenario.sim.dt

    def of(force: np.ndarray, depth: np.ndarray) -> dict[str, Any]:
        return {
            "contact_steps": int(np.sum(force > 0.0)),
            "contact_force_max": _max(force) if force.size else None,
            "contact_impulse": float(np.sum(force) * dt),
            "contact_penetration_max": _max(depth) if depth.size else None,
        }

    out = of(s.contact_force.sum(axis=1), s.contact_depth.max(axis=1) if len(s.t) else np.zeros(0))
    out["obstacles"] = {ob.name: of(s.contact_force[:, i], s.contact_depth[:, i]) for i, ob in enumerate(phys)}
    return out


def _events(res: RunResult, jump: np.ndarray) -> list[dict[str, Any]]:
    """Per schedule event: torque jumps in its window, leaks during and after, re-settling."""
    sc = res.scenario
    s = res.series
    dt = sc.sim.dt
    t = s.t
    tol = sc.metrics.settle_tol
    sch = sc.schedule
    assert sch is not None  # called for a scenario with a schedule
    evs = sch.events
    starts = sch.start  # actual start times (inf: never happened)
    t_end = float(t[-1]) + dt if t.size else 0.0
    out = []
    for k, e in enumerate(evs):
        at = starts[k]
        w0, w1 = at, at + max(e.over, dt)
        nxt = min(starts[k + 1], t_end) if k + 1 < len(evs) else t_end
        tj = t[1:]
        in_jump = (tj >= w0) & (tj <= w1 + 0.5 * dt)
        jw = jump[in_jump] if jump.size else np.zeros(0)
        during = (t >= w0) & (t <= w1)
        after = (t > w1) & (t < nxt)
        names = [sc.tasks[i].name for i in e.tasks]
        regular = [i for i in e.tasks if not sc.tasks[i].is_constraint and e.kind != "deactivate"]
        settle = None
        if regular and np.any(after):
            err = np.max(s.error[after][:, regular], axis=1)
            ta = t[after]
            if err[-1] < tol:
                above = np.nonzero(err >= tol)[0]
                settle = 0.0 if above.size == 0 else float(ta[above[-1] + 1] - w1)
        out.append({
            "index": e.index, "kind": e.kind, "tasks": names, "at": _f(at), "over": e.over,
            "triggered": e.when is not None,
            "torque_jump_max": _max(jw) or 0.0,
            "torque_rate_violations": int(np.sum(jw / dt > sc.metrics.torque_rate_limit)),
            "priority_leak_max_during": _max(s.leak_acc[during]) if np.any(during) else None,
            "priority_leak_max_after": _max(s.leak_acc[after]) if np.any(after) else None,
            "settling_time_after": settle,
        })
    return out


def timing(res: RunResult) -> dict[str, Any]:
    """Wall-clock numbers (machine dependent, excluded from bitwise comparisons).

    ``wall_time_s`` = ``setup_time_s`` (the plant's start, first calls, the level
    energies after the loop) + ``loop_time_s`` (the steps: state read, controller,
    PyBullet step). ``realtime_factor`` is dt over the median wall time of one step, so
    neither the setup nor the first steps' warm-up count (runs of different lengths and
    the methods of one ``compare`` compare fairly).
    """
    ns = res.series.step_ns
    sim_t = len(res.series.t) * res.scenario.sim.dt
    ph = getattr(res.series, "phase_ns", None)
    step_wall = np.asarray(ph, dtype=np.int64).sum(axis=1) if ph is not None and len(ph) else np.zeros(0)
    loop_s = float(step_wall.sum()) / 1e9
    med = float(np.median(step_wall)) / 1e9 if step_wall.size else 0.0
    return {
        "step_time_us_median": _f(np.median(ns) / 1e3) if ns.size else None,
        "step_time_us_p99": _f(np.percentile(ns, 99) / 1e3) if ns.size else None,
        "step_wall_us_median": _f(med * 1e6) if step_wall.size else None,
        "wall_time_s": res.wall_s,
        "loop_time_s": _f(loop_s) if step_wall.size else None,
        "first_step_us": _f(step_wall[0] / 1e3) if step_wall.size else None,
        "setup_time_s": _f(max(res.wall_s - loop_s, 0.0)) if step_wall.size else None,
        "realtime_factor": _f(res.scenario.sim.dt / med) if med > 0 else None,
        "realtime_factor_overall": _f(sim_t / res.wall_s) if res.wall_s > 0 else None,
    }
