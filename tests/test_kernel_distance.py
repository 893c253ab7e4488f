"""Compiled distance constraints (nscli.kernels.distance) against the numpy reference.

Each comparison evaluates one task built with NSCLI_KERNELS=compiled and its twin built
with NSCLI_KERNELS=numpy (the reference definition in nscli.tasks.collision) on the same
State: z, J, F, error, nearest points and distance must agree to ~1e-12 (relative to
the quantity's scale). Random configurations of panda_table (table moved so that the
hand is near, on or through it) and baxter_hands; crafted degenerate cases in exact world
coordinates; the compiled Jacobian and z' against finite differences.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scenario_runs import twins

from nscli import geometry as g
from nscli.activation import Activation
from nscli.kernels import distance as kd
from nscli.kernels import using
from nscli.robot import Body
from nscli.scenario import load_scenario
from nscli.state import State
from nscli.tasks.collision import Collision, SelfCollision, body_pose
from nscli.trajectory import Reference
from nscli.world import Obstacle

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
TOL = 1e-12
I3 = np.eye(3)




def deviation(ec, er) -> dict[str, float]:
    """Max deviation of each field, relative to max(1, |reference|)."""

    def rel(a, b):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert a.shape == b.shape
        return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))

    return {"z": rel(ec.z, er.z), "J": rel(ec.J, er.J), "F": rel(ec.F, er.F), "error": rel(ec.error, er.error),
            "potential": rel(ec.potential, er.potential), "points": rel(ec.points, er.points),
            "distance": rel(ec.distance, er.distance)}


def assert_agree(ec, er, what=""):
    dev = deviation(ec, er)
    assert max(dev.values()) <= TOL, (what, dev, ec, er)
    return dev


def not_ok(task, state) -> int:
    """How many pairs the kernel hands to python-fcl at this state."""
    P, B = task._plan, state.task_data(task).plan  # the static tables, this State's buffers
    W, Ob = B.placements(state), B.obstacle_rows(state.t)
    return int((~kd.pair_hits(W, Ob, P.ei, P.ef, P.pairs, task.delta)[5]).sum())


@pytest.fixture(scope="module")
def panda():
    return twins(lambda: load_scenario(SCEN / "panda_table.yaml"))


@pytest.fixture(scope="module")
def baxter():
    return twins(lambda: load_scenario(SCEN / "baxter_hands.yaml"))


def lowest_point(task, state) -> np.ndarray:
    """The lowest surface point of the task's robot bodies (world)."""
    best = None
    for b in task.bodies:
        R, t = body_pose(state, b)
        for e in (b.shape.a0, b.shape.a1):
            p = R @ e + t - np.array([0.0, 0.0, b.shape.radius])
            if best is None or p[2] < best[2]:
                best = p
    return best


def test_modes_build_the_paths(panda, baxter):
    (pc, pr), (bc, br) = panda, baxter
    assert pc.tasks[0]._plan is not None and pr.tasks[0]._plan is None
    assert bc.tasks[0]._plan is not None and br.tasks[0]._plan is None
    assert not pc.tasks[0]._plan.fallback and not bc.tasks[0]._plan.fallback


def test_panda_table_random(panda):
    """Random postures, table top at the hand +- a few cm, shifted so edges and corners are
    the closest features, some moving; kappa 0 (hard min), 1 mm, 1 cm."""
    scc, scr = panda
    tc, tr = scc.tasks[0], scr.tasks[0]
    st = State(scc.robot, np.array(scc.sim.gravity))
    rng = np.random.default_rng(7)
    h = tc.obstacles[0].shape.h
    worst: dict[str, float] = {}
    fell_back = soft = penetrating = 0
    for i in range(160):
        q = scc.q0 + rng.normal(size=scc.robot.nv) * 0.5
        v = rng.normal(size=scc.robot.nv)
        t = 0.5
        st.update(t, q, v)
        low = lowest_point(tc, st)
        center = low + np.array([*rng.uniform(-1.2, 1.2, 2) * h[:2], -h[2] + rng.uniform(-0.03, 0.03)])
        if i % 4 == 0:  # moving: passes `center` at t = 0.5 with a random velocity
            vel = rng.normal(size=3) * 0.2
            pos = Reference("linear", (0.0, 1.0), np.array([center - 0.5 * vel, center + 0.5 * vel]))
        else:
            pos = Reference.constant(center)
        for task in (tc, tr):
            task.obstacles[0].position = pos
            task.kappa = (0.0, 0.001, 0.01)[i % 3]
        fell_back += not_ok(tc, st) > 0
        ec, er = tc.evaluate(st), tr.evaluate(st)
        soft += tc.kappa > 0 and er.z < er.distance - 1e-9
        penetrating += er.distance < 0
        for k, x in assert_agree(ec, er, i).items():
            worst[k] = max(worst.get(k, 0.0), x)
    # every path taken: python-fcl (axis through the table), soft minimum over several pairs, contact
    assert fell_back >= 10 and soft >= 20 and penetrating >= 10, (fell_back, soft, penetrating)
    print("panda_table max relative deviations:", worst)


def test_baxter_hands_random(baxter):
    scc, scr = baxter
    tc, tr = scc.tasks[0], scr.tasks[0]
    st = State(scc.robot, np.array(scc.sim.gravity))
    rng = np.random.default_rng(8)
    worst: dict[str, float] = {}
    near = penetrating = 0
    for i in range(160):
        q = scc.q0 + rng.normal(size=scc.robot.nv) * 0.4
        st.update(0.0, q, rng.normal(size=scc.robot.nv))
        for task in (tc, tr):
            task.kappa = (0.0, 0.001, 0.05)[i % 3]
        ec, er = tc.evaluate(st), tr.evaluate(st)
        near += er.distance < 0.1
        penetrating += er.distance < 0
        for k, x in assert_agree(ec, er, i).items():
            worst[k] = max(worst.get(k, 0.0), x)
    assert near >= 20 and penetrating >= 5, (near, penetrating)
    print("baxter_hands max relative deviations:", worst)


def test_placements_view_follows_the_state(panda, monkeypatch):
    """W views data.oMi: it must show every update; the copying path gives the same results."""
    scc, scr = panda
    tc = scc.tasks[0]
    st = State(scc.robot, np.array(scc.sim.gravity))
    st.update(0.0, scc.q0, np.zeros(scc.robot.nv))
    W = st.task_data(tc).plan.placements(st)
    assert st.task_data(tc).plan._view
    st.update(0.0, scc.q0 + 0.3, np.zeros(scc.robot.nv))
    for j in range(st.model.njoints):
        assert np.array_equal(W[j, :9], st.data.oMi[j].rotation.ravel(order="F"))
        assert np.array_equal(W[j, 9:], st.data.oMi[j].translation)
    e_view = tc.evaluate(st)
    import nscli.tasks.distance_plan as plan

    monkeypatch.setattr(plan, "oMi_rows", lambda data: None)
    st2 = State(scc.robot, np.array(scc.sim.gravity))
    st2.update(0.0, scc.q0 + 0.3, np.zeros(scc.robot.nv))
    e_copy = tc.evaluate(st2)
    assert not st2.task_data(tc).plan._view
    assert e_copy.z == e_view.z and np.array_equal(e_copy.J, e_view.J)


def test_pairwise_sum_rounds_as_numpy():
    rng = np.random.default_rng(1)
    for m in [*range(1, 140), 255, 256, 257, 1000, 1029]:
        w = rng.exponential(size=m + 3)
        assert kd._pairwise_sum(w, m) == w[:m].sum(), m


# --- crafted cases in exact world coordinates (bodies on the universe joint) -------------------

def body(name, shape, joint=0, R=I3, t=(0.0, 0.0, 0.0)):
    return Body(name, "world", joint, pin.SE3(np.asarray(R, dtype=float), np.asarray(t, dtype=float)), shape)


def fixed(name, shape, p, R=I3):
    return Obstacle(name, shape, np.asarray(R, dtype=float), Reference.constant(np.asarray(p, dtype=float)))


ACT = Activation(10.0, -10.0)  # engaged everywhere below 10 m, with 0 < progress < 1
RZ = pin.rpy.rpyToMatrix(0.3, -0.2, 0.7)
BOX = g.box((0.4, 0.6, 0.2))  # half (0.2, 0.3, 0.1)
CASES = {
    "sphere above a face": ([body("s", g.sphere(0.05))], [fixed("b", BOX, (0.0, 0.0, -0.3))]),
    "sphere at an edge": ([body("s", g.sphere(0.05))], [fixed("b", BOX, (-0.3, 0.0, -0.25))]),
    "sphere at a corner": ([body("s", g.sphere(0.05))], [fixed("b", BOX, (-0.3, -0.4, -0.25))]),
    "sphere center inside a box": ([body("s", g.sphere(0.05))], [fixed("b", BOX, (0.05, 0.0, 0.0))]),
    "sphere penetrating a face": ([body("s", g.sphere(0.05))], [fixed("b", BOX, (0.0, 0.0, -0.125))]),
    "capsule parallel to a face": ([body("c", g.capsule(0.02, (-0.1, 0.0, 0.0), (0.1, 0.0, 0.0)))],
                                   [fixed("b", BOX, (0.0, 0.0, -0.25))]),
    "capsule crossing a box": ([body("c", g.capsule(0.02, (-0.5, 0.1, 0.0), (0.5, -0.1, 0.02)))],
                               [fixed("b", BOX, (0.0, 0.0, 0.0))]),
    "capsule past a corner, edges path": ([body("c", g.capsule(0.02, (-0.5, 0.5, 0.3), (0.5, 0.45, 0.12)))],
                                          [fixed("b", BOX, (0.0, 0.0, 0.0), RZ)]),
    "parallel capsules, overlapping": ([body("c", g.capsule(0.03, (0.0, 0.0, 0.0), (0.4, 0.0, 0.0)))],
                                       [fixed("o", g.capsule(0.02, (-0.1, 0.0, 0.0), (0.1, 0.0, 0.0)), (0.1, 0.1, 0.0))]),
    "parallel capsules, end to end": ([body("c", g.capsule(0.03, (0.0, 0.0, 0.0), (0.4, 0.0, 0.0)))],
                                      [fixed("o", g.capsule(0.02, (-0.1, 0.0, 0.0), (0.1, 0.0, 0.0)), (0.6, 0.05, 0.0))]),
    "collinear capsules": ([body("c", g.capsule(0.03, (0.0, 0.0, 0.0), (0.4, 0.0, 0.0)))],
                           [fixed("o", g.capsule(0.02, (-0.1, 0.0, 0.0), (0.1, 0.0, 0.0)), (0.75, 0.0, 0.0))]),
    "crossed capsules, penetrating": ([body("c", g.capsule(0.05, (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)))],
                                      [fixed("o", g.capsule(0.05, (0.0, -1.0, 0.0), (0.0, 1.0, 0.0)), (0.0, 0.0, 0.03))]),
    "concentric spheres": ([body("s", g.sphere(0.05))], [fixed("o", g.sphere(0.1), (0.0, 0.0, 0.0))]),
    "zero-length capsule = sphere": ([body("s", g.capsule(0.05, (0.1, 0.0, 0.0), (0.1, 0.0, 0.0)))],
                                     [fixed("o", g.sphere(0.1), (0.1, 0.3, 0.0))]),
    "box body vs sphere and box": ([body("B", g.box((0.2, 0.2, 0.2)), R=RZ, t=(0.0, 0.0, 0.1))],
                                   [fixed("o", g.sphere(0.05), (0.0, 0.0, 0.4)), fixed("b", BOX, (0.5, 0.0, 0.0))]),
    "capsule vs cylinder (python-fcl)": ([body("c", g.capsule(0.02, (0.0, 0.0, 0.0), (0.0, 0.0, 0.2)))],
                                         [fixed("y", g.Shape("cylinder", half=(0.1, 0.1, 0.2)), (0.3, 0.0, 0.0))]),
    "two equal spheres (tie)": ([body("s1", g.sphere(0.05), t=(0.1, 0.0, 0.0)), body("s2", g.sphere(0.05), t=(-0.1, 0.0, 0.0))],
                                [fixed("b", BOX, (0.0, 0.0, -0.3))]),
    # equal distances (the low end over the face): the reference lists fast-path capsules first
    "tie: edges-path capsule before a fast-path sphere": (
        [body("c", g.capsule(0.05, (0.0, 0.0, 0.0), (0.5, 0.0, 0.25))), body("s", g.sphere(0.05), t=(-0.1, 0.1, 0.0))],
        [fixed("b", BOX, (0.0, 0.0, -0.25))]),
    "sphere 4e-13 from an edge (python-fcl)": ([body("s", g.sphere(0.05))],
                                                [fixed("b", BOX, (-0.2 - 3e-13, 0.0, -0.1 - 3e-13))]),
}


@pytest.mark.parametrize("kappa", [0.0, 0.001, 0.05])
@pytest.mark.parametrize("case", list(CASES))
def test_crafted_collision(panda, case, kappa):
    scc, _ = panda
    bodies, obstacles = CASES[case]
    st = State(scc.robot, np.array(scc.sim.gravity))
    st.update(0.0, scc.q0, np.zeros(scc.robot.nv))
    tc, tr = twins(lambda mode: Collision("c", bodies, obstacles, ACT, 1.0, 1.0, kappa, kernels=mode))
    ec, er = tc.evaluate(st), tr.evaluate(st)
    assert_agree(ec, er, case)
    if "inside" in case or "crossing" in case or "penetrating" in case:
        assert er.distance < 0
    if "inside" in case or "crossing" in case or "python-fcl" in case:
        assert tc._plan.fallback or not_ok(tc, st) > 0


SELF_CASES = {
    "capsule-capsule, capsule-box, box-capsule, box-box": [
        (body("c", g.capsule(0.02, (-0.1, 0.0, 0.0), (0.1, 0.0, 0.0))), body("B", BOX, t=(0.0, 0.0, -0.3))),
        (body("B2", g.box((0.1, 0.1, 0.1)), t=(0.0, 0.5, 0.0)), body("s", g.sphere(0.03), t=(0.0, 0.7, 0.0))),
        (body("c2", g.capsule(0.02, (0.0, 0.0, 0.0), (0.2, 0.0, 0.0)), t=(0.0, -0.5, 0.0)),
         body("c3", g.capsule(0.02, (0.0, 0.0, 0.0), (0.2, 0.0, 0.0)), t=(0.0, -0.45, 0.0))),
        (body("B3", g.box((0.1, 0.1, 0.1)), t=(1.0, 0.0, 0.0)), body("B4", g.box((0.1, 0.1, 0.1)), t=(1.0, 0.0, 0.15))),
    ],
    "capsule through a box (python-fcl), far pair culled": [
        (body("c", g.capsule(0.02, (-0.5, 0.0, 0.0), (0.5, 0.0, 0.0))), body("B", BOX)),
        (body("s", g.sphere(0.02), t=(0.0, 3.0, 0.0)), body("B5", g.box((0.1, 0.1, 0.1)), t=(0.0, 5.0, 0.0))),
    ],
}


@pytest.mark.parametrize("kappa", [0.0, 0.001, 0.5])
@pytest.mark.parametrize("case", list(SELF_CASES))
def test_crafted_self_collision(panda, case, kappa):
    scc, _ = panda
    st = State(scc.robot, np.array(scc.sim.gravity))
    st.update(0.0, scc.q0, np.zeros(scc.robot.nv))
    tc, tr = twins(lambda mode: SelfCollision("s", SELF_CASES[case], ACT, 1.0, 1.0, kappa, kernels=mode))
    assert tc._plan.fallback == ("box-box" in case)
    assert_agree(tc.evaluate(st), tr.evaluate(st), case)


def test_pair_kernels_against_geometry():
    """The pair closed forms against nscli.geometry on random segments (boxes rotated), with
    the same fallback decisions; capsules are often short, spheres, or parallel to a box axis.

    A segment exactly parallel to a box edge or face has a continuum of nearest points; which
    one each side reports is decided by rounding (numpy's BLAS products round differently
    from the kernel's, e.g. fused multiply-adds), so there only d and n must agree, and the
    kernel's points must be another nearest pair: on the box, d n apart, shifted
    perpendicular to n.
    """
    rng = np.random.default_rng(4)
    fallbacks, alternates = 0, []
    for i in range(400):
        R = np.ascontiguousarray(pin.rpy.rpyToMatrix(*rng.normal(size=3))) if i % 4 else np.eye(3)
        t, h = rng.normal(size=3) * 0.1, rng.uniform(0.05, 0.3, 3)
        a0 = rng.normal(size=3) * 0.5
        a1 = a0 + (rng.normal(size=3) * 0.3 if i % 5 else np.zeros(3))
        if i % 7 == 0:  # parallel to a box axis
            a1 = a0 + R[:, i % 3] * 0.2
        b0, b1 = rng.normal(size=3) * 0.5, rng.normal(size=3) * 0.5
        if i % 6 == 0:
            b1 = b0 + (a1 - a0) * 0.7  # parallel segments
        ref = g.capsule_box(a0, a1, 0.03, R, t, h)
        ok, _fast, d, pa, pb, n = kd.capsule_box(tuple(a0), tuple(a1), 0.03, R, tuple(t), tuple(h))
        assert ok == (ref is not None), i
        if ok:
            pa, pb, n = np.array(pa), np.array(pb), np.array(n)
            assert abs(d - ref.d) <= TOL and np.abs(n - ref.n).max() <= TOL, (i, d, ref)
            if np.abs(pa - ref.pa).max() > TOL or np.abs(pb - ref.pb).max() > TOL:
                loc = R.T @ (pb - t)
                assert np.all(np.abs(loc) <= h + TOL) and np.isclose(np.abs(loc) - h, 0.0, atol=TOL).any(), i
                assert np.abs(pa - pb - d * n).max() <= TOL and abs((pa - ref.pa) @ n) <= TOL, i
                alternates.append(i)
        else:
            fallbacks += 1
        ref = g.capsule_capsule(a0, a1, 0.03, b0, b1, 0.04)
        d, pa, pb, n = kd.capsule_capsule(tuple(a0), tuple(a1), 0.03, tuple(b0), tuple(b1), 0.04)
        assert abs(d - ref.d) <= TOL and np.allclose(pa, ref.pa, rtol=0, atol=TOL), i
        assert np.allclose(pb, ref.pb, rtol=0, atol=TOL) and np.allclose(n, ref.n, rtol=0, atol=TOL), i
    assert 20 <= fallbacks <= 200, fallbacks
    assert all(i % 7 == 0 for i in alternates) and len(alternates) <= 5, alternates


# --- the kernel's derivatives ----------------------------------------------------------------

def _z_and_zdot(task, st, t, q, v):
    st.update(t, q, v)
    ev = task.evaluate(st)
    dz = ev.error[0]
    zdot = -(ev.F[0] + task.K * dz) / (task.D * task.activation.progress(ev.z))
    return ev, zdot


@pytest.mark.parametrize("which", ["panda", "baxter"])
def test_kernel_jacobian_and_rate_against_finite_differences(panda, baxter, which):
    """J = dz/dq by central differences, and z' (with a moving obstacle for the panda) as
    the total time derivative of z along (q + v t, t)."""
    scc = (panda if which == "panda" else baxter)[0]
    task = scc.tasks[0]
    with using("compiled"):
        if which == "panda":
            ob = task.obstacles[0]
            moving = Obstacle("table", ob.shape, ob.R, Reference("linear", (0.0, 1.0), np.array(
                [[0.45, 0.0, 0.26], [0.45, 0.1, 0.22]])))
            task = Collision("c", task.bodies, [moving], ACT, 1.0, 1.0, 0.002)
        else:
            task = SelfCollision("s", task.pairs, ACT, 1.0, 1.0, 0.002)
    assert task._plan is not None
    st = State(scc.robot, np.array(scc.sim.gravity))
    rng = np.random.default_rng(9)
    hq, ht = 1e-6, 1e-6
    for _ in range(3):
        q = scc.q0 + rng.normal(size=scc.robot.nv) * 0.05
        v = rng.normal(size=scc.robot.nv) * 0.3
        ev, zdot = _z_and_zdot(task, st, 0.5, q, v)
        fd = np.zeros(scc.robot.nv)
        for k in range(scc.robot.nv):
            e = np.zeros_like(q)
            e[k] = hq
            fd[k] = (_z_and_zdot(task, st, 0.5, q + e, v)[0].z - _z_and_zdot(task, st, 0.5, q - e, v)[0].z) / (2 * hq)
        assert np.abs(ev.J[0] - fd).max() < 1e-5 * max(1.0, np.abs(fd).max()), (ev.J[0], fd)
        zt = (_z_and_zdot(task, st, 0.5 + ht, q + ht * v, v)[0].z - _z_and_zdot(task, st, 0.5 - ht, q - ht * v, v)[0].z) / (2 * ht)
        assert abs(zdot - zt) < 1e-5 * max(1.0, abs(zt)), (zdot, zt)


def test_kernel_tolerance_equals_the_reference():
    """distance.EPS repeats geometry.EPS (kernel modules import nothing but njit)."""
    from nscli import geometry
    from nscli.kernels import distance

    assert distance.EPS == geometry.EPS
