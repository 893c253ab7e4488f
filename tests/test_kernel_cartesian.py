"""Compiled rotations and Cartesian compliances (nscli.kernels.rotation) against Pinocchio
and the numpy reference (nscli.tasks.cartesian with NSCLI_KERNELS=numpy).

log3 / Jlog3 follow Pinocchio's arithmetic step by step; they agree with pin.log3 /
pin.Jlog3 to 1e-12 except on the band theta in (pi - 0.1, pi - 3.5e-3) where Pinocchio's
formula itself is ill-conditioned: theta = acos((tr - 1) / 2) and log = theta / sin(theta)
unskew(R) turn a last-bit difference of the trace (Pinocchio's binary contracts the cross
products of its renormalization to FMAs, IEEE numba does not) into a relative difference
~eps / delta^2 of log (delta = pi - theta): bound 8 eps / max(delta, 3e-3)^2, <= 2e-10
(measured <= 6 eps / delta^2 on 1e5 samples). Below delta ~ 3.5e-3 both switch to the axis
from the symmetric part and agree to ~1e-15 again.

A Cartesian task is compared field by field (relative to max(1, |reference|)) within 4 times
that bound at its rotation error; while the rpy reference moves, F also carries the rounding
of the reference's own finite difference omega_d = log3(R_dh R_d^T) / h (entries of
R_dh R_d^T ~ h summed from O(1) products, divided by h = 1e-6): |dF| <= 8 D eps / h
(measured <= 2.2 D eps / h).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from scenario_runs import twins

from nscli.kernels import rotation as kr
from nscli.kernels import using
from nscli.scenario import load_dict, load_scenario
from nscli.state import State
from nscli.tasks.cartesian import CartesianTask, rpy_matrix
from nscli.trajectory import Reference

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
EPS = float(np.finfo(float).eps)
TOL = 1e-12
THETAS = [0.0, 1e-12, 1e-8, 1e-4, math.pi - 1e-4, math.pi - 1e-8, math.pi,
          4e-6, 1.22e-4, 2.46e-3, 1.0, 3.0, math.pi - 3.48e-3]  # and the series / branch switches


def bound(theta: float) -> float:
    """Agreement bound of log3 / Jlog3 with Pinocchio at angle theta (module docstring)."""
    delta = math.pi - theta
    return TOL if delta < 3e-3 else max(TOL, 8 * EPS / delta**2)


def axes(rng, k):
    out = [np.eye(3)[i] for i in range(3)] + [np.ones(3) / math.sqrt(3), np.array([1.0, -2.0, 0.5])]
    out += list(rng.normal(size=(k, 3)))
    return [a / np.linalg.norm(a) for a in out]


def check_log(R) -> tuple[float, float]:
    """(deviation of log3, of Jlog3) from Pinocchio's, in units of bound(theta) (log3: times min(1, theta))."""
    theta = np.zeros(1)
    w_ref = pin.log3(R, theta)
    w, th = kr.log3(R)
    J = kr.jlog3(R)
    b = bound(theta[0])
    # below 2.5e-3 theta is sqrt(2 (1 - cos)): the trace's last bit is ~eps / theta of it
    assert abs(th - theta[0]) <= b + (4 * EPS / max(theta[0], 1e-8) if theta[0] < 3e-3 else 0.0)
    # log relative to its size below 1 rad (its series terms there are tiny in absolute terms)
    dw = float(np.abs(w - w_ref).max())
    return (0.0 if dw == 0.0 else dw / (b * min(1.0, theta[0]))), float(np.abs(J - pin.Jlog3(R)).max() / b)


def test_log3_jlog3_random_rotations():
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(3000):
        a = rng.normal(size=3)
        R = pin.exp3(a / np.linalg.norm(a) * rng.uniform(0.0, math.pi))
        if rng.uniform() < 0.3:  # rounding-level non-orthogonal, as R R_d^T
            R = R + rng.normal(size=(3, 3)) * 1e-13
        worst = max(worst, *check_log(R))
    assert worst <= 1.0


@pytest.mark.parametrize("theta", THETAS)
def test_log3_jlog3_at_angle(theta):
    rng = np.random.default_rng(int(theta * 1e6) % 1000)
    for a in axes(rng, 40):
        for R in (pin.exp3(a * theta), pin.exp3(a * theta).T, pin.exp3(-a * theta)):
            dw, dj = check_log(R)
            assert dw <= 1.0 and dj <= 1.0, (theta, a)
            w, th = kr.log3(R)
            # |log| is the angle (Pinocchio's theta itself is coarse, ~sqrt(eps), near 0)
            assert abs(np.linalg.norm(w) - theta) <= (1e-7 if math.pi - theta < 1e-3 else 1e-12)


def test_log3_band_near_pi_within_the_stated_bound():
    """The ill-conditioned band and the branch switch of Pinocchio near pi."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for d in np.concatenate([np.logspace(-9, -1, 400), np.linspace(3.3e-3, 3.7e-3, 200)]):
        a = rng.normal(size=3)
        R = pin.exp3(a / np.linalg.norm(a) * (math.pi - d))
        worst = max(worst, *check_log(R), *check_log(R + rng.normal(size=(3, 3)) * 1e-13))
    assert worst <= 1.0


def test_jlog3_is_the_inverse_left_jacobian():
    """J_l^-1(e) = Jlog3(exp3(-e)): d/ds log3(exp3(s w) E) at 0 = Jlog3(E^T) w."""
    rng = np.random.default_rng(5)
    for theta in (0.3, 1.5, 2.9, 1e-5):
        a = rng.normal(size=3)
        E = pin.exp3(a / np.linalg.norm(a) * theta)
        w = rng.normal(size=3)
        h = 1e-6
        fd = (pin.log3(pin.exp3(h * w) @ E) - pin.log3(pin.exp3(-h * w) @ E)) / (2 * h)
        assert np.abs(kr.jlog3(E.T) @ w - fd).max() < 1e-8


# --- Cartesian tasks: compiled vs numpy reference ----------------------------------------------


def moving_rpy():
    """panda_task_switch with a moving orientation reference (3 angles) and a pose of a subset."""
    raw = yaml.safe_load((SCEN / "panda_task_switch.yaml").read_text())
    raw.pop("schedule")
    o = raw["tasks"][1]
    o.pop("target")
    o["trajectory"] = {"kind": "min_jerk", "waypoints": [{"t": 0.5, "value": [3.14159, 0.3, 0.0]},
                                                         {"t": 2.5, "value": [2.5, -0.4, 0.9]},
                                                         {"t": 4.0, "value": [2.9, 0.1, -0.6]}]}
    raw["tasks"].insert(2, {"name": "pose", "kind": "cartesian_pose", "frame": "tcp", "axes": ["y", "rz", "rx"],
                            "stiffness": [500, 30, 20], "damping": [20, 2, 1],
                            "trajectory": {"kind": "linear", "waypoints": [
                                {"t": 1.0, "value": [0.0, 3.0, 0.2, -0.3]},
                                {"t": 3.0, "value": [0.2, 2.6, -0.1, 0.8]}]}})
    return load_dict(raw, "moving_rpy.yaml", base=SCEN)


SCENARIOS = {
    "panda_table": lambda: load_scenario(SCEN / "panda_table.yaml"),
    "planar4_sim1": lambda: load_scenario(SCEN / "planar4_sim1.yaml"),
    "panda_task_switch": lambda: load_scenario(SCEN / "panda_task_switch.yaml"),
    "moving_rpy": moving_rpy,
}


def cartesian(sc):
    tasks = [t for t in sc.tasks if isinstance(t, CartesianTask)]
    assert tasks
    return tasks


def rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def angle(task, st, ref_x) -> float:
    """|log3(R R_d^T)| of an orientation task (0 for position tasks)."""
    if not task.has_rot:
        return 0.0
    rd = rpy_matrix(task.reference_rpy(ref_x))
    return float(np.linalg.norm(pin.log3(st.frame_rotation(task.frame_id) @ rd.T)))


def compare(tc, tr, st, worst) -> None:
    ec, er = tc.evaluate(st), tr.evaluate(st)
    ref_x, ref_v = tr.reference(st.t)
    b = 4 * bound(angle(tr, st, ref_x))
    moving = tr.has_rot and ref_v[len(tr.lin):].any()
    for field in ("J", "F", "error", "potential"):
        d = rel(getattr(ec, field), getattr(er, field)) / (b + (8 * tr.D.max() * EPS / 1e-6 if field == "F" and moving
                                                               else 0.0))
        worst[field] = max(worst.get(field, 0.0), d)
    worst["jacobian"] = max(worst.get("jacobian", 0.0), rel(tc.jacobian(st), tr.jacobian(st)) / b)
    assert np.array_equal(tc.jacobian(st), ec.J)  # the same kernel arithmetic


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_evaluate_compiled_matches_reference(name):
    sc, sr = twins(SCENARIOS[name])
    tc, tr = cartesian(sc), cartesian(sr)
    assert all(t.compiled for t in tc) and not any(t.compiled for t in tr)
    st = State(sc.robot, np.array(sc.sim.gravity))
    n = len(sc.q0)
    rng = np.random.default_rng(len(name))
    times = [0.0, 0.7, 1.3, 2.0, 3.1, 4.4, sc.sim.duration + 1.0]  # inside and outside the waypoints
    worst: dict[str, float] = {}
    moved = 0
    for k in range(150):
        scale = (0.03, 0.4, 2.0)[k % 3]  # small errors, large ones, anywhere (near pi too)
        q = sc.q0 + rng.normal(size=n) * scale
        v = rng.normal(size=n) * 1.5
        t = times[k % len(times)] if k % 2 else rng.uniform(0.0, sc.sim.duration)
        st.update(t, q, v)
        for a, b in zip(tc, tr):
            compare(a, b, st, worst)
            ref_v = b.reference(t)[1]
            moved += bool(b.has_rot and ref_v[len(b.lin):].any())
    assert set(worst) == {"J", "F", "error", "potential", "jacobian"}
    assert max(worst.values()) <= 1.0, worst
    if name == "moving_rpy":
        assert moved > 100  # the omega_d branch was exercised


def test_reference_changes_and_several_states():
    """R_d follows a new reference object (as the schedule swaps them) and the cached views of
    each State's data.oMf stay current, also with more States than the cache holds."""
    sc, sr = twins(SCENARIOS["panda_task_switch"])
    tc, tr = cartesian(sc)[1], cartesian(sr)[1]
    rng = np.random.default_rng(11)
    states = [State(sc.robot, np.array(sc.sim.gravity)) for _ in range(11)]
    worst: dict[str, float] = {}
    J0 = None
    for k in range(60):
        st = states[k % len(states)] if k % 4 else states[0]
        st.update(1.0, sc.q0 + rng.normal(size=7) * 0.5, rng.normal(size=7))
        if k % 10 == 0:
            ref = Reference.constant(rng.uniform(-3.0, 3.0, 3))
            tc.reference = tr.reference = ref
            J0 = tc.jacobian(st)  # jacobian() first: converts the new R_d itself
            assert rel(J0, tr.jacobian(st)) <= 4 * bound(angle(tr, st, ref(1.0)[0]))
        compare(tc, tr, st, worst)
    assert J0 is not None
    assert max(worst.values()) <= 1.0, worst


def test_position_task_is_exact():
    """Without orientation rows the kernel does the reference's arithmetic: J and error bitwise."""
    sc, sr = twins(SCENARIOS["planar4_sim1"])
    tc, tr = cartesian(sc)[0], cartesian(sr)[0]
    st = State(sc.robot, np.array(sc.sim.gravity))
    rng = np.random.default_rng(2)
    for _ in range(20):
        st.update(rng.uniform(0, 2), sc.q0 + rng.normal(size=4), rng.normal(size=4))
        ec, er = tc.evaluate(st), tr.evaluate(st)
        assert np.array_equal(ec.J, er.J) and np.array_equal(ec.error, er.error)
        assert rel(ec.F, er.F) < 1e-14


# --- derivatives ---------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["compiled", "numpy"])
def test_orientation_jacobian_vs_finite_differences(mode):
    """J_e = J_l^-1(e) J_omega is d e / d q, far from R_d too, on both paths."""
    with using(mode):
        sc = moving_rpy()
    tasks = cartesian(sc)
    assert all(t.compiled == (mode == "compiled") for t in tasks)
    st = State(sc.robot, np.zeros(3))
    rng = np.random.default_rng(4)
    for trial in range(3):
        q = sc.q0 + rng.normal(size=7) * 0.6
        t = 1.7 + trial
        for task in tasks:
            st.update(t, q, np.zeros(7))
            ev = task.evaluate(st)
            assert np.array_equal(task.jacobian(st), ev.J)
            if task.has_rot:
                assert np.linalg.norm(ev.error[len(task.lin):]) > 0.2
            fd = np.zeros_like(ev.J)
            for k in range(7):
                dq = np.zeros(7)
                dq[k] = 1e-6
                st.update(t, q + dq, np.zeros(7))
                ep = task.evaluate(st).error
                st.update(t, q - dq, np.zeros(7))
                fd[:, k] = (ep - task.evaluate(st).error) / 2e-6
            assert np.abs(ev.J - fd).max() < 1e-7, task.name


@pytest.mark.parametrize("mode", ["compiled", "numpy"])
def test_error_rate_of_moving_references(mode):
    """e' in F = -K e - D e' is d e / dt along (t, q + t v) while the rpy reference moves
    (omega_d by its finite difference of step 1e-6: agreement to ~1e-6)."""
    with using(mode):
        sc = moving_rpy()
    st = State(sc.robot, np.zeros(3))
    rng = np.random.default_rng(8)
    for task in cartesian(sc):
        for t in (0.9, 1.6, 2.7, 3.4):
            q, v = sc.q0 + rng.normal(size=7) * 0.4, rng.normal(size=7)
            st.update(t, q, v)
            ev = task.evaluate(st)
            rate = -(ev.F + task.K * ev.error) / task.D
            h = 1e-6
            st.update(t + h, q + h * v, v)
            ep = task.evaluate(st).error
            st.update(t - h, q - h * v, v)
            em = task.evaluate(st).error
            assert np.abs(rate - (ep - em) / (2 * h)).max() < 2e-5 * max(1.0, np.abs(rate).max()), (task.name, t)


def test_copies_hold_no_views():
    """A task holds only parameters: its views of data.oMf and R_d buffers are per State
    (State.task_data), so a copied or unpickled task evaluates on any State."""
    import copy
    import pickle

    sc, sr = twins(SCENARIOS["panda_table"])
    tc, tr = cartesian(sc)[0], cartesian(sr)[0]
    st = State(sc.robot, np.array(sc.sim.gravity))
    st.update(1.0, sc.q0, np.ones(7))
    tc.evaluate(st)
    assert st.task_data(tc).views is not None  # views of this State's data.oMf
    assert not any(isinstance(v, dict) and v for v in vars(tc).values())  # no per-run caches in the task
    for c in (copy.deepcopy(tc), copy.copy(tc), pickle.loads(pickle.dumps(tc))):
        other = State(sc.robot, np.array(sc.sim.gravity))
        other.update(1.2, sc.q0 + 0.3, np.ones(7))
        assert rel(c.evaluate(other).F, tr.evaluate(other).F) < 1e-10
        assert other.task_data(c).rdbuf is not st.task_data(tc).rdbuf
