"""The compiled kernels (nscli.kernels) against their numpy reference definitions.

Per kernel: equal to rounding on random and degenerate inputs. On whole runs: the
metrics of NSCLI_KERNELS=compiled and NSCLI_KERNELS=numpy agree within the tolerance
stated in README "Speed" (relative 1e-8, with absolute floors for quantities that are
themselves rounding noise: leaks of a strict hierarchy, tau_mu power).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from nscli import kernels, metrics
from nscli.errors import NscliError
from nscli.hierarchy import Hierarchy
from nscli.kernels import hierarchy as hk
from nscli.kernels import step as sk
from nscli.runner import Controller, simulate
from nscli.scenario import load_scenario
from nscli.state import State

ROOT = Path(__file__).resolve().parent.parent
SC = ROOT / "scenarios"


@pytest.fixture(autouse=True)
def _compiled_mode(monkeypatch):
    """The compiled side of every comparison is compiled whatever the caller's NSCLI_KERNELS."""
    monkeypatch.setenv("NSCLI_KERNELS", "compiled")


def _random_matrix(rng, m, n, rank=None, repeated=False):
    k = min(m, n)
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = np.sort(rng.uniform(0.1, 3.0, k))[::-1]
    if repeated:
        s[:] = 1.7
    if rank is not None:
        s[rank:] = 0.0
    S = np.zeros((m, n))
    S[:k, :k] = np.diag(s)
    return U @ S @ V.T


@pytest.mark.parametrize("m,n,rank,repeated", [
    (2, 4, None, False), (3, 3, None, False), (6, 7, None, False), (6, 7, 4, False), (5, 14, None, False),
    (6, 7, None, True), (7, 7, 7, False), (8, 5, None, False), (3, 7, 0, False),
])
def test_jacobi_svd_matches_lapack(m, n, rank, repeated):
    rng = np.random.default_rng(m * 100 + n + (rank or 0))
    for _ in range(20):
        A = _random_matrix(rng, m, n, rank, repeated)
        if rng.uniform() < 0.3:  # badly scaled rows
            A = A * np.logspace(-6, 0, m)[:, None]
        k = min(m, n)
        sigma, V = np.empty(k), np.zeros((n, k))
        hk.directions(A, sigma, V)
        ref = np.linalg.svd(A, compute_uv=False)
        smax = max(ref[0], 1e-300)
        assert np.all(np.diff(sigma) <= 0.0)  # descending
        assert np.max(np.abs(sigma - ref)) <= 1e-13 * smax
        nz = sigma > 1e-10 * smax
        Vn = V[:, nz]
        assert np.allclose(Vn.T @ Vn, np.eye(nz.sum()), atol=1e-12)
        # A = U S V^T: the right singular vectors satisfy A^T A V = V S^2
        assert np.allclose(A.T @ (A @ Vn), Vn * sigma[nz] ** 2, atol=1e-12 * smax**2)


def test_jacobi_small_singular_values_relative_accuracy():
    """Graded matrix: Jacobi keeps relative accuracy of tiny singular values (what shaping near a singularity reads)."""
    rng = np.random.default_rng(3)
    U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    V, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    s = np.array([1.0, 1e-4, 1e-9])
    A = U @ np.hstack([np.diag(s), np.zeros((3, 2))]) @ V.T
    sigma, W = np.empty(3), np.zeros((5, 3))
    hk.directions(A, sigma, W)
    assert np.allclose(sigma, s, rtol=1e-6, atol=0)


def test_one_row_closed_form_and_zero_row():
    J = np.array([[3.0, 4.0, 0.0]])
    sigma, V = np.empty(1), np.zeros((3, 1))
    hk.directions(J, sigma, V)
    assert sigma[0] == 5.0 and np.allclose(V[:, 0], [0.6, 0.8, 0.0])
    hk.directions(np.zeros((1, 3)), sigma, V)
    assert sigma[0] == 0.0 and not V.any()


def _states(sc, count, seed=0):
    st = State(sc.robot, np.array(sc.sim.gravity))
    rng = np.random.default_rng(seed)
    for k in range(count):
        q = sc.q0 + (0.4 * rng.standard_normal(sc.robot.nv) if k else 0.0)
        st.update(float(rng.uniform(0, sc.sim.duration)), q, rng.standard_normal(sc.robot.nv))
        yield st, rng


@pytest.mark.parametrize("name", ["panda_table", "planar4_sim1", "planar3_singularity", "baxter_hands",
                                  "panda_task_switch", "planar4_priority_swap", "ur5_singularity"])
@pytest.mark.parametrize("method", ["continuous", "discontinuous", "dls"])
def test_compiled_hierarchy_equals_reference(name, method):
    sc = load_scenario(SC / f"{name}.yaml", {"projector.method": method})
    h = Controller(sc).hierarchy
    assert h.compiled
    for st, rng in _states(sc, 25):
        evals = [t.evaluate(st) for t in sc.tasks]
        stack = sc.schedule.stack(float(rng.uniform(0, sc.sim.duration))) if sc.schedule is not None else None
        got = h.compute(st, evals, stack)
        ref = h.compute_reference(st, evals, stack)
        for field, x, y in zip(got._fields, got, ref):
            scale = max(1.0, float(np.abs(y).max()))
            assert np.max(np.abs(x - y)) <= 1e-10 * scale, (name, method, field, x, y)


def test_compiled_hierarchy_partial_presence_and_shared_levels():
    """Presence fractions (a moving task stands twice) and tasks sharing a level."""
    sc = load_scenario(SC / "planar4_priority_swap.yaml")
    h = Controller(sc).hierarchy
    assert h.compiled
    for st, rng in _states(sc, 20, seed=5):
        evals = [t.evaluate(st) for t in sc.tasks]
        p = float(rng.uniform())
        stack = [(0, 1.0), (1, 1.0 - p), (2, 1.0), (1, p)]
        for field, x, y in zip(h.compute_reference(st, evals, stack)._fields, h.compute(st, evals, stack),
                               h.compute_reference(st, evals, stack)):
            assert np.allclose(x, y, rtol=1e-10, atol=1e-10), field
    shared = Hierarchy(sc.tasks, sc.projector.build(), levels=[1, 1, 2])
    assert shared.compiled
    for st, _ in _states(sc, 10, seed=6):
        evals = [t.evaluate(st) for t in sc.tasks]
        for x, y in zip(shared.compute(st, evals), shared.compute_reference(st, evals)):
            assert np.allclose(x, y, rtol=1e-10, atol=1e-10)


def test_leak_solve_and_least_squares():
    rng = np.random.default_rng(1)
    for m in (2, 3, 6):
        J = rng.normal(size=(m, 7))
        x = rng.normal(size=7)
        ref = np.linalg.solve(J @ J.T, J @ x)
        assert math.isclose(hk._pinv_t_norm(J, x), float(np.linalg.norm(ref)), rel_tol=1e-12)
    J = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])  # J J^T exactly singular: least squares
    x = np.array([1.0, 5.0, 0.0])
    ref = np.linalg.lstsq(J @ J.T, J @ x, rcond=None)[0]
    assert math.isclose(hk._pinv_t_norm(J, x), float(np.linalg.norm(ref)), rel_tol=1e-12)


def test_cholesky_inverse():
    rng = np.random.default_rng(2)
    for n in (1, 3, 7, 14):
        A = rng.normal(size=(n, n))
        M = A @ A.T + n * np.eye(n)
        L, Linv, ok = sk.cholesky_inverse(M)
        assert ok
        assert np.allclose(L, np.linalg.cholesky(M), rtol=1e-13, atol=1e-13 * n)
        assert np.allclose(Linv, np.linalg.inv(np.linalg.cholesky(M)), rtol=1e-12, atol=1e-12)
        assert np.allclose(L @ Linv, np.eye(n), atol=1e-13)
        assert np.array_equal(L, np.tril(L)) and np.array_equal(Linv, np.tril(Linv))
    assert not sk.cholesky_inverse(np.array([[1.0, 2.0], [2.0, 1.0]]))[2]  # indefinite
    assert not sk.cholesky_inverse(np.array([[1.0, 0.0], [0.0, np.nan]]))[2]


def test_step_helpers():
    eff = np.array([1.0, 2.0, 3.0])
    out = np.empty(3)
    assert not sk.saturate(np.array([0.5, -2.0, 3.0]), eff, out) and np.array_equal(out, [0.5, -2.0, 3.0])
    assert sk.saturate(np.array([1.5, -2.5, 0.0]), eff, out) and np.array_equal(out, [1.0, -2.0, 0.0])
    assert sk.check_state(np.zeros(2), np.array([0.5, -3.0]), 4.0) == (0, 3.0)
    assert sk.check_state(np.zeros(2), np.array([0.5, -3.0]), 2.0)[0] == 2
    assert sk.check_state(np.array([0.0, np.inf]), np.zeros(2), 2.0)[0] == 1
    assert sk.all_finite(np.ones(3)) and not sk.all_finite(np.array([1.0, np.nan]))
    K, D = np.array([2.0, 3.0]), np.array([0.5, 0.1])
    err, xd = np.array([0.3, -0.2]), np.array([1.0, 2.0])
    F, V = sk.compliance_force(K, D, err, xd)
    assert np.array_equal(F, -K * err - D * xd)
    assert math.isclose(V, 0.5 * float(err @ (K * err)), rel_tol=1e-15)


def test_kernel_mode_from_environment(monkeypatch):
    monkeypatch.setenv("NSCLI_KERNELS", "numpy")
    assert kernels.mode() == "numpy" and not kernels.compiled()
    sc = load_scenario(SC / "planar3_singularity.yaml")
    assert not Controller(sc).hierarchy.compiled
    monkeypatch.setenv("NSCLI_KERNELS", "fortran")
    with pytest.raises(NscliError, match="valid: compiled, numpy"):
        kernels.mode()


def _metrics(name, overrides):
    sc = load_scenario(SC / f"{name}.yaml", overrides)
    return metrics.flatten(metrics.compute(simulate(sc)))


#: absolute floors of metrics that are rounding noise in both modes
NOISE_FLOOR = {"priority_leak": 1e-9, "tau_mu_power": 1e-5}
TIMING = ("_us", "_ns", "wall", "compute")


@pytest.mark.parametrize("name,method,duration", [
    ("planar3_singularity", "continuous", 2.5), ("planar4_sim1", "continuous", 1.0),
    ("panda_table", "continuous", 1.5), ("panda_task_switch", "continuous", 2.0),
])
def test_whole_runs_compiled_equal_reference(monkeypatch, name, method, duration):
    ov = {"projector.method": method, "sim.duration": duration}
    assert kernels.compiled()
    fast = _metrics(name, ov)
    monkeypatch.setenv("NSCLI_KERNELS", "numpy")
    ref = _metrics(name, ov)
    assert fast.keys() == ref.keys()
    compared = 0
    for key, y in ref.items():
        x = fast[key]
        if not isinstance(y, (int, float)) or isinstance(y, bool) or any(t in key for t in TIMING):
            continue
        if isinstance(y, float) and math.isnan(y):
            assert math.isnan(x), key
            continue
        floor = next((v for k, v in NOISE_FLOOR.items() if k in key), 1e-12)
        assert abs(x - y) <= 1e-8 * abs(y) + floor, (key, x, y)
        compared += 1
    assert compared > 10


@pytest.mark.parametrize("robot,frame,rows", [("planar3", "tcp", [0, 2]), ("panda", "panda_hand_tcp", [0, 1, 2, 3, 4, 5]),
                                              ("panda", "panda_link5", [0, 1, 2])])
def test_manipulability_kernel_equals_reference(robot, frame, rows):
    from nscli.kernels.kinematics import manipulability
    from nscli.robot import RobotModel, load_robot_spec

    rm = RobotModel(load_robot_spec(ROOT / "robots" / f"{robot}.yaml"))
    st = State(rm, np.array([0.0, 0.0, -9.81]))
    fid = rm.model.getFrameId(frame)
    rows = np.array(rows)
    rng = np.random.default_rng(4)
    for _ in range(30):
        st.update(0.0, rng.uniform(-2, 2, rm.nv), np.zeros(rm.nv))
        J6 = st.frame_jacobian(fid)
        w, grad = manipulability(J6, rows)
        Jt = J6[rows]
        H = st.frame_jacobian_derivative(fid)[rows]
        w_ref = math.sqrt(max(float(np.linalg.det(Jt @ Jt.T)), 0.0))
        g_ref = w_ref * np.einsum("ij,ijk->k", np.linalg.solve(Jt @ Jt.T, Jt), H)
        # det(J J^T) rounds relative to the product of the row norms, not to w itself
        scale = float(np.prod(np.linalg.norm(Jt, axis=1)))
        assert abs(w - w_ref) <= 1e-12 * scale
        assert np.allclose(grad, g_ref, rtol=1e-8, atol=1e-11 * max(scale, np.abs(g_ref).max()))


def test_joint_compliance_kernel():
    rng = np.random.default_rng(9)
    q, v = rng.normal(size=7), rng.normal(size=7)
    idx = np.array([1, 4, 6])
    rx, rv, K, D = rng.normal(size=3), rng.normal(size=3), rng.uniform(1, 9, 3), rng.uniform(0, 2, 3)
    err, F, V = sk.joint_compliance(q, v, idx, rx, rv, K, D)
    assert np.array_equal(err, q[idx] - rx)
    assert np.array_equal(F, -K * err - D * (v[idx] - rv))
    assert math.isclose(V, 0.5 * float(err @ (K * err)), rel_tol=1e-15)


def test_kernel_modules_are_self_contained():
    """numba's cache misses changes in other files: no kernel module imports from another."""
    import ast

    folder = ROOT / "nscli" / "kernels"
    for path in folder.glob("*.py"):
        if path.name == "__init__.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("nscli")):
                names = {a.name for a in node.names}
                assert names <= {"njit"}, f"{path.name} imports {names} from {node.module}"


def test_numba_options_pinned():
    """IEEE arithmetic and numpy's error model are what the determinism claims rest on;
    numba's cache does not notice a change of these options (kernels.OPTIONS)."""
    assert kernels.OPTIONS == {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}
    assert hk.levels.targetoptions.get("fastmath") in (False, None) and hk.levels.targetoptions["error_model"] == "numpy"


def test_metrics_record_the_kernel_mode(monkeypatch):
    from nscli.results import summary

    sc = load_scenario(SC / "slider_wall.yaml", {"sim.duration": 0.05})
    assert summary(simulate(sc), git=False)["kernels"] == "compiled"
    monkeypatch.setenv("NSCLI_KERNELS", "numpy")
    sc = load_scenario(SC / "slider_wall.yaml", {"sim.duration": 0.05})
    assert summary(simulate(sc), git=False)["kernels"] == "numpy"
