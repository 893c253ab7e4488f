"""rerun recordings and MCAP logs, read back with rerun's and mcap's own readers.

Values are checked against the run's timeseries.parquet, transforms against Pinocchio's
forward kinematics. Short runs (0.5 s) keep this fast.
"""

from __future__ import annotations

import json
import os
import stat
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from nscli.cli import main
from nscli.recording import RunData
from nscli.recording.data import quaternions
from nscli.recording.rerun_log import activation_colors, write_rrd

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
NS = 1_000_000_000


def invoke(*args, env=None):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False, env=env)


def read_rrd(path: Path) -> dict[str, dict]:
    """entity path -> {"static": {column: last value}, "t": [ns...], column: [rows...]} (temporal rows in time order)."""
    from rerun.chunk import RrdReader

    out: dict[str, dict] = defaultdict(lambda: {"static": {}, "timelines": set()})
    temporal: dict[str, list] = defaultdict(list)
    for ch in RrdReader(str(path)).stream().to_chunks():
        d = ch.to_record_batch().to_pydict()
        d = {k: v for k, v in d.items() if not k.startswith("rerun.controls")}
        e = out[ch.entity_path]
        if ch.is_static:
            for k, v in d.items():
                e["static"][k] = v[-1]
        else:
            e["timelines"].update(ch.timeline_names)
            temporal[ch.entity_path].append(d)
    for ent, parts in temporal.items():
        rows: dict[str, list] = defaultdict(list)
        for d in parts:
            n = len(d["sim_time"])
            for k in set().union(*[p.keys() for p in parts]):
                rows[k] += d.get(k, [None] * n)
        order = np.argsort([t.value for t in rows["sim_time"]], kind="stable")
        for k, v in rows.items():
            out[ent][k] = [v[i] for i in order]
        out[ent]["t"] = np.array([rows["sim_time"][i].value for i in order])
    return dict(out)


def scalars(ent: dict) -> np.ndarray:
    return np.array([row for row in ent["Scalars:scalars"]], dtype=float)


@pytest.fixture(scope="module")
def slider(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec")
    r = invoke("run", SCEN / "slider_wall.yaml", "--out", out, "--duration", 0.5, "--rerun", "--mcap")
    assert r.exit_code == 0, r.output
    d = out / "slider_wall" / "continuous"
    return d, pd.read_parquet(d / "timeseries.parquet"), json.loads((d / "metrics.json").read_text()), r.output


@pytest.fixture(scope="module")
def planar3(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec3")
    r = invoke("run", SCEN / "planar3_singularity.yaml", "--out", out, "--duration", 0.5, "--rerun", "--mcap")
    assert r.exit_code == 0, r.output
    d = out / "planar3_singularity" / "continuous"
    return d, pd.read_parquet(d / "timeseries.parquet"), json.loads((d / "metrics.json").read_text())


# --- rerun ------------------------------------------------------------------------------

def test_run_writes_both_files_after_the_tables(slider):
    d, ts, doc, output = slider
    assert (d / "recording.rrd").is_file() and (d / "log.mcap").is_file()
    assert "recording.rrd" in output and "log.mcap" in output
    assert not list(d.glob(".*tmp"))


def test_rrd_entities_timeline_and_values(slider):
    d, ts, doc, _ = slider
    ents = read_rrd(d / "recording.rrd")
    m = "/continuous"
    for sub in ("tau/cmd", "tau/gravity", "tau_level/wall", "tau_level/pull", "activation/wall", "n_des/wall",
                "z/wall", "error/wall", "error/pull", "leak/wall", "leak_force/pull", "energy/pull", "q", "qd",
                "joints/x", "summary"):
        assert f"{m}/{sub}" in ents, sub
    t_ns = np.round(ts["t"].to_numpy() * NS).astype(np.int64)
    checks = {"tau/cmd": ["tau.x"], "tau_level/wall": ["tau_level.wall.x"], "activation/wall": ["activation.wall"],
              "n_des/wall": ["n_des.wall"], "z/wall": ["z.wall"], "error/pull": ["error.pull"],
              "leak/wall": ["leak.wall"], "energy/pull": ["energy.pull"], "q": ["q.x"]}
    for sub, cols in checks.items():
        e = ents[f"{m}/{sub}"]
        assert e["timelines"] == {"sim_time"}, sub
        np.testing.assert_array_equal(e["t"], t_ns)
        np.testing.assert_allclose(scalars(e), ts[cols].to_numpy(), rtol=0, atol=0, err_msg=sub)
    names = ents[f"{m}/tau/cmd"]["static"]["SeriesLines:names"]
    assert names == ["x"]  # joint names label the torque lines
    assert "torque_jump_max" in ents[f"{m}/summary"]["static"]["TextDocument:text"][0]


def test_rrd_has_default_blueprint(slider):
    from rerun.chunk import RrdReader

    d = slider[0]
    kinds = [e.kind for e in RrdReader(str(d / "recording.rrd")).blueprints()]
    assert "blueprint" in kinds


def _pose(translation, quat_xyzw) -> np.ndarray:
    import pinocchio as pin

    x, y, z, w = quat_xyzw
    T = np.eye(4)
    T[:3, :3] = pin.Quaternion(w, x, y, z).toRotationMatrix()
    T[:3, 3] = translation
    return T


def test_rrd_transforms_reproduce_forward_kinematics(planar3):
    """Composing the recorded joint transforms from the view root gives Pinocchio's TCP position."""
    import pinocchio as pin

    from nscli.recording.data import rebuild_scenario

    d, ts, doc = planar3
    ents = read_rrd(d / "recording.rrd")
    m = "continuous"
    root = ents[f"/{m}/tf_root"]["static"]
    assert root["Transform3D:parent_frame"] == [f"tf#/{m}"] and root["Transform3D:child_frame"] == [f"{m}/base"]
    # every visual sits in a frame of this method's tree
    frames = {v["static"]["CoordinateFrame:frame"][0] for k, v in ents.items()
              if k.startswith(f"/{m}/planar3/visual_geometries/") and "CoordinateFrame:frame" in v["static"]}
    assert frames == {f"{m}/link1", f"{m}/link2", f"{m}/link3"}
    sc = rebuild_scenario(doc)
    model = sc.robot.model
    data = model.createData()
    fid = model.getFrameId("tcp")
    joints = [f"/{m}/joints/j1", f"/{m}/joints/j2", f"/{m}/joints/j3"]
    fixed = ents[f"/{m}/joints/tcp_joint"]["static"]
    for k in (0, len(ts) // 2, len(ts) - 1):
        T = np.eye(4)
        for j in joints:
            e = ents[j]
            T = T @ _pose(e["Transform3D:translation"][k][0], e["Transform3D:quaternion"][k][0])
        T = T @ _pose(fixed["Transform3D:translation"][0], fixed["Transform3D:quaternion"][0])
        q = ts[["q.j1", "q.j2", "q.j3"]].to_numpy()[k]
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(T[:3, 3], data.oMf[fid].translation, atol=1e-6)
    tgt = ents[f"/{m}/world/target/tcp"]
    assert len(tgt["Points3D:positions"]) == (len(ts) + 9) // 10  # every 10 ms


def test_target_markers_come_from_the_kind_not_its_name(tmp_path, planar3, monkeypatch):
    """The recording asks every task for its target point (Task.target_point): a kind that
    declares one gets a marker whatever its name (here the manipulability constraint), and
    the Cartesian position task's marker is its reference, the scenario file's first waypoint
    (x, z) = (-1.0382, 0.8238) at t = 0."""
    from nscli.tasks.manipulability import Manipulability

    d, ts, _ = planar3
    monkeypatch.setattr(Manipulability, "target_point", lambda self, data, t: np.array([0.1, 0.2, t]))
    ents = read_rrd(write_rrd([RunData.from_dir(d)], tmp_path / "r.rrd"))
    n = (len(ts) + 9) // 10  # one every 10 ms
    mine = np.array([row[0] for row in ents["/continuous/world/target/singularity"]["Points3D:positions"]])
    t = ts["t"].to_numpy()[::10]
    np.testing.assert_allclose(mine, np.c_[np.full(n, 0.1), np.full(n, 0.2), t], atol=1e-6)
    tcp = ents["/continuous/world/target/tcp"]["Points3D:positions"]
    assert len(tcp) == n
    np.testing.assert_allclose(np.array(tcp[0][0])[[0, 2]], [-1.0382, 0.8238], atol=1e-6)
    assert not any(e.startswith("/continuous/world/target/") for e in ents if e.endswith(("joint", "wall")))


def test_nearest_points_and_obstacles(tmp_path, planar3):
    """Distance constraints: one segment per step coloured by activation; obstacles fixed and moving."""
    d, ts, doc = planar3
    run = RunData.from_dir(d)
    N, r = len(run.t), len(run.levels)
    pts = np.full((N, r, 2, 3), np.nan)
    pts[:, 0, 0] = np.c_[np.linspace(0, 1, N), np.zeros(N), np.ones(N)]
    pts[:, 0, 1] = pts[:, 0, 0] + [0.0, 0.0, -0.2]
    pts[: N // 4, 0] = np.nan  # no closest pair yet: nothing drawn
    run.points = pts
    eye = np.eye(3)
    table = SimpleNamespace(name="table", shape=SimpleNamespace(kind="box", half=(0.4, 0.3, 0.02)), R=eye,
                            moving=False, pose=lambda t: (eye, np.array([0.5, 0.0, 0.3]), np.zeros(3)))
    ball = SimpleNamespace(name="ball", shape=SimpleNamespace(kind="capsule", radius=0.05, p0=(0, 0, 0), p1=(0, 0, 0)),
                           R=eye, moving=True, pose=lambda t: (eye, np.array([t, 0.0, 1.0]), np.array([1.0, 0, 0])))
    run.scenario.obstacles = [table, ball]
    path = write_rrd([run], tmp_path / "r.rrd")
    ents = read_rrd(path)
    seg = ents["/continuous/world/nearest/singularity"]
    strips = seg["LineStrips3D:strips"]
    assert len(strips) == N
    assert all(s == [] for s in strips[: N // 4])
    k = N // 2
    np.testing.assert_allclose(np.array(strips[k][0]), pts[k, 0], atol=1e-6)
    rgba = activation_colors(run.gate[N // 4:, 0])
    packed = (rgba[:, 0].astype(np.uint32) << 24) | (rgba[:, 1].astype(np.uint32) << 16) | (rgba[:, 2].astype(np.uint32) << 8) | 255
    assert [c[0] for c in seg["LineStrips3D:colors"][N // 4:]] == packed.tolist()
    box = ents["/continuous/world/obstacles/table"]["static"]
    np.testing.assert_allclose(box["Boxes3D:half_sizes"][0], [0.4, 0.3, 0.02], atol=1e-7)
    np.testing.assert_allclose(box["Transform3D:translation"][0], [0.5, 0.0, 0.3], atol=1e-7)
    moving = ents["/continuous/world/obstacles/ball"]
    np.testing.assert_allclose(np.array([p[0] for p in moving["Transform3D:translation"]])[:, 0], run.t, atol=1e-6)


def test_activation_colors_green_to_red():
    c = activation_colors(np.array([0.0, 0.5, 1.0, np.nan]))
    assert c[0, 0] == 0 and c[0, 1] > 150  # green
    assert c[2, 0] > 200 and c[2, 1] == 0  # red
    assert c[1, 0] > 200 and c[1, 1] > 150  # yellow
    assert (c[3] == c[0]).all()


def test_compare_one_recording_with_a_tree_per_method(tmp_path):
    r = invoke("compare", SCEN / "slider_wall.yaml", "--methods", "continuous,discontinuous", "--out", tmp_path,
               "--duration", 0.3, "--rerun", "--no-figure")
    assert r.exit_code == 0, r.output
    path = tmp_path / "slider_wall" / "comparison.rrd"
    ents = read_rrd(path)
    for m in ("continuous", "discontinuous"):
        ts = pd.read_parquet(tmp_path / "slider_wall" / m / "timeseries.parquet")
        e = ents[f"/{m}/tau/cmd"]
        np.testing.assert_array_equal(scalars(e)[:, 0], ts["tau.x"].to_numpy())
        assert e["static"]["SeriesLines:names"] == [f"{m}: x"]
        assert ents[f"/{m}/tf_root"]["static"]["Transform3D:child_frame"] == [f"{m}/base"]
        assert ents[f"/{m}/joints/x"]["Transform3D:parent_frame"][0] == [f"{m}/base"]
    assert not (tmp_path / "slider_wall" / "comparison.png").exists()  # --no-figure


def test_rerun_file_option(tmp_path):
    custom = tmp_path / "my.rrd"
    r = invoke("run", SCEN / "slider_wall.yaml", "--out", tmp_path, "--duration", 0.1, f"--rerun={custom}")
    assert r.exit_code == 0, r.output
    assert custom.is_file() and not (tmp_path / "slider_wall" / "continuous" / "recording.rrd").exists()
    r = invoke("run", "--rerun", SCEN / "slider_wall.yaml")
    assert r.exit_code == 2 and "looks like a scenario" in r.output
    r = invoke("run", SCEN / "slider_wall.yaml", "--mcap", "x.json")
    assert r.exit_code == 2 and ".mcap" in r.output
    r = invoke("run", SCEN / "slider_wall.yaml", SCEN / "slider_wall.yaml", "--rerun", "a.rrd")
    assert r.exit_code == 2 and "one FILE" in r.output


def test_run_data_from_dir_matches_the_run(slider):
    d, ts, doc, _ = slider
    run = RunData.from_dir(d)
    assert run.method == "continuous" and run.joints == ["x"] and [lv.name for lv in run.levels] == ["wall", "pull"]
    np.testing.assert_array_equal(run.tau[:, 0], ts["tau.x"].to_numpy())
    np.testing.assert_array_equal(run.gate[:, 0], ts["activation.wall"].to_numpy())
    assert run.levels[0].constraint and run.levels[0].unit == "m" and run.torque_unit == "N"


# --- MCAP -----------------------------------------------------------------------------------

def read_mcap(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = defaultdict(list)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            msgs[channel.topic].append((message.log_time, json.loads(message.data)))
    schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    counts = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
    return schemas, counts, msgs, summary


def test_mcap_channels_schemas_counts(slider):
    d, ts, doc, _ = slider
    schemas, counts, msgs, summary = read_mcap(d / "log.mcap")
    N = len(ts)
    assert {t: s.name for t, s in schemas.items()} == {
        "/joint_states": "foxglove.JointStates", "/tf": "foxglove.FrameTransforms", "/torques": "nscli.Torques",
        "/levels": "nscli.Levels", "/activations": "nscli.Activations", "/metrics": "nscli.Metrics",
        "/scenario": "nscli.Scenario", "/scene": "foxglove.SceneUpdate", "/robot_description": "std_msgs/String"}
    assert all(s.encoding == "jsonschema" and json.loads(s.data)["title"] == s.name for s in schemas.values())
    assert counts == {"/joint_states": N, "/tf": N, "/torques": N, "/levels": N, "/activations": N,
                      "/metrics": 1, "/scenario": 1, "/scene": 1, "/robot_description": 1}
    t_ns = np.round(ts["t"].to_numpy() * NS).astype(np.int64)
    for topic in ("/joint_states", "/tf", "/levels", "/activations"):
        np.testing.assert_array_equal([lt for lt, _ in msgs[topic]], t_ns)
    assert msgs["/metrics"][0][0] == t_ns[-1]
    assert summary.statistics.message_start_time == 0


def test_mcap_values_match_the_time_series(slider):
    d, ts, doc, _ = slider
    _, _, msgs, _ = read_mcap(d / "log.mcap")
    js = msgs["/joint_states"]
    k = len(ts) // 2
    lt, m = js[k]
    assert m["timestamp"] == {"sec": int(lt // NS), "nsec": int(lt % NS)}
    (joint,) = m["joints"]
    assert joint["name"] == "x"
    for key, col in (("position", "q.x"), ("velocity", "qd.x"), ("effort", "tau.x")):
        np.testing.assert_allclose([mm["joints"][0][key] for _, mm in js], ts[col].to_numpy(), rtol=1e-9, atol=1e-12)
    lv = [mm["levels"] for _, mm in msgs["/levels"]]
    np.testing.assert_allclose([x["pull"]["error"] for x in lv], ts["error.pull"], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose([x["pull"]["energy"] for x in lv], ts["energy.pull"], rtol=1e-9, atol=1e-15)
    assert all(x["wall"]["kinetic"] is None for x in lv)  # not defined for constraints: null, never NaN
    ac = [mm["constraints"]["wall"] for _, mm in msgs["/activations"]]
    np.testing.assert_allclose([a["activation"] for a in ac], ts["activation.wall"], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose([a["n_des"] for a in ac], ts["n_des.wall"], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose([a["z"] for a in ac], ts["z.wall"], rtol=1e-9, atol=1e-15)
    tq = [mm for _, mm in msgs["/torques"]]
    np.testing.assert_allclose([x["levels"]["wall"]["projected"]["x"] for x in tq], ts["tau_level.wall.x"],
                               rtol=1e-9, atol=1e-12)
    met = msgs["/metrics"][0][1]
    assert met["metrics"]["torque_jump_max"] == pytest.approx(doc["metrics"]["torque_jump_max"])
    assert msgs["/scenario"][0][1]["resolved_scenario"] == doc["resolved_scenario"]


def test_mcap_frame_transforms_are_link_poses(planar3):
    import pinocchio as pin

    from nscli.recording.data import rebuild_scenario

    d, ts, doc = planar3
    _, _, msgs, _ = read_mcap(d / "log.mcap")
    model = rebuild_scenario(doc).robot.model
    data = model.createData()
    k = len(ts) - 1
    pin.framesForwardKinematics(model, data, ts[["q.j1", "q.j2", "q.j3"]].to_numpy()[k])
    tfs = {x["child_frame_id"]: x for x in msgs["/tf"][k][1]["transforms"]}
    assert {"base", "link1", "link2", "link3", "tcp"} <= set(tfs)
    # the kinematic tree: each link in its parent link's frame (world -> base -> link1 -> ... -> tcp)
    assert {x["child_frame_id"]: x["parent_frame_id"] for x in tfs.values()} == {
        "base": "world", "link1": "base", "link2": "link1", "link3": "link2", "tcp": "link3"}
    for name in ("link2", "tcp"):
        parent = data.oMf[model.getFrameId(tfs[name]["parent_frame_id"])]
        M = parent.inverse() * data.oMf[model.getFrameId(name)]
        tr, rot = tfs[name]["translation"], tfs[name]["rotation"]
        np.testing.assert_allclose([tr["x"], tr["y"], tr["z"]], M.translation, atol=1e-9)
        q = quaternions(M.rotation[None])[0]
        np.testing.assert_allclose([rot["x"], rot["y"], rot["z"], rot["w"]], q, atol=1e-9)


def test_quaternions_match_pinocchio():
    import pinocchio as pin

    rng = np.random.default_rng(3)
    Rs = [pin.exp3(rng.normal(size=3) * 2) for _ in range(50)] + [np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]),
                                                                   np.diag([-1.0, -1, 1]), np.eye(3)]
    for R, q in zip(Rs, quaternions(np.array(Rs)), strict=False):
        w = pin.Quaternion(R).coeffs()
        w = w if w[3] >= 0 else -w
        assert np.allclose(q, w) or np.allclose(q, -w)
        assert np.allclose(pin.Quaternion(q[3], *q[:3]).toRotationMatrix(), R)


# --- view -------------------------------------------------------------------------------------

def test_view_prints_how_to_open_without_a_display(slider, monkeypatch):
    d = slider[0]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    r = invoke("view", d)
    assert r.exit_code == 0 and str(d / "recording.rrd") in r.output and "rerun --web-viewer" in r.output
    r = invoke("view", d / "log.mcap", "--no-viewer")
    assert r.exit_code == 0 and "Foxglove" in r.output


def test_view_starts_the_viewer_in_the_background(slider, tmp_path, monkeypatch):
    d = slider[0]
    marker = tmp_path / "opened"
    fake = tmp_path / "bin" / "rerun"
    fake.parent.mkdir()
    fake.write_text(f"#!/bin/sh\necho \"$@\" > {marker}\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("PATH", f"{fake.parent}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.delenv("CI", raising=False)
    r = invoke("view", d)
    assert r.exit_code == 0 and "opened" in r.output, r.output
    import time

    for _ in range(100):
        if marker.exists() and marker.read_text().strip():
            break
        time.sleep(0.05)
    assert marker.read_text().strip() == str(d / "recording.rrd")


def test_view_without_recording_says_how_and_make_builds_it(tmp_path):
    r = invoke("run", SCEN / "slider_wall.yaml", "--out", tmp_path, "--duration", 0.1)
    d = tmp_path / "slider_wall" / "continuous"
    r = invoke("view", d)
    assert r.exit_code == 1 and "--rerun" in r.output
    r = invoke("view", d, "--make", "--no-viewer")
    assert r.exit_code == 0 and (d / "recording.rrd").is_file()
    ents = read_rrd(d / "recording.rrd")
    ts = pd.read_parquet(d / "timeseries.parquet")
    np.testing.assert_array_equal(scalars(ents["/continuous/tau/cmd"])[:, 0], ts["tau.x"].to_numpy())


def test_help_of_new_commands():
    for cmd in ("plot", "view"):
        r = invoke(cmd, "--help")
        assert r.exit_code == 0 and "Example" in r.output
    r = invoke("run", "--help")
    assert "--rerun [FILE]" in r.output and "--mcap [FILE]" in r.output


def test_collision_scenario_meshes_obstacle_and_segment(tmp_path):
    """panda_table: example-robot-data meshes resolve, the table is drawn, the nearest-point segment follows the run."""
    r = invoke("run", SCEN / "panda_table.yaml", "--out", tmp_path, "--duration", 0.2, "--rerun", "--mcap")
    assert r.exit_code == 0, r.output
    d = tmp_path / "panda_table" / "continuous"
    ents = read_rrd(d / "recording.rrd")
    meshes = [k for k, v in ents.items() if "/visual_geometries/" in k and "Asset3D:blob" in v["static"]]
    assert len(meshes) >= 8  # links, hand and fingers
    assert "Boxes3D:half_sizes" in ents["/continuous/world/obstacles/table"]["static"]
    ts = pd.read_parquet(d / "timeseries.parquet")
    seg = ents["/continuous/world/nearest/table_avoidance"]["LineStrips3D:strips"]
    k = len(ts) - 1
    robot = ts[[f"nearest.table_avoidance.robot.{a}" for a in "xyz"]].to_numpy()[k]
    other = ts[[f"nearest.table_avoidance.other.{a}" for a in "xyz"]].to_numpy()[k]
    np.testing.assert_allclose(np.array(seg[k][0]), [robot, other], atol=1e-6)
    dist = scalars(ents["/continuous/distance/table_avoidance"])[:, 0]
    np.testing.assert_array_equal(dist, ts["distance.table_avoidance"].to_numpy())
    _, counts, msgs, _ = read_mcap(d / "log.mcap")
    last = msgs["/activations"][-1][1]["constraints"]["table_avoidance"]
    assert last["distance"] == pytest.approx(ts["distance.table_avoidance"].iloc[-1], rel=1e-9)
    assert last["nearest"]["other"]["z"] == pytest.approx(other[2], rel=1e-9)
