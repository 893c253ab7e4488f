"""Physical obstacles (``physical: true``): the plant collides with them.

The expected values come from outside the code under test: where a sphere touches a
wall is geometry (wall face minus radius), the force a spring presses with at rest is
statics (stiffness times its stretch), and a virtual obstacle is one nothing stops.
The robot is a 1 kg mass on a prismatic joint along x with a sphere as its collision
geometry (written here as a bare URDF), gravity along z (no load on the joint).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml

from nscli import metrics
from nscli.errors import ScenarioError
from nscli.results import timeseries_frame
from nscli.runner import simulate
from nscli.scenario import load_scenario

from scenario_runs import SCEN

RADIUS = 0.05  # [m] the pusher's collision sphere
WALL = 0.30  # [m] x of the wall's face toward the pusher
URDF = f"""<?xml version="1.0"?>
<robot name="pusher">
  <link name="base"/>
  <joint name="x" type="prismatic">
    <parent link="base"/><child link="tip"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="1000" velocity="100"/>
  </joint>
  <link name="tip">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <collision><geometry><sphere radius="{RADIUS}"/></geometry></collision>
  </link>
</robot>
"""


def _wall(physical: bool | None = True, kind: str = "box", **extra) -> dict:
    ob = {"name": "wall", "kind": kind, "position": [WALL + 0.05, 0.0, 0.0]}
    if kind == "box":
        ob["size"] = [0.1, 0.4, 0.4]
    ob.update(extra)
    if physical is not None:
        ob["physical"] = physical
    return ob


def _scenario(tmp_path, world: list, tasks: list, duration: float = 2.0, name: str = "push") -> dict:
    (tmp_path / "pusher.urdf").write_text(URDF)
    return {"schema": 1, "name": name, "robot": {"urdf": "pusher.urdf", "q0": [0.0]},
            "sim": {"dt": 0.001, "duration": duration}, "world": world, "tasks": tasks}


def _load(tmp_path, doc: dict):
    f = tmp_path / f"{doc['name']}.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_scenario(f)


def _joint_pull(target: float, K: float = 200.0, D: float = 30.0) -> dict:
    return {"name": "pull", "kind": "joint", "joints": ["x"], "stiffness": K, "damping": D, "target": [target]}


def _penetration(q: np.ndarray) -> np.ndarray:
    """How far the sphere is inside the wall (geometry: its front x + r against the face)."""
    return np.maximum(0.0, q + RADIUS - WALL)


# ----------------------------------------------------------------------------- (a) it stops the robot


@pytest.mark.parametrize("physical", [True, False])
def test_a_physical_wall_stops_the_robot_a_virtual_one_does_not(tmp_path, physical):
    """A joint impedance pulls the sphere 0.1 m past the wall face: the physical wall holds
    it at the face (penetration below 1 mm, the contact solver's softness), the virtual one
    lets it through to the target (penetration = target + r - face = 0.1 m)."""
    target = WALL - RADIUS + 0.1
    sc = _load(tmp_path, _scenario(tmp_path, [_wall(physical)], [_joint_pull(target)]))
    res = simulate(sc)
    q = res.series.q[:, 0]
    pen = _penetration(q)
    m = metrics.compute(res)
    if physical:
        assert pen.max() < 1e-3
        assert q[-1] == pytest.approx(WALL - RADIUS, abs=1e-3)
        assert m["contact_steps"] > 1000  # in contact from about 0.3 s on
        assert m["obstacles"]["wall"]["contact_steps"] == m["contact_steps"]
        assert m["contact_penetration_max"] < 1e-3
    else:
        assert pen[-1] == pytest.approx(0.1, abs=2e-3)  # at the target (settled within 2 mm)
        for key in ("contact_steps", "contact_force_max", "contact_impulse", "contact_penetration_max", "obstacles"):
            assert key not in m  # nothing measured: absent, not 0
        assert res.series.contact_force.shape == (len(q), 0)
        assert not [c for c in timeseries_frame(res).columns if c.startswith("contact_")]


# ----------------------------------------------------------------------------- (b) the force, by statics


@pytest.mark.parametrize("K", [100.0, 400.0])
def test_b_contact_force_is_the_spring_force_at_rest(tmp_path, K):
    """A Cartesian impedance (stiffness K along x) holds its target 2 cm behind the wall
    face: at rest the wall must push back with F = K (x_d - x) (statics of the 1-DOF mass,
    gravity off the joint), x at the face; the measured normal force equals it to 0.1 %,
    and the impulse over the last 0.5 s equals F * 0.5 s. The recorded depth is the
    sphere's overlap with the wall by geometry, q + r - face (the solver rests it 1e-5 m
    deep), in every step: 0 where they are apart."""
    offset = 0.02
    task = {"name": "press", "kind": "cartesian_position", "frame": "tip", "axes": ["x"], "stiffness": K,
            "damping": 2.0 * math.sqrt(K), "target": [WALL - RADIUS + offset]}
    sc = _load(tmp_path, _scenario(tmp_path, [_wall(True)], [task], duration=3.0))
    res = simulate(sc)
    s = res.series
    x = s.q[-1, 0]
    assert x == pytest.approx(WALL - RADIUS, abs=1e-3)  # at the face
    F = K * (WALL - RADIUS + offset - x)  # the spring's force at rest
    assert F == pytest.approx(K * offset, rel=0.05)
    assert s.contact_force[-1, 0] == pytest.approx(F, rel=1e-3)
    last = s.t >= s.t[-1] - 0.5 + 1e-9
    assert float(np.sum(s.contact_force[last, 0]) * sc.sim.dt) == pytest.approx(F * 0.5, rel=2e-3)
    m = metrics.compute(res)
    assert m["contact_force_max"] >= F  # the impact comes on top of the static force
    assert m["contact_impulse"] == pytest.approx(float(np.sum(s.contact_force[:, 0])) * sc.sim.dt)
    pen = _penetration(s.q[:, 0])
    assert pen[-1] > 5e-6  # resting inside the wall's face
    np.testing.assert_allclose(s.contact_depth[:, 0], pen, rtol=0.0, atol=1e-12)
    assert m["contact_penetration_max"] == pytest.approx(pen.max(), abs=1e-12)


def test_b_two_physical_obstacles_are_reported_apart(tmp_path):
    """Two physical walls, the pusher pressed against one: the overall metrics are those of
    the touched one; the other reports 0 steps and 0 N (measured: no contact)."""
    far = _wall(True, name="far")
    far["position"] = [-1.0, 0.0, 0.0]
    sc = _load(tmp_path, _scenario(tmp_path, [_wall(True), far], [_joint_pull(WALL)], duration=1.0))
    m = metrics.compute(simulate(sc))
    assert set(m["obstacles"]) == {"wall", "far"}
    assert m["obstacles"]["far"] == {"contact_steps": 0, "contact_force_max": 0.0, "contact_impulse": 0.0,
                                     "contact_penetration_max": 0.0}
    assert m["obstacles"]["wall"]["contact_steps"] == m["contact_steps"] > 0
    assert m["contact_impulse"] == m["obstacles"]["wall"]["contact_impulse"]


# ----------------------------------------------------------------------------- shapes and motion


def _cube_file(folder, fmt: str) -> str:
    """A cube of edge 0.1 centred at the origin as a mesh file: OBJ, ASCII STL or ASCII PLY."""
    v = [(x, y, z) for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    if fmt == "obj":
        text = "".join(f"v {a} {b} {c}\n" for a, b, c in v) + "".join(
            "f " + " ".join(str(i + 1) for i in q) + "\n" for q in quads)
    elif fmt == "stl":
        text = "solid cube\n" + "".join(
            " facet normal 0 0 0\n  outer loop\n" + "".join("   vertex {} {} {}\n".format(*v[i]) for i in t)
            + "  endloop\n endfacet\n" for t in tris) + "endsolid cube\n"
    else:
        text = (f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty float x\nproperty float y\n"
                f"property float z\nelement face {len(tris)}\nproperty list uchar int vertex_indices\nend_header\n"
                + "".join(f"{a} {b} {c}\n" for a, b, c in v) + "".join(f"3 {a} {b} {c}\n" for a, b, c in tris))
    (folder / f"cube.{fmt}").write_text(text)
    return f"cube.{fmt}"


@pytest.mark.parametrize("kind", ["sphere", "capsule", "cylinder", "mesh.obj", "mesh.stl", "mesh.ply"])
def test_every_obstacle_shape_stops_the_robot_at_its_surface(tmp_path, kind):
    """Sphere (radius 0.05), capsule and cylinder (axis along z, radius 0.05) and a mesh cube
    (OBJ, ASCII STL, PLY; edge 0.1) centred 0.05 m behind the face x = WALL: the sphere stops
    where geometry says, WALL - RADIUS (the convex hull of a mesh: its face). An ASCII STL
    given to PyBullet's own STL loader crashed the process (segmentation fault)."""
    extra: dict = {"radius": 0.05} if kind in ("sphere", "capsule", "cylinder") else {}
    if kind in ("capsule", "cylinder"):
        extra["length"] = 0.2
    if kind.startswith("mesh"):
        extra["file"] = _cube_file(tmp_path, kind.split(".")[1])
        kind = "mesh"
    sc = _load(tmp_path, _scenario(tmp_path, [_wall(True, kind=kind, **extra)], [_joint_pull(WALL)], duration=1.5))
    q = simulate(sc).series.q[:, 0]
    assert _penetration(q).max() < 1e-3
    assert q[-1] == pytest.approx(WALL - RADIUS, abs=1e-4)  # a mesh stopped it 1 mm early (the hull's margin)


def test_a_moving_physical_obstacle_pushes_the_robot(tmp_path):
    """A physical sphere (r = 0.05) moving from x = 0.4 to -0.05 over 1 s pushes the pusher,
    which a weak joint impedance holds at 0: the spheres meet when the ball is at 0.1
    (t = 0.67 s); at the end they touch, the pusher at -0.05 - 0.05 - 0.05 = -0.15
    (geometry), and the ball holds the spring's force K * 0.15 (statics)."""
    traj = {"kind": "linear", "waypoints": [{"t": 0.0, "value": [0.4, 0.0, 0.0]}, {"t": 1.0, "value": [-0.05, 0.0, 0.0]}]}
    ob = {"name": "ball", "kind": "sphere", "radius": 0.05, "trajectory": traj, "physical": True}
    sc = _load(tmp_path, _scenario(tmp_path, [ob], [_joint_pull(0.0, K=20.0, D=10.0)], duration=1.5))
    res = simulate(sc)
    q = res.series.q[:, 0]
    assert q[-1] == pytest.approx(-0.15, abs=2e-3)
    assert np.abs(q[:650]).max() < 1e-9  # untouched until the ball arrives
    m = metrics.compute(res)
    assert 0 < m["contact_steps"] < 900
    assert res.series.contact_force[-1, 0] == pytest.approx(20.0 * 0.15, rel=0.02)
    # while pushed at the ball's constant speed (0.75-0.99 s): the spheres touch (the solver
    # sees the ball's velocity, so it does not sink in), the pusher moves with the ball, and
    # without acceleration the ball's force is the impedance's, K |q| + D |q'| (Newton)
    s = res.series
    push = (s.t >= 0.75) & (s.t < 0.99)
    ball = np.array([sc.world[0].pose(float(t))[1][0] for t in s.t[push]])
    gap = ball - q[push] - 2 * RADIUS
    assert np.abs(gap).max() < 1e-4
    np.testing.assert_allclose(s.v[push, 0], -0.45, atol=1e-3)
    np.testing.assert_allclose(s.contact_force[push, 0], 20.0 * np.abs(q[push]) + 10.0 * np.abs(s.v[push, 0]),
                               rtol=1e-3)


def test_a_moving_physical_obstacle_hits_with_its_velocity(tmp_path):
    """A physical sphere at V = 2 m/s hits the pusher (1 kg, at rest, a weak spring): PyBullet
    makes no restitution, so the impact is plastic against a body of infinite mass, and the
    pusher leaves with the ball's velocity at once (momentum m V = 2 N s in the impact step,
    force m V / dt), the ball sinking into it by at most one step's travel V dt (a discrete
    step finds the contact up to a step late; the solver's penetration recovery of that depth
    adds up to ~10 % to the velocity). An obstacle that the plant saw at rest at each new pose
    would sink in 25 mm and push the pusher out over tens of steps (0.16 m/s after one)."""
    V, dt, m = 2.0, 0.001, 1.0
    traj = {"kind": "linear", "waypoints": [{"t": 0.0, "value": [0.4, 0.0, 0.0]}, {"t": 1.0, "value": [0.4 - V, 0.0, 0.0]}]}
    ob = {"name": "ball", "kind": "sphere", "radius": 0.05, "trajectory": traj, "physical": True}
    sc = _load(tmp_path, _scenario(tmp_path, [ob], [_joint_pull(0.0, K=1.0, D=0.0)], duration=0.3))
    res = simulate(sc)
    s = res.series
    k = int(np.argmax(s.contact_force[:, 0] > 0.0))  # the impact step (the gap of 0.3 m closes at t = 0.15 s)
    assert k > 0 and s.t[k] == pytest.approx(0.15, abs=2e-3)
    assert s.v[k + 1, 0] == pytest.approx(-V, rel=0.1)  # moving with the ball after the impact step
    assert float(s.contact_force[k, 0]) * dt == pytest.approx(m * V, rel=0.1)  # its momentum in that step
    mt = metrics.compute(res)
    assert mt["contact_force_max"] == pytest.approx(m * V / dt, rel=0.1)
    assert mt["contact_penetration_max"] < V * dt


# ----------------------------------------------------------------------------- (c) loading errors


def _error(tmp_path, doc) -> str:
    with pytest.raises(ScenarioError) as ei:
        _load(tmp_path, doc)
    return str(ei.value)


@pytest.mark.parametrize("value", ["yes", 1, None, [True]])
def test_c_physical_must_be_a_boolean(tmp_path, value):
    ob = _wall(None)
    ob["physical"] = value
    msg = _error(tmp_path, _scenario(tmp_path, [ob], [_joint_pull(0.1)]))
    if value is None:  # YAML null: like the other keys, a missing value is not a boolean either
        assert "world[0].physical" in msg
    else:
        assert "world[0].physical" in msg and "true" in msg and "false" in msg


def test_c_a_physical_obstacle_name_has_no_dot(tmp_path):
    """A physical obstacle's name is a key of its metrics and columns: 'table.top' made
    obstacles.table.top.contact_steps, which a suite expectation could not name (read as
    obstacle 'table', metric 'top...'). Refused; a virtual obstacle's name is free."""
    doc = _scenario(tmp_path, [_wall(True, name="wall.top")], [_joint_pull(0.1)])
    msg = _error(tmp_path, doc)
    assert "world[0].name" in msg and "'wall.top'" in msg
    doc["world"][0]["physical"] = False
    _load(tmp_path, doc)


def test_c_a_robot_without_collision_geometry_cannot_touch(tmp_path):
    doc = yaml.safe_load((SCEN / "slider_wall.yaml").read_text())
    doc["world"] = [{"name": "block", "kind": "box", "size": [0.1, 0.1, 0.1], "position": [1.0, 0, 0],
                     "physical": True}]
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    with pytest.raises(ScenarioError) as ei:
        load_scenario(f)
    assert "world[0].physical" in str(ei.value) and "<collision>" in str(ei.value)


def _mesh_pusher(tmp_path, mesh: str) -> dict:
    """The pusher with a collision mesh named ``mesh`` relative to its URDF, which lies in a
    subfolder of the scenario's (as robots/arm4c.urdf and its meshes/ do)."""
    (tmp_path / "robot" / "meshes").mkdir(parents=True, exist_ok=True)
    (tmp_path / "robot" / "pusher.urdf").write_text(URDF.replace(f'<sphere radius="{RADIUS}"/>',
                                                                f'<mesh filename="{mesh}"/>'))
    doc = _scenario(tmp_path, [_wall(True)], [_joint_pull(WALL)], duration=1.5)
    doc["robot"]["urdf"] = "robot/pusher.urdf"
    return doc


def test_a_robot_collision_mesh_relative_to_its_urdf_touches(tmp_path):
    """A collision mesh given relative to the URDF (robots/arm4c.urdf's meshes/...): the plant
    loads a copy of the URDF from another folder, which made PyBullet refuse it ("Cannot load
    URDF file", an internal error). The pusher's mesh is a cube of edge 0.1: it stops with its
    face on the wall's, at WALL - 0.05 (geometry)."""
    doc = _mesh_pusher(tmp_path, "meshes/cube.obj")
    _cube_file(tmp_path / "robot" / "meshes", "obj")
    q = simulate(_load(tmp_path, doc)).series.q[:, 0]
    assert q[-1] == pytest.approx(WALL - 0.05, abs=1e-3)


def test_a_shipped_bare_urdf_robot_runs_with_a_physical_obstacle(tmp_path):
    """arm4c (bare URDF, OBJ collision meshes in meshes/ beside it) with its ball physical:
    the plant builds a collision shape for every link the URDF gives <collision>."""
    from nscli.plant import Plant, urdf_collision_links
    from nscli.world import physical

    doc = yaml.safe_load((SCEN / "arm4c_circle.yaml").read_text())
    doc["world"][0]["physical"] = True
    from nscli.scenario import load_dict

    sc = load_dict(doc, str(SCEN / "arm4c_circle.yaml"), SCEN)
    with Plant(sc.robot, sc.sim.dt, sc.sim.gravity, sc.q0, obstacles=tuple(physical(sc.world))) as pl:
        p = pl.p
        names = {p.getJointInfo(pl.body, j, physicsClientId=pl.cid)[12].decode(): j
                 for j in range(p.getNumJoints(pl.body, physicsClientId=pl.cid))}
        links = urdf_collision_links(sc.robot.spec.urdf)
        assert links
        for ln in links:
            assert p.getCollisionShapeData(pl.body, names.get(ln, -1), physicsClientId=pl.cid), ln


@pytest.mark.parametrize("mesh, says", [
    ("meshes/cube.stl", "ASCII STL"),       # PyBullet's STL loader: binary only (no shape, a warning)
    ("meshes/cube.ply", "not OBJ, STL or COLLADA"),
    ("meshes/none.obj", "'meshes/none.obj' not found"),
])
def test_c_a_robot_collision_mesh_the_plant_cannot_load_is_refused(tmp_path, mesh, says):
    """PyBullet makes no collision shape of such a mesh and says so only on stderr: the link
    would pass through the physical obstacle. Refused at load, naming the link and the file."""
    doc = _mesh_pusher(tmp_path, mesh)
    for fmt in ("stl", "ply"):
        _cube_file(tmp_path / "robot" / "meshes", fmt)
    msg = _error(tmp_path, doc)
    assert "world[0].physical" in msg and "link tip" in msg and says in msg and "pusher.urdf" in msg


@pytest.mark.parametrize("inside", [0.002, 0.0])
def test_c_a_robot_starting_inside_a_physical_obstacle_is_refused(tmp_path, inside):
    """The pusher's sphere starting 2 mm inside the wall (geometry: q0 + r - face): the contact
    solver would kick it out with a force no method caused (160 N for this 1 kg body; 2e9 N
    for a UR5 upper arm 21 mm deep). Refused at load, naming the obstacle, the link and the
    depth; touching the wall (0 mm) is a start like any other."""
    doc = _scenario(tmp_path, [_wall(True)], [_joint_pull(WALL - RADIUS + inside)])
    doc["robot"]["q0"] = [WALL - RADIUS + inside]
    if inside:
        msg = _error(tmp_path, doc)
        assert "world[0]" in msg and "link tip" in msg and "2 mm inside" in msg and "'wall'" in msg
    else:
        _load(tmp_path, doc)


def test_c_a_floor_through_the_panda_base_is_refused(tmp_path):
    """The Panda's URDF gives panda_link1 (which turns with joint 1) a sphere of radius 0.09 m
    at z = 0.333 - 0.333 = 0, the base's plane: a physical floor with its top at z = 0 holds
    90 mm of it (the URDF's numbers); with the top at -0.0905 m it is clear."""
    from nscli.scenario import load_dict

    doc = yaml.safe_load((SCEN / "panda_table_physical.yaml").read_text())
    floor = {"name": "floor", "kind": "box", "size": [2.0, 2.0, 0.1], "position": [0.0, 0.0, -0.05], "physical": True}
    doc["world"].append(floor)
    with pytest.raises(ScenarioError) as ei:
        load_dict(doc, str(SCEN / "panda_table_physical.yaml"), SCEN)
    assert "world[1]" in str(ei.value) and "panda_link1 starts 90 mm inside" in str(ei.value)
    floor["position"] = [0.0, 0.0, -0.0905 - 0.05]
    load_dict(doc, str(SCEN / "panda_table_physical.yaml"), SCEN)


def test_c_validate_refuses_it_in_one_paragraph(tmp_path):
    from click.testing import CliRunner

    from nscli.cli import main

    ob = _wall(None)
    ob["physical"] = "on"
    doc = _scenario(tmp_path, [ob], [_joint_pull(0.1)])
    f = tmp_path / "push.yaml"
    f.write_text(yaml.safe_dump(doc))
    r = CliRunner().invoke(main, ["validate", str(f)])
    assert r.exit_code == 1
    assert "world[0].physical" in r.output and "Traceback" not in r.output


# ----------------------------------------------------------------------------- (d) virtual stays virtual


def test_d_physical_false_is_the_default_and_is_not_written_into_the_resolved_scenario(tmp_path):
    """Virtual scenarios keep their resolved scenario (and so their baselines' notes) as before;
    a given `physical` is kept."""
    sc = _load(tmp_path, _scenario(tmp_path, [_wall(None)], [_joint_pull(0.1)]))
    assert sc.world[0].physical is False and "physical" not in sc.resolved["world"][0]
    sc = _load(tmp_path, _scenario(tmp_path, [_wall(True)], [_joint_pull(0.1)]))
    assert sc.world[0].physical is True and sc.resolved["world"][0]["physical"] is True


def test_d_virtual_runs_load_the_stripped_robot(monkeypatch):
    """Without physical obstacles the plant is built without geometry (nothing to touch)."""
    from nscli import plant as plant_mod

    seen = []
    orig = plant_mod._URDFs.get

    def spy(self, robot, geometry):
        seen.append(geometry)
        return orig(self, robot, geometry)

    monkeypatch.setattr(plant_mod._URDFs, "get", spy)
    sc = load_scenario(SCEN / "panda_table.yaml")
    sc.sim = dataclasses.replace(sc.sim, duration=0.01)  # a few steps suffice
    simulate(sc)
    assert seen == [False]


def test_metrics_json_of_a_physical_run_round_trips(tmp_path):
    """The contact metrics are plain JSON numbers."""
    sc = _load(tmp_path, _scenario(tmp_path, [_wall(True)], [_joint_pull(WALL)], duration=0.5))
    m = metrics.compute(simulate(sc))
    assert json.loads(json.dumps(m))["obstacles"]["wall"]["contact_steps"] == m["contact_steps"]


# ----------------------------------------------------------------------------- the Panda on a physical table


def _panda(tmp_path, links=None, physical=True, duration=None):
    doc = yaml.safe_load((SCEN / "panda_table_physical.yaml").read_text())
    if links is not None:
        doc["tasks"][0]["links"] = links
    doc["world"][0]["physical"] = physical
    if duration is not None:
        doc["sim"]["duration"] = duration
    f = SCEN / "panda_table_physical.yaml"
    from nscli.scenario import load_dict

    return load_dict(doc, str(f), f.parent)


def test_the_robot_does_not_collide_with_itself(tmp_path):
    """The Panda's collision spheres and capsules overlap at the joints (PyBullet's own
    closest-point query finds pairs at distance <= 0), yet the contact solver makes no
    contact between its links: self collision is off (no URDF_USE_SELF_COLLISION)."""
    from nscli.plant import Plant
    from nscli.world import physical

    sc = _panda(tmp_path)
    with Plant(sc.robot, sc.sim.dt, sc.sim.gravity, sc.q0, obstacles=tuple(physical(sc.world))) as pl:
        p = pl.p
        assert len(p.getClosestPoints(pl.body, pl.body, 0.0, physicsClientId=pl.cid)) > 0
        for _ in range(3):
            pl.step(np.zeros(sc.robot.nv))
            assert p.getContactPoints(bodyA=pl.body, bodyB=pl.body, physicsClientId=pl.cid) == ()


def test_a_floor_under_the_robot_base_is_no_contact(tmp_path):
    """A physical floor with its top at the UR5's mounting plane z = 0: the collision mesh of
    base_link (fixed to the world) reaches 5 mm below it, but neither can move, so there is no
    contact to measure; every link that can move is clear of the floor at q0 (PyBullet's own
    closest points) and the TCP stays high: no contact steps, no penetration (it reported the
    base's 5 mm overlap as a penetration in every step)."""
    from nscli.plant import Plant
    from nscli.scenario import load_dict

    doc = yaml.safe_load((SCEN / "ur5_singularity.yaml").read_text())
    doc["sim"]["duration"] = 0.2
    doc["world"] = [{"name": "floor", "kind": "box", "size": [2.0, 2.0, 0.1], "position": [0.0, 0.0, -0.05],
                     "physical": True}]
    sc = load_dict(doc, str(SCEN / "ur5_singularity.yaml"), SCEN)
    with Plant(sc.robot, sc.sim.dt, sc.sim.gravity, sc.q0, obstacles=tuple(sc.world)) as pl:
        p, rigid = pl.p, pl.rigid_links()
        names = {p.getJointInfo(pl.body, j, physicsClientId=pl.cid)[12].decode() for j in rigid if j >= 0}
        assert "base_link" in names
        for j in range(p.getNumJoints(pl.body, physicsClientId=pl.cid)):
            if j not in rigid:
                near = p.getClosestPoints(pl.body, pl.obstacle_bodies[0], 0.01, linkIndexA=j, physicsClientId=pl.cid)
                assert not near, j
    m = metrics.compute(simulate(sc))
    assert m["obstacles"]["floor"] == {"contact_steps": 0, "contact_force_max": 0.0, "contact_impulse": 0.0,
                                       "contact_penetration_max": 0.0}


def test_collision_geometry_without_contact_changes_no_number(tmp_path):
    """Loaded with its collision geometry and a table it never touches (the avoidance keeps
    it 34 mm away), the robot moves bit for bit as the stripped one past a virtual table."""
    a = simulate(_panda(tmp_path, physical=True, duration=3.0)).series
    b = simulate(_panda(tmp_path, physical=False, duration=3.0)).series
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)
    assert not a.contact_force.any()


def test_b_panda_fingers_press_with_the_tcp_impedance_force(tmp_path):
    """Avoidance on the wrist only: the TCP pose impedance (K_z = 1000 N/m) is commanded
    35 mm into the table and the fingers land on it. At rest the table must carry the
    impedance's vertical force K_z (z_tcp - z_d), with z_tcp from Pinocchio's kinematics
    of the final q (statics: the levels below the TCP are projected into its null space,
    so they add no force there); measured to 0.1 %. The constraint's own distance (the
    wrist to the table) never sees the contact."""
    import pinocchio as pin

    sc = _panda(tmp_path, links=["panda_link7"])
    res = simulate(sc)
    s = res.series
    rm = sc.robot
    data = rm.model.createData()
    pin.framesForwardKinematics(rm.model, data, rm.to_pin(s.q[-1]))
    z_tcp = data.oMf[rm.model.getFrameId("panda_hand_tcp")].translation[2]
    z_d = 0.13688  # the scenario's last waypoint
    F = 1000.0 * (z_tcp - z_d)
    assert 40.0 < F < 60.0  # the TCP rests 15 mm above the top (the finger bodies reach below it): 50 mm above z_d
    assert s.contact_force[-1, 0] == pytest.approx(F, rel=1e-3)
    m = metrics.compute(res)
    assert m["levels"]["table_avoidance"]["penetration_max"] == 0.0 and m["contact_steps"] > 2000
    # the numbers README and docs/findings.md quote
    root = SCEN.parent
    readme, findings = (" ".join((root / f).read_text().split()) for f in ("README.md", "docs/findings.md"))
    for text in (readme, findings):
        assert f"carries {s.contact_force[-1, 0]:.2f} N" in text
    assert f"K_z (z - z_d) = {F:.2f} N" in readme
    assert f"1000 N/m x {1000.0 * (z_tcp - z_d):.2f} mm" in findings


# ----------------------------------------------------------------------------- suite expectations


@pytest.mark.parametrize("scenario, key, msg", [
    ("slider_wall.yaml", "contact_steps", "has no physical obstacle"),
    ("panda_table_physical.yaml", "obstacles.chair.contact_steps", "no physical obstacle 'chair'"),
    ("panda_table_physical.yaml", "obstacles.table.contact_force", "unknown contact metric"),
    ("panda_table_physical.yaml", "contact_forces_max", "unknown"),
])
def test_suite_contact_expectations_are_checked(tmp_path, scenario, key, msg):
    """A contact claim on a scenario without physical obstacles (nothing is measured there), on
    an obstacle that is not physical, or of a metric that does not exist is refused at load."""
    from nscli.check import SuiteError, load_suite

    f = tmp_path / "suite.yaml"
    f.write_text(yaml.safe_dump({"suite": 1, "runs": [{"scenario": str(SCEN / scenario), "methods": ["continuous"],
                                                       "expect": {key: {"eq": 0}}}]}))
    with pytest.raises(SuiteError) as ei:
        load_suite(f)
    assert msg in str(ei.value) and "expect" in str(ei.value)
    f.write_text(yaml.safe_dump({"suite": 1, "runs": [{"scenario": str(SCEN / "panda_table_physical.yaml"),
                                                       "methods": ["continuous"],
                                                       "expect": {"obstacles.table.contact_steps": {"eq": 0}}}]}))
    load_suite(f)


def test_a_slower_fast_descent_is_avoided_by_every_projector_method(tmp_path):
    """docs/findings.md: descending in 0.5 s (instead of the suite's 0.3 s) the projector
    methods no longer touch the table, their avoidance stopping the hand 4.0-7.6 mm above it."""
    from nscli.scenario import load_dict

    base = yaml.safe_load((SCEN / "panda_table_physical.yaml").read_text())
    dmin = []
    for meth in ("continuous", "discontinuous", "dls"):
        doc = json.loads(json.dumps(base))
        doc["tasks"][1]["trajectory"]["waypoints"][1]["t"] = 1.0
        doc["sim"]["duration"] = 2.0
        doc["projector"]["method"] = meth
        m = metrics.compute(simulate(load_dict(doc, str(SCEN / "x.yaml"), SCEN)))
        assert m["contact_steps"] == 0, meth
        dmin.append(m["levels"]["table_avoidance"]["min_distance"])
    text = " ".join((SCEN.parent / "docs" / "findings.md").read_text().split())
    assert f"(min distance {min(dmin) * 1e3:.1f}-{max(dmin) * 1e3:.1f} mm;" in text


def test_the_fast_descent_enters_the_band_too_fast_to_stop(tmp_path):
    """docs/findings.md's speeds of the continuous run of panda_table_physical_fast: the TCP's
    vertical speed (Pinocchio's frame Jacobian times the recorded q') where the distance
    first drops below start, and where the plant first reports contact."""
    import pinocchio as pin

    from nscli.scenario import load_dict

    doc = yaml.safe_load((SCEN / "panda_table_physical.yaml").read_text())
    doc["tasks"][1]["trajectory"]["waypoints"][1]["t"] = 0.8  # the suite entry's set
    doc["sim"]["duration"] = 1.8
    sc = load_dict(doc, str(SCEN / "x.yaml"), SCEN)
    s = simulate(sc).series
    rm = sc.robot
    data = rm.model.createData()
    fid = rm.model.getFrameId("panda_hand_tcp")

    def vz(k: int) -> float:
        pin.computeJointJacobians(rm.model, data, rm.to_pin(s.q[k]))
        pin.updateFramePlacements(rm.model, data)
        return float((pin.getFrameJacobian(rm.model, data, fid, pin.LOCAL_WORLD_ALIGNED) @ s.v[k])[2])

    enter = vz(int(np.argmax(s.distance[:, 0] < 0.05)))
    hit = vz(int(np.argmax(s.contact_force[:, 0] > 0.0)))
    text = " ".join((SCEN.parent / "docs" / "findings.md").read_text().split())
    assert f"enters there at {-enter:.2f} m/s" in text and f"reaches the table at {-hit:.2f} m/s" in text
    assert f"= {enter ** 2 / 0.1:.0f} m/s^2" in text
