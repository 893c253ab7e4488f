"""Baselines of ``nscli check``: ``<baselines>/<run>/<method>.json``, read, validated, written."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import short
from ..metrics import flatten
from .suite import BASELINE_SCHEMA, BaselineError, RunSpec

# --------------------------------------------------------------------------- baselines


def read_baseline(path: Path, spec: RunSpec | None = None) -> dict[str, Any]:
    """A baseline document; :class:`BaselineError` with what to do if it is unusable."""
    from ..results import RESULT_SCHEMA

    fix = "create it with `nscli check --update` (and commit it)"
    if not path.exists():
        what = f" for {spec.key}" if spec else ""
        raise BaselineError(path, f"no baseline{what}; {fix}")
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise BaselineError(path, f"cannot read the baseline: {exc.strerror or exc}") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BaselineError(path, f"corrupt baseline (not JSON: {exc}); recreate it with `nscli check --update`") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("metrics"), dict):
        raise BaselineError(path, "corrupt baseline (no `metrics` mapping); recreate it with `nscli check --update`")
    schema = doc.get("baseline_schema")
    if not isinstance(schema, int) or isinstance(schema, bool) or schema < 1:
        raise BaselineError(path, f"corrupt baseline (baseline_schema {schema!r}, expected {BASELINE_SCHEMA}); "
                            "recreate it with `nscli check --update`")
    if schema > BASELINE_SCHEMA:
        raise BaselineError(path, f"written by a newer nscli ({doc.get('nscli_version', '?')}): baseline_schema "
                            f"{schema} > {BASELINE_SCHEMA}, which this nscli ({__version__}) understands; "
                            "upgrade nscli to compare against it")
    rs = doc.get("result_schema", RESULT_SCHEMA)
    if isinstance(rs, int) and rs > RESULT_SCHEMA:
        raise BaselineError(path, f"its metrics are of result_schema {rs} > {RESULT_SCHEMA}; upgrade nscli")
    for key in ("libraries", "host", "resolved_scenario", "timing"):
        if key in doc and not isinstance(doc[key], dict):
            raise BaselineError(path, f"corrupt baseline (`{key}` is {type(doc[key]).__name__}, not a mapping); "
                                "recreate it with `nscli check --update`")
    if spec is not None and doc.get("method") not in (None, spec.method):
        raise BaselineError(path, f"holds method {doc.get('method')!r}, expected {spec.method!r}; "
                            "recreate it with `nscli check --update`")
    return doc


def _value_ok(v: Any) -> bool:
    if isinstance(v, float):
        return math.isfinite(v)
    if isinstance(v, list):
        return all(isinstance(x, (str, int)) and not isinstance(x, bool) for x in v)
    return v is None or isinstance(v, (bool, int, str))


def _prefixes(key: str) -> list[str]:
    parts = key.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def corrupt_values(path: Path, base: dict[str, Any], now: dict[str, Any] | None = None, limit: int = 4) -> str | None:
    """Why the values inside a baseline cannot be compared (a number that is text, NaN, a
    list where a number belongs), or None. Such a baseline is reported by file (exit 1),
    not as a regression."""
    bv = values_of(base)
    nv = values_of(now) if now is not None else {}
    bad = []
    for k, v in bv.items():
        if not _value_ok(v):
            bad.append(f"{k} = {short(v, 30)}")
        elif k in nv and _number(nv[k]) and not (v is None or _number(v)):
            bad.append(f"{k} = {short(v, 30)} (a number belongs there)")
        elif k in nv and isinstance(nv[k], bool) and not (v is None or isinstance(v, bool)):
            bad.append(f"{k} = {short(v, 30)} (true or false belongs there)")
        elif k not in nv and any(p in nv for p in _prefixes(k)):
            bad.append(f"{next(p for p in _prefixes(k) if p in nv)} is a mapping (a value belongs there)")
    if not bad:
        return None
    more = f" (+{len(bad) - limit} more)" if len(bad) > limit else ""
    return (f"{path}: corrupt baseline: {', '.join(bad[:limit])}{more}; recreate it with `nscli check --update` "
            "(or restore it from version control)")


def baseline_document(spec: RunSpec, doc: dict[str, Any], suite_file: Path) -> dict[str, Any]:
    """The file stored for a run: its summary with the baseline schema and suite entry."""
    out = {"baseline_schema": BASELINE_SCHEMA, "run": spec.id, "suite": suite_file.name,
           "set": {k: v for k, v in spec.overrides}}
    out.update(doc)
    return out


def values_of(doc: dict[str, Any]) -> dict[str, Any]:
    """Flattened ``metrics`` and ``timing.*`` of a summary or baseline document."""
    v = flatten(doc.get("metrics") or {})
    v.update(flatten(doc.get("timing") or {}, "timing."))
    return v


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)
