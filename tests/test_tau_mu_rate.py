"""tau_mu's time derivatives without kinematics at q +- h u (Controller.tau_mu).

The outer configurations of the tau_mu difference are first order in time: M +- s M'
with M' = C + C^T (Pinocchio's Coriolis matrix) and J +- s J' with the tasks' analytic
``jacobian_rate``, s = h / |q'|. Checked against the former way, kinematics at
q +- h q'/|q'| (``fd_configurations``), an independent finite difference. Both are
central differences with h = 1e-6 rad of a decomposition whose rounding the difference
amplifies: measured on the states below at most 2e-8 (planar4_sim1) and 2e-7 (the Panda
stack, numpy mode) of max |tau_mu|; a scan of h shows each moving by ~1e-8 between
h = 1e-5 and 1e-6 (rounding) and ~3e-7 at h = 1e-3 (truncation). Bound: 1e-6.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from nscli.kernels import using
from nscli.runner import Controller
from nscli.scenario import load_dict, load_scenario
from nscli.state import State
from nscli.tasks.base import Compliance

from scenario_runs import SCEN

PANDA = {
    "schema": 1, "name": "panda_rate", "robot": {"name": "panda"},
    "tasks": [
        {"name": "tcp", "kind": "cartesian_pose", "frame": "tcp", "stiffness": 100, "damping": 10,
         "target": [0.3, 0.0, 0.5, 3.1, 0.1, 0.2]},
        {"name": "tilt", "kind": "cartesian_orientation", "frame": "panda_link5", "axes": ["rx"], "stiffness": 10,
         "damping": 1, "target": [0.3, 0.2, 0.1]},
        {"name": "posture", "kind": "joint", "stiffness": 10, "damping": 1,
         "target": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]},
    ],
    "controller": {"coriolis_compensation": True},
}


def _scenario(name: str):
    return load_dict(PANDA, "<panda_rate>") if name == "panda" else load_scenario(SCEN / f"{name}.yaml")


def _states(sc, k: int = 12, seed: int = 3):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        yield sc.q0 + rng.uniform(-0.3, 0.3, sc.robot.nv), rng.uniform(-1.5, 1.5, sc.robot.nv)


@pytest.mark.parametrize("mode", ["compiled", "numpy"])
@pytest.mark.parametrize("name", ["planar4_sim1", "panda"])
def test_first_order_tau_mu_matches_kinematics_at_q_plus_minus_h(name, mode):
    with using(mode):
        sc = _scenario(name)
        ctl = Controller(sc)
        assert not ctl.fd_configurations  # every regular kind has a jacobian_rate
        st = State(sc.robot, np.array(sc.sim.gravity), need_coriolis=True, kernels=sc.kernels)
        for q, v in _states(sc):
            st.update(0.3, q, v)
            ctl.fd_configurations = False
            a = ctl.tau_mu(st).copy()
            ctl.fd_configurations = True
            b = ctl.tau_mu(st).copy()
            assert np.abs(b).max() > 1e-3  # a non-trivial tau_mu
            assert np.abs(a - b).max() <= 1e-6 * np.abs(b).max()


class _NoRate(Compliance):
    """A regular task kind without a jacobian_rate (a plugin's): the same task as ``inner``."""

    def __init__(self, inner) -> None:
        super().__init__(inner.name, inner.dim, inner.K, inner.D, inner.reference, kernels=inner.kernels)
        self.inner = inner

    def evaluate(self, state):
        return self.inner.evaluate(state)

    def jacobian(self, state):
        return self.inner.jacobian(state)


@pytest.mark.parametrize("mode", ["compiled", "numpy"])
def test_a_regular_kind_without_jacobian_rate_takes_kinematics_at_q_plus_minus_h(mode):
    """One regular task of the stack has no jacobian_rate: the controller takes tau_mu's outer
    configurations from kinematics at q +- h u for the whole stack, which is exactly what the
    stack of the shipped kinds gives on that path (the same Jacobians at the same States)."""
    with using(mode):
        sc = _scenario("panda")
        own = dataclasses.replace(sc, tasks=[sc.tasks[0], _NoRate(sc.tasks[1]), sc.tasks[2]])
        assert not hasattr(own.tasks[1], "jacobian_rate")
        ctl, ref = Controller(own), Controller(sc)
        assert ctl.fd_configurations and not ref.fd_configurations
        ref.fd_configurations = True
        st = State(sc.robot, np.array(sc.sim.gravity), need_coriolis=True, kernels=sc.kernels)
        for q, v in _states(sc, 4):
            st.update(0.3, q, v)
            want = ref.tau_mu(st).copy()
            assert np.abs(want).max() > 1e-3  # a non-trivial tau_mu
            np.testing.assert_array_equal(ctl.tau_mu(st), want)


def test_first_order_tau_mu_compiled_vs_numpy():
    """The two kernel modes agree to the rounding their differences amplify: the orientation
    rows of J' are a difference quotient themselves (Pinocchio's exp3/Jlog3 vs the kernel's,
    ~1e-10 of J), which the outer difference of tau_mu amplifies again (measured 1.1e-8
    relative; the former FD path: 1.4e-9, docs/findings.md)."""
    out = {}
    for mode in ("compiled", "numpy"):
        with using(mode):
            sc = _scenario("panda")
            ctl = Controller(sc)
            st = State(sc.robot, np.array(sc.sim.gravity), need_coriolis=True, kernels=sc.kernels)
            out[mode] = []
            for q, v in _states(sc):
                st.update(0.3, q, v)
                out[mode].append(ctl.tau_mu(st).copy())
    for a, b in zip(out["compiled"], out["numpy"]):
        assert np.abs(a - b).max() <= 1e-7 * np.abs(b).max()


@pytest.mark.parametrize("mode", ["compiled", "numpy"])
def test_jacobian_rate_is_the_derivative_along_qdot(mode):
    """jacobian_rate vs (J(q + h v) - J(q - h v)) / 2h (h = 1e-5: truncation ~1e-10 of J',
    rounding ~1e-11), for position, orientation (3 and 1 axes), pose and joint tasks."""
    h = 1e-5
    with using(mode):
        sc = _scenario("panda")
        extra = load_dict({**PANDA, "tasks": [{"name": "p", "kind": "cartesian_position", "frame": "tcp",
                                                "stiffness": 1, "damping": 1, "target": [0.3, 0.0, 0.5]},
                                               {"name": "o", "kind": "cartesian_orientation", "frame": "tcp",
                                                "stiffness": 1, "damping": 1, "target": [3.0, 0.2, -0.4]}]},
                          "<panda_rate2>")
        tasks = list(sc.tasks) + list(extra.tasks)
        g = np.array(sc.sim.gravity)
        st, sp, sm = (State(sc.robot, g, kernels=sc.kernels) for _ in range(3))
        for q, v in _states(sc, 6):
            st.update(0.3, q, v)
            sp.update(0.3, q + h * v, v)
            sm.update(0.3, q - h * v, v)
            for task in tasks:
                fd = (task.jacobian(sp) - task.jacobian(sm)) / (2 * h)
                got = task.jacobian_rate(st)
                assert np.abs(got - fd).max() <= 1e-6 * max(np.abs(fd).max(), 1.0), task.name


def test_mdot_is_c_plus_ct():
    """M' = C + C^T (Pinocchio's Coriolis matrix) against the difference of crba along q'."""
    sc = _scenario("panda")
    g = np.array(sc.sim.gravity)
    st, sp, sm = State(sc.robot, g, need_coriolis=True), State(sc.robot, g), State(sc.robot, g)
    h = 1e-5
    for q, v in _states(sc, 4):
        st.update(0.0, q, v)
        sp.update(0.0, q + h * v, v)
        sm.update(0.0, q - h * v, v)
        fd = (sp.M - sm.M) / (2 * h)
        assert np.abs(st.C + st.C.T - fd).max() <= 1e-8 * np.abs(fd).max()
