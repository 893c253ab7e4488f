"""``method: tsid``: TSID's own formulation in its own environment, over a pipe.

Expected values come from outside the code under test: TSID's torque is checked against
the inverse dynamics of nscli's Pinocchio model (another Pinocchio version in another
process), against TSID's documented QP (sum_i w_i ||J_i q'' - a_i||^2 + 1e-8 ||q''||^2,
its HQuadProgFast Hessian regularization) solved here with numpy, and against the
``weighted`` method's torque with the relation between the two formulations stated per
test. The refusals are checked on the shipped files. Tests that need a TSID environment
skip with the reason where none exists (``nscli tsid setup``, or NSCLI_TSID_PYTHON).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from nscli import tsid_env
from nscli.errors import ScenarioError
from nscli.projectors.base import LevelsOut
from nscli.projectors.tsid import inverse_inertia_diag
from nscli.runner import Controller
from nscli.scenario import load_dict, load_scenario
from nscli.state import State

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
OK, WHY = tsid_env.available()
needs_tsid = pytest.mark.skipif(not OK, reason=f"no TSID environment: {WHY}")
#: TSID's HQuadProgFast adds this to the diagonal of its Hessian (DEFAULT_HESSIAN_REGULARIZATION)
TSID_HESSIAN_REG = 1e-8


def _out(r, n):
    return LevelsOut(np.zeros((r, n)), np.zeros((r, n)), np.zeros(r), np.zeros(r), np.zeros(r), np.zeros(r))


def _step(sc, q, v, t=0.0):
    """One control step of ``sc``'s method at (t, q, v): (state, evals, LevelsOut, controller)."""
    ctl = Controller(sc)
    st = State(sc.robot, np.array(sc.sim.gravity), kernels=sc.kernels)
    st.update(t, q, v)
    evals = [task.evaluate(st) for task in sc.tasks]
    out = _out(len(sc.tasks), sc.robot.nv)
    ctl.resolver.solve(st, evals, None, out)
    return st, evals, out, ctl


def _tsid_geometric_rows(sc, st):
    """TSID's task rows: the geometric Jacobian rows of Cartesian tasks, selections of joint tasks."""
    out = []
    for t in sc.tasks:
        out.append(st.frame_jacobian(t.frame_id)[t.rows] if hasattr(t, "frame_id") else t.jacobian(st))
    return out


def _tsid_qp(Js, a, w, n, reg=None):
    """TSID's documented QP of a fixed-base robot without contacts or bounds, solved here:
    argmin sum_i w_i ||J_i q'' - a_i||^2 + q''^T R q'', R = 1e-8 I (or ``reg``)."""
    H = TSID_HESSIAN_REG * np.eye(n) if reg is None else np.array(reg, dtype=float)
    g = np.zeros(n)
    for J, ai, wi in zip(Js, a, w):
        H += wi * J.T @ J
        g += wi * J.T @ ai
    return np.linalg.solve(H, g)


# --- refusals (no TSID environment needed) ---------------------------------------------


def test_refuses_collision_with_the_task_named():
    with pytest.raises(ScenarioError) as exc:
        load_scenario(SCEN / "panda_table.yaml", {"projector.method": "tsid"})
    e = exc.value
    assert e.path == "tasks[0]"
    assert "table_avoidance" in e.message and "collision" in e.message and "TSID" in e.message


def test_validate_refuses_what_tsid_cannot_express(tmp_path):
    """`nscli validate` refuses as `run` does: the loader asks the chosen method."""
    from click.testing import CliRunner

    from nscli.cli import main

    raw = yaml.safe_load((SCEN / "planar3_singularity.yaml").read_text())
    raw.setdefault("projector", {})["method"] = "tsid"
    f = tmp_path / "p3.yaml"
    f.write_text(yaml.safe_dump(raw))
    r = CliRunner().invoke(main, ["validate", str(f)])
    assert r.exit_code == 1
    assert "tasks[0]" in r.output and "manipulability" in r.output and "singularity" in r.output
    raw["projector"]["method"] = "weighted"  # the same file under a method that expresses it
    f.write_text(yaml.safe_dump(raw))
    assert CliRunner().invoke(main, ["validate", str(f)]).exit_code == 0


@pytest.mark.parametrize("name,path", [("panda_task_switch", "schedule"), ("baxter_hands", "tasks[0]"),
                                       ("panda_wall", "tasks[0]")])
def test_refuses_schedules_and_self_collision(name, path):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(SCEN / f"{name}.yaml", {"projector.method": "tsid"})
    assert exc.value.path == path


def _arm4c_without_collision(**edit) -> dict:
    raw = yaml.safe_load((SCEN / "arm4c_circle.yaml").read_text())
    raw["tasks"] = [t for t in raw["tasks"] if t["kind"] != "collision"]
    raw["projector"]["method"] = "tsid"
    for name, task in edit.items():
        next(t for t in raw["tasks"] if t["name"] == name).update(task)
    return raw


def test_continuous_joints_load_but_not_with_joint_bounds():
    """A robot with continuous joints runs under tsid (the worker translates the angles);
    a joint_limit on it is refused, naming TSID's q.tail(na)."""
    raw = _arm4c_without_collision()
    assert load_dict(raw, "arm4c.yaml", base=SCEN).method == "tsid"
    raw["tasks"].append({"name": "j2_stop", "kind": "joint_limit", "joint": "j2",
                         "activation": {"start": 1.0, "full": 1.2}, "stiffness": 50, "damping": 5})
    with pytest.raises(ScenarioError) as exc:
        load_dict(raw, "arm4c.yaml", base=SCEN)
    assert exc.value.path == "tasks[2]" and "q.tail(na)" in exc.value.message and "j1" in exc.value.message


def test_refuses_no_gravity_compensation_and_unknown_weights():
    with pytest.raises(ScenarioError) as exc:
        load_scenario(SCEN / "planar4_sim1.yaml", {"projector.method": "tsid", "controller.gravity_compensation": False})
    assert exc.value.path == "controller.gravity_compensation"
    with pytest.raises(ScenarioError) as exc:
        load_scenario(SCEN / "planar4_sim1.yaml", {"projector.method": "tsid", "projector.weights": {"tpc": 1.0}})
    assert exc.value.path == "projector.weights" and "'tpc'" in exc.value.message


def test_missing_environment_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv(tsid_env.PYTHON_ENV, str(tmp_path / "nope" / "python"))
    sc = load_scenario(SCEN / "planar4_sim1.yaml", {"projector.method": "tsid"})
    with pytest.raises(tsid_env.TsidUnavailable, match="nscli tsid setup"):
        Controller(sc)


# --- the worker -------------------------------------------------------------------------


@needs_tsid
def test_worker_round_trip_is_the_inverse_dynamics_of_nscli_model():
    """The worker's reply [status, tau, q''] at random states: tau = M(q) q'' + h(q, q') of
    nscli's own Pinocchio model (another Pinocchio version, another process), joints in
    nscli's order; an end message ends the worker with status 0."""
    import pinocchio as pin

    sc = load_scenario(SCEN / "panda_joint_limit.yaml", {"projector.method": "tsid"})
    ctl = Controller(sc)
    res = ctl.resolver
    rng = np.random.default_rng(3)
    st = State(sc.robot, np.array(sc.sim.gravity), kernels=sc.kernels)
    st.update(0.0, sc.q0, np.zeros(sc.robot.nv))
    res._start(st)
    w = res.worker
    assert w.info["ok"] and w.info["nv"] == 7 and w.info["tsid"] == "1.7.1"
    m = sc.robot.model
    d = m.createData()
    for k in range(3):
        q = sc.q0 + rng.uniform(-0.2, 0.2, 7)
        v = rng.uniform(-0.5, 0.5, 7)
        st.update(0.01 * k, q, v)
        r = w.step(res.step_message(st))
        assert r.shape == (16,) and r[0] == 0.0 and r[15] in (0.0, 1.0)  # + joint1_stop's bound binding
        tau, dv = r[1:8], r[8:15]
        expect = pin.rnea(m, d, q, v, dv)
        assert np.allclose(tau, expect, rtol=1e-10, atol=1e-9)
    w.close()
    assert w.proc.returncode == 0


# --- one step against the formulations --------------------------------------------------


@needs_tsid
def test_one_step_planar4_sim1_against_tsid_qp_and_weighted():
    """planar4_sim1 at q0 (q' = 0), torque limits off, weight_ratio 0.1 for both methods.

    Relation: at q' = 0 both solve min sum_i w_i ||J_i q'' - r_i||^2 (weighted in u = M q'');
    the stack [tcp x z; rotation ry; joint1] is square and regular, so each task reaches its
    r_i exactly, up to the regularizations (TSID: 1e-8 ||q''||^2; weighted: rho s u^T M^-1 u),
    whose effect on the lowest weight 0.01 is ~1e-6 (with the default ratio 1e-3 the lowest
    weight is 1e-6 and TSID's fixed 1e-8 shifts its task by up to ~1 %). The right-hand sides
    differ by the gain mapping: TSID r_i = -diag(J_i M^-1 J_i^T) K_i e_i, weighted
    r_i = J_i M^-1 J_i^T F_i = -J_i M^-1 J_i^T K_i e_i: equal for the 1-D rotation and joint1
    tasks, different for the 2-D TCP task by the off-diagonal of its inverse inertia."""
    over = {"projector.weight_ratio": 0.1, "sim.torque_limits": False}
    sc_t = load_scenario(SCEN / "planar4_sim1.yaml", {"projector.method": "tsid", **over})
    sc_w = load_scenario(SCEN / "planar4_sim1.yaml", {"projector.method": "weighted", **over})
    n = sc_t.robot.nv
    v0 = np.zeros(n)
    st, evals, out_t, ctl = _step(sc_t, sc_t.q0, v0)
    _, _, out_w, _ = _step(sc_w, sc_w.q0, v0)
    Minv = st.Linv.T @ st.Linv
    tau_t = out_t.tau.sum(axis=0)  # tau - g, all on the top task
    assert np.all(out_t.tau[1:] == 0.0) and np.all(np.isnan(out_t.leak_acc) | (out_t.leak_acc == 0))
    qdd_t = Minv @ tau_t  # q' = 0: h = g
    # 1. TSID's torque is its documented QP with the mapped gains (numpy here, nscli's model)
    Js = _tsid_geometric_rows(sc_t, st)
    spec = ctl.resolver.spec
    a = []
    for task, ev, J in zip(sc_t.tasks, evals, Js):
        lam = inverse_inertia_diag(J, Minv)
        a.append(-lam * task.K * ev.error)  # TSID: a = -Kp e at q' = 0, Kp = diag(J M^-1 J^T) K
    for t_spec, task, J in zip(spec["tasks"], sc_t.tasks, Js):  # the gains the worker got: the mapping at q0
        kp = np.array(t_spec["kp"])[np.array(t_spec["mask"]) == 1]
        assert np.allclose(kp, inverse_inertia_diag(J, Minv) * task.K, rtol=1e-12)
    w = [1.0, 0.1, 0.01]
    qdd_pred = _tsid_qp(Js, a, w, n)
    assert np.allclose(qdd_t, qdd_pred, rtol=1e-8, atol=1e-8 * np.abs(qdd_pred).max())
    # 2. against weighted: the 1-D tasks' accelerations agree, the TCP's differ by the gain mapping
    qdd_w = Minv @ out_w.tau.sum(axis=0)
    scale = np.abs(qdd_t).max()  # each method is within ~1e-6 of its exact solution, relative to this
    for i in (1, 2):
        J = evals[i].J
        assert np.allclose(J @ qdd_t, J @ qdd_w, rtol=0, atol=2e-6 * scale)
    J1, F1 = evals[0].J, evals[0].F
    Lam_inv = J1 @ Minv @ J1.T
    expected_diff = (np.diag(np.diag(Lam_inv)) - Lam_inv) @ F1
    diff = J1 @ qdd_t - J1 @ qdd_w
    assert np.allclose(diff, expected_diff, rtol=0, atol=2e-6 * scale)
    # the off-diagonal is not negligible here: the TCP accelerations differ by ~25 % of their size
    assert np.linalg.norm(diff) > 0.05 * np.linalg.norm(J1 @ qdd_w)


def _panda_pose_stack(method: str) -> dict:
    return {
        "schema": 1, "name": "panda_pose_joint", "robot": {"name": "panda"},
        "sim": {"dt": 0.001, "duration": 0.01, "torque_limits": False},
        "tasks": [
            {"name": "pose", "kind": "cartesian_pose", "frame": "tcp", "stiffness": [800, 800, 800, 60, 60, 60],
             "damping": [50, 50, 50, 5, 5, 5], "target": [0.35, 0.05, 0.45, 3.0, 0.1, 0.2]},
            {"name": "posture", "kind": "joint", "stiffness": 10, "damping": 2,
             "target": [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]},
        ],
        "projector": {"method": method},
    }


@needs_tsid
def test_one_step_panda_pose_and_posture_against_tsid_qp_and_weighted():
    """Panda, a 6-D pose above a 7-D posture (weights 1, 1e-3), one step at q0 (q' = 0).

    Relation: both solve min_q'' sum_i w_i ||J_i q'' - r_i||^2 + q''^T R q'' (weighted in
    u = M q''), with TSID: J_i its geometric rows, r_i = -diag(J_i M^-1 J_i^T) K_i e_i,
    R = 1e-8 I; weighted: J_i nscli's rows (orientation J_l^-1(e) J_omega),
    r_i = J_i M^-1 J_i^T F_i, R = rho s M. Measured here: the whole TSID - weighted
    difference (19 % of q'', the torque differs by more than its own size) is the gain
    mapping, since the pose's inverse inertia has large off-diagonal terms (position-
    orientation coupling ~4.8 against diagonal ~1); the rows (J_e vs J_omega) account for
    ~5e-6 and the regularizations for ~2e-4."""
    sc_t = load_dict(_panda_pose_stack("tsid"), "<panda pose tsid>", base=SCEN)
    sc_w = load_dict(_panda_pose_stack("weighted"), "<panda pose weighted>", base=SCEN)
    n = 7
    v0 = np.zeros(n)
    st, evals, out_t, ctl = _step(sc_t, sc_t.q0, v0)
    _, _, out_w, ctl_w = _step(sc_w, sc_w.q0, v0)
    M, Minv = st.M, st.Linv.T @ st.Linv
    qdd_t = Minv @ out_t.tau.sum(axis=0)
    qdd_w = Minv @ out_w.tau.sum(axis=0)
    Js = _tsid_geometric_rows(sc_t, st)
    Je = [ev.J for ev in evals]
    w = [1.0, 1e-3]
    # TSID's errors: position p_d - p (= -nscli's), orientation R log3(R^T R_d) = -log3(R R_d^T) (= -nscli's e)
    a = [-inverse_inertia_diag(J, Minv) * task.K * ev.error for task, ev, J in zip(sc_t.tasks, evals, Js)]
    qdd_pred = _tsid_qp(Js, a, w, n)
    assert np.allclose(qdd_t, qdd_pred, rtol=0, atol=1e-7 * np.abs(qdd_pred).max())
    # weighted's formulation in q'': its rows, r_i = J M^-1 J^T F, R = rho s M (s: mean diagonal of its Hessian in u)
    b = [J @ Minv @ J.T @ ev.F for J, ev in zip(Je, evals)]
    rho = ctl_w.method.regularization
    s = np.trace(sum(wi * (J @ Minv).T @ (J @ Minv) for J, wi in zip(Je, w))) / n
    qdd_wpred = _tsid_qp(Je, b, w, n, reg=rho * s * M)
    assert np.allclose(qdd_w, qdd_wpred, rtol=0, atol=1e-9 * np.abs(qdd_w).max())
    # the gain mapping is the difference: TSID's QP with the full J M^-1 J^T K e is weighted's to 1e-3
    b_full = [-(J @ Minv @ J.T) @ (task.K * ev.error) for task, ev, J in zip(sc_t.tasks, evals, Js)]
    rel = lambda x: float(np.linalg.norm(x) / np.linalg.norm(qdd_w))  # noqa: E731
    assert rel(_tsid_qp(Js, b_full, w, n) - qdd_w) < 1e-3
    assert rel(qdd_t - qdd_w) > 0.1  # not the same controller: measured 0.19


@needs_tsid
def test_one_step_continuous_joints_against_tsid_qp():
    """arm4c (base yaw j1 and wrist roll j4 continuous), TCP position above a posture, one
    step at q' = 0 with j1 at 3.0 rad and j4 at -3.0 rad against posture targets -3.0 and
    3.0: TSID's posture error is the short way round (wrap(q - q_ref) = +-0.283 rad, not
    the plain +-6.0), so its torque is the documented QP with the wrapped errors."""
    target = [-3.0, 0.6, 0.9, 3.0]
    raw = _arm4c_without_collision(posture={"target": target})
    raw["sim"]["torque_limits"] = False
    raw["projector"]["weight_ratio"] = 0.1
    sc = load_dict(raw, "arm4c.yaml", base=SCEN)
    n = sc.robot.nv
    q = np.array([3.0, 0.5, 1.0, -3.0])
    st, evals, out, ctl = _step(sc, q, np.zeros(n))
    Minv = st.Linv.T @ st.Linv
    qdd = Minv @ out.tau.sum(axis=0)
    Js = _tsid_geometric_rows(sc, st)
    wrap = lambda x: (np.asarray(x) + np.pi) % (2 * np.pi) - np.pi  # noqa: E731
    e_post = np.asarray(q) - np.asarray(target)
    e_post[[0, 3]] = wrap(e_post[[0, 3]])  # the continuous joints
    errors = [evals[0].error, e_post]
    a = [-inverse_inertia_diag(J, Minv) * task.K * e for task, e, J in zip(sc.tasks, errors, Js)]
    pred = _tsid_qp(Js, a, [1.0, 0.1], n)
    assert np.allclose(qdd, pred, rtol=0, atol=1e-7 * np.abs(pred).max())
    plain = _tsid_qp(Js, [a[0], -inverse_inertia_diag(Js[1], Minv) * sc.tasks[1].K * (q - np.asarray(target))],
                     [1.0, 0.1], n)
    assert np.abs(plain - pred).max() > 0.1 * np.abs(pred).max()  # the long way round would differ


# --- end to end ---------------------------------------------------------------------------


@needs_tsid
def test_arm4c_posture_instability_is_tsids_too():
    """docs/findings.md "Exactness amplifies a lower level's gains": TSID itself, with its own
    gain convention and regularization, oscillates on arm4c_circle (collision left out, 2 s)
    as hqp and weighted do, from torque limit to torque limit, while the continuous
    projector tracks the circle (measured: 200 Nm, 1480 violations, TCP error rms 0.069 m
    against 0.0071 Nm, 0, 0.0012 m)."""
    from nscli.metrics import compute
    from nscli.runner import simulate

    raw = _arm4c_without_collision()
    raw["sim"]["duration"] = 2.0
    m = compute(simulate(load_dict(raw, "arm4c.yaml", base=SCEN)))
    raw["projector"]["method"] = "continuous"
    c = compute(simulate(load_dict(raw, "arm4c.yaml", base=SCEN)))
    assert m["torque_rate_violations"] > 1000 and m["torque_jump_max"] > 150.0
    assert m["levels"]["tcp"]["error_rms"] > 20 * c["levels"]["tcp"]["error_rms"]
    assert c["torque_rate_violations"] == 0 and c["torque_jump_max"] < 0.1


@needs_tsid
def test_run_planar4_sim1_end_to_end(tmp_path):
    from click.testing import CliRunner

    from nscli.cli import main

    r = CliRunner().invoke(main, ["run", str(SCEN / "planar4_sim1.yaml"), "--method", "tsid", "--duration", "0.3",
                                  "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "planar4_sim1" / "tsid" / "metrics.json").read_text())
    m = doc["metrics"]
    assert doc["method"] == "tsid" and not m["diverged"] and m["steps"] == 300
    meth = m["method"]
    assert meth["solver_status"] == {"optimal": 300}
    assert meth["environment"]["tsid"] == "1.7.1"
    assert m["levels"]["tcp"]["priority_leak_max"] is None  # not defined for one weighted QP
    assert m["tau_mu_max"] is None  # coriolis_compensation: TSID's inverse dynamics, no tau_mu
    assert m["levels"]["tcp"]["error_final"] < 0.05  # the TCP converges (0.1 m at the start)


@needs_tsid
def test_deterministic_and_joint_bound_holds():
    """Two runs of slider_wall (the wall a TaskJointPosVelAccBounds at full = 0.8) give the same
    torques bit for bit, and the mass stops at the bound: z never passes full."""
    from nscli.runner import simulate

    sc = load_scenario(SCEN / "slider_wall.yaml", {"projector.method": "tsid", "sim.duration": 1.2})
    a, b = simulate(sc), simulate(sc)
    assert np.array_equal(a.series.tau, b.series.tau)
    assert not a.diverged
    z = a.series.z[:, 0]
    assert z.max() > 0.79 and z.max() <= 0.8 + 1e-9
    meth = a.info["method_metrics"]
    assert meth["active_set_changes"] >= 1 and meth["time_active_steps"]["wall"] > 0
