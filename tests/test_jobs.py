"""The job runner shared by `nscli check` and `nscli sweep` (nscli.jobs): worker processes
reused and warmed up once, no process left behind when the driver is SIGKILLed, a Dask
cluster without workers stopped with a clear error (finished runs kept)."""

from __future__ import annotations

import os
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from nscli import jobs
from nscli import sweep as sw
from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SLIDER = ROOT / "scenarios" / "slider_wall.yaml"


def slider_job(key: str, duration: float = 0.05) -> jobs.Job:
    return jobs.Job(key, str(SLIDER), (("sim.duration", duration), jobs.method_override("dls")))


def test_pool_workers_are_reused_and_warm_up_once(monkeypatch):
    import jobs_warm

    shutil.rmtree(jobs_warm.folder(), ignore_errors=True)
    monkeypatch.setattr(jobs.worker, "WARM_UP", [*jobs.WARM_UP, "jobs_warm:record"])
    try:
        out = jobs.run_ordered([slider_job(f"j{i}") for i in range(6)], jobs.PoolEngine(2))
        assert [o.status for o in out] == ["ok"] * 6
        pids = {int(o.worker.rsplit(":", 1)[1]) for o in out}
        assert len(pids) <= 2 and os.getpid() not in pids  # 6 jobs on at most 2 processes
        warmed = {int(p.name): p.read_text().count("warm") for p in jobs_warm.folder().iterdir()}
        assert pids <= set(warmed) and all(warmed[p] == 1 for p in pids)  # once per process
        serial = jobs.run_ordered([slider_job(f"j{i}") for i in range(2)], jobs.SerialEngine())  # warms up here too
        assert [o.doc["metrics"] for o in serial] == [o.doc["metrics"] for o in out[:2]]  # same results in-process
    finally:  # the folder is outside pytest's tmp_path (the workers cannot be told it): always remove it
        shutil.rmtree(jobs_warm.folder(), ignore_errors=True)


def test_forkserver_preload_runs_the_default_warm_up():
    """The pool's forkserver imports nscli.jobs.preload last: it runs the default warm-up
    there (kernels loaded once), and workers forked from it find it done."""
    from nscli.jobs import engines

    assert engines.PRELOAD[-1] == "nscli.jobs.preload"
    code = ("import sys\nimport nscli.jobs.preload\nfrom nscli.jobs import worker\n"
            "print(sorted(worker._done) == sorted(worker.WARM_UP), 'nscli.kernels.hierarchy' in sys.modules,"
            " worker.warm_up_once() is None)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "True", "True"], out.stdout + out.stderr


@pytest.mark.parametrize("kernels", ["compiled", "numpy"])
def test_pool_leaves_no_temporary_folder(tmp_path, kernels):
    """The plant's stripped URDFs go to a temporary folder per process; pool workers end
    with os._exit (no atexit clean-up), so each used to leave its folder behind. The
    forkserver's warm-up makes one its workers inherit (removed when it exits); with
    NSCLI_KERNELS=numpy there is no warm-up run, and a worker's own folder is removed at
    the worker's exit (multiprocessing's finalizers)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp), NSCLI_NO_PROGRESS="1", NSCLI_KERNELS=kernels)
    cmd = [sys.executable, "-c", "from nscli.cli import main; main()", "sweep", str(ROOT / "scenarios" / "ur5_singularity.yaml"),
           "--grid", "sim.duration=0.05,0.1", "--methods", "dls", "--workers", "2", "--no-figures",
           "--out", str(tmp_path / "out")]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    deadline = time.monotonic() + 20  # the forkserver exits (and cleans up) after the driver
    while list(tmp.glob("nscli-urdf-*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not list(tmp.glob("nscli-urdf-*"))


def test_forkserver_preload_survives_ctrl_c():
    """A Ctrl-C at the terminal reaches the whole process group, the forkserver too; while it
    preloads (imports and warm-up: ~1.3 s, ~30 s on a cold numba cache) it ignores it (the
    driver handles it), instead of dying with a traceback on the user's terminal. Its
    handler is back afterwards (the forkserver's children restore it)."""
    code = ("import os, signal\nimport nscli.jobs.worker as w\n"
            "w.warm_up = lambda: os.kill(os.getpid(), signal.SIGINT)\n"  # a Ctrl-C during the warm-up
            "import nscli.jobs.preload\n"
            "print('alive', signal.getsignal(signal.SIGINT) is signal.default_int_handler)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.split() == ["alive", "True"], out.stdout + out.stderr[-2000:]


def _session(sid: int) -> list[int]:
    """Live processes of session ``sid`` (zombies excluded): the driver and all it started."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":  # fields after the name: state ppid pgrp session
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigkill_of_the_driver_leaves_no_process_holding_its_pipes(tmp_path):
    out = tmp_path / "out"
    args = [SLIDER, "--grid", "tasks.wall.activation.n_max=1:40:40", "--methods", "continuous", "--workers", 2,
            "--out", out, "--duration", "0.3", "--no-figures"]
    cmd = [sys.executable, "-c", "import sys; from nscli.cli import main; sys.exit(main())", "sweep", *map(str, args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 120
    try:
        while not list((out / "slider_wall" / "runs").glob(f"*/{sw.RECORD}")):  # workers running
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no run finished in time"
            time.sleep(0.05)
        family = _session(proc.pid)
        assert len(family) >= 4, family  # driver, forkserver, 2 workers (and the resource tracker)
        os.kill(proc.pid, signal.SIGKILL)  # the driver only: no cleanup, no signal to the others
        proc.wait()
        while _session(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _session(proc.pid), f"left behind: {_session(proc.pid)} of {family}"
        for pipe in (proc.stdout, proc.stderr):  # nobody holds the caller's pipes: EOF now
            assert select.select([pipe], [], [], 10)[0], "pipe still open"
            pipe.read()
    finally:
        for pid in _session(proc.pid):
            os.kill(pid, signal.SIGKILL)


def test_dask_cluster_whose_workers_are_all_gone_stops_with_the_finished_runs_kept(tmp_path):
    from distributed import LocalCluster

    design = sw.SweepDesign("gone", (SLIDER,), grid=(sw.Axis("tasks.wall.activation.n_max", tuple(range(1, 9))),),
                            methods=("continuous",), fixed=(("sim.duration", 0.3),))
    seen = []
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:

        def on_result(p, spec, outcome):
            seen.append(spec.run_id)
            if len(seen) == 1:
                cluster.scale(0)  # every worker leaves; 7 runs wait for one that never comes

        engine = sw.DaskEngine(cluster.scheduler_address, worker_timeout=2.0)
        t0 = time.monotonic()
        with pytest.raises(jobs.EngineError, match="no Dask worker has been connected for 2 s"):
            sw.run_sweep(design, tmp_path, engine, figures=False, on_result=on_result)
        assert time.monotonic() - t0 < 90
    kept = {p.parent.name for p in (tmp_path / "gone" / "runs").glob(f"*/{sw.RECORD}")}
    assert kept == set(seen) and 1 <= len(kept) < 8
    assert all(sw.read_record(tmp_path / "gone" / "runs" / k)["status"] == "ok" for k in kept)


def test_dask_without_workers_cli_message(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=True, dashboard_address=None) as cluster:
        r = CliRunner().invoke(main, ["sweep", str(SLIDER), "--methods", "dls", "--duration", "0.05", "--no-figures",
                                      "--scheduler", cluster.scheduler_address, "--worker-timeout", "1",
                                      "--out", str(tmp_path)])
    assert r.exit_code == 1, r.output
    assert "no Dask worker has been connected for 1 s; 1 run(s) not finished" in r.output
    assert "every finished run is kept in" in r.output and "Traceback" not in r.output


def test_bench_methods_builds_the_method_override_through_method_override(monkeypatch):
    """`nscli bench --methods` spells no override key of its own (it wrote "projector.method")."""
    from nscli.cli import bench as cli_bench
    from nscli.jobs import job

    seen = []
    monkeypatch.setattr(job, "METHOD_KEY", "projector.method_as_method_override_spells_it")
    monkeypatch.setattr(cli_bench, "load_scenario", lambda path, over: seen.append(over) or object())
    monkeypatch.setattr(cli_bench, "bench_methods", lambda variants, rounds: [])
    r = CliRunner().invoke(main, ["bench", str(SLIDER), "--methods", "continuous,dls", "--duration", "0.5", "--json"])
    assert r.exit_code == 0, r.output
    assert seen == [{"sim.duration": 0.5, "projector.method_as_method_override_spells_it": m}
                    for m in ("continuous", "dls")]


def test_check_and_sweep_build_the_method_override_the_same_way(tmp_path):
    from nscli import check as chk

    suite = chk.load_suite(ROOT / "scenarios" / "suite.yaml")
    spec = suite.runs[0]
    assert spec.job().overrides[-1] == ("projector.method", spec.method) == jobs.method_override(spec.method)
    d = sw.SweepDesign("m", (SLIDER,), methods=("dls",))
    (s,) = sw.plan(d)
    assert ("projector.method", "dls") in s.job().overrides
