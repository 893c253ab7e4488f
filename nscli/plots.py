"""Paper-style figures of runs (matplotlib, Agg canvas: no display, no pyplot state).

For the runs of one scenario (one or several methods), :func:`plot_runs` writes PNG and
SVG files of

* ``activation``: a(z) = 1 - N_des(z) of every constraint with the shaped curve and the
  recorded samples (Dietrich et al. 2012, Fig. 3);
* ``torques``: commanded torque per joint over time, one panel per run stacked
  (continuous vs. discontinuous: 2012, Fig. 7);
* ``leak``: the lower levels' torque seen in the direction of each higher level,
  |J_i^{+T} sum_{l>i} tau_l| (2012, Fig. 6), beside the acceleration it causes there,
  |J_i M^{-1} sum_{l>i} tau_l|;
* ``errors``: task error per regular level (2013, Fig. 3 / 6);
* ``energies``: S_i = T_i + V_i per regular level (2013, Fig. 7).

:func:`plot_comparison` writes the figure of ``nscli compare``: torques per method and
bars of the headline metrics. Shaded bands in the time plots: a constraint partly active
(light) and fully active (dark).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .recording.data import Level, RunData, flatten

METHOD_COLORS = {"continuous": "#1f5fbf", "discontinuous": "#d6452a", "dls": "#2a9d4b"}
FALLBACK = ["#7b3fa0", "#c98a00", "#00838f", "#6d4c41", "#ad1457"]
MARKERS = ("o", "s", "^", "D", "v")
FORMATS = ("png", "svg")
LOG_DECADES = 1e-14  # log-scale panels show at most 14 decades below the largest value
DPI = 150


def _figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, out_dir: Path, stem: str, root: Path | None = None, what: str = "--out") -> list[Path]:
    """``<stem>.png`` and ``.svg`` in ``out_dir``, each atomically (:func:`nscli.writing.atomic_write`;
    ``root``: the folder the user named, no link allowed between it and the files)."""
    import io

    from .writing import atomic_write

    paths = []
    for ext in FORMATS:
        p = out_dir / f"{stem}.{ext}"
        buf = io.BytesIO()
        fig.savefig(buf, dpi=DPI, format=ext, metadata={"Software": "nscli"} if ext == "png" else None)
        atomic_write(p, buf.getvalue(), root=root, what=what)
        paths.append(p)
    return paths


def run_labels(runs: list[RunData]) -> list[str]:
    """The method of each run; its folder's parent too where methods repeat."""
    ms = [r.method for r in runs]
    return [m if ms.count(m) == 1 else f"{m} ({_where(r)})" for m, r in zip(ms, runs, strict=False)]


def _where(r: RunData) -> str:
    return str((r.doc or {}).get("created", "")) or r.name


def run_colors(runs: list[RunData]) -> list[str]:
    out, k = [], 0
    used: set[str] = set()
    for r in runs:
        c = METHOD_COLORS.get(r.method)
        if c is None or c in used:
            c = FALLBACK[k % len(FALLBACK)]
            k += 1
        used.add(c)
        out.append(c)
    return out


def _joint_colors(n: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return [cmap(k % 10) for k in range(n)]


def _shade_activation(ax, run: RunData) -> None:
    """Bands where any constraint is partly (light) or fully (darker) active."""
    if not run.constraints or len(run.t) < 2:
        return
    a = np.max(np.stack([run.gate[:, lv.index] for lv in run.constraints], axis=1), axis=1)
    for mask, alpha in ((a > 0.0) & (a < 1.0), 0.10), ((a >= 1.0), 0.22):
        for t0, t1 in _spans(run.t, mask):
            ax.axvspan(t0, t1, color="0.45", alpha=alpha, lw=0)


def _mark_events(ax, run: RunData) -> None:
    """Schedule events (dynamic hierarchies): their windows as hatched bands, labelled."""
    events = ((run.doc or {}).get("metrics") or {}).get("events") or []
    for e in events:
        if e.get("at") is None:  # a triggered event that never happened
            continue
        t0, t1 = float(e["at"]), float(e["at"]) + float(e.get("over") or 0.0)
        if t1 > t0 and run.method == "continuous":
            ax.axvspan(t0, t1, facecolor="none", edgecolor="tab:purple", hatch="//", lw=0, alpha=0.5)
        ax.axvline(t0, color="tab:purple", lw=0.8, ls="--")
        ax.annotate(f"{e['kind']} {'/'.join(e.get('tasks', []))}", (t0, 1.0), xycoords=("data", "axes fraction"),
                    fontsize=7, color="tab:purple", rotation=90, va="top", ha="right")


def _spans(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    if not mask.any():
        return []
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[s]), float(t[e]) + dt) for s, e in zip(starts, ends, strict=False)]


def _shade_note(runs: list[RunData]) -> str:
    return "  (shaded: a constraint partly / fully active)" if any(r.constraints for r in runs) else ""


def _title(runs: list[RunData], what: str) -> str:
    return f"{runs[0].name}: {what}"


# --- figures --------------------------------------------------------------------------

def fig_activation(runs: list[RunData]):
    """a(z) and N_des(z) of each constraint, shaped curve and recorded samples (2012, Fig. 3)."""
    first = runs[0]
    cons = first.constraints
    if not cons:
        return None
    fig = _figure(5.2 * len(cons), 4.0)
    axes = fig.subplots(1, len(cons), squeeze=False)[0]
    labels, colors = run_labels(runs), run_colors(runs)
    for ax, lv in zip(axes, cons, strict=False):
        act = lv.activation
        assert act is not None  # a constraint's level
        w = abs(act.width)
        zs = np.concatenate([r.z[:, lv.index] for r in runs])
        zs = zs[np.isfinite(zs)]
        # the transition and the recorded samples on its active side; the far inactive side is cut
        if act.full > act.start:
            lo, hi = act.start - 1.0 * w, max([act.full] + ([float(zs.max())] if zs.size else [])) + 0.5 * w
        else:
            lo, hi = min([act.full] + ([float(zs.min())] if zs.size else [])) - 0.5 * w, act.start + 1.0 * w
        grid = np.linspace(lo, hi, 600)
        a = np.array([act.value(float(z)) for z in grid])
        ax.plot(grid, a, color="k", lw=2.0, label=f"a(z), {act.shape}, N'_max = {act.n_max:.3g}")
        ax.plot(grid, 1.0 - a, color="k", lw=1.2, ls="--", label="N_des(z) = 1 - a(z)")
        for k, (r, lab, c) in enumerate(zip(runs, labels, colors, strict=False)):
            z, g = r.z[:, lv.index], r.gate[:, lv.index]
            ok = np.isfinite(z) & (z >= lo) & (z <= hi)
            step = max(1, int(ok.sum() // 400))
            ax.plot(z[ok][::step], g[ok][::step], ls="none", marker=MARKERS[k % len(MARKERS)], ms=4 + 1.5 * k,
                    mfc="none", mew=1.0, color=c, alpha=0.75, label=f"{lab}: recorded a")
        ax.axvline(act.start, color="0.45", lw=0.9, ls=":", label=f"start z = {act.start:.3g} (a = 0)")
        ax.axvline(act.full, color="0.45", lw=0.9, ls="-.", label=f"full z = {act.full:.3g} (a = 1)")
        ax.set_xlim(lo, hi)
        unit = f" [{lv.unit}]" if lv.unit and lv.unit != "-" else " [-]"
        ax.set_xlabel(f"activation variable z of {lv.name} ({lv.kind}){unit}")
        ax.set_ylabel("activation a, N_des [-]")
        ax.set_ylim(-0.05, 1.12)
        ax.set_title(f"{lv.label}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7.5, loc="center left" if act.width > 0 else "center right", framealpha=0.9)
    fig.suptitle(_title(runs, "constraint activation vs. z (cf. 2012 Fig. 3)"))
    return fig


def fig_torques(runs: list[RunData]):
    """Commanded torque per joint over time, one panel per run (2012, Fig. 7)."""
    fig = _figure(9.0, 1.0 + 2.4 * len(runs))
    axes = fig.subplots(len(runs), 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    for ax, r, lab in zip(axes, runs, run_labels(runs), strict=False):
        _shade_activation(ax, r)
        _mark_events(ax, r)
        for k, (j, c) in enumerate(zip(r.joints, _joint_colors(len(r.joints)), strict=False)):
            ax.plot(r.t, r.tau[:, k], color=c, lw=1.2, label=j)
        jump = (r.doc or {}).get("metrics", {}).get("torque_jump_max")
        note = f"max |Δτ| per step = {jump:.3g} {r.torque_unit}" if isinstance(jump, (int, float)) else ""
        ax.set_title(f"{lab}", fontsize=10, loc="left")
        if note:
            ax.set_title(note, fontsize=9, loc="right", color="0.3")
        ax.set_ylabel(f"τ [{r.torque_unit}]")
        ax.grid(alpha=0.3)
        ax.legend(title="joint", fontsize=7, title_fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0),
                  borderaxespad=0.0, ncol=1 if len(r.joints) <= 8 else 2)  # beside the panel, never over the curves
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(_title(runs, "commanded joint torques (cf. 2012 Fig. 7)" + _shade_note(runs)))
    return fig


def _leak_levels(first: RunData) -> list[Level]:
    """Levels that have lower levels below them (constraints first, they are the 2012 case)."""
    lowest = max((x.level for x in first.levels), default=0)
    lv = [x for x in first.levels if x.level < lowest]
    return sorted(lv, key=lambda x: (not x.constraint, x.index))


def fig_leak(runs: list[RunData]):
    """Lower-level torque in the direction of each higher level and the acceleration it causes (2012, Fig. 6)."""
    first = runs[0]
    levels = _leak_levels(first)
    if not levels:
        return None
    fig = _figure(11.0, 1.0 + 2.5 * len(levels))
    axes = fig.subplots(len(levels), 2, sharex=True, squeeze=False)
    labels, colors = run_labels(runs), run_colors(runs)
    for row, lv in zip(axes, levels, strict=False):
        for r, lab, c in zip(runs, labels, colors, strict=False):
            row[0].plot(r.t, r.leak_force[:, lv.index], color=c, lw=1.2, label=lab)
            row[1].plot(r.t, r.leak_acc[:, lv.index], color=c, lw=1.2, label=lab)
        if lv.constraint:  # the level's own activation, on a twin axis
            for ax in row:
                tw = ax.twinx()
                for r, c in zip(runs, colors, strict=False):
                    tw.plot(r.t, r.gate[:, lv.index], color=c, lw=0.9, ls=":", alpha=0.8)
                tw.set_ylim(-0.05, 1.6)
                tw.set_ylabel(f"activation a of {lv.name} (dotted) [-]", fontsize=8, color="0.35")
                tw.tick_params(labelsize=7, colors="0.35")
        fu = lv.force_unit if lv.force_unit and lv.force_unit != "-" else "force units of z"
        xu = lv.unit if lv.unit and lv.unit != "-" else "units of z"
        row[0].set_ylabel(f"{lv.label}\n|J⁺ᵀ Σ_(l>{lv.level}) τ_l| [{fu}]")
        row[1].set_ylabel(f"|J M⁻¹ Σ_(l>{lv.level}) τ_l| [{xu}/s²]")
        for ax in row:
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="best")
    axes[0, 0].set_title("lower-level torque in the level's direction (2012 Fig. 6)", fontsize=10)
    axes[0, 1].set_title("acceleration it causes on the level (priority leak)", fontsize=10)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    fig.suptitle(_title(runs, "what the lower levels do to the higher ones"))
    return fig


def _per_regular(runs: list[RunData], ylabel: str, values, title: str, unit_of):
    """One row per regular level: linear scale (as in the papers) beside log scale (convergence)."""
    first = runs[0]
    levels = first.regular
    if not levels:
        return None
    fig = _figure(12.0, 1.2 + 2.2 * len(levels))
    axes = fig.subplots(len(levels), 2, sharex=True, squeeze=False)
    labels, colors = run_labels(runs), run_colors(runs)
    for row, lv in zip(axes, levels, strict=False):
        top = 0.0
        for r, lab, c in zip(runs, labels, colors, strict=False):
            y = values(r)[:, lv.index]
            row[0].plot(r.t, y, color=c, lw=1.3, label=lab)
            pos = np.where(y > 0, y, np.nan)
            if np.isfinite(pos).any():
                row[1].semilogy(r.t, pos, color=c, lw=1.1, label=lab)
                top = max(top, float(np.nanmax(pos)))
        if top > 0:
            row[1].set_ylim(bottom=max(row[1].get_ylim()[0], top * LOG_DECADES), top=top * 3)
        row[0].set_ylabel(f"{lv.label}\n{ylabel} [{unit_of(lv)}]")
        for ax in row:
            _mark_events(ax, runs[0])
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="best")
    axes[0, 0].set_title("linear scale", fontsize=10)
    axes[0, 1].set_title("log scale (at most 14 decades)", fontsize=10)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    fig.suptitle(_title(runs, title))
    return fig


def fig_errors(runs: list[RunData]):
    """Task error per regular level (2013, Fig. 3 / 6)."""
    return _per_regular(runs, "‖x - x_d‖", lambda r: r.error, "task errors per level (cf. 2013 Fig. 3, 6)",
                        lambda lv: lv.unit)


def fig_energies(runs: list[RunData]):
    """S_i = T_i + V_i per regular level (2013, Fig. 7)."""
    return _per_regular(runs, "S_i = T_i + V_i", lambda r: r.energy,
                        "level energies (cf. 2013 Fig. 7, eq. (26), (28))", lambda lv: "J")


FIGURES = {"activation": fig_activation, "torques": fig_torques, "leak": fig_leak, "errors": fig_errors,
           "energies": fig_energies}


def plot_runs(runs: list[RunData], out_dir: Path, only: list[str] | None = None, root: Path | None = None,
              what: str = "--out") -> list[Path]:
    """Write the figures of the runs of one scenario into ``out_dir``; returns the files.
    ``root``/``what``: as for :func:`nscli.writing.atomic_write`."""
    names = {r.name for r in runs}
    if len(names) != 1:
        raise ValueError(f"runs of one scenario only, got {sorted(names)}")
    out: list[Path] = []
    for stem, make in FIGURES.items():
        if only and stem not in only:
            continue
        fig = make(runs)
        if fig is not None:
            out += _save(fig, Path(out_dir), stem, root, what)
    return out


# --- comparison ------------------------------------------------------------------------------

def _comparison_bars(first: RunData) -> list[tuple[str, str, str]]:
    """(flattened metric key, label, unit) shown as bars."""
    bars = [("torque_jump_max", "max torque jump per step", first.torque_unit),
            ("projected_torque_rate_max", "max projected torque rate", f"{first.torque_unit}/s")]
    lowest = max((lv.level for lv in first.levels), default=0)
    top = next((lv for lv in first.levels if lv.level < lowest), None)
    if top is not None:
        xu = top.unit if top.unit and top.unit != "-" else "units of z"
        bars.append((f"levels.{top.name}.priority_leak_max", f"{top.label}: priority leak max", f"{xu}/s²"))
    reg = first.regular
    if reg:
        lv = reg[-1]
        bars.append((f"levels.{lv.name}.error_rms", f"{lv.label}: error rms", lv.unit))
    bars.append(("timing.step_time_us_median", "controller step (median)", "µs"))
    return bars


def fig_comparison(runs: list[RunData]):
    """Commanded torques per method (stacked) beside bars of the headline metrics."""
    first = runs[0]
    bars = _comparison_bars(first)
    fig = _figure(14.0, max(1.2 + 2.3 * len(runs), 1.0 + 1.6 * len(bars)))
    left, right = fig.subfigures(1, 2, width_ratios=[2.2, 1.0])
    tax = left.subplots(len(runs), 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    labels, colors = run_labels(runs), run_colors(runs)
    for ax, r, lab in zip(tax, runs, labels, strict=False):
        _shade_activation(ax, r)
        _mark_events(ax, r)
        for k, (j, c) in enumerate(zip(r.joints, _joint_colors(len(r.joints)), strict=False)):
            ax.plot(r.t, r.tau[:, k], color=c, lw=1.1, label=j)
        ax.set_title(lab, fontsize=10, loc="left")
        ax.set_ylabel(f"τ [{r.torque_unit}]")
        ax.grid(alpha=0.3)
        ax.legend(title="joint", fontsize=7, title_fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0),
                  borderaxespad=0.0, ncol=1 if len(r.joints) <= 8 else 2)  # beside the panel, never over the curves
    tax[-1].set_xlabel("time t [s]")
    left.suptitle("commanded joint torques" + _shade_note(runs), fontsize=11)
    bax = right.subplots(len(bars), 1, squeeze=False)[:, 0]
    flat = []
    for r in runs:
        doc = r.doc or {}
        f = flatten(doc.get("metrics", {}))
        f.update({f"timing.{k}": v for k, v in doc.get("timing", {}).items()})
        flat.append(f)
    for ax, (key, label, unit) in zip(bax, bars, strict=False):
        vals = [f.get(key) for f in flat]
        y = np.arange(len(runs))
        v = np.array([float(x) if isinstance(x, (int, float)) and x is not None else np.nan for x in vals])
        ax.barh(y, np.nan_to_num(v), color=colors, height=0.6)
        ax.set_yticks(y, labels, fontsize=8)
        ax.invert_yaxis()
        top = np.nanmax(v) if np.isfinite(v).any() else 1.0
        for yy, x in zip(y, v, strict=False):
            ax.text((0.0 if not np.isfinite(x) else x) + 0.01 * (top or 1.0), yy,
                    "n/a" if not np.isfinite(x) else f"{x:.3g}", va="center", fontsize=8)
        ax.set_xlim(0, 1.25 * (top if top and np.isfinite(top) and top > 0 else 1.0))
        ax.set_title(f"{label} [{unit}]" if unit else label, fontsize=9)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))  # no overlapping long tick labels
        ax.grid(axis="x", alpha=0.3)
    right.suptitle("metrics", fontsize=11)
    fig.suptitle(_title(runs, "methods compared"), fontsize=12)
    return fig


def plot_comparison(runs: list[RunData], out_dir: Path, stem: str = "comparison", root: Path | None = None) -> list[Path]:
    return _save(fig_comparison(runs), Path(out_dir), stem, root)
