"""The MCAP log draws the bodies the constraints use and carries the plant's contacts.

Read back with mcap's own reader and checked against the official foxglove schemas
(tests/test_recordings_truth.py). Where a body is drawn is checked against Pinocchio's own
placement of the URDF collision object (buildModelsFromUrdf, updateGeometryPlacements) and a
convex hull coal computes here from Pinocchio's geometry, not against nscli's body code; the
contact channel against the run's timeseries.parquet.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scenario_runs import arm4c_urdf
from test_recordings_truth import NS, SCEN, invoke, read_mcap, validate_mcap

ROOT = SCEN.parent


def _se3(p: dict):
    import pinocchio as pin

    x, q = p["position"], p["orientation"]
    return pin.XYZQUATToSE3(np.array([x["x"], x["y"], x["z"], q["x"], q["y"], q["z"], q["w"]]))


def _link_placements(urdf: Path, package_dirs: list[str]) -> dict[str, list[tuple[object, object]]]:
    """Link -> [(collision GeometryObject, its pose in the link's frame)] by Pinocchio alone, at a
    random q (the pose in the link's frame does not depend on q)."""
    import pinocchio as pin

    model, cmodel, _ = pin.buildModelsFromUrdf(str(urdf), package_dirs=package_dirs)
    data, cdata = model.createData(), cmodel.createData()
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.updateGeometryPlacements(model, data, cmodel, cdata)
    out: dict[str, list] = {}
    for k, go in enumerate(cmodel.geometryObjects):
        link = model.frames[go.parentFrame].name
        out.setdefault(link, []).append((go, data.oMf[go.parentFrame].inverse() * cdata.oMg[k]))
    return out


def _hull_in_link(go, rel) -> tuple[np.ndarray, np.ndarray]:
    """coal's convex hull of Pinocchio's mesh geometry (URDF scale applied by Pinocchio), placed by rel:
    vertices (k, 3) and triangles as vertex coordinates (m, 3, 3)."""
    gm = go.geometry
    gm.buildConvexHull(True, "Qt")
    hull = gm.convex
    V = np.asarray(hull.points(), dtype=float).reshape(-1, 3)
    T = np.array([[hull.polygons(i)[j] for j in range(3)] for i in range(hull.num_polygons)])
    V = V @ np.asarray(rel.rotation).T + np.asarray(rel.translation)
    return V, V[T]


def _same_triangles(got: np.ndarray, want: np.ndarray, atol: float = 1e-9) -> None:
    """The same set of triangles (m, 3, 3), whatever the order of triangles and of their corners."""
    assert got.shape == want.shape

    def key(tri):
        return tuple(sorted(tuple(np.round(p / atol).astype(np.int64)) for p in tri))

    assert sorted(map(key, got)) == sorted(map(key, want))


def _check_hull(tri: dict, go, rel) -> int:
    """One TriangleListPrimitive against the hull of one collision object; returns its vertex count."""
    assert _se3(tri["pose"]).isIdentity(1e-12)  # vertices given in the link's frame
    P = np.array([[p[a] for a in "xyz"] for p in tri["points"]])
    idx = np.asarray(tri["indices"]).reshape(-1, 3)
    V, want = _hull_in_link(go, rel)
    assert len(P) == len(V)
    # every vertex is one of the hull's (the hull's vertex order may differ)
    np.testing.assert_allclose(np.min(np.linalg.norm(P[:, None] - V[None], axis=2), axis=1), 0.0, atol=1e-9)
    _same_triangles(P[idx], want, atol=1e-7)
    return len(P)


@pytest.fixture(scope="module")
def arm4c(tmp_path_factory):
    """arm4c with `geometry: convex`: link3's collision mesh scaled and its origin rotated, link4's
    collision a rotated URDF cylinder (a hull and a cylinder where the link frame is not the body's);
    its continuous joints j1 and j4 start off zero."""
    tmp = tmp_path_factory.mktemp("arm4c_convex")
    c = "<collision>"
    urdf = arm4c_urdf(tmp / "robots", [
        (c + '<origin xyz="0 0 0.2"/><geometry><mesh filename="meshes/arm4c_link3.obj"/>',
         c + '<origin xyz="0.01 0 0.2" rpy="0.3 0.2 0.1"/><geometry>'
             '<mesh filename="meshes/arm4c_link3.obj" scale="1.1 0.8 1.0"/>'),
        (c + '<origin xyz="0 0 0.05"/><geometry><mesh filename="meshes/arm4c_link4.obj"/></geometry>',
         c + '<origin xyz="0.005 0 0.05" rpy="0 0.4 -0.2"/><geometry>'
             '<cylinder radius="0.035" length="0.09"/></geometry>')])
    doc = yaml.safe_load((SCEN / "arm4c_circle.yaml").read_text())
    doc["tasks"][0]["geometry"] = "convex"
    doc["robot"]["urdf"] = str(urdf)
    doc["robot"]["q0"] = [0.3, 0.6, 0.9, -0.4]  # the continuous joints j1, j4 off zero
    f = tmp / "arm4c_convex.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    r = invoke("run", f, "--out", tmp, "--duration", 0.03, "--mcap", "--rerun")
    assert r.exit_code == 0, r.output
    return tmp / doc["name"] / "continuous", urdf


def test_mcap_convex_bodies_are_coal_hulls_and_cylinders_where_pinocchio_places_them(arm4c):
    d, urdf = arm4c
    schemas, msgs, _ = read_mcap(d / "log.mcap")
    assert validate_mcap(schemas, msgs) == sum(len(v) for v in msgs.values())
    (_, scene), = msgs["/scene"]
    coll = {e["id"]: e for e in scene["entities"] if e["id"].startswith("collision/")}
    assert set(coll) == {"collision/link3", "collision/link4"}  # the constraint's links, no other
    for i, e in coll.items():
        assert e["frame_id"] == i.split("/", 1)[1] and e["frame_locked"]
    placed = _link_placements(urdf, [str(urdf.parent)])
    # link3: the hull of the scaled mesh, as triangles, nothing else
    e3 = coll["collision/link3"]
    assert [k for k in ("spheres", "cylinders", "cubes", "models", "triangles") if e3[k]] == ["triangles"]
    (go3, rel3), = placed["link3"]
    assert tuple(go3.meshScale) == pytest.approx((1.1, 0.8, 1.0))
    (tri,) = e3["triangles"]
    assert _check_hull(tri, go3, rel3) >= 8
    # link4: the URDF cylinder as a CylinderPrimitive (not a capsule's cylinder and spheres)
    e4 = coll["collision/link4"]
    assert [k for k in ("spheres", "cylinders", "cubes", "models", "triangles") if e4[k]] == ["cylinders"]
    (go4, rel4), = placed["link4"]
    (cyl,) = e4["cylinders"]
    r, h = float(go4.geometry.radius), 2.0 * float(go4.geometry.halfLength)
    assert (r, h) == pytest.approx((0.035, 0.09))
    assert [cyl["size"][a] for a in "xyz"] == pytest.approx([2 * r, 2 * r, h], abs=1e-12)
    M = _se3(cyl["pose"])
    np.testing.assert_allclose(M.translation, rel4.translation, atol=1e-12)
    np.testing.assert_allclose(M.rotation, rel4.rotation, atol=1e-12)
    assert cyl["bottom_scale"] == cyl["top_scale"] == 1.0


def test_mcap_and_rerun_draw_the_same_hull(arm4c):
    """One source of truth: the MCAP triangles are the rerun recording's Mesh3D (float32 there)."""
    from test_recording import read_rrd

    d, _ = arm4c
    _, msgs, _ = read_mcap(d / "log.mcap")
    (_, scene), = msgs["/scene"]
    (tri,) = next(e for e in scene["entities"] if e["id"] == "collision/link3")["triangles"]
    ents = read_rrd(d / "recording.rrd")
    (st,) = [v["static"] for k, v in ents.items() if k.startswith("/continuous/collision_bodies/link3/")]
    V = np.asarray(st["Mesh3D:vertex_positions"], dtype=float).reshape(-1, 3)
    P = np.array([[p[a] for a in "xyz"] for p in tri["points"]])
    np.testing.assert_allclose(P, V, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(tri["indices"]).reshape(-1, 3),
                                  np.asarray(st["Mesh3D:triangle_indices"]).reshape(-1, 3))


def test_mcap_panda_wall_convex_hulls(tmp_path):
    """The suite's panda_wall_convex (panda_meshes, `geometry: convex`): link7 and the hand, whose
    frame sits on link7's joint behind two fixed joints, as the hulls of their URDF meshes."""
    from nscli.robot import erd_share_dir

    raw = yaml.safe_load((SCEN / "panda_wall.yaml").read_text())
    raw["robot"]["name"] = "panda_meshes"
    raw["tasks"][0]["geometry"] = "convex"
    f = tmp_path / "panda_wall_convex.yaml"
    f.write_text(yaml.safe_dump(raw, sort_keys=False))
    r = invoke("run", f, "--out", tmp_path, "--duration", 0.01, "--mcap")
    assert r.exit_code == 0, r.output
    schemas, msgs, _ = read_mcap(tmp_path / "panda_wall" / "continuous" / "log.mcap")
    validate_mcap(schemas, msgs)
    (_, scene), = msgs["/scene"]
    coll = {e["id"]: e for e in scene["entities"] if e["id"].startswith("collision/")}
    assert set(coll) == {"collision/panda_link7", "collision/panda_hand"}
    share = erd_share_dir()
    urdf = share / "robots" / "panda_description" / "urdf" / "panda.urdf"
    placed = _link_placements(urdf, [str(share.parent)])
    for link in ("panda_link7", "panda_hand"):
        (go, rel), = [(g, m) for g, m in placed[link] if g.meshPath]
        (tri,) = coll[f"collision/{link}"]["triangles"]
        assert _check_hull(tri, go, rel) > 50


@pytest.fixture(scope="module")
def contact(tmp_path_factory):
    """panda_table_physical with the avoidance on the wrist only and a fast descent: the fingers
    hit the physical table at t ~ 0.74 s; a virtual sphere beside it."""
    tmp = tmp_path_factory.mktemp("contact")
    raw = yaml.safe_load((SCEN / "panda_table_physical.yaml").read_text())
    raw["tasks"][0]["links"] = ["panda_link7"]
    raw["tasks"][1]["trajectory"]["waypoints"][1]["t"] = 0.8
    raw["world"].append({"name": "ghost", "kind": "sphere", "radius": 0.05, "position": [0.6, 0.3, 0.5]})
    f = tmp / "contact.yaml"
    f.write_text(yaml.safe_dump(raw, sort_keys=False))
    r = invoke("run", f, "--out", tmp, "--duration", 0.85, "--mcap")
    assert r.exit_code == 0, r.output
    d = tmp / raw["name"] / "continuous"
    return d, pd.read_parquet(d / "timeseries.parquet")


def test_mcap_contact_channel_is_the_time_series(contact):
    d, ts = contact
    schemas, msgs, _ = read_mcap(d / "log.mcap")
    assert validate_mcap(schemas, msgs) == sum(len(v) for v in msgs.values())
    assert schemas["/contact"].name == "nscli.Contact"
    table = json.loads(schemas["/contact"].data)["properties"]["obstacles"]["properties"]["table"]["properties"]
    assert "[N]" in table["force"]["description"] and "[m]" in table["penetration"]["description"]
    got = msgs["/contact"]
    assert len(got) == len(ts)
    np.testing.assert_array_equal([lt for lt, _ in got], np.round(ts["t"].to_numpy() * NS).astype(np.int64))
    assert all(set(m["obstacles"]) == {"table"} for _, m in got)  # the virtual ghost measures nothing
    force = np.array([m["obstacles"]["table"]["force"] for _, m in got])
    depth = np.array([m["obstacles"]["table"]["penetration"] for _, m in got])
    want_f, want_d = ts["contact_force.table"].to_numpy(), ts["contact_penetration.table"].to_numpy()
    assert (want_f > 0).sum() > 20 and want_d.max() > 0  # the fingers are on the table
    np.testing.assert_allclose(force, want_f, rtol=1e-9, atol=0)
    np.testing.assert_allclose(depth, want_d, rtol=1e-9, atol=0)
    np.testing.assert_allclose([m["t"] for _, m in got], ts["t"].to_numpy(), rtol=1e-9, atol=0)
    # the same channel from the run folder (RunData.from_dir: what a rebuilt log reads)
    from nscli.recording import RunData
    from nscli.recording.mcap_log import channels

    again = channels(RunData.from_dir(d))["/contact"][2]
    assert [m for _, m in got] == [json.loads(x) for x in again]


def test_mcap_scene_marks_physical_obstacles(contact):
    d, _ = contact
    _, msgs, _ = read_mcap(d / "log.mcap")
    (_, scene), = msgs["/scene"]
    ents = {e["id"]: e for e in scene["entities"]}
    table, ghost = ents["obstacle/table"], ents["obstacle/ghost"]
    assert table["metadata"] == [{"key": "physical", "value": "true"}]
    assert ghost["metadata"] == [{"key": "physical", "value": "false"}]
    c_table, c_ghost = table["cubes"][0]["color"], ghost["spheres"][0]["color"]
    assert c_table != c_ghost and c_table["a"] > c_ghost["a"]  # opaque against translucent, as in rerun


def test_mcap_tf_of_a_robot_with_continuous_joints(arm4c):
    """arm4c's j1 and j4 are continuous (two configuration entries each in Pinocchio): composing
    /tf gives Pinocchio's pose of every link at the recorded q (the log was not written before)."""
    import pinocchio as pin

    d, urdf = arm4c
    _, msgs, _ = read_mcap(d / "log.mcap")
    ts = pd.read_parquet(d / "timeseries.parquet")
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    k = len(ts) - 1
    q = []
    for j in model.joints[1:]:
        th = float(ts[f"q.{model.names[j.id]}"].iloc[k])
        q += [np.cos(th), np.sin(th)] if j.nq == 2 else [th]
    assert len(q) == model.nq == model.nv + 2
    pin.framesForwardKinematics(model, data, np.array(q))
    tfs = {x["child_frame_id"]: x for x in msgs["/tf"][k][1]["transforms"]}

    def world(name):
        x = tfs[name]
        M = _se3({"position": x["translation"], "orientation": x["rotation"]})
        return M if x["parent_frame_id"] == "world" else world(x["parent_frame_id"]) * M

    for link in ("link2", "link4", "tcp"):
        want = data.oMf[model.getFrameId(link)]
        got = world(link)
        np.testing.assert_allclose(got.translation, want.translation, atol=1e-8)
        np.testing.assert_allclose(got.rotation, want.rotation, atol=1e-8)
