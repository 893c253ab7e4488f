"""``nscli bench --sweep``: a sweep timed end to end, with the time of each run split up.

The sweep runs as ``nscli sweep`` in a process of its own (what a user waits for:
start-up and imports, the worker pool, the runs, writing each run, the table and the
figures), into a temporary folder that is removed afterwards. Each run's split is read
back from what the sweep recorded: ``run.json`` ``wall_s`` (the worker's time for the
run) and ``metrics.json`` ``timing`` (the simulation's ``wall_time_s``, ``setup_time_s``,
``first_step_us``, ``step_time_us_median``):

- load + serialize: worker time - simulation (scenario parsing and overrides; metrics
  and parquet bytes);
- setup: the simulation outside its steps (controller and plant before them, the level
  energies after them);
- first step: its wall time (without a warm-up: loading the compiled kernels);
- steps: the other steps.

``overhead`` = a run's wall_s / (steps x step_time_us_median), the issue's measure of how
much of a run is not the controller's own step (the full step with the plant is ~1.7x).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from .errors import NscliError

SCENARIO = "panda_table"  # a name: ./scenarios/ or shipped
GRID = "tasks.table_avoidance.stiffness=1000:3000:10"
SPLIT = ("load_serialize_s", "setup_s", "first_step_s", "steps_s")


def bench_sweep(scenario: Path, grid: str = GRID, duration: float = 1.0, workers: int = 2,
                methods: str = "continuous", figures: bool = True) -> dict[str, Any]:
    """Time ``nscli sweep SCENARIO --grid GRID --methods METHODS --duration D --workers W``
    end to end; the result has ``wall_s`` and one split per run (module docstring)."""
    with tempfile.TemporaryDirectory(prefix="nscli-bench-sweep-") as tmp:
        cmd = [sys.executable, "-c", "import sys; from nscli.cli import main; sys.exit(main())", "sweep",
               str(scenario), "--grid", grid, "--methods", methods, "--duration", repr(float(duration)),
               "--workers", str(workers), "--out", tmp, *([] if figures else ["--no-figures"])]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            raise NscliError(f"bench --sweep: the sweep failed (exit {proc.returncode}): {' / '.join(tail)}")
        runs = [_split(d) for d in sorted(Path(tmp).glob("*/runs/*")) if (d / "metrics.json").is_file()]
    # a worker's first run: the earliest finished (seconds), ties to the slower first step
    runs.sort(key=lambda r: (r["worker"], r["finished"], -r["first_step_s"]))
    for i, r in enumerate(runs):
        r["first_of_worker"] = i == 0 or runs[i - 1]["worker"] != r["worker"]
    med = {k: float(np.median([r[k] for r in runs])) for k in (*SPLIT, "wall_s", "overhead")} if runs else {}
    shown = [c for c in cmd[3:] if not c.startswith(tmp)]
    return {"command": "nscli " + " ".join(a for a in shown if a != "--out"),
            "wall_s": wall, "runs": runs, "median": med, "workers": workers,
            "run_time_sum_s": float(sum(r["wall_s"] for r in runs)),
            "overhead_max": max((r["overhead"] for r in runs), default=float("nan"))}


def _split(run_dir: Path) -> dict[str, Any]:
    rec = json.loads((run_dir / "run.json").read_text())
    doc = json.loads((run_dir / "metrics.json").read_text())
    tim, steps = doc["timing"], int(doc["metrics"]["steps"])
    sim, setup, first = tim["wall_time_s"], tim["setup_time_s"], (tim["first_step_us"] or 0.0) / 1e6
    return {
        "run_id": rec["run_id"], "worker": rec.get("worker", ""), "finished": rec.get("finished", ""),
        "wall_s": rec["wall_s"], "load_serialize_s": rec["wall_s"] - sim, "setup_s": setup, "first_step_s": first,
        "steps_s": sim - setup - first, "steps": steps, "step_time_us_median": tim["step_time_us_median"],
        "overhead": rec["wall_s"] / (steps * tim["step_time_us_median"] / 1e6),
    }


__all__ = ["GRID", "SCENARIO", "SPLIT", "bench_sweep"]
