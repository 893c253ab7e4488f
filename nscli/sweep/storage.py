"""A sweep on disk: ``OUT/<sweep>/runs/<run-id>/`` with ``run.json`` written last."""

from __future__ import annotations

import json
import uuid
from datetime import datetime, timezone
from pathlib import Path

from .. import results
from ..jobs import DIVERGED, FAILED, OK, Outcome
from ..writing import check_links
from .design import SweepDesign
from .plan import RunSpec
from .values import slug

RECORD_SCHEMA = 1  # run.json
RECORD = "run.json"
DEFAULT_OUT = Path("results") / "sweeps"


def sweep_root(out: Path, design: SweepDesign) -> Path:
    """``OUT/<sweep>/``: the folder of one sweep."""
    return Path(out) / slug(design.name)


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
    check_links(root, (d.relative_to(root),))  # before anything in it is removed or written
    d.mkdir(parents=True, exist_ok=True)
    for stale in d.glob(".*.tmp"):  # left by a killed attempt
        stale.unlink(missing_ok=True)
    (d / RECORD).unlink(missing_ok=True)
    if out.doc is not None and out.timeseries is not None:
        doc = dict(out.doc)
        doc["git_revision"] = git_revision  # of the scenario's checkout here, not on a remote worker
        results.write_rendered(d, doc, out.timeseries, root=root)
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
    results.atomic_write(d / RECORD, (json.dumps(rec, indent=2, default=str) + "\n").encode(), root=root)
    return rec
