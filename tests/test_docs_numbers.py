"""The numbers docs/findings.md and README quote from the shipped runs, against the
committed baselines (which `nscli check` compares with fresh runs in CI), to the precision
they are printed with. A change that moves a quoted metric fails here until the text is
regenerated, so the docs cannot drift from what the simulation does.

Numbers the docs quote from runs that are not in the suite (N'_max 2 and 20 of the
slider, the 3-DOF fast approach) are asserted by the tests that make those runs
(test_paper_claims.py); benchmark timings are measurements, not asserted.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from nscli.metrics import flatten

ROOT = Path(__file__).resolve().parent.parent
FINDINGS = (ROOT / "docs" / "findings.md").read_text()
BASE = ROOT / "results" / "baselines"


def m(run: str, key: str):
    return flatten(json.loads((BASE / f"{run}.json").read_text())["metrics"])[key]


def g(digits: int):
    """%.{digits}g as the docs print it: 1.88e-7, not 1.88e-07."""
    def f(x):
        return re.sub(r"e-0(\d)", r"e-\1", f"{x:.{digits}g}")
    return f


def fixed(places: int):
    return lambda x: f"{x:.{places}f}"


def i(x):
    return str(int(x))


def cells(doc: str, prefix: str) -> list[str]:
    """The cells of the one table row starting with ``prefix``."""
    lines = [ln for ln in doc.splitlines() if ln.startswith(prefix)]
    assert len(lines) == 1, (prefix, lines)
    return [c.strip() for c in lines[0].strip().strip("|").split("|")]


P3 = "planar3_singularity"
P3I = "planar3_singularity_identity"
S = "levels.singularity."
ROWS = [  # (row prefix, [(cell, run, metric, format)])
    ("| dynamic | continuous |", [(2, f"{P3}/continuous", "torque_jump_max", g(3)), (3, f"{P3}/continuous", "torque_rate_violations", i),
                                 (4, f"{P3}/continuous", S + "activation_switches", i), (5, f"{P3}/continuous", S + "time_full", fixed(3)),
                                 (8, f"{P3}/continuous", S + "z_min", fixed(3))]),
    ("| dynamic | discontinuous |", [(2, f"{P3}/discontinuous", "torque_jump_max", g(3)),
                                    (3, f"{P3}/discontinuous", "torque_rate_violations", i),
                                    (4, f"{P3}/discontinuous", S + "activation_switches", i),
                                    (5, f"{P3}/discontinuous", S + "time_full", fixed(3)),
                                    (6, f"{P3}/discontinuous", S + "priority_leak_max_full", g(2)),
                                    (7, f"{P3}/discontinuous", S + "priority_leak_force_max_full", g(2)),
                                    (8, f"{P3}/discontinuous", S + "z_min", fixed(3))]),
    ("| dynamic | dls |", [(2, f"{P3}/dls", "torque_jump_max", g(3)), (3, f"{P3}/dls", "torque_rate_violations", i),
                          (4, f"{P3}/dls", S + "activation_switches", i), (5, f"{P3}/dls", S + "time_full", fixed(3)),
                          (8, f"{P3}/dls", S + "z_min", fixed(3))]),
    ("| identity | continuous |", [(2, f"{P3I}/continuous", "torque_jump_max", g(3)),
                                  (3, f"{P3I}/continuous", "torque_rate_violations", i),
                                  (8, f"{P3I}/continuous", S + "z_min", fixed(3))]),
    ("| identity | discontinuous |", [(2, f"{P3I}/discontinuous", "torque_jump_max", g(3)),
                                     (3, f"{P3I}/discontinuous", "torque_rate_violations", i),
                                     (4, f"{P3I}/discontinuous", S + "activation_switches", i),
                                     (5, f"{P3I}/discontinuous", S + "time_full", fixed(3)),
                                     (6, f"{P3I}/discontinuous", S + "priority_leak_max_full", g(2)),
                                     (7, f"{P3I}/discontinuous", S + "priority_leak_force_max_full", g(2)),
                                     (8, f"{P3I}/discontinuous", S + "z_min", fixed(3))]),
    ("| 5 |", [(1, "slider_wall/continuous", "torque_jump_max", fixed(2)),
               (2, "slider_wall/discontinuous", "torque_jump_max", g(3)),
               (3, "slider_wall/discontinuous", "levels.wall.activation_switches", i)]),
] + [
    (f"| {meth} | ", [(1, f"panda_table/{meth}", "torque_jump_max", fmt), (2, f"panda_table/{meth}", "torque_rate_violations", i),
                      (3, f"panda_table/{meth}", "levels.table_avoidance.activation_switches", i),
                      (4, f"panda_table/{meth}", "levels.table_avoidance.contact_episodes", i),
                      (5, f"panda_table/{meth}", "levels.table_avoidance.min_distance", fixed(3))])
    for meth, fmt in (("continuous", g(2)), ("discontinuous", g(3)), ("dls", fixed(1)))
]
BAXTER = [  # second table with method rows: baxter_hands (its own prefix: 7 cells)
    (meth, [(1, "torque_jump_max", jf), (2, "torque_rate_violations", i), (3, "levels.hands.activation_switches", i),
            (4, "levels.hands.min_distance", fixed(3)), (5, "feasibility_ratio_min", ff),
            (6, "levels.right_tcp.error_rms", fixed(3))])
    for meth, jf, ff in (("continuous", g(2), g(2)), ("discontinuous", g(3), g(2)), ("dls", g(3), g(2)))
]
UR5 = [
    ("| continuous (A_des", "continuous", g(2), g(2)), ("| discontinuous (epsilon", "discontinuous", g(3), g(2)),
    ("| dls (lambda", "dls", g(2), g(3)),
]


def section(title: str) -> str:
    """The text of the findings section whose heading contains ``title``."""
    parts = re.split(r"^## ", FINDINGS, flags=re.M)
    hit = [p for p in parts if title in p.splitlines()[0]]
    assert len(hit) == 1, title
    return hit[0]


@pytest.mark.parametrize("prefix, quoted", ROWS, ids=[r[0] for r in ROWS])
def test_findings_tables(prefix, quoted):
    doc = section("Fig. 10-11") if prefix.startswith(("| continuous", "| discontinuous", "| dls")) else FINDINGS
    c = cells(doc, prefix)
    for k, run, key, fmt in quoted:
        assert c[k] == fmt(m(run, key)), (prefix, key, c[k], m(run, key))


@pytest.mark.parametrize("meth, quoted", BAXTER, ids=[b[0] for b in BAXTER])
def test_findings_baxter(meth, quoted):
    c = cells(section("Fig. 8-9"), f"| {meth} |")
    for k, key, fmt in quoted:
        assert c[k] == fmt(m(f"baxter_hands/{meth}", key)), (key, c[k])


@pytest.mark.parametrize("prefix, meth, jf, lf", UR5, ids=[u[1] for u in UR5])
def test_findings_ur5(prefix, meth, jf, lf):
    c = cells(FINDINGS, prefix)
    run = f"ur5_singularity/{meth}"
    assert c[1] == jf(m(run, "torque_jump_max")) and c[2] == i(m(run, "torque_rate_violations"))
    assert c[3] == lf(m(run, "levels.tcp.priority_leak_max"))
    assert c[4] == fixed(3)(m(run, "levels.tcp.error_rms")) and c[5] == i(m(run, "torque_saturation_steps"))


def test_findings_dynamic_hierarchies():
    for prefix, run, k in (("| panda_task_switch | orientation enters |", "panda_task_switch", 0),
                           ("| panda_task_switch | orientation leaves |", "panda_task_switch", 1),
                           ("| planar4_priority_swap | rotation", "planar4_priority_swap", 0),
                           ("| planar4_priority_swap | and back |", "planar4_priority_swap", 1)):
        c = cells(FINDINGS, prefix)
        ev = f"events[{k}]."
        jc = m(f"{run}/continuous", ev + "torque_jump_max")
        leak = m(f"{run}/continuous", ev + "priority_leak_max_after")
        assert c[2].split(" / ")[:2] == [g(2)(jc), i(m(f"{run}/continuous", ev + "torque_rate_violations"))], c
        assert c[2].split(" / ")[2] == g(1)(leak) and leak < 1e-14  # strict after the window
        jd = m(f"{run}/discontinuous", ev + "torque_jump_max")
        assert c[3].split(" / ") == [g(3)(jd), i(m(f"{run}/discontinuous", ev + "torque_rate_violations"))], c


def test_findings_sentences():
    FINDINGS = " ".join(globals()["FINDINGS"].split())  # sentences wrap across lines
    r1, r2 = "planar4_sim1/continuous", "planar4_sim2/continuous"
    st = [fixed(3)(m(r1, f"levels.{n}.settling_time")) for n in ("tcp", "rotation", "joint1")]
    assert f"TCP {st[0]} s, rotation {st[1]} s, joint 1 {st[2]} s" in FINDINGS
    assert f"tau_mu peaks at {fixed(1)(m(r1, 'tau_mu_max'))} Nm while its power max |tau_mu^T q'| is " \
           f"{g(3)(m(r1, 'tau_mu_power_max'))} W" in FINDINGS
    st2 = " / ".join(fixed(3)(m(r2, f"levels.{n}.settling_time")) for n in ("tcp", "rotation", "joint1"))
    assert f"tau_mu peaks at {g(3)(m(r2, 'tau_mu_max'))} Nm with power {g(3)(m(r2, 'tau_mu_power_max'))} W. " \
           f"Settling: {st2} s" in FINDINGS
    j = "panda_joint_limit/"
    sw = "levels.joint1_stop.activation_switches"
    assert (f"continuous {g(2)(m(j + 'continuous', 'torque_jump_max'))} Nm largest step, {i(m(j + 'continuous', sw))} "
            f"switches; discontinuous {g(3)(m(j + 'discontinuous', 'torque_jump_max'))} Nm, "
            f"{i(m(j + 'discontinuous', sw))} switches; dls {g(3)(m(j + 'dls', 'torque_jump_max'))} Nm, "
            f"{i(m(j + 'dls', sw))} switches") in FINDINGS
    assert "every method keeps the joint below 0.43 rad" in FINDINGS
    for meth in ("continuous", "discontinuous", "dls"):
        assert m(j + meth, "levels.joint1_stop.z_max") < 0.43  # z = the joint angle


def test_findings_peer_sentences():
    """The prose of "Continuous projection against QP controllers" quotes suite runs too."""
    text = " ".join(FINDINGS.split())
    a = "arm4c_circle/hqp"
    assert (f"{g(3)(m(a, 'torque_jump_max'))} Nm steps, {i(m(a, 'torque_rate_violations'))} violations, and the "
            f"barrier, fed by the oscillation, changes its active set {i(m(a, 'method.active_set_changes'))} times") in text
    leaks = [g(2)(m(f"planar4_sim{k}/hqp", "levels.tcp.priority_leak_max")) for k in (1, 2)]
    wl = [g(2)(m(f"planar4_sim{k}/weighted", "levels.tcp.priority_leak_max")) for k in (1, 2)]
    assert f"hqp's top-level leak is {leaks[0]} (sim 1) and {leaks[1]} (sim 2) m/s^2" in text
    assert f"weighted leaks {wl[0]} and {wl[1]} m/s^2" in text
    assert f"z_min {g(9)(m('panda_table/hqp', 'levels.table_avoidance.z_min'))} m on panda_table" in text


def test_findings_identity_dls_row_fresh():
    """The one row of the planar3 table that is not a suite run: run it."""
    from scenario_runs import run

    _, mm = run(P3, **{"projector.method": "dls", "projector.weighting": "identity"})
    L = mm["levels"]["singularity"]
    c = cells(FINDINGS, "| identity | dls |")
    assert c[2:6] == [g(3)(mm["torque_jump_max"]), i(mm["torque_rate_violations"]), i(L["activation_switches"]),
                      fixed(3)(L["time_full"])]
    assert c[8] == fixed(3)(L["z_min"])


@pytest.mark.parametrize("n_max", [2, 20])
def test_findings_slider_rows_fresh(n_max):
    """The slider table's N'_max = 2 and 20 rows (the suite runs N'_max = 5): run them."""
    from scenario_runs import run

    act = {"tasks.wall.activation": {"full": 0.8, "n_max": n_max, "direction": "increasing"}}
    _, mc = run("slider_wall", **act)
    _, md = run("slider_wall", **act, **{"projector.method": "discontinuous"})
    c = cells(FINDINGS, f"| {n_max} |")
    assert c[1:] == [fixed(2)(mc["torque_jump_max"]), g(3)(md["torque_jump_max"]),
                     i(md["levels"]["wall"]["activation_switches"])]


EXACT = [(label, run, meth, task)
         for meths, runs in ((("continuous", "discontinuous", "dls"),
                              (("arm4c_circle (fitted)", "arm4c_circle", "ball_avoidance"),
                               ("arm4c_circle_convex", "arm4c_circle_convex", "ball_avoidance"))),
                             (("continuous", "discontinuous", "dls", "hqp"),
                              (("panda_wall_fitted", "panda_wall_fitted", "wall_avoidance"),
                               ("panda_wall_convex", "panda_wall_convex", "wall_avoidance"))))
         for meth in meths for label, run, task in runs]


@pytest.mark.parametrize("label, run, meth, task", EXACT, ids=[f"{e[1]}/{e[2]}" for e in EXACT])
def test_findings_exact_bodies(label, run, meth, task):
    """The fitted-capsule vs convex-hull table (geometry: convex) from the suite's baselines."""
    c = cells(section("Exact robot bodies"), f"| {label} | {meth} |")
    r = f"{run}/{meth}"
    sw = m(r, f"levels.{task}.activation_switches")
    assert c[2:] == [g(3)(m(r, "torque_jump_max")), i(m(r, "torque_rate_violations")),
                     "-" if sw is None else i(sw), fixed(4)(m(r, f"levels.{task}.min_distance"))], c


@pytest.mark.parametrize("kappa, readme_row, findings_row", [
    (0.0, "| kappa 0 (hard minimum) |", "| kappa 0 |"),
    (0.0005, "| kappa 0.5 mm |", "| kappa 0.5 mm |"),
    (0.001, "| kappa 1 mm (default) |", "| kappa 1 mm (default) |"),
    (0.002, "| kappa 2 mm |", "| kappa 2 mm |"),
    (0.005, "| kappa 5 mm |", "| kappa 5 mm |"),
    (0.01, "| kappa 10 mm |", "| kappa 10 mm |")])
def test_smoothing_table_fresh(kappa, readme_row, findings_row):
    """README / findings: `smoothing` re-examined on baxter_hands (sweeps/baxter_smoothing.yaml),
    every row from fresh runs; bias = max of true minimum - z while active."""
    import numpy as np
    from scenario_runs import run

    res, met = run("baxter_hands", **{"tasks.hands.smoothing": kappa})
    s = res.series
    active = s.gate[:, 0] > 0
    bias = 1000.0 * float(np.max(s.distance[active, 0] - s.z[active, 0]))
    step = float(np.abs(np.diff(s.tau_levels[:, 0, :], axis=0)).max())
    lv = met["levels"]["hands"]
    jump, viol = g(3)(met["torque_jump_max"]), i(met["torque_rate_violations"])
    readme = (ROOT / "README.md").read_text()
    assert cells(readme, readme_row)[1:] == [jump, viol, fixed(2)(bias), fixed(4)(lv["min_distance"])]
    assert cells(FINDINGS, findings_row)[1:] == [jump, viol, g(3)(step), fixed(2)(bias), fixed(4)(lv["min_distance"]),
                                                 fixed(4)(lv["z_min"])]


def test_findings_physical_table():
    """The physical-table table, against the baselines of its suite runs."""
    rows = [(f"| {meth} |", f"panda_table_physical/{meth}") for meth in ("continuous", "discontinuous", "dls", "hqp",
                                                                        "weighted")]
    rows.append(("| continuous, avoidance on the wrist only |", "panda_table_physical_wrist_only/continuous"))
    doc = section("Obstacles the plant can touch")
    for prefix, run in rows:
        c = _row_cells(doc, prefix, 0)  # the first table's row
        assert c[1:] == [i(m(run, "contact_steps")), g(4)(m(run, "contact_force_max")), g(4)(m(run, "contact_impulse")),
                         fixed(4)(m(run, "levels.table_avoidance.min_distance")), g(3)(m(run, "torque_jump_max")),
                         i(m(run, "torque_rate_violations"))], (prefix, c)
    w = "panda_table_physical_wrist_only/continuous"
    text = " ".join(doc.split())
    assert f"land at t = {5.0 - m(w, 'contact_steps') * 0.001:.3f} s" in text  # in contact from then to the end
    assert f"({g(4)(m(w, 'contact_force_max'))} N for 1 ms" in text
    assert f"by at most {g(2)(m(w, 'contact_penetration_max'))} m" in text
    assert f"({g(3)(m(w, 'torque_jump_max'))} Nm, {i(m(w, 'torque_rate_violations'))} violations)" in text
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"(a {g(4)(m(w, 'contact_force_max'))} N impact step)" in readme
    assert f"stay in contact for {i(m(w, 'contact_steps'))} steps" in readme


def test_findings_physical_table_fast():
    doc = section("Obstacles the plant can touch")
    for meth in ("continuous", "discontinuous", "dls", "hqp", "weighted"):
        run = f"panda_table_physical_fast/{meth}"
        c = _row_cells(doc, f"| {meth} |", 1)  # the second table's row
        assert c[1:] == [i(m(run, "contact_steps")), g(4)(m(run, "contact_force_max")), g(3)(m(run, "contact_impulse")),
                         fixed(4)(m(run, "levels.table_avoidance.min_distance")),
                         i(m(run, "torque_saturation_steps"))], (meth, c)
    f = "panda_table_physical_fast/"
    imp = [m(f + meth, "contact_impulse") for meth in ("continuous", "discontinuous", "dls")]
    sat = [m(f + meth, "torque_saturation_steps") for meth in ("continuous", "discontinuous", "dls")]
    clear = [m(f + meth, "levels.table_avoidance.min_distance") * 1e3 for meth in ("hqp", "weighted")]
    text = " ".join(doc.split())
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"one step's impulse of {min(imp):.0f}-{max(imp):.0f} N s" in text
    assert f"hit the table once, {min(imp):.0f}-{max(imp):.0f} N s in one step" in readme
    assert f"clipped in {min(sat)}-{max(sat)} steps" in text
    assert f"stops the hand {min(clear):.0f}-{max(clear):.0f} mm above" in text
    assert f"stops the hand {min(clear):.0f}-{max(clear):.0f} mm above" in readme


def _row_cells(doc: str, prefix: str, k: int) -> list[str]:
    """The cells of the k-th table row starting with ``prefix`` (two tables share row names)."""
    lines = [ln for ln in doc.splitlines() if ln.startswith(prefix)]
    return [c.strip() for c in lines[k].strip().strip("|").split("|")]


def test_findings_convex_smoothness_fresh():
    """findings / README (Exact robot bodies): how fast the distance Jacobian changes along
    arm4c_circle_convex's path for the hulls and the fitted capsules (both evaluated at the
    run's states; |dJ| / |dq| per step), from a fresh run."""
    import numpy as np
    from scenario_runs import run

    from nscli.scenario import load_scenario
    from nscli.state import State

    res, _ = run("arm4c_circle", **{"tasks.ball_avoidance.geometry": "convex"})
    s = res.series
    dq = np.linalg.norm(np.diff(s.q, axis=0), axis=1)
    moving = dq > 0
    active = (s.gate[1:, 0] > 0)[moving]
    out = {}
    for geo in ("convex", "primitives"):
        sc = load_scenario(ROOT / "scenarios" / "arm4c_circle.yaml", {"tasks.ball_avoidance.geometry": geo})
        (task,) = [t for t in sc.tasks if t.name == "ball_avoidance"]
        st = State(sc.robot, np.array(sc.sim.gravity))
        J = []
        for q in s.q:
            st.update(0.0, q, np.zeros_like(q))
            J.append(task.evaluate(st).J[0].copy())
        r = np.linalg.norm(np.diff(np.array(J), axis=0), axis=1)[moving] / dq[moving]
        out[geo] = (g(2)(r.max()), fixed(2)(np.median(r[active])))
    (hm, hmed), (cm, cmed) = out["convex"], out["primitives"]
    text = " ".join(section("Exact robot bodies").split())
    assert f"max |dJ|/|dq| {hm} m/rad vs {cm} for the capsules, median while active {hmed} vs {cmed})" in text
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"path max |dJ|/|dq| {hm} m/rad for the hulls vs {cm} for the fitted capsules" in readme


def test_findings_convex_witness_jump_fresh():
    """findings (Exact robot bodies): the step of panda_wall_convex/continuous's largest torque
    change is a jump of the hull's witness across a face parallel to the wall, from a fresh run."""
    import numpy as np
    from scenario_runs import run

    res, met = run("panda_wall", **{"robot.name": "panda_meshes", "tasks.wall_avoidance.geometry": "convex"})
    s = res.series
    (i,) = [k for k, t in enumerate(res.scenario.tasks) if t.name == "wall_avoidance"]
    k = int(np.argmax(np.abs(np.diff(s.tau, axis=0)).max(axis=1)))  # the step k -> k + 1
    assert np.abs(s.tau[k + 1] - s.tau[k]).max() == met["torque_jump_max"]
    p0, p1 = s.points[k, i, 0], s.points[k + 1, i, 0]
    text = " ".join(section("Exact robot bodies").split())
    assert (f"at t = {s.t[k + 1]:.3f} s the witness jumps {1e3 * np.linalg.norm(p1 - p0):.0f} mm (y from "
            f"{p0[1]:.3f} to {p1[1]:.3f} m) at activation {s.gate[k, i]:.2f}, a {g(2)(met['torque_jump_max'])} Nm "
            "step under the continuous method") in text


def _baxter_far(y: float, kappa: float):
    """baxter_hands with the right TCP's middle waypoint at y (findings: the issue's Baxter case)."""
    import yaml
    from scenario_runs import run

    raw = yaml.safe_load((ROOT / "scenarios" / "baxter_hands.yaml").read_text())
    (tcp,) = [t for t in raw["tasks"] if t["name"] == "right_tcp"]
    wps = tcp["trajectory"]["waypoints"]
    wps[1]["value"][1] = y
    return run("baxter_hands", **{"tasks.right_tcp.trajectory.waypoints": wps, "tasks.hands.smoothing": kappa})


def test_findings_baxter_far_fresh():
    """findings (the issue's Baxter case re-examined): driven to y = 0.55 and 0.40 m the
    largest steps are not the self-collision level's (it is inactive there), from fresh runs."""
    import numpy as np

    text = " ".join(FINDINGS.split())
    jumps = []
    for kappa in (0.0, 0.001, 0.005):
        res, met = _baxter_far(0.55, kappa)
        jumps.append(met["torque_jump_max"])
        if kappa == 0.001:
            s, rob = res.series, res.scenario.robot
            dtau = np.abs(np.diff(s.tau, axis=0))
            k = int(np.argmax(dtau.max(axis=1)))
            lv = np.abs(np.diff(s.tau_levels, axis=0))[k].max(axis=1)  # each level's step there
            assert s.gate[k + 1, 0] == 0.0
            assert (f"the largest step ({met['torque_jump_max']:.1f} Nm on {rob.joint_names[int(np.argmax(dtau[k]))]} "
                    f"at t = {s.t[k + 1]:.3f} s) is in the posture level's torque ({lv[2]:.1f} Nm) while the "
                    f"self-collision constraint is inactive (activation 0, distance {s.distance[k + 1, 0]:.3f} m)") in text
            assert f"of the {met['torque_rate_violations']} violating steps" in text
    assert f"gives {min(jumps):.0f}-{max(jumps):.0f} Nm for every smoothing" in text
    own = []
    for kappa in (0.0, 0.001, 0.005):
        res, met = _baxter_far(0.40, kappa)
        s = res.series
        own.append(float(np.abs(np.diff(s.tau_levels[:, 0, :], axis=0)).max()))
        if kappa == 0.001:
            k = int(np.argmax(np.abs(np.diff(s.tau, axis=0)).max(axis=1)))
            tcp = float(np.abs(np.diff(s.tau_levels[:, 1, :], axis=0))[k].max())
            assert s.gate[k + 1, 0] == 0.0
            assert (f"y = 0.40 m: {met['torque_jump_max']:.1f} Nm (the right TCP level, {tcp:.1f} Nm, at "
                    f"t = {s.t[k + 1]:.3f} s, joints at their limits, torque saturated), "
                    f"{met['torque_rate_violations']} violations") in text
    assert f"(its largest: {own[0]:.1f} / {own[1]:.1f} / {own[2]:.1f} Nm for kappa = 0 / 1 / 5 mm at y = 0.40)" in text


def test_findings_tsid_sentences():
    """The TSID prose of "Continuous projection against QP controllers" quotes the suite's
    tsid runs (their baselines are made in the TSID environment; this reads only the files)."""
    text = " ".join(section("Continuous projection against QP controllers").split())
    s, u = "slider_wall/", "ur5_singularity/"
    assert m(s + "hqp", "torque_jump_max") == m(s + "weighted", "torque_jump_max")  # "hqp/weighted ... with"
    assert (f"on the slider it is a hard stop with a {g(3)(m(s + 'tsid', 'torque_jump_max'))} Nm impulse where the "
            f"damped barrier of hqp/weighted stops at `full` with {fixed(2)(m(s + 'hqp', 'torque_jump_max'))} Nm") in text
    assert abs(m(s + "tsid", "levels.wall.z_max") - 0.8) < 1e-12  # the stop at `full` = 0.8 (slider_wall.yaml)
    assert (f"drives the TCP into the singularity (rms {g(2)(m(u + 'tsid', 'levels.tcp.error_rms'))} vs "
            f"{g(2)(m(u + 'continuous', 'levels.tcp.error_rms'))}) at the price of "
            f"{i(m(u + 'tsid', 'torque_rate_violations'))} torque-rate violations") in text
    jumps = [f"{m(f'planar4_sim{k}/tsid', 'torque_jump_max'):.0f}" for k in (1, 2)]
    assert f"TSID's largest steps there are of the same size ({jumps[0]} Nm on sim 1, {jumps[1]} Nm on sim 2" in text
