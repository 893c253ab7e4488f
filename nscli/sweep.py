"""Parameter sweeps: grids and seeded variations of scenarios, run anywhere, kept run by run.

A :class:`SweepDesign` (from ``nscli sweep`` options or a sweep file) names scenario
files, a grid of key paths (the :func:`nscli.scenario.set_key` syntax: ``projector.damping``,
``tasks.0.activation.n_max``, ``tasks.wall.activation.n_max``), methods, seeds, fixed
overrides and random variations of numeric keys. :func:`plan` expands it into the
cartesian product of :class:`RunSpec` records, each with a **stable run id** derived from
everything that determines the run (the parsed scenario file, the overrides in the order
they are applied, the seed): the same run has the same id in every invocation, whatever
the engine, so a sweep that was interrupted, killed or extended skips what it finished.

:func:`execute` runs one spec (pure: it reads no file and writes nothing; it returns the
``metrics.json`` document and the ``timeseries.parquet`` bytes), so it can run in this
process, in a local process pool or on any Dask distributed worker that has nscli
installed. The driver (:func:`run_sweep`) writes each outcome as soon as it arrives:
``OUT/<sweep>/runs/<run-id>/timeseries.parquet``, ``metrics.json`` (as
:func:`nscli.results.write_run` writes them, atomically) and last ``run.json`` (the sweep
record: parameters, status ``ok | diverged | failed``, reason). A run counts as finished
once its ``run.json`` exists. A run whose overrides are invalid (``ScenarioError``) or that
raises is recorded as ``failed`` with its reason; one that diverges as ``diverged`` with
its metrics; the sweep goes on. A run lost to the infrastructure (a worker process died)
is not recorded, so the next invocation runs it.

:func:`collect` builds one tidy table (one row per run: parameters, status, flattened
metrics such as ``levels.wall.priority_leak_max``, ``timing.*``), written as
``table.parquet`` and ``table.csv``; :func:`make_figures` draws metric vs. swept parameter
per method (median line, min-max band over seeds) and box plots per method.
"""

from __future__ import annotations

import copy
import fnmatch
import hashlib
import io
import itertools
import json
import math
import multiprocessing as mp
import os
import re
import signal
import socket
import time
import uuid
import zlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from . import results
from .errors import NscliError, did_you_mean, short
from .loading import parse_yaml, peek_yaml, read_yaml
from .metrics import flatten
from .projectors import METHODS
from .scenario import get_key

SWEEP_SCHEMA = 1  # the `sweep:` version of sweep files
RECORD_SCHEMA = 1  # run.json
OK, DIVERGED, FAILED = "ok", "diverged", "failed"
RECORD = "run.json"
DEFAULT_OUT = Path("results") / "sweeps"
FIGURE_METRICS = ("torque_jump_max", "projected_torque_rate_max", "torque_rate_violations",
                  "levels.*.priority_leak_max", "levels.*.activation_switches", "levels.*.error_final")
ID_COLUMNS = ("run_id", "scenario", "method", "seed")
SWEEP_KEYS = {"sweep", "name", "description", "scenarios", "methods", "seeds", "seed", "set", "grid",
              "variations", "figures"}


class SweepError(NscliError):
    """A sweep design is invalid: ``where`` names the file or option, ``path`` the entry."""

    def __init__(self, where: str, path: str, message: str) -> None:
        self.where, self.path, self.message = where, path, message
        super().__init__(f"{where}: {path}: {message}" if path else f"{where}: {message}")


# --------------------------------------------------------------------------- values


#: values of one range, and runs of one sweep (checked before anything is planned)
MAX_RANGE = 10_000
MAX_RUNS = 100_000
_RANGE = re.compile(r"^\s*([-+.0-9eE]+)\s*:\s*([-+.0-9eE]+)\s*:\s*([0-9]+)\s*(?::\s*(lin|log)\s*)?$")


def parse_value(text: str) -> Any:
    """One value of an option, as YAML (``0.05`` -> float, ``[1, 2]`` -> list, ``dls`` -> str)."""
    return parse_yaml(text, "value", lambda _f, _p, msg: SweepError("value", short(text, 40), msg))


def _number(text: str) -> int | float:
    v = parse_value(text)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(text)
    return v


def expand_range(start: float, stop: float, num: int, log: bool = False) -> list[int | float]:
    """``num`` values from ``start`` to ``stop`` inclusive, evenly (``log``: geometrically) spaced.

    Integers when ``start``, ``stop`` and the step are integers; otherwise floats rounded
    to 12 significant digits (so ``0:0.3:4`` gives 0.1, not 0.30000000000000004 / 3).
    """
    if num < 1:
        raise ValueError("num must be >= 1")
    if num > MAX_RANGE:
        raise ValueError(f"num = {num}: a range has at most {MAX_RANGE} values")
    if num == 1:
        return [start]
    if log:
        if start <= 0 or stop <= 0:
            raise ValueError("a log range needs start > 0 and stop > 0")
        vals = np.geomspace(start, stop, num)
    else:
        if all(isinstance(x, int) for x in (start, stop)) and (stop - start) % (num - 1) == 0:
            step = (stop - start) // (num - 1)
            return [int(start + i * step) for i in range(num)]
        vals = np.linspace(start, stop, num)
    return [float(f"{v:.12g}") for v in vals]


def _split_top(text: str) -> list[str]:
    """Split on commas outside brackets and quotes (``[1,2],[3,4]`` -> two items)."""
    items, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    items.append("".join(cur))
    return [s.strip() for s in items]


def _dedupe(values: Iterable[Any]) -> tuple[Any, ...]:
    seen: dict[str, Any] = {}
    for v in values:
        seen.setdefault(_canon(v), v)
    return tuple(seen.values())


def _canon(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


# --------------------------------------------------------------------------- design


@dataclass(frozen=True)
class Axis:
    """One swept key path and its values (grid axes combine as a cartesian product)."""

    key: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Variation:
    """A seeded random perturbation of a numeric key (scalar or list, elementwise).

    ``uniform``: an offset drawn from U(a, b); ``gaussian``: from N(a, b^2) (mean a, std b).
    ``relative``: the offset is a fraction of the nominal value (x (1 + offset)). The
    generator is seeded by (base seed, run seed, key), so every method and grid point of
    one seed sees the same perturbation (common random numbers).
    """

    key: str
    dist: str  # uniform | gaussian
    a: float
    b: float
    relative: bool = False

    def sample(self, nominal: Any, base_seed: int, seed: int) -> Any:
        rng = np.random.default_rng(np.random.SeedSequence([base_seed, seed, zlib.crc32(self.key.encode())]))
        vec = isinstance(nominal, list)
        x = nominal if vec else [nominal]
        if not x or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x):
            raise ValueError(f"cannot perturb {self.key}: its value {nominal!r} is not a number or a list of numbers")
        n = len(x)
        d = rng.uniform(self.a, self.b, n) if self.dist == "uniform" else rng.normal(self.a, self.b, n)
        out = [float(v * (1.0 + dv)) if self.relative else float(v + dv) for v, dv in zip(x, d, strict=True)]
        return out if vec else out[0]


@dataclass(frozen=True)
class CurveFigure:
    """Time series of selected runs overlaid: ``y`` columns against ``x`` (e.g. ``n_des.wall``
    vs ``z.wall``), with ``slope`` a second panel of dy/dx; ``where`` filters table rows
    (column -> value or list of values); ``label`` names the column that labels lines."""

    name: str
    x: str
    y: tuple[str, ...]
    slope: bool = False
    where: tuple[tuple[str, Any], ...] = ()
    label: str | None = None
    title: str = ""


@dataclass(frozen=True)
class SweepDesign:
    name: str
    scenarios: tuple[Path, ...]
    grid: tuple[Axis, ...] = ()
    methods: tuple[str, ...] = tuple(METHODS)
    seeds: tuple[int, ...] = (0,)
    base_seed: int = 0
    variations: tuple[Variation, ...] = ()
    fixed: tuple[tuple[str, Any], ...] = ()  # `set`: overrides of every run
    figure_metrics: tuple[str, ...] = FIGURE_METRICS  # names or fnmatch patterns
    curves: tuple[CurveFigure, ...] = ()
    description: str = ""
    source: str | None = None  # the sweep file, if any

    def check(self) -> None:
        where = self.source or "sweep"
        if not self.scenarios:
            raise SweepError(where, "scenarios", "give at least one scenario file")
        bad = [m for m in self.methods if m not in METHODS]
        if bad or not self.methods:
            raise SweepError(where, "methods", f"{bad or self.methods!r}: {did_you_mean(str(bad[0]) if bad else '', METHODS)}")
        keys = [a.key for a in self.grid]
        for a in self.grid:
            if a.key == "projector.method":
                raise SweepError(where, "grid", "sweep methods with --methods (or `methods:`), not projector.method")
            if not a.values:
                raise SweepError(where, f"grid.{a.key}", "has no values")
        dup = {k for k in keys if keys.count(k) > 1}
        if dup:
            raise SweepError(where, "grid", f"key(s) given twice: {sorted(dup)}")
        if len(self.seeds) > 1 and not self.variations:
            raise SweepError(where, "seeds", f"{len(self.seeds)} seeds without variations would repeat identical runs "
                             "(the simulation is deterministic); add variations or use one seed")
        if len(set(self.seeds)) != len(self.seeds) or any(s < 0 for s in self.seeds):
            raise SweepError(where, "seeds", f"must be distinct integers >= 0, got {list(self.seeds)}")


def parse_grid_option(text: str, where: str = "--grid") -> Axis:
    """``KEY=V1,V2,...`` where each V is a YAML value or a range ``start:stop:num[:log]``."""
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key or not rest.strip():
        raise SweepError(where, text, "expected KEY=V1,V2,... or KEY=start:stop:num")
    values: list[Any] = []
    for item in _split_top(rest):
        if not item:
            raise SweepError(where, text, "empty value (two commas in a row?)")
        values += _grid_item(item, where, key)
    return Axis(key, _dedupe(values))


def _grid_item(item: Any, where: str, key: str) -> list[Any]:
    if isinstance(item, str):
        m = _RANGE.match(item)
        if m:
            try:
                return expand_range(_number(m[1]), _number(m[2]), int(m[3]), m[4] == "log")
            except ValueError as exc:
                raise SweepError(where, f"grid.{key}", f"bad range {item!r}: {exc}") from None
        return [parse_value(item)] if where.startswith("--") else [item]
    if isinstance(item, dict) and set(item) >= {"start", "stop", "num"}:
        extra = set(item) - {"start", "stop", "num", "log"}
        if extra:
            raise SweepError(where, f"grid.{key}", f"unknown key(s) {sorted(extra)} in a range (start, stop, num, log)")
        try:
            return expand_range(item["start"], item["stop"], int(item["num"]), bool(item.get("log", False)))
        except (TypeError, ValueError) as exc:
            raise SweepError(where, f"grid.{key}", f"bad range {item!r}: {exc}") from None
    return [item]


def parse_set_option(text: str, where: str = "--set") -> tuple[str, Any]:
    key, sep, rest = text.partition("=")
    if not sep or not key.strip():
        raise SweepError(where, text, "expected KEY=VALUE")
    return key.strip(), parse_value(rest)


def parse_vary_option(text: str, where: str = "--vary") -> Variation:
    """``KEY=uniform:LO:HI`` or ``KEY=gaussian:STD`` or ``KEY=gaussian:MEAN:STD`` (absolute offsets)."""
    key, sep, rest = text.partition("=")
    parts = [p.strip() for p in rest.split(":")]
    try:
        if not sep or not key.strip():
            raise ValueError
        if parts[0] == "uniform" and len(parts) == 3:
            return _variation(key.strip(), "uniform", [_number(parts[1]), _number(parts[2])], False, where)
        if parts[0] == "gaussian" and len(parts) in (2, 3):
            nums = [_number(p) for p in parts[1:]]
            return _variation(key.strip(), "gaussian", nums if len(nums) == 2 else nums[0], False, where)
    except ValueError:
        pass
    raise SweepError(where, text, "expected KEY=uniform:LO:HI, KEY=gaussian:STD or KEY=gaussian:MEAN:STD")


def _variation(key: str, dist: str, spec: Any, relative: bool, where: str) -> Variation:
    path = f"variations.{key}"
    if dist == "uniform":
        if not (isinstance(spec, list) and len(spec) == 2 and all(_isnum(v) for v in spec)) or spec[1] < spec[0]:
            raise SweepError(where, path, f"uniform needs [low, high] with low <= high, got {spec!r}")
        return Variation(key, "uniform", float(spec[0]), float(spec[1]), relative)
    mean, std = (0.0, spec) if _isnum(spec) else (tuple(spec) if isinstance(spec, list) and len(spec) == 2 else (None, None))
    if not (_isnum(mean) and _isnum(std)) or std < 0:
        raise SweepError(where, path, f"gaussian needs STD or [MEAN, STD] with STD >= 0, got {spec!r}")
    return Variation(key, "gaussian", float(mean), float(std), relative)


def _isnum(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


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
        grid.append(Axis(str(key), _dedupe(v for it in items for v in _grid_item(it, where, str(key)))))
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
    figs = raw.get("figures") or {}
    for key, what in (("metrics", "a list of metric names or patterns"), ("curves", "a list of {name, x, y, ...}")):
        v = figs.get(key)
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
    methods = raw.get("methods", list(METHODS))
    if isinstance(methods, str):
        methods = [m.strip() for m in methods.split(",")]
    figs = raw.get("figures") or {}
    if not isinstance(figs, dict) or set(figs) - {"metrics", "curves"}:
        raise SweepError(where, "figures", "must be a mapping with `metrics` and/or `curves`")
    curves = [_curve(c, where, i) for i, c in enumerate(figs.get("curves") or [])]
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


# --------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep; everything a worker needs, nothing read from disk there."""

    run_id: str
    scenario: str  # the scenario's name
    file: str  # the scenario file (as given; names it in error messages)
    raw: dict  # the scenario file as parsed (nominal)
    method: str
    seed: int
    params: dict  # grid key -> value
    perturbed: dict  # variation key -> sampled value
    overrides: tuple[tuple[str, Any], ...]  # applied in order with set_key
    error: str | None = None  # planning failed (e.g. a variation's key does not exist): recorded as failed


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", s).strip("_") or "run"


def make_run_id(scenario: str, raw: dict, method: str, overrides: Sequence[tuple[str, Any]], seed: int) -> str:
    """``<scenario>-<method>-s<seed>-<12 hex>``; the hash covers the parsed scenario file,
    the overrides in application order (method and sampled perturbations included) and the seed."""
    h = hashlib.sha256(_canon({"scenario": raw, "overrides": [list(o) for o in overrides], "seed": seed}).encode())
    return f"{_slug(scenario)}-{method}-s{seed}-{h.hexdigest()[:12]}"


def plan(design: SweepDesign) -> list[RunSpec]:
    """Expand ``design``: scenarios x grid (cartesian, in grid order) x methods x seeds."""
    from .errors import ScenarioError
    from .scenario import set_key

    design.check()
    total = len(design.scenarios) * len(design.methods) * len(design.seeds) * math.prod(len(a.values) for a in design.grid)
    if total > MAX_RUNS:
        raise SweepError("sweep", "grid", f"{total} runs (scenarios x grid x methods x seeds); a sweep has at most "
                         f"{MAX_RUNS}")
    specs: dict[str, RunSpec] = {}
    grid_keys = {a.key for a in design.grid}
    fixed = sorted(((k, v) for k, v in dict(design.fixed).items() if k not in grid_keys), key=lambda kv: kv[0])
    for path in design.scenarios:
        raw = read_yaml(path, ScenarioError, "scenario file")
        if not isinstance(raw, dict):
            raise ScenarioError(str(path), "", "must be a mapping (a scenario file)")
        name = str(raw.get("name") or Path(path).stem)
        resolved_cache: dict[str, Any] = {}
        for combo in itertools.product(*(a.values for a in design.grid)):
            params = {a.key: v for a, v in zip(design.grid, combo, strict=True)}
            base = fixed + sorted(params.items(), key=lambda kv: kv[0])
            for method in design.methods:
                for seed in design.seeds:
                    overrides = [*base, ("projector.method", method)]
                    perturbed: dict[str, Any] = {}
                    error = None
                    if design.variations:
                        try:
                            applied = raw
                            for k, v in overrides:
                                applied = set_key(applied, k, v, str(path))
                            for var in design.variations:
                                nominal = _nominal(applied, var.key, str(path), resolved_cache)
                                perturbed[var.key] = var.sample(nominal, design.base_seed, seed)
                        except (NscliError, KeyError, ValueError) as exc:
                            error = str(exc) if not isinstance(exc, KeyError) else \
                                f"{path}: {exc.args[0]}: no such key to perturb"
                    overrides += sorted(perturbed.items(), key=lambda kv: kv[0])
                    rid = make_run_id(name, raw, method, overrides, seed)
                    specs.setdefault(rid, RunSpec(rid, name, str(path), raw, method, seed, params, perturbed,
                                                  tuple(overrides), error))
    return list(specs.values())


def _nominal(applied: dict, key: str, file: str, cache: dict[str, Any]) -> Any:
    """The value a variation perturbs: from the file, else the default the loader fills in."""
    try:
        return copy.deepcopy(get_key(applied, key))
    except KeyError:
        pass
    from .scenario import load_dict

    ck = _canon(applied)
    if ck not in cache:
        cache[ck] = load_dict(applied, file, base=Path(file).parent).resolved
    return copy.deepcopy(get_key(cache[ck], key))


# --------------------------------------------------------------------------- execution


@dataclass(frozen=True)
class Outcome:
    """What a worker returns for one run (the driver writes it)."""

    run_id: str
    status: str  # ok | diverged | failed
    reason: str | None
    wall_s: float  # load + simulation + serialization in the worker [s]
    doc: dict | None  # metrics.json (results.summary)
    timeseries: bytes | None  # timeseries.parquet
    worker: str


@dataclass(frozen=True)
class Lost:
    """A run the infrastructure lost (worker died, pool broken): not recorded, retried next time."""

    run_id: str
    reason: str


def execute(spec: RunSpec) -> Outcome:
    """Run one spec; never raises for a bad scenario or a failing simulation."""
    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    if spec.error:
        return Outcome(spec.run_id, FAILED, spec.error, 0.0, None, None, worker)
    try:
        from .runner import simulate
        from .scenario import load_dict, set_key

        raw: Any = spec.raw
        for k, v in spec.overrides:
            raw = set_key(raw, k, v, spec.file)
        sc = load_dict(raw, spec.file, base=Path(spec.file).parent)
        res = simulate(sc)
        doc, parquet = results.render_run(res, git=False)  # the main process records its revision
    except NscliError as exc:
        return Outcome(spec.run_id, FAILED, str(exc), time.perf_counter() - t0, None, None, worker)
    except Exception as exc:  # noqa: BLE001 - recorded with its reason; the sweep goes on
        return Outcome(spec.run_id, FAILED, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0, None, None, worker)
    status = DIVERGED if res.diverged else OK
    return Outcome(spec.run_id, status, res.diverged_reason if res.diverged else None, time.perf_counter() - t0,
                   doc, parquet, worker)


class Engine(Protocol):
    name: str

    def run(self, specs: Sequence[RunSpec]) -> Iterator[tuple[RunSpec, Outcome | Lost]]:
        """Yield each spec with its outcome as it completes (any order)."""
        ...


class SerialEngine:
    """In this process, one run after the other (``--workers 1``)."""

    name = "serial"

    def run(self, specs: Sequence[RunSpec]) -> Iterator[tuple[RunSpec, Outcome | Lost]]:
        for s in specs:
            yield s, execute(s)


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle


class PoolEngine:
    """A local process pool (forkserver, preloaded with nscli), one task per run."""

    name = "pool"

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def run(self, specs: Sequence[RunSpec]) -> Iterator[tuple[RunSpec, Outcome | Lost]]:
        if not specs:
            return
        if "forkserver" in mp.get_all_start_methods():
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(["nscli.sweep", "nscli.runner", "nscli.scenario", "nscli.results"])
        else:  # pragma: no cover - not Linux
            ctx = mp.get_context("spawn")
        ex = ProcessPoolExecutor(max_workers=min(self.workers, len(specs)), mp_context=ctx, initializer=_worker_init)
        complete = False
        try:
            futs = {ex.submit(execute, s): s for s in specs}
            for f in as_completed(futs):
                s = futs[f]
                try:
                    out: Outcome | Lost = f.result()
                except Exception as exc:  # noqa: BLE001 - BrokenProcessPool and the like
                    out = Lost(s.run_id, f"{type(exc).__name__}: {exc}")
                yield s, out
            complete = True
        finally:  # interrupted: drop what has not started; a running run is lost, not recorded
            ex.shutdown(wait=complete, cancel_futures=not complete)


class DaskEngine:
    """An existing Dask distributed cluster (``distributed.Client(address)``), one task per run.

    The workers need nscli installed (same version); they read no file: the scenario
    travels inside the spec and the results come back to this process, which writes them.
    """

    name = "dask"

    def __init__(self, address: str, timeout: float = 20.0) -> None:
        self.address = address
        self.timeout = timeout

    def run(self, specs: Sequence[RunSpec]) -> Iterator[tuple[RunSpec, Outcome | Lost]]:
        try:
            from distributed import Client
            from distributed import as_completed as dask_completed
        except ImportError:
            raise SweepError("--scheduler", self.address,
                             "needs Dask distributed: pip install 'nscli[sweep]'") from None
        if not specs:
            return
        try:
            client = Client(self.address, set_as_default=False, timeout=self.timeout)
        except (OSError, TimeoutError) as exc:
            raise SweepError("--scheduler", self.address, f"cannot reach the Dask scheduler: {exc}") from None
        futures: list = []
        try:
            by_key = {f"nscli-sweep-{s.run_id}": s for s in specs}
            futures = client.map(execute, list(specs), key=list(by_key), pure=False)
            for f in dask_completed(futures, loop=client.loop):
                s = by_key[f.key]
                try:
                    out: Outcome | Lost = f.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker, CancelledError, ...
                    out = Lost(s.run_id, f"{type(exc).__name__}: {exc}")
                f.release()
                yield s, out
        finally:
            try:
                client.cancel([f for f in futures if not f.done()])
            finally:
                client.close()


# --------------------------------------------------------------------------- driver


def sweep_root(out: Path, design: SweepDesign) -> Path:
    """``OUT/<sweep>/``: the folder of one sweep."""
    return Path(out) / _slug(design.name)


def runs_dir(root: Path) -> Path:
    return root / "runs"


def read_record(run_dir: Path) -> dict | None:
    """The run.json of a finished run, or None (absent, unreadable or incomplete)."""
    try:
        rec = json.loads((run_dir / RECORD).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("status") not in (OK, DIVERGED, FAILED):
        return None
    if rec["status"] != FAILED and not (run_dir / "metrics.json").is_file():
        return None
    return rec


def write_outcome(root: Path, sweep: str, spec: RunSpec, out: Outcome, engine: str,
                  git_revision: str | None = None) -> dict:
    """Write one run atomically: timeseries.parquet, metrics.json, then run.json (the marker)."""
    d = runs_dir(root) / spec.run_id
    d.mkdir(parents=True, exist_ok=True)
    for stale in d.glob(".*.tmp"):  # left by a killed attempt
        stale.unlink(missing_ok=True)
    (d / RECORD).unlink(missing_ok=True)
    if out.doc is not None and out.timeseries is not None:
        doc = dict(out.doc)
        doc["git_revision"] = git_revision  # of the scenario's checkout here, not on a remote worker
        results.write_rendered(d, doc, out.timeseries)
    else:
        for f in ("timeseries.parquet", "metrics.json"):
            (d / f).unlink(missing_ok=True)
    rec = {
        "record_schema": RECORD_SCHEMA,
        "run_id": spec.run_id,
        "sweep": sweep,
        "scenario": spec.scenario,
        "scenario_file": spec.file,
        "method": spec.method,
        "seed": spec.seed,
        "params": spec.params,
        "perturbed": spec.perturbed,
        "overrides": [list(o) for o in spec.overrides],
        "status": out.status,
        "reason": out.reason,
        "wall_s": out.wall_s,
        "engine": engine,
        "worker": out.worker,
        "finished": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "attempt": uuid.uuid4().hex,
    }
    results.atomic_write(d / RECORD, (json.dumps(rec, indent=2, default=str) + "\n").encode())
    return rec


@dataclass
class Progress:
    """Counts of one invocation (``skipped``: finished before it started)."""

    planned: int = 0
    skipped: int = 0
    todo: int = 0
    ok: int = 0
    diverged: int = 0
    failed: int = 0
    lost: int = 0
    lost_reasons: list[str] = field(default_factory=list)

    @property
    def done(self) -> int:
        return self.ok + self.diverged + self.failed


@dataclass(frozen=True)
class SweepResult:
    root: Path
    progress: Progress
    table: pd.DataFrame  # every finished run of the plan, in plan order
    files: tuple[Path, ...]  # table.parquet, table.csv, figures
    wall_s: float
    warnings: tuple[str, ...] = ()


def run_sweep(design: SweepDesign, out: Path, engine: Engine, *, retry_failed: bool = False,
              figures: bool = True, on_start: Callable[[Progress], None] | None = None,
              on_result: Callable[[Progress, RunSpec, Outcome | Lost], None] | None = None) -> SweepResult:
    """Plan, skip what is finished, run the rest on ``engine``, write each run as it completes,
    then the table and the figures. An interruption (KeyboardInterrupt) propagates after the
    finished runs are on disk."""
    t0 = time.perf_counter()
    specs = plan(design)
    root = sweep_root(out, design)
    rdir = runs_dir(root)
    prog = Progress(planned=len(specs))
    todo = []
    for s in specs:
        rec = read_record(rdir / s.run_id)
        if rec is None or (retry_failed and rec["status"] == FAILED):
            todo.append(s)
    prog.skipped, prog.todo = len(specs) - len(todo), len(todo)
    results.atomic_write(root / "sweep.json", (json.dumps(_design_doc(design, specs), indent=2, default=str) + "\n").encode())
    revs: dict[str, str | None] = {}
    if on_start:
        on_start(prog)
    it = engine.run(todo)
    try:
        for spec, outcome in it:
            if isinstance(outcome, Lost):
                prog.lost += 1
                prog.lost_reasons.append(outcome.reason)
            else:
                folder = str(Path(spec.file).resolve().parent)
                if folder not in revs:
                    revs[folder] = results.git_revision(Path(folder))
                write_outcome(root, design.name, spec, outcome, engine.name, revs[folder])
                setattr(prog, outcome.status, getattr(prog, outcome.status) + 1)
            if on_result:
                on_result(prog, spec, outcome)
    finally:
        close = getattr(it, "close", None)
        if close:
            close()
    table = collect(root, specs)
    files = list(write_table(table, root))
    warnings: list[str] = []
    if figures and len(table):
        figs, warnings = make_figures(table, design, root)
        files += figs
    return SweepResult(root, prog, table, tuple(files), time.perf_counter() - t0, tuple(warnings))


def _design_doc(design: SweepDesign, specs: list[RunSpec]) -> dict:
    return {
        "sweep_schema": SWEEP_SCHEMA,
        "name": design.name,
        "description": design.description,
        "source": design.source,
        "scenarios": [str(p) for p in design.scenarios],
        "methods": list(design.methods),
        "seeds": list(design.seeds),
        "seed": design.base_seed,
        "set": [list(o) for o in design.fixed],
        "grid": {a.key: list(a.values) for a in design.grid},
        "variations": [vars(v) for v in design.variations],
        "runs": [s.run_id for s in specs],
        "written": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


# --------------------------------------------------------------------------- table


def _param_columns(values: dict[str, Any], suffix: str = "") -> dict[str, Any]:
    """Scalars as they are; a list of scalars as ``key.0``, ``key.1``, ... (set_key paths)."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        if isinstance(v, list) and all(not isinstance(x, (list, dict)) for x in v):
            for i, x in enumerate(v):
                out[f"{k}.{i}{suffix}"] = x
        elif isinstance(v, (list, dict)):
            out[k + suffix] = _canon(v)
        else:
            out[k + suffix] = v
    return out


def collect(root: Path, specs: Sequence[RunSpec]) -> pd.DataFrame:
    """One row per finished run of ``specs`` (plan order): ids, parameters, status, metrics, timing."""
    rows = []
    grid_keys = {k for s in specs for k in s.params}
    for s in specs:
        d = runs_dir(root) / s.run_id
        rec = read_record(d)
        if rec is None:
            continue
        row: dict[str, Any] = {"run_id": s.run_id, "scenario": s.scenario, "method": s.method, "seed": s.seed}
        row.update(_param_columns(s.params))
        for k, v in s.perturbed.items():  # named like the key, unless that is a grid column already
            row.update(_param_columns({k: v}, " (perturbed)" if k in grid_keys else ""))
        row["status"], row["reason"] = rec["status"], rec.get("reason")
        if rec["status"] != FAILED:
            try:
                doc = json.loads((d / "metrics.json").read_text())
            except (OSError, ValueError):
                doc = {}
            row.update(flatten(doc.get("metrics", {})))
            row.update(flatten(doc.get("timing", {}), "timing."))
        row["wall_s"] = rec.get("wall_s")
        rows.append(row)
    frame = pd.DataFrame(rows)
    if len(frame):
        tail = [c for c in frame.columns if c.startswith("timing.")] + ["wall_s"]
        frame = frame[[c for c in frame.columns if c not in tail] + tail]
    return frame


def _parquet_safe(frame: pd.DataFrame) -> pd.DataFrame:
    """Object columns of mixed types (a parameter that is 1 here and 'a' there) as strings."""
    out = frame.copy()
    for c in out.columns:
        if out[c].dtype == object:
            kinds = {type(v) for v in out[c] if v is not None and not (isinstance(v, float) and math.isnan(v))}
            if len(kinds) > 1:
                out[c] = [None if v is None else str(v) for v in out[c]]
    return out


def write_table(table: pd.DataFrame, root: Path) -> tuple[Path, Path]:
    buf = io.BytesIO()
    _parquet_safe(table).to_parquet(buf, index=False)
    pq, csv = root / "table.parquet", root / "table.csv"
    results.atomic_write(pq, buf.getvalue())
    results.atomic_write(csv, table.to_csv(index=False).encode())
    return pq, csv


def metric_columns(table: pd.DataFrame, patterns: Iterable[str]) -> list[str]:
    """Numeric columns matching ``patterns`` (names or fnmatch patterns), in pattern order."""
    ok = table[table["status"] == OK] if "status" in table else table
    out: list[str] = []
    for p in patterns:
        for c in table.columns:
            if c not in out and fnmatch.fnmatchcase(c, p) and pd.api.types.is_numeric_dtype(table[c]) \
                    and not pd.api.types.is_bool_dtype(table[c]) and ok[c].notna().any():
                out.append(c)
    return out


# --------------------------------------------------------------------------- figures


def _save(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    results.atomic_write(path, buf.getvalue())
    return path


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
    else:
        ax.set_yscale("symlog", linthresh=float(pos.min()))
        ax.set_ylim(bottom=0.0)


def make_figures(table: pd.DataFrame, design: SweepDesign, root: Path) -> tuple[list[Path], list[str]]:
    """figures/vs_<param>.png per numeric grid axis, figures/box.png, and the design's curves."""
    from matplotlib.figure import Figure  # no pyplot: no global state, Agg canvas

    fdir = root / "figures"
    files: list[Path] = []
    warnings: list[str] = []
    ok = table[table["status"] == OK]
    not_shown = int((table["status"] != OK).sum())
    metrics = metric_columns(table, design.figure_metrics)
    methods = [m for m in design.methods if m in set(ok["method"])]
    axes = [a.key for a in design.grid if a.key in ok and pd.api.types.is_numeric_dtype(ok[a.key])
            and ok[a.key].nunique() > 1]
    note = f" ({not_shown} diverged/failed runs not shown)" if not_shown else ""
    if metrics and methods:
        ncol = 2 if len(metrics) > 1 else 1
        nrow = math.ceil(len(metrics) / ncol)
        for p in axes:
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
                ax.set_xlabel(p)
                ax.set_ylabel(mcol, fontsize=8)
                if _log_ok(ok[p], 10):
                    ax.set_xscale("log")
                _yscale(ax, ok[mcol])
                ax.grid(True, alpha=0.3)
                if i == 0:
                    ax.legend(fontsize=7)
            spread = "seeds" if split else "seeds and the other swept parameters"
            fig.suptitle(f"{design.name}: metrics vs {p} (median, band: min-max over {spread}){note}", fontsize=10)
            files.append(_save(fig, fdir / f"vs_{_slug(p)}.png"))
        fig = Figure(figsize=(4.2 * ncol, 3.0 * nrow + 0.6), layout="constrained")
        for i, mcol in enumerate(metrics):
            ax = fig.add_subplot(nrow, ncol, i + 1)
            data = [ok.loc[ok["method"] == m, mcol].dropna().to_numpy(dtype=float) for m in methods]
            ax.boxplot(data, tick_labels=methods)
            ax.set_title(mcol, fontsize=8)
            _yscale(ax, np.concatenate(data) if data else [])
            ax.grid(True, axis="y", alpha=0.3)
        fig.suptitle(f"{design.name}: distribution per method over {len(ok)} runs{note}", fontsize=10)
        files.append(_save(fig, fdir / "box.png"))
    for cv in design.curves:
        path, warn = _curve_figure(ok, cv, design, root)
        files += [path] if path else []
        warnings += warn
    return files, warnings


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
    return _save(fig, root / "figures" / f"{_slug(cv.name)}.png"), warnings


def with_options(design: SweepDesign, *, grid: Sequence[Axis] = (), fixed: Sequence[tuple[str, Any]] = (),
                 variations: Sequence[Variation] = (), methods: Sequence[str] | None = None,
                 seeds: int | None = None, base_seed: int | None = None, name: str | None = None) -> SweepDesign:
    """``design`` with command-line options on top (a --grid key replaces the file's axis)."""
    keys = {a.key for a in grid}
    new = replace(
        design,
        grid=tuple(a for a in design.grid if a.key not in keys) + tuple(grid),
        fixed=tuple(design.fixed) + tuple(fixed),
        variations=tuple(v for v in design.variations if v.key not in {x.key for x in variations}) + tuple(variations),
        methods=tuple(methods) if methods else design.methods,
        seeds=tuple(range(seeds)) if seeds else design.seeds,
        base_seed=design.base_seed if base_seed is None else base_seed,
        name=name or design.name,
    )
    new.check()
    return new


__all__ = [
    "Axis", "CurveFigure", "DaskEngine", "Engine", "Lost", "Outcome", "PoolEngine", "Progress", "RunSpec",
    "SerialEngine", "SweepDesign", "SweepError", "SweepResult", "Variation", "collect", "execute", "expand_range",
    "get_key", "is_sweep_file", "load_sweep_file", "make_figures", "make_run_id", "parse_grid_option",
    "parse_set_option", "parse_value", "parse_vary_option", "plan", "read_record", "run_sweep", "sweep_root", "with_options",
    "write_outcome", "write_table",
]
