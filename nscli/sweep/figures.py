"""Sweep figures: metric vs swept parameter per method, box plots, time-series curves."""

from __future__ import annotations

import io
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import results
from ..jobs import OK
from .design import CurveFigure, SweepDesign
from .storage import runs_dir
from .table import metric_columns
from .values import slug


def _save(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    results.atomic_write(path, buf.getvalue(), root=path.parent.parent)  # no link at figures/ or the file
    return path


#: units of the metrics (by the last part of the column) and of swept keys (by their last part)
UNITS = {
    "torque_jump_max": "Nm | N", "torque_max": "Nm | N", "torque_rate_max": "Nm/s | N/s",
    "projected_torque_rate_max": "Nm/s | N/s", "tau_mu_power_max": "W", "tau_mu_max": "Nm",
    "priority_leak_max": "units of x / s²", "priority_leak_max_full": "units of x / s²",
    "priority_leak_max_transition": "units of x / s²", "priority_leak_force_max": "N | Nm",
    "priority_leak_force_max_full": "N | Nm", "error_final": "m | rad", "error_max": "m | rad", "error_rms": "m | rad",
    "settling_time": "s", "time_fully_active": "s", "time_active": "s", "time_full": "s",
    "time_in_contact_zone": "s", "energy_final": "J", "z_min": "units of z", "z_max": "units of z",
    "min_distance": "m", "penetration_max": "m", "feasibility_ratio_min": "-",
    "step_time_us_median": "µs", "step_time_us_p99": "µs", "step_wall_us_median": "µs", "wall_time_s": "s",
    "loop_time_s": "s", "setup_time_s": "s", "realtime_factor": "-",
    # swept keys
    "stiffness": "N/m | Nm/rad", "damping": "Ns/m | Nms/rad", "n_max": "1 / units of z", "duration": "s",
    "dt": "s", "epsilon": "-", "start": "units of z", "full": "units of z",
}
COUNTS = {"torque_rate_violations", "torque_saturation_steps", "activation_switches", "contact_episodes", "steps"}


def metric_label(col: str) -> str:
    """``levels.wall.priority_leak_max`` -> ``wall: priority_leak_max [units of x / s²]``."""
    parts = col.split(".")
    leaf = parts[-1]
    name = f"{parts[1]}: {leaf}" if parts[0] == "levels" and len(parts) == 3 else col
    unit = "count" if leaf in COUNTS else UNITS.get(leaf)
    return f"{name} [{unit}]" if unit else name


def key_label(key: str) -> str:
    """A swept key path in words: ``tasks.wall.activation.n_max`` -> ``wall activation n_max [1 / units of z]``."""
    parts = key.split(".")
    if parts[0] == "tasks" and len(parts) > 2:
        parts = parts[1:]
    elif parts[0] in ("sim", "projector", "controller", "metrics") and len(parts) > 1:
        parts = parts[1:] if parts[0] != "projector" else parts
    unit = UNITS.get(parts[-1])
    return " ".join(parts) + (f" [{unit}]" if unit else "")


def _integer_ticks(ax: Any, col: str) -> None:
    """Whole-number ticks for counts (on a linear axis)."""
    from matplotlib.ticker import MaxNLocator

    if col.split(".")[-1] in COUNTS and ax.get_yscale() == "linear":
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))


def _log_ok(values: Iterable[float], ratio: float) -> bool:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    return v.size > 1 and bool(np.all(v > 0)) and v.max() / v.min() >= ratio


def _yscale(ax: Any, values: Iterable[float]) -> None:
    """Log when the values span two decades; symlog (linear below the smallest positive
    value) when some are zero, so that zeros stay visible."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    pos = v[v > 0]
    if v.size < 2 or np.any(v < 0) or pos.size < 2 or pos.max() / pos.min() < 100:
        return
    if pos.size == v.size:
        ax.set_yscale("log")
    else:  # 0..linthresh (a power of ten) as wide as one decade, so the 0 tick stands apart from the next
        # (matplotlib stretches the linear part by linscale / (1 - 1/base) decades)
        ax.set_yscale("symlog", linthresh=10.0 ** math.floor(math.log10(float(pos.min()))), linscale=0.9)
        ax.set_ylim(bottom=0.0)


def make_figures(table: pd.DataFrame, design: SweepDesign, root: Path,
                 processes: int = 1) -> tuple[list[Path], list[str]]:
    """figures/vs_<param>.png per numeric grid axis, figures/box.png, and the design's curves.

    ``processes`` > 1 draws them side by side: this process draws the first, each other
    process (forked from the local pool's forkserver, :func:`nscli.jobs.pool_context`) one
    of the rest; matplotlib takes ~0.6 s for a figure of eight panels, most of it laying
    out and drawing text. The files are the same either way (tests/test_sweep.py).
    """
    todo = figure_list(table, design)
    if processes > 1 and len(todo) > 1:
        done = _draw_side_by_side(todo, table, design, root, min(processes, len(todo)) - 1)
    else:
        done = [draw_figure(item, table, design, root) for item in todo]
    files = [path for path, _ in done if path is not None]
    return files, [w for _, warn in done for w in warn]


def _draw_side_by_side(todo: list, table: pd.DataFrame, design: SweepDesign, root: Path,
                       helpers: int) -> list[tuple[Path | None, list[str]]]:
    """The first figure here, the others in ``helpers`` processes; a figure whose process
    could not run (the pool broke, no process could start) is drawn here instead."""
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    from ..jobs import pool_context
    from ..jobs.worker import init_pool_worker

    try:
        ex = ProcessPoolExecutor(helpers, mp_context=pool_context(), initializer=init_pool_worker,
                                 initargs=(os.getpid(), ()))
        futs = [ex.submit(draw_figure, item, table, design, root) for item in todo[1:]]
    except (OSError, BrokenProcessPool):
        return [draw_figure(item, table, design, root) for item in todo]
    with ex:
        done = [draw_figure(todo[0], table, design, root)]
        for item, f in zip(todo[1:], futs, strict=True):
            try:
                done.append(f.result())
            except (OSError, BrokenProcessPool):
                done.append(draw_figure(item, table, design, root))
    return done


def preload() -> None:
    """Import matplotlib's figure and Agg canvas (~0.3 s; the sweep driver does it while its runs go)."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


def figure_list(table: pd.DataFrame, design: SweepDesign) -> list[tuple[str, Any]]:
    """The figures of :func:`make_figures`, each ("vs", grid key) | ("box", None) | ("curve", index)."""
    ok = table[table["status"] == OK]
    metrics = metric_columns(table, design.figure_metrics)
    methods = [m for m in design.methods if m in set(ok["method"])]
    out: list[tuple[str, Any]] = []
    if metrics and methods:
        out += [("vs", a.key) for a in design.grid if a.key in ok and pd.api.types.is_numeric_dtype(ok[a.key])
                and ok[a.key].nunique() > 1]
        out.append(("box", None))
    return out + [("curve", i) for i in range(len(design.curves))]


def draw_figure(item: tuple[str, Any], table: pd.DataFrame, design: SweepDesign,
                root: Path) -> tuple[Path | None, list[str]]:
    """Draw and write one figure of :func:`figure_list`: (its file or None, warnings)."""
    kind, what = item
    ok = table[table["status"] == OK]
    if kind == "curve":
        return _curve_figure(ok, design.curves[what], design, root)
    not_shown = int((table["status"] != OK).sum())
    metrics = metric_columns(table, design.figure_metrics)
    methods = [m for m in design.methods if m in set(ok["method"])]
    note = f" ({not_shown} diverged/failed runs not shown)" if not_shown else ""
    if kind == "vs":
        return _vs_figure(ok, design, what, metrics, methods, note, root), []
    return _box_figure(ok, design, metrics, methods, note, root), []


def _vs_figure(ok: pd.DataFrame, design: SweepDesign, p: str, metrics: list[str], methods: list[str], note: str,
               root: Path) -> Path:
    """Metrics vs grid key ``p`` per method: median line, min-max band."""
    from matplotlib.figure import Figure  # no pyplot: no global state, Agg canvas

    ncol = 2 if len(metrics) > 1 else 1
    nrow = math.ceil(len(metrics) / ncol)
    others = [a.key for a in design.grid if a.key != p and a.key in ok and ok[a.key].nunique() > 1]
    combos = ok[others].drop_duplicates().to_dict("records") if others else [{}]
    split = len(combos) * len(methods) <= 8
    fig = Figure(figsize=(6.4 * ncol, 3.2 * nrow + 0.6), layout="constrained")
    for i, mcol in enumerate(metrics):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        for m in methods:
            for combo in (combos if split else [{}]):
                sel = ok[ok["method"] == m]
                for k, v in combo.items():
                    sel = sel[sel[k] == v]
                g = sel.groupby(p)[mcol].agg(["median", "min", "max"]).dropna()
                if g.empty:
                    continue
                label = m + "".join(f", {k.split('.')[-1]}={v:g}" if isinstance(v, (int, float)) else f", {v}"
                                    for k, v in combo.items())
                (line,) = ax.plot(g.index, g["median"], marker="o", ms=3, label=label)
                if (g["max"] > g["min"]).any():
                    ax.fill_between(g.index, g["min"], g["max"], color=line.get_color(), alpha=0.2, lw=0)
        ax.set_xlabel(key_label(p))
        ax.set_ylabel(metric_label(mcol), fontsize=8)
        if _log_ok(ok[p], 10):
            ax.set_xscale("log")
        grid_values = sorted(ok[p].dropna().unique())
        if len(grid_values) <= 12:  # the swept values as ticks, in plain numbers
            ax.set_xticks(grid_values, [f"{v:g}" for v in grid_values])
            ax.xaxis.set_minor_formatter("")
        _yscale(ax, ok[mcol])
        _integer_ticks(ax, mcol)
        ax.grid(True, alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    seeds = ok["seed"].nunique() if "seed" in ok else 1
    spread = ("seeds" if seeds > 1 else "") if split else \
        ("seeds and the other swept parameters" if seeds > 1 else "the other swept parameters")
    how = f"median, band: min-max over {spread}" if spread else "one run per point"
    fig.suptitle(f"{design.name}: metrics vs {key_label(p)} ({how}){note}", fontsize=10)
    return _save(fig, root / "figures" / f"vs_{slug(p)}.png")


def _box_figure(ok: pd.DataFrame, design: SweepDesign, metrics: list[str], methods: list[str], note: str,
                root: Path) -> Path:
    """The distribution of each metric per method."""
    from matplotlib.figure import Figure

    ncol = 2 if len(metrics) > 1 else 1
    nrow = math.ceil(len(metrics) / ncol)
    fig = Figure(figsize=(4.2 * ncol, 3.0 * nrow + 0.6), layout="constrained")
    for i, mcol in enumerate(metrics):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        data = [ok.loc[ok["method"] == m, mcol].dropna().to_numpy(dtype=float) for m in methods]
        ax.boxplot(data, tick_labels=methods)
        ax.set_title(metric_label(mcol), fontsize=8)
        _yscale(ax, np.concatenate(data) if data else [])
        _integer_ticks(ax, mcol)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"{design.name}: distribution per method over {len(ok)} runs{note}", fontsize=10)
    return _save(fig, root / "figures" / "box.png")


def _curve_figure(ok: pd.DataFrame, cv: CurveFigure, design: SweepDesign, root: Path) -> tuple[Path | None, list[str]]:
    from matplotlib.figure import Figure

    sel = ok
    for k, v in cv.where:
        if k not in sel:
            return None, [f"figure {cv.name}: no column {k!r} in the table"]
        sel = sel[sel[k].isin(v if isinstance(v, list) else [v])]
    if sel.empty:
        return None, [f"figure {cv.name}: no finished run matches {dict(cv.where)}"]
    label = cv.label or next((a.key for a in design.grid if a.key in sel and sel[a.key].nunique() > 1), "run_id")
    fig = Figure(figsize=(6.4, 3.0 * (len(cv.y) * (2 if cv.slope else 1)) + 0.6), layout="constrained")
    nrow = len(cv.y) * (2 if cv.slope else 1)
    warnings: list[str] = []
    axs = [fig.add_subplot(nrow, 1, i + 1) for i in range(nrow)]
    for _, row in sel.sort_values(label).iterrows():
        try:
            ts = pd.read_parquet(runs_dir(root) / row["run_id"] / "timeseries.parquet", columns=[cv.x, *cv.y])
        except Exception as exc:  # noqa: BLE001 - a missing column or file is reported, not fatal
            warnings.append(f"figure {cv.name}: {row['run_id']}: {exc}")
            continue
        x = ts[cv.x].to_numpy(float)
        for j, ycol in enumerate(cv.y):
            y = ts[ycol].to_numpy(float)
            xu, idx = np.unique(x, return_index=True)
            yu = y[idx]
            lab = f"{label.split('.')[-1]} = {row[label]:g}" if isinstance(row[label], (int, float)) else str(row[label])
            ax = axs[j * (2 if cv.slope else 1)]
            ax.plot(xu, yu, label=lab)
            ax.set_ylabel(ycol)
            if cv.slope and xu.size > 2:
                xs = np.linspace(xu[0], xu[-1], 600)
                dy = np.gradient(np.interp(xs, xu, yu), xs)
                axs[j * 2 + 1].plot(xs, dy, label=f"{lab}: max |d/dx| = {np.max(np.abs(dy)):.3g}")
                axs[j * 2 + 1].set_ylabel(f"d {ycol} / d {cv.x}")
    for ax in axs:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axs[-1].set_xlabel(cv.x)
    fig.suptitle(cv.title or f"{design.name}: {', '.join(cv.y)} vs {cv.x}", fontsize=10)
    return _save(fig, root / "figures" / f"{slug(cv.name)}.png"), warnings
