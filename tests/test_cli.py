"""End-to-end CLI runs that reopen what they wrote, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from nscli.cli import main

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_help_for_every_command():
    for cmd in [[], ["run"], ["compare"], ["validate"], ["list"]]:
        r = invoke(*cmd, "--help")
        assert r.exit_code == 0 and "Example" in r.output, cmd


def test_run_writes_and_reopens(tmp_path):
    r = invoke("run", SCEN / "slider_wall.yaml", "--out", tmp_path, "--duration", 1.0, "--method", "discontinuous")
    assert r.exit_code == 0, r.output
    d = tmp_path / "slider_wall" / "discontinuous"
    doc = json.loads((d / "metrics.json").read_text())
    ts = pd.read_parquet(d / "timeseries.parquet")
    assert doc["result_schema"] == 1 and doc["method"] == "discontinuous"
    assert doc["resolved_scenario"]["sim"]["duration"] == 1.0
    assert doc["resolved_scenario"]["projector"]["epsilon"] == 1e-4  # defaults filled in
    assert len(ts) == doc["metrics"]["steps"] == 1000
    tau = ts["tau.x"].to_numpy()
    assert doc["metrics"]["torque_jump_max"] == pytest.approx(np.abs(np.diff(tau)).max(), rel=1e-12)
    assert doc["metrics"]["levels"]["wall"]["z_max"] == pytest.approx(ts["z.wall"].max())
    assert "torque_jump_max" in r.output and str(d / "metrics.json") in r.output
    assert not list(d.glob(".*tmp"))  # no temporary files left behind


def test_compare_writes_csv(tmp_path):
    r = invoke("compare", SCEN / "slider_wall.yaml", "--methods", "continuous,discontinuous", "--out", tmp_path,
               "--duration", 1.0)
    assert r.exit_code == 0, r.output
    df = pd.read_csv(tmp_path / "slider_wall" / "comparison.csv")
    assert list(df["method"]) == ["continuous", "discontinuous"]
    for m in df["method"]:
        doc = json.loads((tmp_path / "slider_wall" / m / "metrics.json").read_text())
        assert df.loc[df.method == m, "torque_jump_max"].item() == pytest.approx(doc["metrics"]["torque_jump_max"])
    assert "x)" in r.output  # ratios printed


def test_compare_rejects_unknown_method(tmp_path):
    r = invoke("compare", SCEN / "slider_wall.yaml", "--methods", "continuous,svd")
    assert r.exit_code == 2 and "svd" in r.output


def test_validate_shipped():
    r = invoke("validate", *sorted(SCEN.glob("*.yaml")))
    assert r.exit_code == 0, r.output
    assert r.output.count("ok ") == len(list(SCEN.glob("*.yaml")))


def test_list():
    assert "planar4" in invoke("list", "robots").output
    assert "dls" in invoke("list", "methods").output
    assert "manipulability" in invoke("list", "tasks").output
    assert "planar3_singularity.yaml" in invoke("list", "scenarios", "--dir", SCEN).output


def _bad(tmp_path: Path, edit) -> tuple[int, str]:
    raw = yaml.safe_load((SCEN / "planar4_sim1.yaml").read_text())
    edit(raw)
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(raw))
    out = tmp_path / "out"
    r = invoke("run", f, "--out", out)
    assert "Traceback" not in r.output
    assert not out.exists()  # nothing written for an invalid scenario
    return r.exit_code, r.output


@pytest.mark.parametrize("edit, expect", [
    (lambda r: r["tasks"][0].update(frame="tpc"), ["bad.yaml", "tasks[0].frame", "did you mean 'tcp'"]),
    (lambda r: r["tasks"][0].update(target=[0.9]), ["tasks[0].target", "has 1 values, expected 2"]),
    (lambda r: r["tasks"][1].update(stiffness=-5), ["tasks[1].stiffness", ">= 0"]),
    (lambda r: r["tasks"][2].update(kind="jiont"), ["tasks[2].kind", "did you mean 'joint'"]),
    (lambda r: r["projector"].update(method="svd"), ["projector.method", "continuous"]),
    (lambda r: r["robot"].update(q0=[0, 0]), ["robot.q0", "expected 4"]),
    (lambda r: r.update(schema=7), ["schema", "newer"]),
    (lambda r: r["sim"].update(dtt=0.1), ["sim.dtt", "unknown key", "did you mean 'dt'"]),
    (lambda r: r["robot"].update(name="panda7"), ["robot.name", "not a known robot"]),
    (lambda r: r["tasks"][2].update(joints=["j9"]), ["tasks[2].joints[0]", "j1"]),
])
def test_bad_input_clear_error(tmp_path, edit, expect):
    code, out = _bad(tmp_path, edit)
    assert code == 1
    for e in expect:
        assert e in out, (e, out)


def test_not_yaml(tmp_path):
    f = tmp_path / "x.yaml"
    f.write_text("tasks: [a, b\n")
    r = invoke("validate", f)
    assert r.exit_code == 1 and "not valid YAML" in r.output and "Traceback" not in r.output


def test_divergence_exit_status(tmp_path):
    raw = yaml.safe_load((SCEN / "slider_wall.yaml").read_text())
    raw["tasks"][1]["stiffness"] = 1e8  # explicit integration at 1 ms is unstable
    raw["sim"]["duration"] = 0.5
    raw["sim"]["torque_limits"] = False  # else the 1000 N effort limit keeps it stable
    raw["sim"]["allow_coarse"] = True  # else refused at load: the step is numerically unstable (nscli.accuracy)
    f = tmp_path / "div.yaml"
    f.write_text(yaml.safe_dump(raw))
    r = invoke("run", f, "--out", tmp_path / "o")
    assert r.exit_code == 3, r.output
    doc = json.loads((tmp_path / "o" / "slider_wall" / "continuous" / "metrics.json").read_text())
    assert doc["metrics"]["diverged"] is True and doc["metrics"]["diverged_at"] > 0
    assert "velocity" in doc["metrics"]["diverged_reason"]


def test_deterministic_bitwise(tmp_path):
    docs = []
    for k in range(2):
        r = invoke("run", SCEN / "planar3_singularity.yaml", "--duration", 1.5, "--out", tmp_path / str(k))
        assert r.exit_code == 0
        docs.append(json.loads((tmp_path / str(k) / "planar3_singularity" / "continuous" / "metrics.json").read_text()))
    assert json.dumps(docs[0]["metrics"]) == json.dumps(docs[1]["metrics"])
    a = pd.read_parquet(tmp_path / "0" / "planar3_singularity" / "continuous" / "timeseries.parquet").drop(columns="step_time_us")
    b = pd.read_parquet(tmp_path / "1" / "planar3_singularity" / "continuous" / "timeseries.parquet").drop(columns="step_time_us")
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_bench_json_runs(tmp_path):
    """The benchmark command runs and reports what it promises (no timing is asserted)."""
    r = invoke("bench", SCEN / "slider_wall.yaml", "--duration", 0.05, "--rounds", 1, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output[r.output.index("{"):])
    d = doc["slider_wall"]
    assert d["steps"] == 50 and d["floor_us"] > 0 and d["full_us"] > 0
    assert d["ratio"] == pytest.approx(d["full_us"] / d["floor_us"])
    assert set(d["phases_us"]) == {"state", "model", "tasks", "distances", "projection", "compensation",
                                   "recording", "plant"}


def test_bench_reference_runs_numpy_in_the_same_rounds():
    import os

    before = os.environ.get("NSCLI_KERNELS")
    r = invoke("bench", SCEN / "slider_wall.yaml", "--duration", 0.05, "--rounds", 1, "--json", "--reference")
    assert r.exit_code == 0, r.output
    d = json.loads(r.output[r.output.index("{"):])["slider_wall"]
    assert d["reference_us"] > 0 and d["speedup"] == pytest.approx(d["reference_us"] / d["full_us"])
    assert os.environ.get("NSCLI_KERNELS") == before  # restored after the reference runs


def test_compile_notice_only_when_the_cache_is_cold(monkeypatch):
    from nscli import kernels
    from nscli.cli import _compile_notice

    monkeypatch.setattr(kernels, "cache_is_warm", lambda: False)
    r = CliRunner().invoke(main, ["run", "--help"])
    assert "compiling" not in r.output  # help never compiles
    import click

    printed = []
    monkeypatch.setattr(click, "echo", lambda msg, err=False: printed.append((msg, err)))
    _compile_notice()
    assert printed and printed[0][1] and "compiling the control-step kernels" in printed[0][0]
    printed.clear()
    monkeypatch.setattr(kernels, "cache_is_warm", lambda: True)
    _compile_notice()
    monkeypatch.setenv("NSCLI_KERNELS", "numpy")
    monkeypatch.setattr(kernels, "cache_is_warm", lambda: False)
    _compile_notice()
    assert printed == []
