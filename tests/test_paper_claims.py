"""The shipped scenarios against the papers' claims (Dietrich et al. 2012, 2013).

Each test runs the real closed loop (PyBullet plant, Pinocchio controller). Where the
simulation does not reproduce a claim exactly, the test states what it does show and
docs/findings.md gives the numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scenario_runs import run


@pytest.fixture(scope="module")
def sim1():
    return run("planar4_sim1")


def test_sim1_all_levels_converge_within_half_a_second(sim1):
    """2013 Sec. VII-A: 'They all converge to zero within less than 0.5 s.'"""
    res, m = sim1
    for name in ("tcp", "rotation", "joint1"):
        st = m["levels"][name]["settling_time"]
        assert st is not None and st < 0.5, (name, st)
    k = int(round(0.5 / res.scenario.sim.dt))
    assert np.all(res.series.error[k:] < 1e-3)


def test_sim1_tau_mu_is_power_conserving_but_not_small(sim1):
    """2013 eq. (22): P_mu = tau_mu^T q' = 0; tau_mu itself reaches tens of Nm."""
    res, m = sim1
    s = res.series
    assert m["tau_mu_max"] > 10.0
    scale = np.max(np.abs(s.tau_mu)) * np.max(np.abs(s.v))  # [W], the power it could carry
    assert m["tau_mu_power_max"] < 1e-8 * scale


def test_sim1_strict_hierarchy(sim1):
    """Dynamically consistent projection: the lower levels cause no acceleration above."""
    _, m = sim1
    for name in ("tcp", "rotation"):
        assert m["levels"][name]["priority_leak_max"] < 1e-9


def test_sim2_energies():
    """2013 Fig. 7: S_2 non-increasing for t > 0.25 s; S_3 'as soon as level 2 has converged'.

    Measured: S_2 never increases after 0.25 s; S_3 still has bumps of ~1e-4 J after
    0.4 s (the paper says non-increasing after 0.4 s) and is non-increasing after 1.0 s.
    """
    res, m = run("planar4_sim2")
    s = res.series
    S = s.kinetic + s.potential
    t = s.t
    dS2 = np.diff(S[t >= 0.25, 1])
    assert dS2.max() <= 1e-12
    dS3 = np.diff(S[t >= 0.4, 2])
    bumps = dS3[dS3 > 0].sum()
    assert 0 < bumps < 1e-3  # the finding: small, but not zero
    assert np.diff(S[t >= 1.0, 2]).max() <= 1e-12
    assert np.diff(S[:, 0]).max() <= 1e-12  # Prop. 1: S_1 never increases, from t = 0
    assert S[-1, 0] < 1e-9 and m["levels"]["tcp"]["settling_time"] < 1.0


@pytest.fixture(scope="module")
def planar3():
    out = {}
    for method in ("continuous", "discontinuous"):
        for weighting in ("dynamic", "identity"):
            out[method, weighting] = run("planar3_singularity", **{
                "projector.method": method, "projector.weighting": weighting})
    return out


@pytest.mark.parametrize("weighting", ["dynamic", "identity"])
def test_planar3_continuous_removes_torque_jumps(planar3, weighting):
    """2012 Fig. 7: discontinuous projection jumps at the switchings, continuous does not."""
    _, mc = planar3["continuous", weighting]
    _, md = planar3["discontinuous", weighting]
    assert md["levels"]["singularity"]["activation_switches"] > 10
    assert md["torque_jump_max"] >= 10.0 * mc["torque_jump_max"]
    assert mc["torque_rate_violations"] == 0 < md["torque_rate_violations"]


@pytest.mark.parametrize("method", ["continuous", "discontinuous"])
def test_planar3_singularity_avoided(planar3, method):
    """z (manipulability) stays above `full` = 0.10 under the dynamic weighting W = M (findings:
    z_min; under W = I the discontinuous run reaches z = 0.004, a finding of docs/findings.md)."""
    res, m = planar3[method, "dynamic"]
    full = next(t for t in res.scenario.tasks if t.is_constraint).activation.full
    assert m["levels"]["singularity"]["z_min"] > full


def test_planar3_dynamic_weighting_strict_while_fully_active(planar3):
    """J_1 M^-1 N tau_2 = 0 while the constraint is fully active (W = M)."""
    _, m = planar3["discontinuous", "dynamic"]
    L = m["levels"]["singularity"]
    assert L["time_fully_active"] > 1.0
    assert L["priority_leak_max_full"] < 1e-9


def test_planar3_static_projector_passes_fig6_test_but_leaks(planar3):
    """W = I: J_1^{+T} N tau_2 = 0 (2012 Fig. 6) holds, yet J_1 M^-1 N tau_2 != 0.

    The rods couple the joint inertias, so the static projector lets the Cartesian
    impedance accelerate the constrained direction: the benchmark shows it.
    """
    _, m = planar3["discontinuous", "identity"]
    L = m["levels"]["singularity"]
    assert L["time_fully_active"] > 0.1
    assert L["priority_leak_force_max_full"] < 1e-9
    assert L["priority_leak_max_full"] > 1.0  # [1/s^2 in z units]: a real acceleration


def test_planar3_continuous_strict_once_fully_active():
    """A fast approach drives the continuous activation past `full` (a steady conflict
    settles inside the band); while fully active the hierarchy is strict."""
    _, m = run("planar3_singularity", **{
        "tasks.singularity.stiffness": 200, "tasks.singularity.damping": 2,
        "tasks.tcp.trajectory": {"kind": "min_jerk", "waypoints": [
            {"t": 0.0, "value": [-1.0382, 0.8238]}, {"t": 1.0, "value": [-0.6, 1.8]}]},
    })
    L = m["levels"]["singularity"]
    assert L["time_fully_active"] > 0.01
    assert L["priority_leak_max_full"] < 1e-9


@pytest.mark.parametrize("n_max", [2.0, 5.0, 20.0])
def test_slider_projected_torque_rate_obeys_eq17(n_max):
    """2012 eq. (17): |d/dt (N tau_sec)| <= N'_max |z'| |tau_sec| + N |tau_sec'|."""
    res, m = run("slider_wall", **{"tasks.wall.activation": {"full": 0.8, "n_max": n_max, "direction": "increasing"}})
    s = res.series
    dt = res.scenario.sim.dt
    tau_sec = s.tau_raw[:, 1, 0]
    zdot = s.v[:, 0]
    bound = n_max * np.abs(zdot * tau_sec) + np.abs(np.gradient(tau_sec, dt))
    rate = np.abs(np.diff(s.tau_levels[:, 1, 0])) / dt
    # the step is one explicit Euler step: allow the change of the bound within it
    assert np.all(rate <= np.maximum(bound[:-1], bound[1:]) * 1.02 + 1e-9)
    assert m["levels"]["wall"]["time_active"] > 0  # the wall was reached


@pytest.mark.parametrize("n_max, quoted", [(2.0, "2.00"), (5.0, "5.00"), (20.0, "19.98")])
def test_slider_closed_loop_traces_fig3_slope(n_max, quoted):
    """README (sweeps/slider_nmax.yaml): with the wall a pure projection lock (stiffness 0)
    the mass traces N_des(z), steepest slope max |dN_des/dz| = N'_max, computed as the
    sweep's fig3 does (unique z, resampled on 600 points, np.gradient)."""
    res, _ = run("slider_wall", **{"tasks.wall.activation.n_max": n_max, "tasks.wall.stiffness": 0})
    x, y = res.series.z[:, 0], 1.0 - res.series.gate[:, 0]
    xu, idx = np.unique(x, return_index=True)
    xs = np.linspace(xu[0], xu[-1], 600)
    slope = np.abs(np.gradient(np.interp(xs, xu, y[idx]), xs)).max()
    assert abs(slope - n_max) < 2e-3 * n_max
    assert f"{slope:.2f}" == quoted
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    assert "max |dN_des/dz| = 2.00, 5.00, 19.98 for N'_max = 2, 5, 20" in readme


def test_suite_expectations_hold_on_fresh_runs():
    """The fast part of the shipped suite's expectations (slider x 6, planar4 sim 1: 7 runs;
    slider_wall/tsid skipped without the TSID environment) on fresh runs; `nscli check` in
    .ci/run evaluates all of them on fresh runs."""
    from nscli import check as chk

    suite = chk.load_suite(Path(__file__).resolve().parent.parent / "scenarios" / "suite.yaml")
    rep = chk.check(suite, only=["slider_wall/*", "planar4_sim1/continuous"])
    assert len(rep.runs) == 7 and not rep.failed
    assert {r.spec.key for r in rep.skipped} <= {"slider_wall/tsid"}
    exps = [(r.spec.key, e.expectation.metric, e.status) for r in rep.runs for e in r.expectations]
    assert len(exps) >= 10
    assert all(st == "ok" for *_, st in exps), [x for x in exps if x[2] != "ok"]
