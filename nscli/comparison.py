"""Which metrics a method comparison shows, and their labels (``nscli compare``'s table,
the tables of ``nscli report``).

Levels are labelled by their level number (shared levels repeat it, as in
``metrics.json``). The overall priority leak of a level is dominated by steps where it
is inactive or in transition; where the fully-active leak differs, both rows show,
labelled ("all steps" / "fully active").
"""

from __future__ import annotations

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


def keys(flats: list[dict[str, Any]], levels: dict[str, dict]) -> list[str]:
    """The flattened keys of the table, in order, present for some method."""
    def present(k: str) -> bool:
        return any(k in f for f in flats)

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
