"""The default method set of compare, sweep and suite entries without `methods`, and the
compare table's rows, ratios and timing fairness.

The default set is written out here (not taken from the registry): the shipped methods that
run in nscli's own process. tsid (its separate environment) and plugin methods run when named.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from nscli import registry
from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
DEFAULT = ["continuous", "discontinuous", "dls", "hqp", "weighted"]


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture
def no_tsid(monkeypatch, tmp_path):
    """No TSID environment anywhere (as on a fresh install)."""
    monkeypatch.delenv("NSCLI_TSID_PYTHON", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))


# ------------------------------------------------------------------ the default set


def test_default_set_is_the_in_process_shipped_methods():
    assert registry.default_methods() == DEFAULT
    assert "tsid" in registry.shipped_methods()  # shipped, yet opt-in
    assert registry.methods()["tsid"].cls.in_default_set is False  # declared by tsid itself


def test_plugin_methods_are_not_in_the_default_set():
    plugins = [k for k, e in registry.methods().items() if e.origin != "nscli"]
    if not plugins:
        pytest.skip("no plugin method installed (pip install -e examples/plugins/nscli-example)")
    for k in plugins:  # the example plugin's classes inherit in_default_set = True
        assert registry.methods()[k].cls.in_default_set is True
        assert k not in registry.default_methods()


def test_help_texts_name_the_default_set():
    for cmd in ("compare", "sweep"):
        out = " ".join(invoke(cmd, "--help").output.split())
        assert ", ".join(DEFAULT) in out and "tsid, which runs only when named" in out, cmd
    out = invoke("list", "methods").output
    assert f"default set (compare, sweep, suite entries without `methods`): {', '.join(DEFAULT)}; tsid" in out


@pytest.mark.parametrize("scenario", ["panda_table", "planar4_sim1"])
def test_compare_without_methods_runs_the_default_set(tmp_path, no_tsid, scenario):
    """panda_table: tsid refuses its collision constraint; planar4_sim1: tsid could express it,
    but there is no TSID environment. Both ran tsid by default and exited 1."""
    r = invoke("compare", scenario, "--duration", 0.01, "--no-figure", "--out", tmp_path)
    assert r.exit_code == 0, r.output
    df = pd.read_csv(tmp_path / scenario / "comparison.csv")
    assert list(df["method"]) == DEFAULT
    assert sorted(p.name for p in (tmp_path / scenario).iterdir() if p.is_dir()) == DEFAULT


def test_compare_still_refuses_tsid_when_named(tmp_path, no_tsid):
    r = invoke("compare", "planar4_sim1", "--methods", "continuous,tsid", "--duration", 0.01, "--out", tmp_path)
    assert r.exit_code == 1 and "method tsid needs a TSID environment" in r.output


def test_sweep_defaults_to_the_default_set(tmp_path):
    from nscli import sweep as sw

    assert sw.SweepDesign("s", (SCEN / "slider_wall.yaml",)).methods == tuple(DEFAULT)
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"sweep": 1, "scenarios": [str(SCEN / "slider_wall.yaml")],
                                 "grid": {"tasks.wall.stiffness": [100, 200]}}))
    design = sw.load_sweep_file(f)
    assert design.methods == tuple(DEFAULT)
    assert sorted({s.method for s in sw.plan(design)}) == DEFAULT


def test_suite_entry_without_methods_runs_the_default_set(tmp_path):
    from nscli import check as chk

    f = tmp_path / "suite.yaml"
    f.write_text(yaml.safe_dump({"suite": 1, "runs": [{"scenario": str(SCEN / "slider_wall.yaml")},
                                                      {"scenario": str(SCEN / "planar4_sim1.yaml"),
                                                       "methods": ["tsid"]}]}))
    suite = chk.load_suite(f)
    assert [s.key for s in suite.runs] == [f"slider_wall/{m}" for m in DEFAULT] + ["planar4_sim1/tsid"]


def test_shipped_suite_keeps_its_87_runs():
    """The default set left the suite's 87 runs of nscli's own methods as they were; tsid runs
    only where the suite names it (the five scenarios it can express: 92 runs in all)."""
    from nscli import check as chk

    suite = chk.load_suite(SCEN / "suite.yaml")
    own = [s for s in suite.runs if s.method != "tsid"]
    assert len(own) == 87 and len(suite.runs) == 92


# ------------------------------------------------------------------ timing fairness of compare


def test_compare_warms_up_before_the_first_timed_run(tmp_path, monkeypatch):
    """The first method's timed run must not pay the process's first calls: the registered
    warm-up (the kernels from numba's cache) and two untimed steps of every method's run come
    before the first timed run. (Without, panda_table at 1 s, continuous first: loop_time_s
    0.270 s against 0.125 s, setup_time_s 78 ms against 17 ms, the first step 79 ms against
    6.1 ms; medians of 7 processes, README "The compare table".)"""
    from nscli import runner, warmup
    from nscli.jobs import worker

    events: list = []
    real = runner.simulate

    def spy(sc, *args, **kw):
        events.append((sc.method, sc.sim.steps))
        return real(sc, *args, **kw)

    monkeypatch.setattr(worker, "_done", set())  # as in a fresh process
    monkeypatch.setattr(warmup, "load_kernels", lambda: events.append("kernels"))
    monkeypatch.setattr(runner, "simulate", spy)
    r = invoke("compare", "slider_wall", "--methods", "hqp,continuous,dls", "--duration", 0.05, "--no-figure",
               "--out", tmp_path)
    assert r.exit_code == 0, r.output
    methods = ["hqp", "continuous", "dls"]
    assert events == ["kernels", *[(m, 2) for m in methods], *[(m, 50) for m in methods]]


def test_compare_metrics_are_bitwise_those_of_run(tmp_path):
    """The warm-up shares nothing with the timed runs: compare writes the metrics `run` does
    (a schedule scenario: its Schedule object is reset by each run)."""
    a, b = tmp_path / "compare", tmp_path / "run"
    methods = ["continuous", "hqp"]
    r = invoke("compare", "planar4_priority_swap", "--methods", ",".join(methods), "--duration", 1.4,
               "--no-figure", "--out", a)
    assert r.exit_code == 0, r.output
    for m in methods:
        assert invoke("run", "planar4_priority_swap", "--method", m, "--duration", 1.4, "--out", b).exit_code == 0
        got, want = (json.loads((d / "planar4_priority_swap" / m / "metrics.json").read_text()) for d in (a, b))
        assert got["metrics"]["events"] and got["metrics"] == want["metrics"], m  # the swap at 1.0 s included


# ------------------------------------------------------------------ the compare table


def test_ratio_rule_noise_floor():
    """The noise floors are the absolute parts of nscli check's default tolerances (README,
    "Guarding your controller in CI"): 1e-10 for priority leaks, 1e-9 Nm for torque jumps,
    0 for counts and timing."""
    from nscli import comparison as c

    leak = "levels.tcp.priority_leak_max"
    assert c.ratio(leak, 0.1132, 1.772e-18) == c.NA  # was "6.39e+16x"
    assert c.ratio(leak, 0.1132, 1e-10) == c.NA  # at the floor
    assert c.ratio(leak, 4e-10, 2e-10) == "2x"  # above it
    assert c.ratio(leak, 3e-13, 1e-13) is None  # both round-off: no ratio
    assert c.ratio(leak, 1e-13, 0.2) == "5e-13x"  # a reference above the floor keeps its ratio
    assert c.ratio("torque_jump_max", 1.0, 5e-10) == c.NA and c.ratio("torque_jump_max", 1.0, 2e-9) == "5e+08x"
    assert c.ratio("torque_rate_violations", 5, 0) is None and c.ratio("torque_rate_violations", 5, 2) == "2.5x"
    assert c.ratio("timing.loop_time_s", 0.2, 0.1) == "2x"
    assert c.ratio("diverged", True, True) is None and c.ratio(leak, None, 0.1) is None
    assert c.ratio(leak, float("nan"), 0.1) is None


def test_rows_null_for_every_method_are_left_out():
    from nscli import comparison as c

    levels = {"wall": {"level": 1}, "tcp": {"level": 2}}
    flats = [{"levels.wall.priority_leak_force_max_full": None, "levels.tcp.priority_leak_force_max_full": 0.5,
              "levels.tcp.settling_time": None, "levels.wall.z_min": 0.1},
             {"levels.wall.priority_leak_force_max_full": None, "levels.tcp.priority_leak_force_max_full": None,
              "levels.tcp.settling_time": None, "levels.wall.z_min": 0.2}]
    keys = c.keys(flats, levels)
    assert "levels.wall.priority_leak_force_max_full" not in keys  # "-" for every method
    assert "levels.tcp.priority_leak_force_max_full" in keys  # a value for one method
    assert "levels.tcp.settling_time" in keys  # null is a result: never settles
    assert c.cell("levels.tcp.settling_time", flats[0]) == "never"
    assert c.cell("levels.tcp.priority_leak_force_max_full", flats[1]) == "-"
    assert c.cell("levels.tcp.settling_time", {}) == "-"  # no such level for this method


@pytest.fixture(scope="module")
def panda_compare(tmp_path_factory):
    """The reviewer's case: panda_table at 1 s under continuous, discontinuous, dls."""
    out = tmp_path_factory.mktemp("panda_compare")
    r = invoke("compare", "panda_table", "--methods", "continuous,discontinuous,dls", "--duration", 1.0,
               "--no-figure", "--out", out)
    assert r.exit_code == 0, r.output
    return out, r.output


def test_compare_table_cosmetics_panda_table(panda_compare):
    from nscli import comparison as c

    _, output = panda_compare
    lines = output.splitlines()
    leak = [ln for ln in lines if "L2 tcp: priority_leak_max (all steps)" in ln]
    assert len(leak) == 1 and "n/a*" in leak[0] and "e+16x" not in output
    assert " ".join(c.NA_NOTE.split()[:6]) in " ".join(output.split())
    assert not [ln for ln in lines if "table_avoidance: priority_leak_force_max_full" in ln]  # "-" everywhere
    assert [ln for ln in lines if "tcp: priority_leak_force_max_full" in ln]  # continuous has a value


def test_report_page_comparison_has_the_same_rule(panda_compare, tmp_path):
    out, _ = panda_compare
    page = tmp_path / "report.html"
    r = invoke("report", out / "panda_table", "-o", page)
    assert r.exit_code == 0, r.output
    html = page.read_text()
    assert "(n/a*)" in html and "e+16x" not in html and "value is at round-off level (at most the metric" in html
    assert "table_avoidance: priority_leak_force_max_full" not in html
