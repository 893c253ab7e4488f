"""Exact robot collision bodies (`geometry: convex`, issue 14 item 2): a link's URDF
collision mesh as the convex hull of its vertices, distances through coal.

- the distance of a hull to a sphere equals the brute-force point-triangle distance of
  the sphere's centre to the hull's triangles (scipy's qhull, an independent hull) minus
  the radius; to a box, the distance of two convex point sets solved as a QP (proxsuite);
  to a capsule whose segment is off its frame's origin, the segment-hull QP minus the radius;
- a URDF <cylinder> stays a cylinder of its radius and length: the distance of spheres around
  it is the point-cylinder distance in the frame of its <collision> origin;
- the distance Jacobian n^T (J_pa - J_pb) equals central differences of the distance
  along random joint directions where the one-sided differences agree (away from the
  switches of the witness feature), for a collision (obstacle: sphere, box) and a
  self-collision constraint (both sides robot bodies);
- the witness switches are real: rolling a hull (a 24-sided prism) about its axis with
  its end cap parallel to a wall face, the distance stays constant and so does the
  fitted capsule's Jacobian, while the hull's jumps (its witness wanders over the cap);
- a <collision> origin (xyz, rpy) and a mesh scale place and scale the hull as the URDF says
  (vertices from the OBJ text and the URDF's rpy convention, written out here);
- overlapping shapes: the signed (negative) distance, normal, witnesses and gradient of a
  sphere inside the hull (face planes) and the depth of a box overlapping it (separating axes);
- bad keys and links without URDF geometry are refused with the key path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from nscli import geometry as g
from nscli.cli import main
from nscli.scenario import load_scenario
from nscli.state import State

from scenario_runs import arm4c_urdf

ROOT = Path(__file__).resolve().parent.parent
MESH = ROOT / "robots" / "meshes" / "arm4c_link3.obj"
I3 = np.eye(3)


def _pt_tri(p, a, b, c):
    """Distance of point p to triangle abc (Ericson, RTCD 5.1.5), written out here."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    if d1 <= 0 and d2 <= 0:
        return np.linalg.norm(p - a)
    bp = p - b
    d3, d4 = ab @ bp, ac @ bp
    if d3 >= 0 and d4 <= d3:
        return np.linalg.norm(p - b)
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        return np.linalg.norm(p - (a + d1 / (d1 - d3) * ab))
    cp = p - c
    d5, d6 = ab @ cp, ac @ cp
    if d6 >= 0 and d5 <= d6:
        return np.linalg.norm(p - c)
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        return np.linalg.norm(p - (a + d2 / (d2 - d6) * ac))
    va = d3 * d6 - d5 * d4
    if va <= 0 and d4 - d3 >= 0 and d5 - d6 >= 0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return np.linalg.norm(p - (b + w * (c - b)))
    den = 1.0 / (va + vb + vc)
    return np.linalg.norm(p - (a + ab * vb * den + ac * vc * den))


def _verts():
    """The mesh's vertices read from the OBJ text (not through the code under test)."""
    return np.array([[float(x) for x in ln.split()[1:4]] for ln in MESH.read_text().splitlines() if ln.startswith("v ")])


def test_hull_sphere_distance_brute_force():
    from scipy.spatial import ConvexHull

    V = _verts()
    H = ConvexHull(V)
    hull = g.Shape("mesh", mesh=str(MESH))
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(150):
        c = rng.normal(size=3) * np.array([0.06, 0.06, 0.2])
        if np.all(H.equations[:, :3] @ c + H.equations[:, 3] <= 0):
            continue  # centre inside the hull
        r = 0.02
        exact = min(_pt_tri(c, *V[s]) for s in H.simplices) - r
        R = g._rotation_z_to(rng.normal(size=3))  # a posed hull: the sphere in its frame is c
        t = rng.normal(size=3)
        hit = g.pair_distance(hull, R, t, None, g.sphere(r), I3, R @ c + t, None)
        assert hit.d == pytest.approx(exact, abs=1e-8)  # GJK's tolerance (python-fcl 0.7: off by up to 76 mm)
        if exact > 1e-6:  # the witnesses realise the distance, n points from b to a
            assert np.linalg.norm(hit.pa - hit.pb) == pytest.approx(exact, abs=1e-8)
            assert hit.n @ (R @ c + t - hit.pa) < 0
        checked += 1
    assert checked > 100


def test_hull_box_distance_qp():
    from proxsuite import proxqp
    from scipy.spatial import ConvexHull

    V = _verts()
    hull = g.Shape("mesh", mesh=str(MESH))
    half = np.array([0.05, 0.2, 0.1])
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    rng = np.random.default_rng(5)
    for _ in range(12):
        R = g._rotation_z_to(rng.normal(size=3))
        t = rng.normal(size=3) * 0.1 + np.array([0.0, 0.0, 0.0])
        tb = t + g._rotation_z_to(rng.normal(size=3)) @ np.array([0.0, 0.0, 0.35])
        A = V @ R.T + t
        B = corners + tb

        # min |sum_i l_i a_i - sum_j m_j b_j|^2 over the two simplices (proxsuite's dense QP)
        M = np.hstack([A.T, -B.T])
        n = M.shape[1]
        Aeq = np.zeros((2, n))
        Aeq[0, :len(A)] = 1.0
        Aeq[1, len(A):] = 1.0
        res = proxqp.dense.solve(H=M.T @ M, g=np.zeros(n), A=Aeq, b=np.ones(2), l_box=np.zeros(n),
                                 u_box=np.ones(n), eps_abs=1e-13)
        x = res.x
        exact = float(np.linalg.norm(M @ x))
        if exact < 0.01:
            continue
        hit = g.pair_distance(hull, R, t, None, g.box(2 * half), I3, tb, None)
        assert hit.d == pytest.approx(exact, abs=1e-8)
        # the witnesses lie on the two bodies and realise the distance
        assert np.linalg.norm(hit.pa - hit.pb) == pytest.approx(hit.d, abs=1e-9)
        assert np.all(np.abs(hit.pb - tb) <= half + 1e-9)
        Hq = ConvexHull(A)
        assert np.max(Hq.equations[:, :3] @ hit.pa + Hq.equations[:, 3]) <= 1e-8  # assimp reads float32


def _segment_hull_qp(A0, A1, P):
    """Distance of segment A0-A1 to the convex hull of the points P: min |s0 A0 + s1 A1 -
    sum_j l_j P_j| over the two simplices (proxsuite's dense QP), written out here."""
    from proxsuite import proxqp

    M = np.hstack([np.array([A0, A1]).T, -P.T])
    n = M.shape[1]
    Aeq = np.zeros((2, n))
    Aeq[0, :2] = 1.0
    Aeq[1, 2:] = 1.0
    res = proxqp.dense.solve(H=M.T @ M, g=np.zeros(n), A=Aeq, b=np.ones(2), l_box=np.zeros(n), u_box=np.ones(n),
                             eps_abs=1e-13)
    return float(np.linalg.norm(M @ res.x))


def test_capsule_hull_distance_qp():
    """A capsule whose segment is off its frame's origin (a fitted capsule's, a hand-written
    one's) against a posed hull, through coal (GJK on the capsule placed at its segment's
    centre): the segment-hull distance of the QP above minus the radius, for the capsule
    on either side of the pair (a robot body is a, an obstacle or the other body b)."""
    V = _verts()
    hull = g.Shape("mesh", mesh=str(MESH))
    cap = g.capsule(0.015, (0.04, -0.03, 0.05), (0.06, 0.02, 0.25))  # centre (0.05, -0.005, 0.15)
    rng = np.random.default_rng(9)
    checked = 0
    for _ in range(30):
        Rh, th = g._rotation_z_to(rng.normal(size=3)), rng.normal(size=3) * 0.1
        Rc = g._rotation_z_to(rng.normal(size=3)) @ _rpy(0, 0, rng.uniform(0, 6.3))
        tc = th + rng.normal(size=3) * 0.25
        exact = _segment_hull_qp(Rc @ cap.a0 + tc, Rc @ cap.a1 + tc, V @ Rh.T + th) - cap.radius
        if exact < 0.005:
            continue  # touching or overlapping: the QP's distance is 0 there
        ab = g.pair_distance(cap, Rc, tc, None, hull, Rh, th, None)
        ba = g.pair_distance(hull, Rh, th, None, cap, Rc, tc, None)
        assert ab.d == pytest.approx(exact, abs=1e-8)
        assert ba.d == pytest.approx(exact, abs=1e-8)
        assert np.linalg.norm(ab.pa - ab.pb) == pytest.approx(exact, abs=1e-8)  # witnesses on the surfaces
        checked += 1
    assert checked > 15


def _cylinder_distance(p, radius, half):
    """Distance of a point p (cylinder frame: axis z, centred) to a solid cylinder, outside it."""
    dr = max(float(np.hypot(p[0], p[1])) - radius, 0.0)
    da = max(abs(float(p[2])) - half, 0.0)
    return float(np.hypot(dr, da))


def test_convex_cylinder_is_the_urdf_cylinder(tmp_path):
    """`geometry: convex` keeps a URDF <cylinder> (radius, length) as a cylinder: the distance
    of spheres around it (past its end caps, its side and its rims) is the point-cylinder
    distance in the frame of the URDF's <collision> origin (its rpy written out here) on the
    joint's placement (Pinocchio's forward kinematics), minus the sphere's radius."""
    from nscli.robot import robot_model, spec_from_urdf
    from nscli.tasks.collision import body_pose

    xyz, rpy, radius, length = np.array([0.01, -0.02, 0.2]), (0.3, -0.2, 0.1), 0.04, 0.3
    urdf = arm4c_urdf(tmp_path, [(
        '<collision><origin xyz="0 0 0.2"/><geometry><mesh filename="meshes/arm4c_link3.obj"/></geometry>',
        f'<collision><origin xyz="{" ".join(map(str, xyz))}" rpy="{" ".join(map(str, rpy))}"/>'
        f'<geometry><cylinder radius="{radius}" length="{length}"/></geometry>')], "arm4c_cylinder.urdf")
    rm = robot_model(spec_from_urdf(urdf))
    (body,) = [b for b in rm.convex_bodies() if b.link == "link3"]
    assert body.shape.kind == "cylinder"
    st = State(rm, np.zeros(3))
    st.update(0.0, np.array([0.4, -0.7, 0.9, 0.3]), np.zeros(4))
    J = st.data.oMi[rm.model.getJointId("j3")]
    Rc = np.asarray(J.rotation) @ _rpy(*rpy)
    tc = np.asarray(J.rotation) @ xyz + np.asarray(J.translation)
    Rb, tb = body_pose(st, body)
    rs = 0.01
    rng = np.random.default_rng(10)
    regions = [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.7, 0.7, 0.9), (-0.5, 0.8, -1.0)]
    for _ in range(8):
        for dx, dy, dz in regions:  # beyond a cap, the side, the rims
            p = np.array([dx * radius, dy * radius, dz * length / 2]) * 1.6 + rng.normal(size=3) * 0.005
            exact = _cylinder_distance(p, radius, length / 2) - rs
            hit = g.pair_distance(body.shape, Rb, tb, None, g.sphere(rs), I3, Rc @ p + tc, None)
            assert hit.d == pytest.approx(exact, abs=1e-7), (dx, dy, dz)


def _scenario(tmp_path, geometry, obstacle):
    raw = yaml.safe_load((ROOT / "scenarios" / "arm4c_circle.yaml").read_text())
    raw["robot"]["urdf"] = str(ROOT / "robots" / "arm4c.urdf")
    raw["world"] = [{"name": "ball", "kind": "sphere", "radius": 0.05, "position": [0.45, 0.22, 0.80]},
                    {"name": "wall", "kind": "box", "size": [0.05, 1.0, 1.0], "position": [0.80, 0.0, 0.6]}]
    raw["tasks"][0].update(geometry=geometry, obstacles=[obstacle])
    raw["tasks"].insert(1, {"name": "self", "kind": "self_collision", "links": ["link4"], "other": ["link1"],
                            "geometry": geometry, "activation": {"start": 0.08, "full": 0.03},
                            "stiffness": 100, "damping": 1})
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(raw))
    return load_scenario(p)


@pytest.mark.parametrize("obstacle", ["ball", "wall"])
def test_convex_jacobian_finite_differences(tmp_path, obstacle):
    sc = _scenario(tmp_path, "convex", obstacle)
    assert {b.shape.kind for b in sc.tasks[0].bodies} == {"mesh"}
    st = State(sc.robot, np.array(sc.sim.gravity))
    rng = np.random.default_rng(6)
    for task in sc.tasks[:2]:
        checked = 0
        for _ in range(16):
            q = sc.q0 + rng.normal(size=sc.robot.nv) * 0.6
            u = rng.normal(size=sc.robot.nv)
            u /= np.linalg.norm(u)

            def z(x, task=task):
                st.update(0.0, x, np.zeros_like(x))
                ev = task.evaluate(st)
                return ev.z, ev.J[0]

            h = 1e-5
            z0, J = z(q)
            zp, _ = z(q + h * u)
            zm, _ = z(q - h * u)
            if abs((zp - z0) - (z0 - zm)) > 1e-3 * h:  # a witness feature switch within h
                continue
            assert J @ u == pytest.approx((zp - zm) / (2 * h), abs=1e-6)
            checked += 1
        assert checked >= 10, task.name


def _roll_jacobians(tmp_path, geometry):
    """J_d along a roll of link4 (the continuous wrist joint j4) next to the wall."""
    sc = _scenario(tmp_path, geometry, "wall")
    task = sc.tasks[0]
    st = State(sc.robot, np.array(sc.sim.gravity))
    q = np.array([0.0, 0.0, 1.5707963, 0.0])  # link3 and link4 horizontal, toward the wall
    out = []
    for a in np.linspace(0.0, 0.6, 301):
        q[3] = a
        st.update(0.0, q, np.zeros(4))
        ev = task.evaluate(st)
        out.append((ev.distance, ev.J[0].copy()))
    return out


def test_witness_switch_jumps_for_hulls_not_capsules(tmp_path):
    """link4 points at the wall, its end cap parallel to the face: rolling it about its axis
    leaves every distance unchanged. The capsule's Jacobian stays constant; the hull's
    witness point wanders over the flat cap (face-face contact: every cap point is a
    witness, coal returns one) and the Jacobian jumps though nothing moved closer."""
    conv = _roll_jacobians(tmp_path, "convex")
    caps = _roll_jacobians(tmp_path, "primitives")
    for run in (conv, caps):
        d = np.array([x[0] for x in run])
        assert np.ptp(d) < 1e-8
    steps = lambda run: np.array([np.abs(b[1] - a[1]).max() for a, b in zip(run, run[1:])])  # noqa: E731
    assert steps(caps).max() < 1e-12
    sc = steps(conv)
    assert sc.max() > 1e-3 and np.count_nonzero(sc > 1e-3) >= 2  # [m] jumps of n^T J_p, |dq| = 2 mrad
    findings = " ".join((ROOT / "docs" / "findings.md").read_text().split())
    assert f"hull's Jacobian jumps by up to {1e3 * sc.max():.1f} mm (|n^T J_p| entries) per 2 mrad" in findings


def test_bad_geometry_key(tmp_path):
    raw = yaml.safe_load((ROOT / "scenarios" / "arm4c_circle.yaml").read_text())
    raw["robot"]["urdf"] = str(ROOT / "robots" / "arm4c.urdf")
    raw["tasks"][0]["geometry"] = "exact"
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(raw))
    r = CliRunner().invoke(main, ["validate", str(p)])
    assert r.exit_code != 0 and "tasks[0].geometry" in r.output and "convex" in r.output, r.output
    assert "Traceback" not in r.output
    raw["tasks"][0]["geometry"] = "convex"
    raw["tasks"][0]["links"] = ["link3", "tcp"]  # tcp has no <collision> element
    p.write_text(yaml.safe_dump(raw))
    r = CliRunner().invoke(main, ["validate", str(p)])
    assert r.exit_code != 0 and "tasks[0].links[1]" in r.output and "URDF collision geometry" in r.output, r.output


def test_convex_on_a_described_robot_uses_the_urdf():
    """Baxter's description has hand-written capsules; `geometry: convex` takes its URDF's
    cylinders instead (exact, through coal)."""
    sc = load_scenario(ROOT / "scenarios" / "baxter_hands.yaml", {"tasks.hands.geometry": "convex"})
    kinds = {b.shape.kind for b in sc.tasks[0].pairs[0]}
    assert kinds == {"cylinder"}
    st = State(sc.robot, np.array(sc.sim.gravity))
    st.update(0.0, sc.q0, np.zeros_like(sc.q0))
    ev = sc.tasks[0].evaluate(st)
    assert 0.0 < ev.distance < 0.5


def _rpy(r, p, y):
    """URDF's rpy: R = Rz(y) Ry(p) Rx(r), written out here."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def test_convex_body_placed_and_scaled_as_the_urdf_says(tmp_path):
    """A <collision> element with an origin (xyz, rpy) and a non-uniform mesh scale: the posed
    hull's vertices are those of the OBJ text scaled, moved by the origin and by the joint's
    placement (Pinocchio's forward kinematics of j3), to assimp's float32 precision."""
    from scipy.spatial import ConvexHull

    from nscli.robot import robot_model, spec_from_urdf
    from nscli.tasks.collision import body_pose

    xyz, rpy, scale = np.array([0.01, -0.02, 0.2]), (0.3, -0.2, 0.1), np.array([1.5, 0.5, 2.0])
    urdf = arm4c_urdf(tmp_path, [(
        '<collision><origin xyz="0 0 0.2"/><geometry><mesh filename="meshes/arm4c_link3.obj"/>',
        f'<collision><origin xyz="{" ".join(map(str, xyz))}" rpy="{" ".join(map(str, rpy))}"/>'
        f'<geometry><mesh filename="meshes/arm4c_link3.obj" scale="{" ".join(map(str, scale))}"/>')], "arm4c_scaled.urdf")
    rm = robot_model(spec_from_urdf(urdf))
    (body,) = [b for b in rm.convex_bodies() if b.link == "link3"]
    st = State(rm, np.zeros(3))
    q = np.array([0.4, -0.7, 0.9, 0.3])
    st.update(0.0, q, np.zeros(4))
    R, t = body_pose(st, body)
    V, _ = g.mesh_hull(body.shape.mesh, body.shape.scale)
    ours = V @ R.T + t
    J = st.data.oMi[rm.model.getJointId("j3")]
    ref = (_verts() * scale) @ _rpy(*rpy).T + xyz
    ref = ref @ np.asarray(J.rotation).T + np.asarray(J.translation)
    ref = ref[ConvexHull(ref).vertices]
    assert len(ours) == len(ref)
    gap = np.linalg.norm(ours[:, None, :] - ref[None, :, :], axis=2)
    assert gap.min(axis=1).max() < 1e-7 and gap.min(axis=0).max() < 1e-7


def test_hull_penetration_signed_distance():
    """Overlapping shapes: coal's EPA gives the signed distance (negative), the normal and the
    witnesses, against independent references: a sphere whose centre is inside the hull is
    -(its centre's distance to the nearest face plane) - r deep (scipy's hull equations) and
    is pushed out along that face's outward normal m, so n (b to a) = -m, p_a - p_b = d n and
    dd/dt_b = -n (central differences); a box overlapping the posed hull is as deep as the
    smallest overlap over the separating axes (both hulls' face normals and the cross
    products of their edges)."""
    from scipy.spatial import ConvexHull

    V = _verts()
    H = ConvexHull(V)
    hull = g.Shape("mesh", mesh=str(MESH))
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(200):
        c = rng.uniform(-1, 1, size=3) * np.array([0.03, 0.03, 0.19])
        s = H.equations[:, :3] @ c + H.equations[:, 3]  # <= 0 inside: minus the distances to the face planes
        if s.max() >= 0:
            continue
        k = int(np.argmax(s))
        m = H.equations[k, :3]
        other = np.linalg.norm(H.equations[:, :3] - m, axis=1) > 1e-9  # not the same plane (its triangles)
        if s[k] - s[other].max() < 1e-5:  # (10 finite-difference steps)
            continue  # two faces almost equally near: the push-out direction is not unique
        r = 0.01
        R = g._rotation_z_to(rng.normal(size=3))
        t = rng.normal(size=3)
        cw = R @ c + t
        hit = g.pair_distance(hull, R, t, None, g.sphere(r), I3, cw, None)
        assert hit.d == pytest.approx(s[k] - r, abs=1e-7)
        assert hit.n == pytest.approx(-(R @ m), abs=1e-6)
        assert hit.pa - hit.pb == pytest.approx(hit.d * hit.n, abs=1e-7)
        e = 1e-6
        fd = [(g.pair_distance(hull, R, t, None, g.sphere(r), I3, cw + e * u, None).d
               - g.pair_distance(hull, R, t, None, g.sphere(r), I3, cw - e * u, None).d) / (2 * e) for u in I3]
        assert np.array(fd) == pytest.approx(-hit.n, abs=1e-5)
        checked += 1
    assert checked > 50

    edges = {tuple(sorted((s_[i], s_[(i + 1) % 3]))) for s_ in H.simplices for i in range(3)}
    E = np.array([V[b] - V[a] for a, b in edges])
    half = np.array([0.03, 0.05, 0.02])
    C = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    deep = 0
    for _ in range(60):
        R = g._rotation_z_to(rng.normal(size=3)) @ _rpy(0, 0, rng.uniform(0, 6.3))
        t = rng.normal(size=3) * np.array([0.03, 0.03, 0.1])
        A = V @ R.T + t
        axes = [*(H.equations[:, :3] @ R.T), *I3]
        for ed in E @ R.T:
            for f in I3:
                x = np.cross(ed, f)
                if np.linalg.norm(x) > 1e-9:
                    axes.append(x / np.linalg.norm(x))
        U = np.array(axes)
        U = np.vstack([U, -U])
        depth = float(((C @ U.T).max(axis=0) - (A @ U.T).min(axis=0)).min())  # the least push of A out along u
        if depth < 1e-4:
            continue
        hit = g.pair_distance(hull, R, t, None, g.box(2 * half), I3, np.zeros(3), None)
        assert hit.d == pytest.approx(-depth, abs=1e-7)
        deep += 1
    assert deep > 20


def test_mcap_draws_a_scaled_convex_body_scaled():
    """The MCAP scene draws a `geometry: convex` body as the hull of its mesh with the URDF's
    mesh scale: the triangles' bounding box is the OBJ file's vertices' (read here) times the scale."""
    import pinocchio as pin

    from nscli.recording.foxglove import body_primitives

    scale = np.array([1.5, 0.5, 2.0])
    (tri,) = body_primitives(g.Shape("mesh", mesh=str(MESH), scale=tuple(scale)), pin.SE3.Identity(), {})["triangles"]
    P = np.array([[p[a] for a in "xyz"] for p in tri["points"]])
    V = np.array([[float(x) for x in line.split()[1:4]] for line in MESH.read_text().splitlines()
                  if line.startswith("v ")]) * scale
    np.testing.assert_allclose([P.min(axis=0), P.max(axis=0)], [V.min(axis=0), V.max(axis=0)], atol=1e-6)


def test_convex_with_a_missing_mesh_file(tmp_path):
    """A <collision> mesh that does not exist: one error naming the key, the URDF and the file."""
    text = (ROOT / "robots" / "arm4c.urdf").read_text().replace("meshes/arm4c_link3.obj", "meshes/missing_link3.obj")
    (tmp_path / "meshes").symlink_to(ROOT / "robots" / "meshes")
    (tmp_path / "arm4c_missing.urdf").write_text(text)
    raw = yaml.safe_load((ROOT / "scenarios" / "arm4c_circle.yaml").read_text())
    raw["robot"]["urdf"] = "arm4c_missing.urdf"
    raw["tasks"][0]["geometry"] = "convex"
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(raw))
    r = CliRunner().invoke(main, ["validate", str(p)])
    assert r.exit_code != 0 and "Traceback" not in r.output, r.output
    assert all(w in r.output for w in ("tasks[0].geometry", "arm4c_missing.urdf", "missing_link3.obj")), r.output


def test_flat_mesh_is_refused_not_a_crash(tmp_path):
    """A flat collision mesh (a plate: its vertices span a plane) has no solid hull; qhull through
    coal crashed the process (segmentation fault in validate). Now: one error naming the key
    and the file, for a robot body (`geometry: convex`, only on a link the constraint names)
    and for a mesh obstacle."""
    import subprocess
    import sys

    (tmp_path / "meshes").mkdir()
    for f in (ROOT / "robots" / "meshes").glob("*.obj"):
        (tmp_path / "meshes" / f.name).symlink_to(f)
    (tmp_path / "meshes" / "plate.obj").write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\n")
    text = (ROOT / "robots" / "arm4c.urdf").read_text().replace("meshes/arm4c_link3.obj", "meshes/plate.obj")
    (tmp_path / "arm4c_plate.urdf").write_text(text)
    raw = yaml.safe_load((ROOT / "scenarios" / "arm4c_circle.yaml").read_text())
    body = dict(raw, robot=dict(raw["robot"], urdf="arm4c_plate.urdf"))
    body["tasks"] = [dict(raw["tasks"][0], geometry="convex")] + raw["tasks"][1:]
    obstacle = dict(raw, robot=dict(raw["robot"], urdf=str(ROOT / "robots" / "arm4c.urdf")))
    obstacle["world"] = [{"name": "ball", "kind": "mesh", "file": "meshes/plate.obj", "position": [0.45, 0.22, 0.8]}]
    for case, doc, words in (("body", body, ("tasks[0].links[0]", "link3", "plate.obj", "arm4c_plate.urdf", "flat")),
                             ("obstacle", obstacle, ("world[0].file", "plate.obj", "flat"))):
        p = tmp_path / f"{case}.yaml"
        p.write_text(yaml.safe_dump(doc))
        r = subprocess.run([sys.executable, "-c", "from nscli.cli import main; main()", "validate", str(p)],
                           capture_output=True, text=True, timeout=120)
        out = r.stdout + r.stderr
        assert r.returncode == 1 and "Traceback" not in out, (case, r.returncode, out)
        assert all(w in out for w in words), (case, out)
    other = dict(body)  # the flat mesh on a link the constraint does not name: no hull needed
    other["tasks"] = [dict(body["tasks"][0], links=["link4"])] + body["tasks"][1:]
    p = tmp_path / "other.yaml"
    p.write_text(yaml.safe_dump(other))
    r = CliRunner().invoke(main, ["validate", str(p)])
    assert r.exit_code == 0, r.output
