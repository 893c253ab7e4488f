"""The sweep table: one row per finished run (parameters, status, flattened metrics)."""

from __future__ import annotations

import fnmatch
import io
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from .. import results
from ..jobs import FAILED, OK
from ..metrics import flatten
from .plan import RunSpec
from .storage import read_record, runs_dir
from .values import canon

ID_COLUMNS = ("run_id", "scenario", "method", "seed")


def _param_columns(values: dict[str, Any], suffix: str = "") -> dict[str, Any]:
    """Scalars as they are; a list of scalars as ``key.0``, ``key.1``, ... (set_key paths)."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        if isinstance(v, list) and all(not isinstance(x, (list, dict)) for x in v):
            for i, x in enumerate(v):
                out[f"{k}.{i}{suffix}"] = x
        elif isinstance(v, (list, dict)):
            out[k + suffix] = canon(v)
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
    results.atomic_write(pq, buf.getvalue(), root=root)
    results.atomic_write(csv, table.to_csv(index=False).encode(), root=root)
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
