"""What a sweep is: scenario files, grid axes, methods, seeds, variations, figures."""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import NscliError, did_you_mean
from ..jobs import METHOD_KEY
from ..registry import default_methods
from ..registry import methods as _methods

FIGURE_METRICS = ("torque_jump_max", "projected_torque_rate_max", "torque_rate_violations",
                  "levels.*.priority_leak_max", "levels.*.activation_switches", "levels.*.error_final")


class SweepError(NscliError):
    """A sweep design is invalid: ``where`` names the file or option, ``path`` the entry."""

    def __init__(self, where: str, path: str, message: str) -> None:
        self.where, self.path, self.message = where, path, message
        super().__init__(f"{where}: {path}: {message}" if path else f"{where}: {message}")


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
    methods: tuple[str, ...] = field(default_factory=lambda: tuple(default_methods()))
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
        bad = [m for m in self.methods if m not in _methods()]
        if bad or not self.methods:
            raise SweepError(where, "methods", f"{bad or self.methods!r}: {did_you_mean(str(bad[0]) if bad else '', _methods())}")
        keys = [a.key for a in self.grid]
        for a in self.grid:
            if a.key == METHOD_KEY:
                raise SweepError(where, "grid", f"sweep methods with --methods (or `methods:`), not {METHOD_KEY}")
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
