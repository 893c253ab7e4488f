"""The rerun recording shows the controller's collision bodies and which obstacles are physical.

Read back with rerun's own reader (tests/test_recording.read_rrd); where a body is in the
world is checked against Pinocchio's kinematics of the recorded q, composed from the
recorded joint transforms (the viewer's way), not from nscli's placement code.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from scenario_runs import arm4c_urdf
from test_recording import SCEN, _pose, invoke, read_rrd, scalars


@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    out = tmp_path_factory.mktemp("bodies")
    doc = yaml.safe_load((SCEN / "panda_table_physical.yaml").read_text())
    doc["tasks"][0]["links"] = ["panda_link7", "panda_hand"]  # the fingers unguarded
    doc["world"].append({"name": "ghost", "kind": "sphere", "radius": 0.05, "position": [0.6, 0.3, 0.5]})
    f = out / "bodies.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    r = invoke("run", f, "--out", out, "--duration", 0.3, "--rerun")
    assert r.exit_code == 0, r.output
    d = out / doc["name"] / "continuous"
    return d, read_rrd(d / "recording.rrd"), pd.read_parquet(d / "timeseries.parquet"), f


def test_the_constraint_bodies_are_recorded_in_their_link_frames(panda):
    """One entity per body of the constraint's links (none of the unguarded fingers), each
    attached to its link's frame; composed with the recorded joint transforms, a capsule's
    end sits where Pinocchio's forward kinematics of the recorded q puts it."""
    import pinocchio as pin

    from nscli.scenario import load_scenario

    d, ents, ts, f = panda
    m = "continuous"
    bodies = {k: v["static"] for k, v in ents.items() if k.startswith(f"/{m}/collision_bodies/")}
    links = {k.split("/")[3] for k in bodies}
    assert links == {"panda_link7", "panda_hand"}
    for k, st in bodies.items():
        assert st["CoordinateFrame:frame"] == [f"{m}/{k.split('/')[3]}"]
        assert any(c in st for c in ("Capsules3D:radii", "Ellipsoids3D:half_sizes", "Boxes3D:half_sizes"))
    sc = load_scenario(f)
    rm = sc.robot
    data = rm.model.createData()
    chain = {"panda_link7": [f"panda_joint{i}" for i in range(1, 8)]}
    chain["panda_hand"] = chain["panda_link7"] + ["panda_joint8", "panda_hand_joint"]
    qcols = [f"q.{j}" for j in rm.joint_names]
    checked = 0
    for body in rm.bodies:
        if body.link not in chain or body.shape.kind != "capsule" or np.allclose(body.shape.p0, body.shape.p1):
            continue
        st = bodies[f"/{m}/collision_bodies/{body.link}/{body.name}"]
        local = np.array(st["Capsules3D:translations"][0])  # the capsule's p0 in the link frame
        for k in (0, len(ts) - 1):
            T = np.eye(4)
            for j in chain[body.link]:
                e = ents[f"/{m}/joints/{j}"]
                if "Transform3D:translation" in e["static"]:
                    T = T @ _pose(e["static"]["Transform3D:translation"][0], e["static"]["Transform3D:quaternion"][0])
                else:
                    T = T @ _pose(e["Transform3D:translation"][k][0], e["Transform3D:quaternion"][k][0])
            got = (T @ np.r_[local, 1.0])[:3]
            pin.forwardKinematics(rm.model, data, rm.to_pin(ts[qcols].to_numpy()[k]))
            want = data.oMi[body.joint].act(body.R @ np.asarray(body.shape.p0) + body.t)
            np.testing.assert_allclose(got, want, atol=1e-6)
            checked += 1
    assert checked >= 4  # link7's and the hand's capsules, first and last step


def test_physical_and_virtual_obstacles_are_told_apart(panda):
    """The physical table is drawn opaque in another colour than the virtual ghost sphere and
    carries physical = true; the plant's contact force is a time series beside them."""
    d, ents, ts, _ = panda
    table = ents["/continuous/world/obstacles/table"]["static"]
    ghost = ents["/continuous/world/obstacles/ghost"]["static"]
    assert table["physical"] == [True] and ghost["physical"] == [False]
    c_table = table["Boxes3D:colors"][0]
    c_ghost = ghost["Capsules3D:colors"][0]
    assert c_table != c_ghost
    assert (c_table & 0xFF) > (c_ghost & 0xFF)  # more opaque
    f = ents["/continuous/contact_force/table"]
    np.testing.assert_array_equal(scalars(f)[:, 0], ts["contact_force.table"].to_numpy())
    assert "/continuous/contact_force/ghost" not in ents  # a virtual obstacle: nothing measured


def test_a_scenario_without_distance_constraints_records_no_bodies(tmp_path):
    r = invoke("run", SCEN / "panda_joint_limit.yaml", "--out", tmp_path, "--duration", 0.05, "--rerun")
    assert r.exit_code == 0, r.output
    ents = read_rrd(tmp_path / "panda_joint_limit" / "continuous" / "recording.rrd")
    assert not [k for k in ents if "/collision_bodies/" in k]
    assert not [k for k in ents if "/contact_force/" in k]


def test_recording_made_from_the_run_folder_shows_the_same(panda, tmp_path):
    """`nscli view --make` rebuilds the recording from metrics.json + timeseries.parquet:
    the same bodies and the contact force."""
    from nscli.recording import RunData
    from nscli.recording.rerun_log import write_rrd

    d, ents, ts, _ = panda
    again = read_rrd(write_rrd([RunData.from_dir(d)], tmp_path / "again.rrd"))
    assert {k for k in again if "/collision_bodies/" in k} == {k for k in ents if "/collision_bodies/" in k}
    np.testing.assert_array_equal(scalars(again["/continuous/contact_force/table"])[:, 0],
                                  ts["contact_force.table"].to_numpy())


def test_self_collision_bodies_of_both_sides_are_recorded(tmp_path):
    """baxter_hands: a self_collision constraint between the right hand/forearm and the left
    ones; the bodies of both sides are recorded (and no other link's)."""
    from nscli.scenario import load_scenario

    r = invoke("run", SCEN / "baxter_hands.yaml", "--out", tmp_path, "--duration", 0.02, "--rerun")
    assert r.exit_code == 0, r.output
    ents = read_rrd(tmp_path / "baxter_hands" / "continuous" / "recording.rrd")
    links = {k.split("/")[3] for k in ents if k.startswith("/continuous/collision_bodies/")}
    assert links == {"right_hand_link", "right_lower_forearm", "left_hand_link", "left_lower_forearm"}
    sc = load_scenario(SCEN / "baxter_hands.yaml")
    want = {b.name for b in sc.robot.bodies if b.link in links}
    got = {k.split("/")[4] for k in ents if k.startswith("/continuous/collision_bodies/")}
    assert got == want


def test_convex_bodies_are_recorded_as_their_hulls(tmp_path):
    """arm4c with `geometry: convex` (its collision origins rotated here): link3 and link4
    are recorded as the convex hulls of their URDF meshes (rerun Mesh3D), and, composed with the recorded joint transforms,
    every hull vertex sits where Pinocchio's own placement of the URDF collision object
    (updateGeometryPlacements of buildGeomFromUrdf, not nscli's body code) puts the hull's
    point at the recorded q."""
    import pinocchio as pin

    from nscli.geometry import mesh_convex
    from nscli.scenario import load_scenario

    c = "<collision>"  # arm4c with link3's and link4's collision origins rotated
    urdf = arm4c_urdf(tmp_path / "robots", [
        (c + '<origin xyz="0 0 0.2"/><geometry><mesh filename="meshes/arm4c_link3.obj"/>',
         c + '<origin xyz="0.01 0 0.2" rpy="0.3 0.2 0.1"/><geometry><mesh filename="meshes/arm4c_link3.obj"/>'),
        (c + '<origin xyz="0 0 0.05"/><geometry><mesh filename="meshes/arm4c_link4.obj"/>',
         c + '<origin xyz="0 0 0.05" rpy="0 0.4 -0.2"/><geometry><mesh filename="meshes/arm4c_link4.obj"/>')])
    doc = yaml.safe_load((SCEN / "arm4c_circle.yaml").read_text())
    doc["tasks"][0]["geometry"] = "convex"
    doc["robot"]["urdf"] = str(urdf)
    f = tmp_path / "arm4c_convex.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    r = invoke("run", f, "--out", tmp_path, "--duration", 0.05, "--rerun")
    assert r.exit_code == 0, r.output
    d = tmp_path / doc["name"] / "continuous"
    ents = read_rrd(d / "recording.rrd")
    ts = pd.read_parquet(d / "timeseries.parquet")
    m = "continuous"
    bodies = {k: v["static"] for k, v in ents.items() if k.startswith(f"/{m}/collision_bodies/")}
    assert {k.split("/")[3] for k in bodies} == {"link3", "link4"}
    assert all("Mesh3D:vertex_positions" in st for st in bodies.values())
    sc = load_scenario(f)
    rm = sc.robot
    geom = pin.buildGeomFromUrdf(rm.model, str(urdf), pin.COLLISION, package_dirs=[str(urdf.parent)])
    gdata = geom.createData()
    data = rm.model.createData()
    chain = {"link3": ["j1", "j2", "j3"], "link4": ["j1", "j2", "j3", "j4"]}
    k = len(ts) - 1
    q = ts[[f"q.{j}" for j in rm.joint_names]].to_numpy()[k]
    pin.forwardKinematics(rm.model, data, rm.to_pin(q))
    pin.updateGeometryPlacements(rm.model, data, geom, gdata)
    checked = 0
    for path, st in bodies.items():
        link = path.split("/")[3]
        go = next(i for i, g in enumerate(geom.geometryObjects) if rm.model.frames[g.parentFrame].name == link)
        obj = geom.geometryObjects[go]
        hull = np.asarray(mesh_convex(obj.meshPath, tuple(obj.meshScale)).points(), dtype=float)
        oMg = gdata.oMg[go]
        want = hull @ np.asarray(oMg.rotation).T + np.asarray(oMg.translation)
        T = np.eye(4)
        for j in chain[link]:
            e = ents[f"/{m}/joints/{j}"]
            T = T @ _pose(e["Transform3D:translation"][k][0], e["Transform3D:quaternion"][k][0])
        V = np.asarray(st["Mesh3D:vertex_positions"], dtype=float).reshape(-1, 3)
        got = V @ T[:3, :3].T + T[:3, 3]
        np.testing.assert_allclose(got, want, atol=1e-6)
        checked += 1
    assert checked == 2
