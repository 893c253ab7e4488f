"""Command-line options of ``nscli sweep``: ``--grid``, ``--set``, ``--vary`` (also the
grid entries of sweep files, which share the range syntax)."""

from __future__ import annotations

from typing import Any

from .design import Axis, SweepError, Variation
from .values import _RANGE, _isnum, _number, _split_top, dedupe, expand_range, parse_value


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
    return Axis(key, dedupe(values))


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
