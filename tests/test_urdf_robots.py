"""Any fixed-base URDF (issue 14): collision bodies fitted to meshes, continuous joints.

- fit_capsule holds every vertex and, for a cylinder mesh, is the analytic enclosing
  capsule (radius r, segment the full axis length);
- a bare `robot: urdf:` scenario (robots/arm4c.urdf: mesh collision geometry only, two
  continuous joints) gets fitted bodies for `collision` and `self_collision` without a
  robots/*.yaml;
- continuous joints: nscli's q is the angle; Pinocchio's configuration (cos, sin) built
  from it gives the same kinematics at q and q + 2 pi, and the joint Jacobian column of
  a continuous joint is the derivative of the frame position with respect to the angle
  (central differences through to_pin).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from click.testing import CliRunner

from nscli import geometry as g
from nscli.cli import main
from nscli.robot import RobotModel, available_robots, load_robot_spec, spec_from_urdf
from nscli.scenario import load_scenario
from nscli.state import State

ROOT = Path(__file__).resolve().parent.parent
ARM = ROOT / "robots" / "arm4c.urdf"


def _seg_dist(x, p, q):
    d = q - p
    a = float(d @ d)
    s = 0.0 if a == 0.0 else min(max(float((x - p) @ d) / a, 0.0), 1.0)
    return float(np.linalg.norm(x - (p + s * d)))


def test_fit_capsule_holds_the_vertices():
    rng = np.random.default_rng(3)
    for _ in range(20):
        A = rng.normal(size=(3, 3)) @ np.diag([0.2, 0.05, 0.03])
        V = rng.normal(size=(300, 3)) @ A.T + rng.normal(size=3)
        c = g.fit_capsule(V)
        worst = max(_seg_dist(v, c.a0, c.a1) for v in V)
        assert worst <= c.radius + 1e-12
        assert worst == pytest.approx(c.radius, abs=1e-12)  # a vertex touches: not larger than needed


def test_fit_capsule_of_a_cylinder_is_analytic():
    n, r, L = 48, 0.04, 0.4
    ang = 2 * np.pi * np.arange(n) / n
    V = np.concatenate([np.c_[r * np.cos(ang), r * np.sin(ang), np.full(n, z)] for z in (-L / 2, L / 2)])
    c = g.fit_capsule(V)
    assert c.radius == pytest.approx(r, rel=1e-9)
    assert sorted([c.a0[2], c.a1[2]]) == pytest.approx([-L / 2, L / 2], abs=1e-9)
    assert np.allclose([c.a0[:2], c.a1[:2]], 0.0, atol=1e-9)


def test_bare_urdf_bodies_and_continuous_joints():
    rm = RobotModel(spec_from_urdf(ARM))
    assert rm.nq == 6 and rm.nv == 4 and rm.continuous.tolist() == [True, False, False, True]
    assert {b.link for b in rm.bodies} == {"link1", "link2", "link3", "link4"}
    assert all(b.fitted and b.shape.kind == "capsule" for b in rm.bodies)
    assert np.isinf(rm.lower[0]) and rm.lower[1] == -2.5
    q = np.array([0.3, 0.6, 0.9, -2.0])
    assert np.allclose(rm.from_pin(rm.to_pin(q)), q)
    m = rm.model
    d1, d2 = m.createData(), m.createData()
    fid = m.getFrameId("tcp")
    pin.framesForwardKinematics(m, d1, rm.to_pin(q))
    pin.framesForwardKinematics(m, d2, rm.to_pin(q + np.array([2 * np.pi, 0, 0, 4 * np.pi])))
    assert np.allclose(d1.oMf[fid].homogeneous, d2.oMf[fid].homogeneous, atol=1e-12)


def test_jacobian_in_angles_matches_finite_differences():
    rm = RobotModel(spec_from_urdf(ARM))
    st = State(rm, np.array([0.0, 0.0, -9.81]))
    q = np.array([3.5, 0.6, 0.9, -4.0])  # continuous joints past +-pi
    st.update(0.0, q, np.zeros(4))
    fid = rm.model.getFrameId("tcp")
    J = st.frame_jacobian(fid)[:3]
    h = 1e-6
    for k in range(4):
        e = np.zeros(4)
        e[k] = h
        sp, sm = State(rm, np.zeros(3)), State(rm, np.zeros(3))
        sp.update(0.0, q + e, np.zeros(4), kinematics_only=True)
        sm.update(0.0, q - e, np.zeros(4), kinematics_only=True)
        fd = (sp.frame_position(fid) - sm.frame_position(fid)) / (2 * h)
        assert np.allclose(fd, J[:, k], atol=1e-8)


def test_bare_urdf_scenario_with_collision_and_self_collision(tmp_path):
    raw = yaml.safe_load((ROOT / "scenarios" / "arm4c_circle.yaml").read_text())
    raw["robot"]["urdf"] = str(ARM)
    raw["tasks"].insert(1, {"name": "self", "kind": "self_collision", "links": ["link4"], "other": ["link1"],
                            "activation": {"start": 0.08, "full": 0.03}, "stiffness": 500, "damping": 10})
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(raw))
    sc = load_scenario(f)
    assert [t.kind for t in sc.tasks[:2]] == ["collision", "self_collision"]
    r = CliRunner().invoke(main, ["run", str(f), "--out", str(tmp_path / "out"), "--duration", "0.05"])
    assert r.exit_code == 0, r.output


def test_list_robots_shows_fitted_bodies():
    r = CliRunner().invoke(main, ["list", "robots"])
    assert r.exit_code == 0
    assert "kinova" in r.output and "ur10" in r.output and "fitted to the mesh" in r.output


@pytest.mark.parametrize("name", ["kinova", "ur10"])
def test_named_robots_from_example_robot_data(name):
    rm = RobotModel(load_robot_spec(available_robots()[name]))
    assert rm.nv == 6 and len(rm.bodies) >= 6
    if name == "kinova":
        assert rm.continuous.sum() == 3
