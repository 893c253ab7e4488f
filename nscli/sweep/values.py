"""Values of sweep options and files: YAML scalars, ranges, canonical forms.

Option values and sweep files are read by :mod:`nscli.loading` (YAML 1.2 scalars: ``1e-3``
is a float, ``2:20:10`` a range string, not a base-60 integer). :func:`canonical` is the form a value takes in a
run id and in the run: a float with an integral value is that integer (``5.0`` -> ``5``),
so that ``n_max=5`` and ``n_max=5.0``, or a range that happens to hit 1.0, name the same
run.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..errors import short
from ..loading import parse_yaml
from .design import SweepError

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
    items: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""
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


def canonical(value: Any) -> Any:
    """The canonical form of a value in run ids and runs: a float with an integral value
    (below 2^53) is that integer (``5.0`` -> ``5``, ``-0.0`` -> ``0``), recursively in lists
    and mappings; everything else as it is. The scenario reads both as the same number."""
    if isinstance(value, float) and math.isfinite(value) and value.is_integer() and abs(value) < 2.0**53:
        return int(value)
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if isinstance(value, dict):
        return {k: canonical(v) for k, v in value.items()}
    return value


def dedupe(values: Iterable[Any]) -> tuple[Any, ...]:
    """Canonical values, each once (first occurrence kept: ``5, 5.0, 2`` -> ``5, 2``)."""
    seen: dict[str, Any] = {}
    for v in values:
        v = canonical(v)
        seen.setdefault(canon(v), v)
    return tuple(seen.values())


def canon(obj: Any) -> str:
    """A value as canonical JSON text (sorted keys, no spaces): what run ids hash."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def _isnum(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", s).strip("_") or "run"
