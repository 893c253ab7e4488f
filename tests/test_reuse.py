"""Per-process reuse (PyBullet clients, the plant URDF, robot models) changes no number.

A run on a reused client (reset with ``resetSimulation``), with the cached stripped URDF
and the cached RobotModel, must give bitwise the same time series and metrics as a run
in a process state where nothing was cached yet, also after a run of another robot.
"""

from __future__ import annotations

import numpy as np
import pytest

from nscli import metrics, plant, robot
from nscli.runner import simulate
from nscli.scenario import load_scenario

from scenario_runs import SCEN

TIMERS = {"step_ns", "phase_ns"}  # wall times, the only fields allowed to differ


def _fresh_process_state() -> None:
    """Forget every cached client, plant URDF and robot model (as in a new process)."""
    import pybullet as p

    for cid in plant._CLIENTS.free:
        p.disconnect(physicsClientId=cid)
    plant._CLIENTS.free.clear()
    plant._URDF.made.clear()
    robot._MODELS.clear()


def _run(name: str):
    res = simulate(load_scenario(SCEN / f"{name}.yaml", {"sim.duration": 0.4}))
    return res, metrics.compute(res)


def _assert_same(a, b) -> None:
    (ra, ma), (rb, mb) = a, b
    for f in ra.series.__dataclass_fields__:
        if f not in TIMERS:
            np.testing.assert_array_equal(getattr(ra.series, f), getattr(rb.series, f), err_msg=f, strict=True)
    assert ma == mb


@pytest.mark.parametrize("name", ["panda_table", "panda_joint_limit", "planar4_sim1"])
def test_reused_plant_is_bitwise_fresh(name):
    _fresh_process_state()
    fresh = _run(name)
    assert plant._CLIENTS.free, "the client was not kept for reuse"
    _assert_same(fresh, _run(name))  # same robot, reused client, URDF and model
    _run("slider_wall")  # another robot on the same client in between
    _assert_same(fresh, _run(name))


def test_plant_urdf_has_no_geometry(tmp_path):
    """The plant's URDF keeps joints and inertias, drops <collision>/<visual> (virtual obstacles need none)."""
    import xml.etree.ElementTree as ET

    rm = load_scenario(SCEN / "panda_table.yaml").robot
    out = plant.plant_urdf(rm.spec.urdf, rm.spec.locked_joints, tmp_path)
    src, got = ET.parse(rm.spec.urdf).getroot(), ET.parse(out.path).getroot()
    assert src.find("link/collision") is not None and got.find("link/collision") is None
    assert got.find("link/visual") is None
    assert len(got.findall("link/inertial")) == len(src.findall("link/inertial"))
    locked = set(rm.spec.locked_joints)
    assert {j.get("name") for j in got.iter("joint") if j.get("type") != "fixed"} == \
        {j.get("name") for j in src.iter("joint") if j.get("type") != "fixed"} - locked
    (tmp_path / "g").mkdir()
    kept = plant.plant_urdf(rm.spec.urdf, rm.spec.locked_joints, tmp_path / "g", geometry=True)
    assert ET.parse(kept.path).getroot().find("link/collision") is not None
    assert "package://" not in kept.path.read_text()


def test_warm_up_loads_the_kernels_and_changes_no_number():
    """After nscli.warmup.load_kernels (in a fresh process) runs of the shipped scenarios
    need no kernel signature that is not loaded yet (no numba cache load or compile left
    for their first step), and their metrics are those of a process without warm-up."""
    import json
    import subprocess
    import sys

    code = ("import json, sys\nfrom numba.core.registry import CPUDispatcher\nimport nscli.kernels as K\n"
            "from nscli import warmup, metrics\nfrom nscli.runner import simulate\n"
            "from nscli.scenario import load_scenario\n"
            "def sigs():\n    return {(n, k): len(d.signatures) for n, m in list(sys.modules.items()) "
            "if n.startswith('nscli.') for k, d in vars(m).items() if isinstance(d, CPUDispatcher)}\n"
            "if sys.argv[1] == 'warm':\n    warmup.load_kernels()\n"
            "before = sigs()\nout = {}\n"
            "for f in sys.argv[2:]:\n    r = simulate(load_scenario(f, {'sim.duration': 0.05}))\n"
            "    out[f] = metrics.compute(r)\n"
            "after = sigs()\n"
            "new = sorted('.'.join(k) for k, v in after.items() if v > before.get(k, 0))\n"
            "print(json.dumps({'new': new, 'm': out}))")
    files = [str(SCEN / f"{n}.yaml") for n in ("planar4_sim1", "panda_table", "planar3_singularity")]
    got = {}
    for mode in ("cold", "warm"):
        p = subprocess.run([sys.executable, "-c", code, mode, *files], capture_output=True, text=True, check=True)
        got[mode] = json.loads(p.stdout.strip().splitlines()[-1])
    assert got["cold"]["new"], "the check sees no kernel load at all"
    assert got["warm"]["new"] == [], got["warm"]["new"]
    assert got["warm"]["m"] == got["cold"]["m"]


def test_parquet_bytes_read_back_as_pandas_writes_them():
    """results.parquet_bytes (pyarrow without dictionary pages) holds what
    DataFrame.to_parquet(index=False) holds: the same frame, dtypes, index and pandas
    metadata, in a smaller file."""
    import io

    import pandas as pd
    import pyarrow.parquet as pq

    from nscli.results import parquet_bytes, timeseries_frame

    res = simulate(load_scenario(SCEN / "panda_table.yaml", {"sim.duration": 0.2}))
    frame = timeseries_frame(res)
    ours, theirs = io.BytesIO(parquet_bytes(frame)), io.BytesIO()
    frame.to_parquet(theirs, index=False)
    a, b = pd.read_parquet(ours), pd.read_parquet(io.BytesIO(theirs.getvalue()))
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    pd.testing.assert_frame_equal(a, frame, check_exact=True)
    assert pq.read_schema(ours).metadata[b"pandas"] == pq.read_schema(io.BytesIO(theirs.getvalue())).metadata[b"pandas"]
    assert len(ours.getvalue()) < len(theirs.getvalue())
