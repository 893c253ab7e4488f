"""Tolerances of ``nscli check``: the default by metric, the suite's override layers."""

from __future__ import annotations

import fnmatch
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

# --------------------------------------------------------------------------- tolerances


@dataclass(frozen=True)
class Tolerance:
    """How one metric is compared: within ``abs + rel |baseline|`` it holds.

    Attributes:
        rel: relative part [-].
        abs: absolute part [units of the metric].
        direction: ``lower`` or ``higher`` is better, or ``either`` (two-sided: any
            change beyond the tolerance is a regression).
        ignore: not compared at all (timing, by default).
        null_worst: null means "never" (settling time: never settles), the worst value.
    """

    rel: float
    abs: float
    direction: str
    ignore: bool = False
    null_worst: bool = False

    def bound(self, base: float) -> float:
        return self.abs + self.rel * abs(base)

    def describe(self) -> str:
        if self.ignore:
            return "ignored"
        if self.rel == 0 and self.abs == 0:
            return "exact"
        parts = ([f"{self.rel:.3g} rel"] if self.rel else []) + ([f"{self.abs:.3g}"] if self.abs else [])
        return " + ".join(parts)

    def as_dict(self) -> dict[str, Any]:
        return {"rel": self.rel, "abs": self.abs, "direction": self.direction, "ignore": self.ignore}


def _tol(direction: str, rel: float, abs_: float, **kw: Any) -> Tolerance:
    return Tolerance(rel, abs_, direction, **kw)


PHYSICS_REL = 1e-6  # measured noise: a 1e-9 rad change of q0 moves these by <= 4e-7 relative
ONE_STEP = 1.5e-3  # [s] one control step at 1 kHz (with margin): quantized times
EXACT = _tol("either", 0.0, 0.0)

#: default tolerance per metric name (the last part of the key); README "Guarding your
#: controller in CI" has the same table. Absolute parts sit above round-off, where a
#: relative comparison is meaningless (a leak of 1e-13 that becomes 3e-13 is noise).
DIRECTIONS: dict[str, Tolerance] = {
    "steps": EXACT,
    "diverged": _tol("lower", 0.0, 0.0),
    "level": EXACT,
    "kind": EXACT,
    "torque_jump_max": _tol("lower", PHYSICS_REL, 1e-9),  # [Nm]
    "torque_rate_max": _tol("lower", PHYSICS_REL, 1e-6),  # [Nm/s]
    "torque_rate_violations": _tol("lower", 0.0, 0.0),  # [count]
    "torque_max": _tol("lower", PHYSICS_REL, 1e-9),  # [Nm]
    "torque_saturation_steps": _tol("lower", 0.0, 0.0),  # [count]
    "projected_torque_rate_max": _tol("lower", PHYSICS_REL, 1e-6),  # [Nm/s]
    "feasibility_ratio_min": _tol("higher", PHYSICS_REL, 1e-9),  # [-]
    "tau_mu_power_max": _tol("lower", PHYSICS_REL, 1e-6),  # [W] ~1e-7 is round-off
    "tau_mu_max": _tol("either", PHYSICS_REL, 1e-9),  # [Nm]
    "priority_leak_max": _tol("lower", PHYSICS_REL, 1e-10),  # [m/s^2 | rad/s^2]
    "priority_leak_max_full": _tol("lower", PHYSICS_REL, 1e-10),
    "priority_leak_max_transition": _tol("lower", PHYSICS_REL, 1e-10),
    "priority_leak_force_max": _tol("lower", PHYSICS_REL, 1e-9),  # [N | Nm]
    "priority_leak_force_max_full": _tol("lower", PHYSICS_REL, 1e-9),
    "time_fully_active": _tol("either", 0.0, ONE_STEP),  # [s]
    "error_final": _tol("lower", PHYSICS_REL, 1e-9),  # [m | rad]
    "error_max": _tol("lower", PHYSICS_REL, 1e-9),
    "error_rms": _tol("lower", PHYSICS_REL, 1e-9),
    "settling_time": _tol("lower", 0.0, ONE_STEP, null_worst=True),  # [s]
    "energy_final": _tol("lower", PHYSICS_REL, 1e-9),  # [J]
    "activation_switches": _tol("lower", 0.0, 0.0),  # [count]
    "time_active": _tol("either", 0.0, ONE_STEP),  # [s]
    "time_full": _tol("either", 0.0, ONE_STEP),  # [s]
    "z_min": _tol("either", PHYSICS_REL, 1e-9),  # [units of z]
    "z_max": _tol("either", PHYSICS_REL, 1e-9),
    "contact_episodes": _tol("lower", 0.0, 0.0),  # [count] entries into the activation zone
    "time_in_contact_zone": _tol("either", 0.0, ONE_STEP),  # [s]
    "min_distance": _tol("higher", PHYSICS_REL, 1e-9),  # [m] collision constraints
    "penetration_max": _tol("lower", PHYSICS_REL, 1e-9),  # [m]
    # the plant's contacts with physical obstacles (overall and obstacles.<name>.<metric>); a 1e-9
    # rad change of q0 moved them by <= 8.4e-8 relative (panda_table_physical_wrist_only)
    "contact_steps": _tol("lower", 0.0, 0.0),  # [count]
    "contact_force_max": _tol("lower", PHYSICS_REL, 1e-6),  # [N]
    "contact_impulse": _tol("lower", PHYSICS_REL, 1e-9),  # [N s]
    "contact_penetration_max": _tol("lower", PHYSICS_REL, 1e-9),  # [m]
    # per schedule event, events[<k>].<metric> (torque_jump_max, torque_rate_violations, kind: as above)
    "index": EXACT,
    "tasks": EXACT,
    "triggered": EXACT,
    "at": _tol("either", PHYSICS_REL, 1e-9),  # [s]
    "over": _tol("either", PHYSICS_REL, 1e-9),  # [s]
    "priority_leak_max_during": _tol("lower", PHYSICS_REL, 1e-10),
    "priority_leak_max_after": _tol("lower", PHYSICS_REL, 1e-10),
    "settling_time_after": _tol("lower", 0.0, ONE_STEP, null_worst=True),  # [s]
}
#: timing is wall clock (machine dependent): ignored unless a suite gives a tolerance
TIMING: dict[str, Tolerance] = {
    "step_time_us_median": _tol("lower", 0.5, 0.0, ignore=True),
    "step_time_us_p99": _tol("lower", 0.5, 0.0, ignore=True),
    "wall_time_s": _tol("lower", 0.5, 0.0, ignore=True),
    "first_step_us": _tol("lower", 0.5, 0.0, ignore=True),
    "realtime_factor": _tol("higher", 0.5, 0.0, ignore=True),
    "step_wall_us_median": _tol("lower", 0.5, 0.0, ignore=True),
    "loop_time_s": _tol("lower", 0.5, 0.0, ignore=True),
    "setup_time_s": _tol("lower", 0.5, 0.0, ignore=True),
    "realtime_factor_overall": _tol("higher", 0.5, 0.0, ignore=True),
}
UNKNOWN = _tol("either", PHYSICS_REL, 1e-12)
STRUCTURAL = {"steps", "level", "kind"}
TOP_METRICS = {"steps", "diverged", "diverged_at", "diverged_reason", "torque_jump_max", "torque_rate_max",
               "torque_rate_violations", "torque_max", "torque_saturation_steps", "projected_torque_rate_max",
               "feasibility_ratio_min", "tau_mu_power_max", "tau_mu_max"}
EVENT_METRICS = {"index", "kind", "tasks", "at", "over", "torque_jump_max", "torque_rate_violations",
                 "priority_leak_max_during", "priority_leak_max_after", "settling_time_after"}
#: the plant's contacts (scenarios with physical obstacles): overall, and obstacles.<name>.<metric>
CONTACT_METRICS = {"contact_steps", "contact_force_max", "contact_impulse", "contact_penetration_max"}
LEVEL_METRICS = (set(DIRECTIONS) - TOP_METRICS - EVENT_METRICS - CONTACT_METRICS - {"steps", "diverged"}) | \
    {"feasibility_ratio_min", "kind"}


def default_tolerance(key: str) -> Tolerance:
    """The default tolerance of a flattened metric key (``levels.tcp.settling_time``):
    by the metric's name, the last part of the key."""
    leaf = key.rsplit(".", 1)[-1]
    if key.startswith("timing."):
        return TIMING.get(leaf, _tol("either", 0.5, 0.0, ignore=True))
    if key in ("diverged_at", "diverged_reason"):
        return replace(EXACT, ignore=True)
    return DIRECTIONS.get(leaf, UNKNOWN)


#: one layer of overrides: metric key or glob -> the fields it sets
Layer = dict[str, dict[str, Any]]


def resolve_tolerance(key: str, layers: Sequence[Layer]) -> Tolerance:
    """Default for ``key``, then each layer (suite, run, method) in turn.

    Within a layer an exact key wins over globs, and a longer glob over a shorter one.
    A layer's entry replaces only the fields it gives; any entry other than
    ``ignore: true`` makes the metric compared (so a tolerance on timing enables it).
    Wall-clock ``timing.*`` keys are matched only by patterns that name ``timing.``
    themselves: a loose ``"*"`` on a chaotic run must not start comparing the machine's
    load (it did: numpy kernels made a step 3x slower and failed the run).
    """
    tol = default_tolerance(key)
    timing = key.startswith("timing.")
    for layer in layers:
        best: str | None = key if key in layer else None
        if best is None:
            hits = [p for p in layer if fnmatch.fnmatchcase(key, p) and (not timing or p.startswith("timing."))]
            best = max(hits, key=len) if hits else None
        if best is None:
            continue
        spec = layer[best]
        tol = replace(tol, ignore=bool(spec.get("ignore", False)),
                      **{k: spec[k] for k in ("rel", "abs", "direction") if k in spec})
    return tol
