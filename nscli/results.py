"""A run's results: ``metrics.json`` and ``timeseries.parquet``, written as one folder, atomically.

``metrics.json`` is self-describing: result schema version, nscli and library versions,
git revision (when the scenario lives in a git checkout), host, date, the resolved
scenario, the deterministic ``metrics`` and the machine-dependent ``timing``.
"""

from __future__ import annotations

import datetime as _dt
import functools
import io
import json
import platform
import subprocess
import uuid
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import __version__, metrics
from .runner import RunResult
from .writing import atomic_write, replace_folder  # noqa: F401 - atomic_write is used as results.atomic_write

RESULT_SCHEMA = 1
#: the libraries whose versions can move a run's metrics (daqp: the QP solver of hqp and weighted)
LIBRARIES = ("numpy", "pin", "pybullet", "example-robot-data", "python-fcl", "pandas", "pyarrow", "daqp")


def library_versions() -> dict[str, str | None]:
    """The versions of :data:`LIBRARIES` (looked up once per process: the metadata reads
    took ~6 ms of every run's writing in a sweep worker)."""
    return dict(_library_versions())


@functools.cache
def _library_versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for lib in LIBRARIES:
        try:
            out[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            out[lib] = None
    return out


def git_revision(where: Path) -> str | None:
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=where, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    if rev.returncode != 0:
        return None
    return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def timeseries_frame(res: RunResult) -> pd.DataFrame:
    """One row per control step; columns documented in README, "Output files"."""
    sc = res.scenario
    s = res.series
    joints = sc.robot.joint_names
    cols: dict[str, np.ndarray] = {"t": s.t}
    for j, name in enumerate(joints):
        cols[f"q.{name}"] = s.q[:, j]
    for j, name in enumerate(joints):
        cols[f"qd.{name}"] = s.v[:, j]
    for j, name in enumerate(joints):
        cols[f"tau.{name}"] = s.tau[:, j]
    for j, name in enumerate(joints):
        cols[f"tau_gravity.{name}"] = s.gravity[:, j]
    if sc.controller.coriolis_compensation:
        for j, name in enumerate(joints):
            cols[f"tau_mu.{name}"] = s.tau_mu[:, j]
    for i, task in enumerate(sc.tasks):
        for j, name in enumerate(joints):
            cols[f"tau_level.{task.name}.{name}"] = s.tau_levels[:, i, j]
        for j, name in enumerate(joints):
            cols[f"tau_unprojected.{task.name}.{name}"] = s.tau_raw[:, i, j]
        cols[f"error.{task.name}"] = s.error[:, i]
        cols[f"activation.{task.name}"] = s.gate[:, i]
        cols[f"activation_min.{task.name}"] = s.act_min[:, i]
        if task.is_constraint:
            cols[f"z.{task.name}"] = s.z[:, i]
            if task.reports_distance:
                cols[f"distance.{task.name}"] = s.distance[:, i]
                for w, side in enumerate(("robot", "other")):
                    for c, ax in enumerate("xyz"):
                        cols[f"nearest.{task.name}.{side}.{ax}"] = s.points[:, i, w, c]
            cols[f"n_des.{task.name}"] = 1.0 - s.gate[:, i]
        cols[f"leak.{task.name}"] = s.leak_acc[:, i]
        cols[f"leak_force.{task.name}"] = s.leak_force[:, i]
        cols[f"potential.{task.name}"] = s.potential[:, i]
        cols[f"kinetic.{task.name}"] = s.kinetic[:, i]
        cols[f"energy.{task.name}"] = s.kinetic[:, i] + s.potential[:, i]
    from .world import physical

    for i, ob in enumerate(physical(sc.world)):  # only with physical obstacles (README "Output files")
        cols[f"contact_force.{ob.name}"] = s.contact_force[:, i]
        cols[f"contact_penetration.{ob.name}"] = s.contact_depth[:, i]
    cols["saturated"] = s.saturated
    cols["step_time_us"] = s.step_ns / 1e3
    return pd.DataFrame(cols)


def run_dir(root: Path, scenario: str, method: str) -> Path:
    return root / scenario / method


def summary(res: RunResult, git: bool = True) -> dict[str, Any]:
    """The ``metrics.json`` document; ``git=False`` skips the git revision (two git calls)."""
    sc = res.scenario
    return {
        "result_schema": RESULT_SCHEMA,
        "nscli_version": __version__,
        "scenario": sc.name,
        "scenario_file": Path(sc.file).name,
        "method": sc.method,
        "robot": sc.robot.name,
        "run_id": uuid.uuid4().hex,  # names this run's artifacts (recordings carry it; `nscli view` compares)
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "host": {"name": platform.node(), "machine": platform.machine(), "python": platform.python_version(),
                 "system": platform.system()},
        "libraries": library_versions(),
        "kernels": res.info.get("kernels"),  # NSCLI_KERNELS of the run: compiled or numpy (README "Speed")
        "git_revision": git_revision(Path(sc.file).resolve().parent) if git else None,
        # nscli.accuracy: is sim.dt fine enough for the scenario's fastest mode (README, "Time step and accuracy")
        "accuracy": sc.accuracy.as_dict() if getattr(sc, "accuracy", None) is not None else None,
        "metrics": metrics.compute(res),
        "timing": metrics.timing(res),
        "resolved_scenario": sc.resolved,
    }


def render_run(res: RunResult, git: bool = True) -> tuple[dict[str, Any], bytes]:
    """A run's two results in memory: the ``metrics.json`` document and the parquet bytes."""
    return summary(res, git), parquet_bytes(timeseries_frame(res))


def parquet_bytes(frame: pd.DataFrame) -> bytes:
    """``frame.to_parquet(index=False)`` through pyarrow directly, without dictionary encoding:
    the columns of a time series are floats that rarely repeat, for which the dictionary
    pages pyarrow tries first cost most of the write and made the file larger (panda_table,
    1 s: 20 -> 10 ms and 755 -> 670 kB; the same columns, dtypes and pandas metadata read
    back, tested)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(pa.Table.from_pandas(frame, preserve_index=False), buf, use_dictionary=False)
    return buf.getvalue()


def write_rendered(out_dir: Path, doc: dict[str, Any], parquet: bytes, root: Path | None = None) -> tuple[Path, Path]:
    """Write a rendered run as one folder, atomically (:func:`nscli.writing.replace_folder`):
    a reader sees the previous run's metrics.json and timeseries.parquet or these, never a mix.
    ``root``: the output folder ``out_dir`` lies below (no link between them, checked again)."""
    mpath = out_dir / "metrics.json"
    tpath = out_dir / "timeseries.parquet"
    text = json.dumps(doc, indent=2, sort_keys=False, allow_nan=True) + "\n"
    replace_folder(out_dir, {tpath.name: parquet, mpath.name: text.encode()}, root=root)
    return mpath, tpath


def estimated_bytes(sc) -> int:
    """An upper bound of a run's files: 8 bytes per value of the time series plus 256 kB."""
    n, r = sc.robot.nv, len(sc.tasks)
    columns = 3 + 5 * n + r * (2 * n + 9) + 7 * sum(bool(getattr(t, "reports_distance", False)) for t in sc.tasks)
    return 8 * columns * (sc.sim.steps + 1) + (256 << 10)


def write_run(res: RunResult, out_dir: Path, root: Path | None = None) -> tuple[Path, Path, dict[str, Any]]:
    """Write both files of a run into ``out_dir`` (below ``root``: :func:`write_rendered`);
    returns their paths and the summary."""
    doc, parquet = render_run(res)
    mpath, tpath = write_rendered(out_dir, doc, parquet, root)
    return mpath, tpath, doc
