"""Terminal output: compact tables of metrics (the HTML page of ``nscli report`` is :mod:`nscli.report_page`)."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table

from .. import comparison
from ..comparison import fmt

HEADLINE = [
    ("torque_jump_max", "Nm"),
    ("torque_rate_violations", ""),
    ("projected_torque_rate_max", "Nm/s"),
    ("feasibility_ratio_min", ""),
    ("tau_mu_power_max", "W"),
    ("contact_steps", ""),  # the plant's contacts: only in runs with physical obstacles
    ("contact_force_max", "N"),
    ("contact_impulse", "N s"),
]
LEVEL_KEYS = [
    ("priority_leak_max", "m/s^2"),
    ("priority_leak_max_full", "m/s^2"),
    ("priority_leak_force_max_full", "N"),
    ("error_final", ""),
    ("settling_time", "s"),
    ("activation_switches", ""),
    ("z_min", ""),
    ("z_max", ""),
]




def console() -> Console:
    """Rich console of stdout: COLUMNS honoured, no wrapping off a terminal, quiet on a
    closed pipe (:mod:`nscli.cli.streams`)."""
    from . import streams

    return streams.console()


def run_table(doc: dict[str, Any]) -> Table:
    m = doc["metrics"]
    tm = doc["timing"]
    title = f"{doc['scenario']} - {doc['method']}"
    if m.get("diverged"):
        title += f"  [DIVERGED at t = {m['diverged_at']:.3f} s: {m['diverged_reason']}]"
    t = Table(title=title, title_justify="left")
    t.add_column("metric")
    t.add_column("value", justify="right")
    for key, unit in HEADLINE:
        if key in m:
            t.add_row(f"{key} [{unit}]" if unit else key, fmt(m[key]))
    for name, lv in m["levels"].items():
        for key, unit in LEVEL_KEYS:
            if key in lv:
                t.add_row(f"L{lv['level']} {name}: {key}" + (f" [{unit}]" if unit else ""), fmt(lv[key]))
    t.add_row("step_time_us_median", fmt(tm["step_time_us_median"]))
    t.add_row("realtime_factor (dt / median step)", fmt(tm["realtime_factor"]))
    if "loop_time_s" in tm:
        t.add_row("wall time: setup + loop [s]", f"{fmt(tm['setup_time_s'])} + {fmt(tm['loop_time_s'])}")
    return t


def compare_table(scenario: str, methods: list[str], flat: dict[str, dict[str, Any]], keys: list[str],
                  labels: dict[str, str] | None = None) -> Table:
    t = Table(title=f"{scenario}: methods side by side (ratio to {methods[0]})", title_justify="left")
    t.add_column("metric")
    for m in methods:
        t.add_column(m, justify="right")
    base = methods[0]
    na = False
    for key in keys:
        row = [(labels or {}).get(key, key)]
        b = flat[base].get(key)
        for m in methods:
            text = comparison.cell(key, flat[m])
            r = comparison.ratio(key, flat[m].get(key), b) if m != base else None
            if r is not None:
                text += f" ({r})"
                na |= r == comparison.NA
            row.append(text)
        t.add_row(*row)
    if na:
        t.caption, t.caption_justify = comparison.NA_NOTE, "left"
    return t
