"""Which metrics a method comparison shows, and their labels (``nscli compare``'s table,
the tables of ``nscli report``).

Levels are labelled by their level number (shared levels repeat it, as in
``metrics.json``). The overall priority leak of a level is dominated by steps where it
is inactive or in transition; where the fully-active leak differs, both rows show,
labelled ("all steps" / "fully active"). A row null for every method (a level never fully
active under any) is left out; a null settling time is a result ("never" settles) and
shows as such.

**Ratios** to the first method (the reference) are left out where they mean nothing: a
value over a reference at round-off level, at or below the metric's *noise floor* (the
absolute part of its default ``nscli check`` tolerance, :mod:`nscli.check.tolerances`:
1e-10 for a priority leak, 1e-9 Nm for a torque jump) shows :data:`NA` instead of, say,
"6.39e+16x", with :data:`NA_NOTE` under the table; two values both at round-off show no
ratio.
"""

from __future__ import annotations

import math
from typing import Any


def fmt(v: Any) -> str:
    """A metric value for a table: None "-", booleans yes/no, floats to 4 digits."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if v == 0.0:
            return "0"
        return f"{v:.4g}"
    return str(v)

KEYS = ["torque_jump_max", "torque_rate_max", "torque_rate_violations", "projected_torque_rate_max",
        "feasibility_ratio_min", "tau_mu_power_max", "torque_saturation_steps",
        "contact_steps", "contact_force_max", "contact_impulse", "contact_penetration_max"]  # physical obstacles only
LEVEL_KEYS = ["priority_leak_max", "priority_leak_max_full", "priority_leak_force_max_full", "error_final",
              "error_rms", "settling_time", "activation_switches", "time_full", "z_min", "z_max", "min_distance"]
TIMING_KEYS = ["step_time_us_median", "step_wall_us_median", "realtime_factor", "loop_time_s", "setup_time_s"]
LABELS = {
    "priority_leak_max": "priority_leak_max (all steps)",
    "priority_leak_max_full": "priority_leak_max_full (fully active)",
    "priority_leak_force_max_full": "priority_leak_force_max_full (fully active)",
    "realtime_factor": "realtime_factor (dt / median step)",
}
#: a row shown only where its value differs from this row's (for some method)
SHOW_IF_DIFFERENT = {"priority_leak_max_full": "priority_leak_max"}


#: the ratio cell of a value over a reference at round-off level, and its note under the table
NA = "n/a*"
NA_NOTE = ("* n/a: the reference's value is at round-off level (at most the metric's noise floor, the absolute part "
           "of its default `nscli check` tolerance, e.g. 1e-10 for a priority leak), where a ratio means nothing")
#: what a null of these metrics means (else null is "-": not defined for the method)
NULL_MEANS = {"settling_time": "never", "settling_time_after": "never"}


def noise_floor(key: str) -> float:
    """The round-off level of a flattened metric key: the absolute part of its default
    ``nscli check`` tolerance (0 for counts and timing)."""
    from .check.tolerances import default_tolerance

    return default_tolerance(key).abs


def ratio(key: str, value: Any, ref: Any) -> str | None:
    """The ratio cell ``"1.31x"`` of ``value`` to the reference's ``ref`` for metric ``key``;
    :data:`NA` where ``ref`` is at round-off level and ``value`` is not; None where no ratio
    applies (not numbers, booleans, non-finite, a zero reference of a count, both at round-off)."""
    nums = [x for x in (value, ref) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)]
    if len(nums) < 2:
        return None
    floor = noise_floor(key)
    if ref == 0 and floor == 0:  # a zero count or time: no ratio, as no round-off either
        return None
    if abs(ref) <= floor:
        return NA if abs(value) > floor else None
    return f"{value / ref:.3g}x"


def cell(key: str, flat: dict[str, Any]) -> str:
    """A method's value of ``key`` for a table: :func:`fmt`, a null of :data:`NULL_MEANS` in words."""
    v = flat.get(key)
    if v is None and key in flat and key.rsplit(".", 1)[-1] in NULL_MEANS:
        return NULL_MEANS[key.rsplit(".", 1)[-1]]
    return fmt(v)


def keys(flats: list[dict[str, Any]], levels: dict[str, dict]) -> list[str]:
    """The flattened keys of the table, in order: those with a value for some method (or a
    null that means something, :data:`NULL_MEANS`)."""
    def present(k: str) -> bool:
        meaningful_null = k.rsplit(".", 1)[-1] in NULL_MEANS
        return any(k in f and (f[k] is not None or meaningful_null) for f in flats)

    out = [k for k in KEYS if present(k)]
    for task in levels:
        for leaf in LEVEL_KEYS:
            k = f"levels.{task}.{leaf}"
            if not present(k):
                continue
            other = SHOW_IF_DIFFERENT.get(leaf)
            if other and all(f.get(k) == f.get(f"levels.{task}.{other}") or f.get(k) is None for f in flats):
                continue  # equal to the overall value (or never fully active): one row says it
            out.append(k)
    out += [f"timing.{k}" for k in TIMING_KEYS if present(f"timing.{k}")]
    return out


def label(key: str, levels: dict[str, dict]) -> str:
    """``levels.tcp.error_rms`` -> ``L2 tcp: error_rms``; timing and top metrics as they are (with a note)."""
    if key.startswith("levels."):
        task, leaf = key.split(".", 2)[1:]
        return f"L{levels.get(task, {}).get('level', '?')} {task}: {LABELS.get(leaf, leaf)}"
    if key.startswith("timing."):
        leaf = key.split(".", 1)[1]
        return f"timing.{LABELS.get(leaf, leaf)}"
    return LABELS.get(key, key)
