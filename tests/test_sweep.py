"""`nscli sweep`: design parsing, stable run ids, engines (local pool, serial, Dask
LocalCluster) giving one table, resume after a kill, failed and diverged runs recorded."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from nscli import sweep as sw
from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SLIDER = ROOT / "scenarios" / "slider_wall.yaml"
SHIPPED = ROOT / "scenarios" / "sweeps" / "slider_nmax.yaml"
SHORT = ["--duration", "0.3", "--no-figures"]


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def records(root: Path) -> dict[str, dict]:
    out = {}
    for f in (root / "runs").glob(f"*/{sw.RECORD}"):
        out[f.parent.name] = json.loads(f.read_text())
    return out


def deterministic(table: pd.DataFrame) -> pd.DataFrame:
    """The table without wall-clock columns (metrics are bitwise deterministic, timing is not)."""
    return table.drop(columns=[c for c in table.columns if c.startswith("timing.") or c == "wall_s"])


# ------------------------------------------------------------------ parsing and planning


def test_grid_option_values_ranges_and_lists():
    assert sw.parse_grid_option("tasks.wall.activation.n_max=2,5,20").values == (2, 5, 20)
    assert sw.parse_grid_option("a=1:5:5").values == (1, 2, 3, 4, 5)
    assert sw.parse_grid_option("a=0:0.3:4").values == (0.0, 0.1, 0.2, 0.3)
    assert sw.parse_grid_option("a=0.001:1:4:log").values == (0.001, 0.01, 0.1, 1.0)
    assert sw.parse_grid_option("a=2,1:3:3,20").values == (2, 1, 3, 20)  # union, first occurrence kept
    assert sw.parse_grid_option("projector.damping=1e-3,0.05").values == (0.001, 0.05)  # YAML 1.2 floats
    ax = sw.parse_grid_option("tasks.pull.target=[1.0],[1.2, 3],dls,true")
    assert ax.values == ([1.0], [1.2, 3], "dls", True)
    for bad in ("novalue", "a=", "a=1,,2", "=1"):
        with pytest.raises(sw.SweepError):
            sw.parse_grid_option(bad)


def test_vary_and_set_options():
    v = sw.parse_vary_option("tasks.pull.target=uniform:-0.1:0.1")
    assert (v.dist, v.a, v.b) == ("uniform", -0.1, 0.1)
    g = sw.parse_vary_option("tasks.wall.stiffness=gaussian:5")
    assert (g.dist, g.a, g.b) == ("gaussian", 0.0, 5.0)
    assert sw.parse_set_option("sim.duration=0.5") == ("sim.duration", 0.5)
    with pytest.raises(sw.SweepError):
        sw.parse_vary_option("x=normal:1")


def test_run_ids_are_stable_and_independent_of_option_order():
    a = sw.SweepDesign("s", (SLIDER,), grid=(sw.Axis("sim.dt", (0.001,)), sw.Axis("tasks.wall.stiffness", (100, 200))),
                       methods=("dls", "continuous"))
    b = sw.SweepDesign("s", (SLIDER,), grid=(sw.Axis("tasks.wall.stiffness", (200, 100)), sw.Axis("sim.dt", (0.001,))),
                       methods=("continuous", "dls"))
    ids_a, ids_b = [s.run_id for s in sw.plan(a)], [s.run_id for s in sw.plan(b)]
    assert len(ids_a) == len(set(ids_a)) == 4
    assert sorted(ids_a) == sorted(ids_b)
    assert ids_a == [s.run_id for s in sw.plan(a)]  # same design, same ids
    assert all(i.startswith("slider_wall-") for i in ids_a)


def test_variations_are_seeded_and_common_to_methods():
    d = sw.SweepDesign("v", (SLIDER,), methods=("continuous", "dls"), seeds=(0, 1, 2),
                       variations=(sw.Variation("tasks.pull.target", "uniform", -0.1, 0.1),
                                   sw.Variation("projector.damping", "gaussian", 0.0, 0.01, relative=True)))
    specs = sw.plan(d)
    assert len(specs) == 6
    by = {(s.method, s.seed): s.perturbed for s in specs}
    for seed in range(3):
        assert by[("continuous", seed)] == by[("dls", seed)]  # common random numbers
        t = by[("continuous", seed)]["tasks.pull.target"]
        assert isinstance(t, list) and len(t) == 1 and 1.1 <= t[0] <= 1.3
        assert 0.04 < by[("dls", seed)]["projector.damping"] < 0.06  # nominal: the loader's default 0.05
    assert len({json.dumps(by[("dls", s)]) for s in range(3)}) == 3
    assert [s.perturbed for s in sw.plan(d)] == [s.perturbed for s in specs]
    with pytest.raises(sw.SweepError, match="seeds"):
        sw.SweepDesign("x", (SLIDER,), seeds=(0, 1)).check()  # identical runs without variations


def test_shipped_sweep_file_plans():
    d = sw.load_sweep_file(SHIPPED)
    assert d.name == "slider_nmax" and d.methods == ("continuous", "discontinuous")
    nmax = dict((a.key, a.values) for a in d.grid)["tasks.wall.activation.n_max"]
    assert nmax[:3] == (2, 5, 20) and set(range(1, 31)) == set(nmax)
    specs = sw.plan(d)
    assert len(specs) == 30 * 2 * 2 and len({s.run_id for s in specs}) == len(specs)
    assert d.curves and d.curves[0].x == "z.wall"


def test_sweep_file_errors(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("sweep: 1\nscenarios: [x.yaml]\ngrdi: {}\n")
    with pytest.raises(sw.SweepError, match="did you mean 'grid'"):
        sw.load_sweep_file(f)
    f.write_text("sweep: 2\nscenarios: [x.yaml]\n")
    with pytest.raises(sw.SweepError, match="newer"):
        sw.load_sweep_file(f)
    f.write_text("sweep: 1\nscenarios: [x.yaml]\ngrid: {a: 2:20:10}\n")  # not base 60: a range
    assert sw.load_sweep_file(f).grid[0].values == (2, 4, 6, 8, 10, 12, 14, 16, 18, 20)
    # figures.metrics: a typo is an error naming the entry (it drew nothing, silently)
    f.write_text("sweep: 1\nscenarios: [x.yaml]\nfigures: {metrics: [torque_jump_max, levels.*.settlign_time]}\n")
    with pytest.raises(sw.SweepError, match=r"figures\.metrics\[1\].*did you mean 'settling_time'"):
        sw.load_sweep_file(f)
    f.write_text("sweep: 1\nscenarios: [x.yaml]\nfigures: {metrics: [timing.step_time_us_mediam]}\n")
    with pytest.raises(sw.SweepError, match=r"figures\.metrics\[0\].*step_time_us_median"):
        sw.load_sweep_file(f)
    ok = ["levels.tcp.settling_time", "levels.*.priority_leak_*", "method.active_set_changes", "timing.*",
          "torque_rate_violations", "events[*].torque_jump_max"]
    f.write_text("sweep: 1\nscenarios: [x.yaml]\nfigures: {metrics: [" + ", ".join(f"'{m}'" for m in ok) + "]}\n")
    assert sw.load_sweep_file(f).figure_metrics == tuple(ok)


# ------------------------------------------------------------------ running


def test_dask_local_cluster_gives_the_local_pool_table(tmp_path):
    from distributed import LocalCluster

    args = [SLIDER, "--grid", "tasks.wall.activation.n_max=2,20", "--methods", "continuous,discontinuous", *SHORT]
    r = invoke("sweep", *args, "--workers", 2, "--out", tmp_path / "pool")
    assert r.exit_code == 0, r.output
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        r = invoke("sweep", *args, "--scheduler", cluster.scheduler_address, "--out", tmp_path / "dask")
    assert r.exit_code == 0, r.output
    pool = pd.read_parquet(tmp_path / "pool" / "slider_wall" / "table.parquet")
    dask = pd.read_parquet(tmp_path / "dask" / "slider_wall" / "table.parquet")
    assert len(pool) == 4 and set(pool["status"]) == {"ok"}
    pd.testing.assert_frame_equal(deterministic(pool), deterministic(dask), check_exact=True)  # README: identical
    assert {r["engine"] for r in records(tmp_path / "dask" / "slider_wall").values()} == {"dask"}
    assert {r["engine"] for r in records(tmp_path / "pool" / "slider_wall").values()} == {"pool"}
    assert (pool["levels.wall.z_max"] > 0).all() and "levels.wall.priority_leak_max" in pool


def test_failed_and_diverged_runs_are_recorded_and_the_sweep_goes_on(tmp_path):
    args = [SLIDER, "--grid", "tasks.wall.activation.n_max=5,-1", "--grid", "sim.max_joint_velocity=100,0.01",
            "--methods", "continuous", "--workers", 1, "--out", tmp_path, "--duration", "0.3"]
    r = invoke("sweep", *args)
    assert r.exit_code == 1, r.output  # a failed run: exit 1, after the whole sweep ran
    root = tmp_path / "slider_wall"
    t = pd.read_csv(root / "table.csv")
    assert len(t) == 4
    st = dict(zip(zip(t["tasks.wall.activation.n_max"], t["sim.max_joint_velocity"], strict=True), t["status"], strict=True))
    assert st == {(5, 100): "ok", (5, 0.01): "diverged", (-1, 100): "failed", (-1, 0.01): "failed"}
    failed = t[t.status == "failed"]
    assert failed["reason"].str.contains("tasks[0].activation.n_max: must be > 0", regex=False).all()
    div = t[t.status == "diverged"].iloc[0]
    assert "max_joint_velocity" in div["reason"] and bool(div["diverged"]) and div["steps"] >= 1
    assert (root / "runs" / div["run_id"] / "metrics.json").is_file()  # metrics of a diverged run are kept
    assert not (root / "runs" / failed.iloc[0]["run_id"] / "metrics.json").exists()
    assert (root / "figures" / "box.png").stat().st_size > 0
    before = records(root)
    r = invoke("sweep", *args)  # nothing to do: failed runs are finished too
    assert "4 finished before, 0 to run" in r.output and records(root) == before
    r = invoke("sweep", *args, "--retry-failed")
    assert "2 finished before, 2 to run" in r.output
    after = records(root)
    changed = {k for k in after if after[k]["attempt"] != before[k]["attempt"]}
    assert changed == set(failed["run_id"])


def test_killed_sweep_resumes_without_loss_or_rerun(tmp_path):
    out = tmp_path / "out"
    root = out / "slider_wall"
    args = [SLIDER, "--grid", "tasks.wall.activation.n_max=1:12:12", "--methods", "continuous", "--workers", 2,
            "--out", out, *SHORT]
    cmd = [sys.executable, "-c", "import sys; from nscli.cli import main; sys.exit(main())", "sweep", *map(str, args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    try:
        while len(list((root / "runs").glob(f"*/{sw.RECORD}"))) < 3:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline, "no run finished in time"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver, its pool and the forkserver: no cleanup at all
        proc.wait()
    finished = {k: v["attempt"] for k, v in records(root).items()}
    assert 3 <= len(finished) < 12, len(finished)
    r = invoke("sweep", *args)
    assert r.exit_code == 0, r.output
    assert f"{len(finished)} finished before, {12 - len(finished)} to run" in r.output
    after = records(root)
    assert len(after) == 12
    assert {k: after[k]["attempt"] for k in finished} == finished  # none of them ran twice
    t = pd.read_parquet(root / "table.parquet")
    assert len(t) == 12 and t["run_id"].is_unique and set(t["status"]) == {"ok"}
    assert sorted(t["tasks.wall.activation.n_max"]) == list(range(1, 13))
    assert not list(root.rglob("*.tmp"))


def test_figures_drawn_side_by_side_are_the_serial_ones(tmp_path):
    """make_figures(processes=2) draws in a second process (forked from the pool's
    forkserver) what processes=1 draws here: the same files, byte for byte."""
    design = sw.with_options(sw.SweepDesign(name="slider_wall", scenarios=(SLIDER,)),
                             grid=[sw.parse_grid_option("tasks.wall.activation.n_max=2,20")],
                             fixed=[("sim.duration", 0.3)], methods=["continuous", "discontinuous"])
    res = sw.run_sweep(design, tmp_path / "runs", sw.SerialEngine(), figures=False)
    assert len(res.table) == 4
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    a, _ = sw.make_figures(res.table, design, serial, processes=1)
    b, _ = sw.make_figures(res.table, design, parallel, processes=2)
    assert [p.relative_to(serial) for p in a] == [p.relative_to(parallel) for p in b]
    assert len(a) == 2  # vs_<n_max>.png, box.png
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes(), pa.name


def test_cli_default_out_is_the_sweep_packages():
    """nscli.cli.sweep spells the default --out itself (importing nscli.sweep pulls in pandas)."""
    from nscli.cli import sweep as cli_sweep

    assert cli_sweep.DEFAULT_OUT == sw.DEFAULT_OUT


def test_figures_drawn_here_when_no_process_can_start(tmp_path, monkeypatch):
    """A broken helper pool does not lose the figures: they are drawn in this process."""
    from concurrent.futures.process import BrokenProcessPool

    from nscli.sweep import figures

    design = sw.with_options(sw.SweepDesign(name="slider_wall", scenarios=(SLIDER,)),
                             grid=[sw.parse_grid_option("tasks.wall.activation.n_max=2,20")],
                             fixed=[("sim.duration", 0.2)], methods=["continuous"])
    res = sw.run_sweep(design, tmp_path / "runs", sw.SerialEngine(), figures=False)

    class Broken:
        def __init__(self, *a, **k):
            raise BrokenProcessPool("no process")

    monkeypatch.setattr("concurrent.futures.ProcessPoolExecutor", Broken)
    files, _ = figures.make_figures(res.table, design, tmp_path / "f", processes=2)
    assert [p.name for p in files] == ["vs_tasks.wall.activation.n_max.png", "box.png"]
    assert all(p.stat().st_size > 1000 for p in files)


def test_sweep_freezes_the_heap_only_at_exit(tmp_path):
    """`nscli sweep` registers gc.freeze for interpreter exit (the last collections there
    cost ~0.5 s); in the process itself nothing is frozen (an in-process caller's garbage is
    still collected)."""
    import gc

    r = invoke("sweep", SLIDER, "--grid", "tasks.wall.activation.n_max=2", "--methods", "dls", "--workers", 1,
               *SHORT, "--out", tmp_path / "a")
    assert r.exit_code == 0, r.output
    assert gc.get_freeze_count() == 0
    code = ("import atexit, gc, sys\n"
            "atexit.register(lambda: sys.stderr.write(f'frozen={gc.get_freeze_count() > 0}\\n'))\n"
            "from nscli.cli import main\n"
            f"main(['sweep', {str(SLIDER)!r}, '--grid', 'tasks.wall.activation.n_max=2', '--methods', 'dls',"
            f" '--workers', '1', '--duration', '0.3', '--no-figures', '--out', {str(tmp_path / 'b')!r}])")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "frozen=True" in p.stderr, p.stderr
