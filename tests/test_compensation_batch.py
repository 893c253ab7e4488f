"""Stacked (batched) 2013 decompositions equal the one-configuration ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nscli import compensation as c
from nscli.scenario import load_scenario
from nscli.state import State

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.mark.parametrize("name", ["planar4_sim1", "panda_table", "baxter_hands"])
def test_batched_energies_and_decomposition(name):
    sc = load_scenario(SCEN / f"{name}.yaml")
    reg = [t for t in sc.tasks if not t.is_constraint]
    st = State(sc.robot, np.array(sc.sim.gravity))
    rng = np.random.default_rng(2)
    Ms, vs, Jss, ref, decs = [], [], [[] for _ in reg], [], []
    for _ in range(6):
        q = sc.q0 + rng.normal(size=sc.robot.nv) * 0.2
        v = rng.normal(size=sc.robot.nv)
        st.update(0.0, q, v)
        Js = [t.jacobian(st) for t in reg]
        d = c.decompose(st.M, Js)
        decs.append(d)
        ref.append(c.kinetic_energies(d, v))
        Ms.append(st.M.copy())
        vs.append(v)
        for i, J in enumerate(Js):
            Jss[i].append(J.copy())
    E = c.kinetic_energies_batch(np.array(Ms), [np.array(x) for x in Jss], np.array(vs))
    assert np.allclose(E, np.array(ref), rtol=1e-12, atol=1e-12)
    assert np.allclose(E.sum(axis=1), [0.5 * v @ M @ v for v, M in zip(vs, Ms)], rtol=1e-12)
    stacked = c.decompose(np.array(Ms), [np.array(x) for x in Jss])
    for k, d in enumerate(decs):
        sk = c.split(stacked, k)
        for i in range(len(reg) - 1):  # the last level's basis is not unique; the others are
            assert np.allclose(sk.X[i], d.X[i], atol=1e-10) and np.allclose(sk.Jbar[i], d.Jbar[i], atol=1e-10)
        assert np.allclose(c.kinetic_energies(sk, vs[k]), ref[k], atol=1e-12)
