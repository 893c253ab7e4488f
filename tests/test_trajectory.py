"""Smooth paths (issue 14): the C^4 spline through waypoints, the circle, slerp and the spline on SO(3).

Expected values from outside the code: the spline passes the waypoints and has the
derivatives a finite difference of its own position shows, continuous across the
waypoints (position, velocity, acceleration; checked by one-sided differences on both
sides of each knot); its two-waypoint case is the rest-to-rest min_jerk polynomial
10u^3 - 15u^4 + 6u^5; the circle stays on the circle of the given center, radius and
plane with speed 2 pi r / T after the ramp; slerp agrees with the geodesic built from
Pinocchio's exp3/log3 independently (constant angular velocity axis, the angle s(u) theta).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from nscli.errors import ScenarioError
from nscli.scenario import load_scenario
from nscli.trajectory import PLANES, Circle, Reference

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
TIMES = (0.5, 1.0, 1.8, 2.2, 3.5)
VALUES = np.array([[0.0, 1.0], [0.3, 0.8], [-0.1, 0.9], [0.2, 1.2], [0.1, 1.0]])


def derivs(ref: Reference, t: float, h: float = 1e-4):
    """Position, velocity (the reference's own), and acceleration (central difference of velocity)."""
    x, v = ref(t)
    a = (ref(t + h)[1] - ref(t - h)[1]) / (2 * h)
    return x, v, a


def test_spline_through_waypoints_with_rest_ends():
    ref = Reference("spline", TIMES, VALUES)
    for t, x in zip(TIMES, VALUES):
        assert np.allclose(ref(t)[0], x, atol=1e-12)
    for t in (TIMES[0], TIMES[-1]):  # rest at the ends: zero velocity and acceleration
        assert np.allclose(ref(t)[1], 0.0, atol=1e-12)
        for tt in (t - 1e-6, t + 1e-6):
            assert np.allclose(ref(tt)[1], 0.0, atol=1e-6)
    # it does not stop in between (min_jerk would): speed at the inner knots is not zero
    assert all(np.linalg.norm(ref(t)[1]) > 0.05 for t in TIMES[1:-1])


def test_spline_velocity_is_the_derivative_and_c2_at_knots():
    ref = Reference("spline", TIMES, VALUES)
    ts = np.linspace(0.3, 3.7, 681)
    h = 1e-6
    for t in ts:
        fd = (ref(t + h)[0] - ref(t - h)[0]) / (2 * h)
        assert np.allclose(fd, ref(t)[1], atol=1e-6)
    e = 1e-7  # one-sided limits on both sides of each inner knot
    for t in TIMES[1:-1]:
        xl, vl = ref(t - e)
        xr, vr = ref(t + e)
        assert np.allclose(xl, xr, atol=1e-6) and np.allclose(vl, vr, atol=1e-5)
        al = (ref(t - e)[1] - ref(t - e - 1e-5)[1]) / 1e-5
        ar = (ref(t + e + 1e-5)[1] - ref(t + e)[1]) / 1e-5
        assert np.allclose(al, ar, rtol=1e-3, atol=1e-3)


def test_spline_of_two_waypoints_is_min_jerk():
    ref = Reference("spline", (1.0, 3.0), np.array([[0.0], [2.0]]))
    mj = Reference("min_jerk", (1.0, 3.0), np.array([[0.0], [2.0]]))
    for t in np.linspace(0.5, 3.5, 31):
        assert np.allclose(ref(t)[0], mj(t)[0], atol=1e-12)
        assert np.allclose(ref(t)[1], mj(t)[1], atol=1e-12)


@pytest.mark.parametrize("plane", ["xy", "yz", "xz"])
def test_circle(plane):
    e1, e2 = (np.array(e) for e in PLANES[plane])
    c = np.array([0.4, 0.1, 0.5])
    circ = Circle(c, 0.05, e1, e2, period=2.0, t0=1.0, phase=0.3, ramp=0.5)
    ref = Reference("circle", (1.0,), (c + 0.05 * (math.cos(0.3) * e1 + math.sin(0.3) * e2))[None, :], circle=circ)
    assert np.allclose(ref(0.0)[0], ref(1.0)[0]) and np.allclose(ref(0.0)[1], 0.0)
    for t in np.linspace(0.0, 6.0, 241):
        x, v = ref(t)
        r = x - c
        assert abs(float(r @ np.cross(e1, e2))) < 1e-12  # in the plane
        assert abs(np.linalg.norm(r) - 0.05) < 1e-12  # on the circle
        fd = (ref(t + 1e-6)[0] - ref(t - 1e-6)[0]) / 2e-6
        assert np.allclose(fd, v, atol=1e-7)
        if t > 1.5 + 1e-9:
            assert np.linalg.norm(v) == pytest.approx(2 * math.pi * 0.05 / 2.0, rel=1e-12)
    # from rest through the ramp: velocity and acceleration continuous at its start and end
    for t in (1.0, 1.5):
        _, vl, al = derivs(ref, t - 1e-4)
        _, vr, ar = derivs(ref, t + 1e-4)
        assert np.allclose(vl, vr, atol=1e-4) and np.allclose(al, ar, atol=5e-3)


def test_slerp_is_the_geodesic():
    rpy0, rpy1 = np.array([3.0, 0.2, -0.4]), np.array([-2.9, -0.3, 1.2])  # roll wraps through pi
    ref = Reference("min_jerk", (0.0, 2.0), np.array([np.r_[0.1, 0.2, 0.3, rpy0], np.r_[0.4, 0.2, 0.3, rpy1]]),
                    rotation=3)
    R0, R1 = pin.rpy.rpyToMatrix(*rpy0), pin.rpy.rpyToMatrix(*rpy1)
    w = pin.log3(R0.T @ R1)
    for t in np.linspace(0.0, 2.0, 41):
        u = t / 2.0
        s = u ** 3 * (10 - 15 * u + 6 * u * u)
        x, v = ref(t)
        assert np.allclose(pin.rpy.rpyToMatrix(*x[3:]), R0 @ pin.exp3(s * w), atol=1e-12)
        # the rpy rate maps back to the angular velocity R0 s' w of the geodesic
        sd = 30 * u * u * (1 - u) ** 2 / 2.0
        omega = pin.rpy.computeRpyJacobian(x[3:], pin.WORLD) @ v[3:]
        assert np.allclose(omega, R0 @ (sd * w), atol=1e-10)
    # component-wise rpy would turn the long way round through roll 0 instead
    mid = Reference("min_jerk", (0.0, 2.0), ref.values)(1.0)[0]
    assert abs(mid[3]) < 0.2 and abs(abs(ref(1.0)[0][3]) - math.pi) < 0.2


WAYPOINTS = (0.0, 1.0, 2.5, 3.0, 4.2)
RPY = np.array([[0.1, 0.2, 0.3], [1.0, -0.5, 2.0], [2.5, 0.3, -2.9], [-0.3, 0.1, 0.5], [0.2, 1.2, 0.0]])


def _omega_fd(ref, t, h=1e-5):
    """World angular velocity by a central difference of R(t) (independent of the code's rates)."""
    R = lambda s: pin.rpy.rpyToMatrix(*ref(s)[0][3:])  # noqa: E731
    return pin.log3(R(t + h) @ R(t - h).T) / (2 * h)


def test_spline_on_so3_passes_through_the_waypoints_smoothly():
    """`spline` + `rotation: slerp`: R(t_k) = R_k at every waypoint (roll wrapping through pi
    included), the rpy rates map to the angular velocity of R(t) (finite differences), and
    the angular velocity and acceleration are continuous at the inner waypoints (C^2)."""
    vals = np.hstack([np.arange(15.0).reshape(5, 3) * 0.01, RPY])
    ref = Reference("spline", WAYPOINTS, vals, rotation=3)
    for tk, rpy in zip(WAYPOINTS, RPY):
        assert np.allclose(pin.rpy.rpyToMatrix(*ref(tk)[0][3:]), pin.rpy.rpyToMatrix(*rpy), atol=1e-12)
    for t in np.linspace(0.05, 4.15, 37):
        x, v = ref(t)
        omega = pin.rpy.computeRpyJacobian(x[3:], pin.WORLD) @ v[3:]
        assert np.allclose(omega, _omega_fd(ref, t), atol=1e-6), t
    for tk in WAYPOINTS[1:-1]:
        wl, wr = _omega_fd(ref, tk - 1e-4), _omega_fd(ref, tk + 1e-4)
        al = (_omega_fd(ref, tk - 1e-4) - _omega_fd(ref, tk - 3e-4)) / 2e-4
        ar = (_omega_fd(ref, tk + 3e-4) - _omega_fd(ref, tk + 1e-4)) / 2e-4
        assert np.linalg.norm(wl - wr) < 1e-3 * (1 + np.linalg.norm(wl)), tk
        assert np.linalg.norm(al - ar) < 2e-2 * (1 + np.linalg.norm(al)), tk
    # it starts and ends at rest, as the positions do
    assert np.allclose(ref(1e-9)[1], 0.0, atol=1e-6) and np.allclose(ref(4.2 - 1e-9)[1], 0.0, atol=1e-6)


def test_spline_on_so3_about_one_axis_is_the_scalar_spline_of_the_angle():
    """Rotations about one fixed axis commute: R(t) = Rz(theta(t)) with theta the scalar
    spline through the yaw angles (the position spline's arithmetic, another code path)."""
    yaw = np.array([0.0, 0.8, 2.0, 2.9, 1.5])
    vals = np.column_stack([np.zeros((5, 2)), yaw])
    ref = Reference("spline", WAYPOINTS, vals, rotation=0)
    scalar = Reference("spline", WAYPOINTS, yaw[:, None])
    for t in np.linspace(0.0, 4.2, 43):
        th, thd = scalar(t)
        x, v = ref(t)
        assert np.allclose(pin.rpy.rpyToMatrix(*x), pin.rpy.rpyToMatrix(0.0, 0.0, float(th[0])), atol=1e-12)
        assert np.allclose(v, [0.0, 0.0, thd[0]], atol=1e-10)


def test_spline_on_so3_of_two_waypoints_is_the_min_jerk_geodesic():
    vals = np.hstack([np.zeros((2, 3)), RPY[1:3]])
    a, b = Reference("spline", (0.5, 2.0), vals, rotation=3), Reference("min_jerk", (0.5, 2.0), vals, rotation=3)
    for t in np.linspace(0.5, 2.0, 16):
        assert np.allclose(pin.rpy.rpyToMatrix(*a(t)[0][3:]), pin.rpy.rpyToMatrix(*b(t)[0][3:]), atol=1e-12)
        assert np.allclose(a(t)[1], b(t)[1], atol=1e-9)


def _load(tmp_path, edit):
    raw = yaml.safe_load((SCEN / "panda_table.yaml").read_text())
    edit(raw["tasks"][1])
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(raw))
    return load_scenario(f)


def test_scenario_keys(tmp_path):
    sc = _load(tmp_path, lambda t: t["trajectory"].update(kind="spline"))
    assert sc.tasks[1].reference.kind == "spline"
    sc = _load(tmp_path, lambda t: t["trajectory"].update(rotation="slerp"))
    assert sc.tasks[1].reference.rotation == 3
    circ = {"kind": "circle", "center": [0.3, 0.0, 0.4], "radius": 0.05, "plane": "yz", "period": 2.0,
            "rpy": [3.14159, 0.0, 0.0]}
    sc = _load(tmp_path, lambda t: t.update(trajectory=circ))
    assert sc.tasks[1].reference.kind == "circle"
    with pytest.raises(ScenarioError, match="rpy"):
        _load(tmp_path, lambda t: t.update(trajectory={k: v for k, v in circ.items() if k != "rpy"}))
    sc = _load(tmp_path, lambda t: t["trajectory"].update(kind="spline", rotation="slerp"))
    assert sc.tasks[1].reference.kind == "spline" and sc.tasks[1].reference.rotation == 3
