"""Determinism across processes: the same scenarios run by `nscli run` in two separate
processes, under different PYTHONHASHSEED, give bitwise-equal metrics and time series.

(tests/test_cli.py checks two runs in one process; a dependence on hashing, set order,
object ids or anything else per process would pass there and fail here.)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
#: tau_mu (planar4_sim1), distance constraints (panda_table), a schedule (planar4_priority_swap)
RUNS = [("planar4_sim1", "continuous"), ("panda_table", "continuous"), ("planar4_priority_swap", "continuous")]


def run_in_process(out: Path, seed: str) -> None:
    env = dict(os.environ, PYTHONHASHSEED=seed, NSCLI_NO_PROGRESS="1")
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    p = subprocess.run([sys.executable, "-c", "from nscli.cli import main; main()", "run",
                        *(str(SCEN / f"{name}.yaml") for name, _ in RUNS), "--duration", "0.6", "--out", str(out)],
                       env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr


def test_bitwise_equal_across_processes_and_hash_seeds(tmp_path):
    run_in_process(tmp_path / "a", "0")
    run_in_process(tmp_path / "b", "4242")
    for name, method in RUNS:
        da, db = (tmp_path / x / name / method for x in "ab")
        ma = json.loads((da / "metrics.json").read_text())["metrics"]
        mb = json.loads((db / "metrics.json").read_text())["metrics"]
        assert json.dumps(ma, sort_keys=True) == json.dumps(mb, sort_keys=True), name
        a = pd.read_parquet(da / "timeseries.parquet").drop(columns="step_time_us")
        b = pd.read_parquet(db / "timeseries.parquet").drop(columns="step_time_us")
        assert list(a.columns) == list(b.columns) and len(a) == 600
        for c in a.columns:
            x, y = a[c].to_numpy(), b[c].to_numpy()
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), (name, c)
        assert np.any(a.filter(like="tau.").to_numpy() != 0)
