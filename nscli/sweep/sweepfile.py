"""Sweep files (``sweep: 1``, README "Sweeps"): read and validated into a SweepDesign."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import did_you_mean, short
from ..loading import peek_yaml, read_yaml
from ..registry import default_methods
from .design import FIGURE_METRICS, Axis, CurveFigure, SweepDesign, SweepError
from .options import _grid_item, _variation
from .values import dedupe

SWEEP_SCHEMA = 1  # the `sweep:` version of sweep files
SWEEP_KEYS = {"sweep", "name", "description", "scenarios", "methods", "seeds", "seed", "set", "grid",
              "variations", "figures"}


def is_sweep_file(path: Path) -> bool:
    """A sweep file is a YAML mapping with a ``sweep:`` (schema) key; scenarios have ``schema:``."""
    raw = peek_yaml(path)
    return isinstance(raw, dict) and "sweep" in raw


def load_sweep_file(path: str | Path) -> SweepDesign:
    """Read a sweep file (format in README, "Sweeps"); scenario paths are relative to it."""
    path = Path(path)
    where = str(path)
    raw = read_yaml(path, SweepError, "sweep file")
    if not isinstance(raw, dict):
        raise SweepError(where, "", "must be a mapping with `sweep: 1` and `scenarios:`")
    for k in raw:
        if k not in SWEEP_KEYS:
            raise SweepError(where, str(k), f"unknown key; {did_you_mean(str(k), sorted(SWEEP_KEYS))}")
    schema = raw.get("sweep")
    if not isinstance(schema, int) or isinstance(schema, bool) or schema < 1:
        raise SweepError(where, "sweep", f"must be the integer {SWEEP_SCHEMA}, got {schema!r}")
    if schema > SWEEP_SCHEMA:
        raise SweepError(where, "sweep", f"version {schema} is newer than this nscli understands ({SWEEP_SCHEMA}); upgrade nscli")
    scen = raw.get("scenarios")
    if isinstance(scen, str):
        scen = [scen]
    if not isinstance(scen, list) or not scen or not all(isinstance(s, str) for s in scen):
        raise SweepError(where, "scenarios", "must be a list of scenario files (relative to the sweep file)")
    grid_raw = raw.get("grid") or {}
    if not isinstance(grid_raw, dict):
        raise SweepError(where, "grid", "must be a mapping KEY: [values] (or a range)")
    grid = []
    for key, spec in grid_raw.items():
        items = spec if isinstance(spec, list) else [spec]
        grid.append(Axis(str(key), dedupe(v for it in items for v in _grid_item(it, where, str(key)))))
    fixed_raw = raw.get("set") or {}
    if not isinstance(fixed_raw, dict):
        raise SweepError(where, "set", "must be a mapping KEY: value")
    for key, ok, what in (("variations", lambda x: isinstance(x, list), "a list of {key, uniform|gaussian}"),
                          ("methods", lambda x: isinstance(x, str) or (isinstance(x, list) and all(isinstance(m, str) for m in x)),
                           "a list of method names"),
                          ("seed", lambda x: isinstance(x, int) and not isinstance(x, bool), "an integer"),
                          ("figures", lambda x: isinstance(x, dict), "a mapping with `metrics` and/or `curves`")):
        if raw.get(key) is not None and not ok(raw[key]):
            raise SweepError(where, key, f"must be {what}, got {short(raw[key])}")
    figs_raw = raw.get("figures") or {}
    for key, what in (("metrics", "a list of metric names or patterns"), ("curves", "a list of {name, x, y, ...}")):
        v = figs_raw.get(key)
        if v is not None and not (isinstance(v, list) and (key == "curves" or all(isinstance(m, str) for m in v))):
            raise SweepError(where, f"figures.{key}", f"must be {what}, got {short(v)}")
    variations = []
    for i, v in enumerate(raw.get("variations") or []):
        if not isinstance(v, dict) or "key" not in v or len({"uniform", "gaussian"} & set(v)) != 1:
            raise SweepError(where, f"variations[{i}]", "must be {key: ..., uniform: [low, high]} or {key: ..., gaussian: std}")
        extra = set(v) - {"key", "uniform", "gaussian", "relative"}
        if extra:
            raise SweepError(where, f"variations[{i}]", f"unknown key(s) {sorted(extra)} (key, uniform, gaussian, relative)")
        dist = "uniform" if "uniform" in v else "gaussian"
        variations.append(_variation(str(v["key"]), dist, v[dist], bool(v.get("relative", False)), where))
    seeds = raw.get("seeds", 1)
    if isinstance(seeds, int) and not isinstance(seeds, bool) and seeds >= 1:
        seeds = list(range(seeds))
    if not isinstance(seeds, list) or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise SweepError(where, "seeds", f"must be a count >= 1 or a list of integers, got {raw.get('seeds')!r}")
    methods = raw.get("methods", default_methods())
    if isinstance(methods, str):
        methods = [m.strip() for m in methods.split(",")]
    figs = raw.get("figures") or {}
    if not isinstance(figs, dict) or set(figs) - {"metrics", "curves"}:
        raise SweepError(where, "figures", "must be a mapping with `metrics` and/or `curves`")
    curves = [_curve(c, where, i) for i, c in enumerate(figs.get("curves") or [])]
    for i, pattern in enumerate(figs.get("metrics") or []):
        _figure_metric(where, f"figures.metrics[{i}]", pattern)
    design = SweepDesign(
        name=str(raw.get("name") or path.stem),
        scenarios=tuple(path.parent / s for s in scen),
        grid=tuple(grid),
        methods=tuple(methods),
        seeds=tuple(seeds),
        base_seed=int(raw.get("seed", 0)),
        variations=tuple(variations),
        fixed=tuple((str(k), v) for k, v in fixed_raw.items()),
        figure_metrics=tuple(figs.get("metrics") or FIGURE_METRICS),
        curves=tuple(curves),
        description=str(raw.get("description") or ""),
        source=where,
    )
    design.check()
    return design


def _figure_metric(where: str, path: str, pattern: str) -> None:
    """A metric name or pattern of ``figures.metrics`` must be able to match a metric: its
    last part (``levels.*.z_min`` -> ``z_min``) a metric's name, or a pattern of names that
    matches one; ``method.*`` (a method's own metrics) and ``timing.*`` as in metrics.json.
    A typo would otherwise draw nothing, silently."""
    import fnmatch

    from ..check import DIRECTIONS, EVENT_METRICS, LEVEL_METRICS, TIMING, TOP_METRICS

    head, _, leaf = pattern.rpartition(".")
    if head.split(".")[0] == "method" and leaf:
        return  # a method's own metrics: their names are the method's
    names = set(TIMING) if head.split(".")[0] == "timing" else \
        (set(TOP_METRICS) | set(LEVEL_METRICS) | set(EVENT_METRICS) | set(DIRECTIONS)) - {"level", "kind", "index"}
    if leaf and any(fnmatch.fnmatchcase(n, leaf) for n in names):
        return
    raise SweepError(where, path, f"{pattern!r} names no metric; {did_you_mean(leaf or pattern, sorted(names))} "
                     "(a name like torque_jump_max, levels.<task>.<metric> or levels.*.<metric>)")


def _curve(c: Any, where: str, i: int) -> CurveFigure:
    p = f"figures.curves[{i}]"
    known = {"name", "x", "y", "slope", "where", "label", "title"}
    if not isinstance(c, dict) or not {"x", "y"} <= set(c) or set(c) - known:
        raise SweepError(where, p, f"must be a mapping with x, y and optionally {sorted(known - {'x', 'y'})}")
    y = c["y"] if isinstance(c["y"], list) else [c["y"]]
    w = c.get("where") or {}
    if not isinstance(w, dict):
        raise SweepError(where, f"{p}.where", "must be a mapping column: value (or list of values)")
    return CurveFigure(str(c.get("name") or f"curves{i}"), str(c["x"]), tuple(str(v) for v in y), bool(c.get("slope")),
                       tuple(w.items()), c.get("label"), str(c.get("title") or ""))
