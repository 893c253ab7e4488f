"""Sweep run ids hash canonical values: a number is one run however it is spelled
(n_max=5 or 5.0, a range that lands on 1.0 or 1), so extending a grid re-uses the points
it shares with the old one (README, "Sweeps")."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from nscli import jobs
from nscli import sweep as sw
from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SLIDER = ROOT / "scenarios" / "slider_wall.yaml"
KEY = "tasks.wall.activation.n_max"


def ids(*values) -> dict:
    d = sw.SweepDesign("c", (SLIDER,), grid=(sw.Axis(KEY, tuple(values)),), methods=("continuous",))
    return {s.params[KEY]: s.run_id for s in sw.plan(d)}


def test_int_and_float_spellings_are_one_run():
    assert sw.parse_grid_option(f"{KEY}=5,5.0,2").values == (5, 2)
    assert ids(5.0) == ids(5) and list(ids(5.0)) == [5] and isinstance(list(ids(5.0))[0], int)
    assert ids(0.5) != ids(5)
    a = ids(*sw.parse_grid_option(f"{KEY}=1:30:12").values)
    b = ids(*sw.parse_grid_option(f"{KEY}=1:30:30").values)
    assert a[1] == b[1] and a[30] == b[30]  # 1:30:12 has 1.0 and 30.0, 1:30:30 has 1 and 30
    assert sw.canonical([1.0, {"a": -0.0, "b": 2.5}, True, "x"]) == [1, {"a": 0, "b": 2.5}, True, "x"]


def test_the_spellings_are_the_same_simulation():
    """What makes the canonical id sound: the scenario reads 5 and 5.0 as the same number."""
    def run(v):
        job = jobs.Job("x", str(SLIDER), (("sim.duration", 0.2), (KEY, v), jobs.method_override("continuous")))
        return jobs.execute(job)

    a, b = run(5), run(5.0)
    assert a.status == b.status == "ok" and a.doc["metrics"] == b.doc["metrics"]


def test_extending_a_grid_reuses_the_shared_points(tmp_path):
    args = [str(SLIDER), "--methods", "dls", "--duration", "0.05", "--workers", "1", "--no-figures", "--out", str(tmp_path)]
    r = CliRunner().invoke(main, ["sweep", *args, "--grid", f"{KEY}=1:3:3"])
    assert r.exit_code == 0 and "3 runs, 0 finished before, 3 to run" in r.output, r.output
    r = CliRunner().invoke(main, ["sweep", *args, "--grid", f"{KEY}=1:3:5"])  # 1.0, 1.5, 2.0, 2.5, 3.0
    assert r.exit_code == 0 and "5 runs, 3 finished before, 2 to run" in r.output, r.output
    r = CliRunner().invoke(main, ["sweep", *args, "--grid", f"{KEY}=3.0,2,1.5"])
    assert r.exit_code == 0 and "3 runs, 3 finished before, 0 to run" in r.output, r.output
