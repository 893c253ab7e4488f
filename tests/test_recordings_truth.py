"""Recordings that tell the truth: Foxglove scene and official schemas, stale artifacts,
moving obstacles in both recordings, level labels under shared levels."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
#: the official foxglove JSON schemas, shipped verbatim (foxglove-sdk, schemas/jsonschema)
OFFICIAL = ROOT / "nscli" / "recording" / "foxglove_schemas"
NS = 1_000_000_000


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def read_mcap(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        msgs = defaultdict(list)
        schemas = {}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            schemas[channel.topic] = schema
            msgs[channel.topic].append((message.log_time, json.loads(message.data)))
        f.seek(0)
        meta = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    return schemas, msgs, meta


def validate_mcap(schemas, msgs) -> int:
    """Every message valid against its channel's schema; the foxglove.* schemas are the official
    ones verbatim, the nscli.* ones list every key of every object as required. Returns the count."""
    import jsonschema

    checked = 0
    for topic, schema in schemas.items():
        if schema.name.startswith("foxglove."):
            ref = json.loads((OFFICIAL / (schema.name.split(".")[1] + ".json")).read_text())
            assert json.loads(schema.data) == ref, topic  # the embedded schema is the official one
        else:
            ref = json.loads(schema.data)
            if schema.name.startswith("nscli."):
                assert_all_required(ref, topic)
        validator = jsonschema.Draft7Validator(ref)
        for _, m in msgs[topic]:
            errors = list(validator.iter_errors(m))
            assert not errors, (topic, errors[0].message, list(errors[0].path))
            checked += 1
    return checked


def assert_all_required(schema: dict, where: str) -> None:
    """Every object of a JSON schema requires each of its properties."""
    if schema.get("type") == "object" and "properties" in schema:
        assert sorted(schema.get("required", [])) == sorted(schema["properties"]), where
        for k, sub in schema["properties"].items():
            assert_all_required(sub, f"{where}.{k}")
    if isinstance(schema.get("items"), dict):
        assert_all_required(schema["items"], f"{where}[]")


def moving_table(tmp_path: Path, duration: float = 0.3) -> Path:
    """panda_table with the table moving 0.1 m along y over the run (a moving obstacle)."""
    raw = yaml.safe_load((SCEN / "panda_table.yaml").read_text())
    table = raw["world"][0]
    p = table.pop("position")
    table["trajectory"] = {"kind": "linear", "waypoints": [{"t": 0.0, "value": p},
                                                           {"t": duration, "value": [p[0], p[1] + 0.1, p[2]]}]}
    raw["sim"]["duration"] = duration
    raw["robot"]["name"] = "panda"
    path = tmp_path / "moving_table.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fox")
    scen = moving_table(tmp)
    r = invoke("run", scen, "--out", tmp / "out", "--rerun", "--mcap")
    assert r.exit_code == 0, r.output
    d = tmp / "out" / "panda_table" / "continuous"
    return d, pd.read_parquet(d / "timeseries.parquet"), json.loads((d / "metrics.json").read_text())


def test_every_mcap_message_is_valid_against_the_official_schemas(panda):
    d, ts, doc = panda
    schemas, msgs, meta = read_mcap(d / "log.mcap")
    official = {s.name: s for s in schemas.values() if s.name.startswith("foxglove.")}
    assert set(official) == {"foxglove.JointStates", "foxglove.FrameTransforms", "foxglove.SceneUpdate"}
    checked = validate_mcap(schemas, msgs)
    assert checked == sum(len(v) for v in msgs.values()) > 5 * len(ts)
    assert "/contact" not in msgs  # no physical obstacle: no contact channel
    # log time = simulation time, and the file says so
    t_ns = np.round(ts["t"].to_numpy() * NS).astype(np.int64)
    np.testing.assert_array_equal([lt for lt, _ in msgs["/tf"]], t_ns)
    assert "simulation time" in meta["nscli"]["time"] and meta["nscli"]["run_id"] == doc["run_id"]


def test_mcap_tree_follows_the_urdf_joints(panda):
    """/tf is the URDF's tree (parent link -> child link), and composing it gives Pinocchio's link poses."""
    import pinocchio as pin

    from nscli.recording.data import rebuild_scenario

    d, ts, doc = panda
    _, msgs, _ = read_mcap(d / "log.mcap")
    sc = rebuild_scenario(doc)
    urdf = ET.parse(sc.robot.spec.urdf).getroot()
    joint_of = {j.find("child").get("link"): j.find("parent").get("link") for j in urdf.iter("joint")}
    k = len(ts) - 1
    tfs = {x["child_frame_id"]: x for x in msgs["/tf"][k][1]["transforms"]}
    for child, x in tfs.items():
        if child.startswith("obstacle/"):
            assert x["parent_frame_id"] == "world"
        elif child in joint_of:
            assert x["parent_frame_id"] == joint_of[child], child
        else:
            assert x["parent_frame_id"] == "world"
    assert tfs["panda_link1"]["parent_frame_id"] == "panda_link0"
    assert tfs["panda_leftfinger"]["parent_frame_id"] == "panda_hand"

    def world_pose(name):
        x = tfs[name]
        tr, r = x["translation"], x["rotation"]
        M = pin.XYZQUATToSE3(np.array([tr["x"], tr["y"], tr["z"], r["x"], r["y"], r["z"], r["w"]]))
        return M if x["parent_frame_id"] == "world" else world_pose(x["parent_frame_id"]) * M

    model = sc.robot.model
    data = model.createData()
    q = ts[[f"q.{j}" for j in sc.robot.joint_names]].to_numpy()[k]
    pin.framesForwardKinematics(model, data, q)
    for name in ("panda_link4", "panda_hand_tcp", "panda_rightfinger"):
        want = data.oMf[model.getFrameId(name)]
        got = world_pose(name)
        np.testing.assert_allclose(got.translation, want.translation, atol=1e-8)
        np.testing.assert_allclose(got.rotation, want.rotation, atol=1e-8)


def test_mcap_scene_robot_model_table_and_segment(panda):
    d, ts, doc = panda
    _, msgs, _ = read_mcap(d / "log.mcap")
    assert "<robot" in msgs["/robot_description"][0][1]["data"]
    (t0, scene), = msgs["/scene"]
    assert t0 == 0
    ents = {e["id"]: e for e in scene["entities"]}
    meshes = [e for i, e in ents.items() if i.startswith("robot/") and e["models"]]
    assert len(meshes) >= 8 and all(m["models"][0]["data"] and m["models"][0]["media_type"] for m in meshes)
    assert all(e["frame_locked"] and e["frame_id"] == i.split("/", 1)[1] for i, e in ents.items()
               if i.startswith(("robot/", "collision/")))
    assert sum(len(e["spheres"]) for i, e in ents.items() if i.startswith("collision/")) >= 10
    table = ents["obstacle/table"]
    assert table["frame_id"] == "obstacle/table"
    assert table["cubes"][0]["size"] == pytest.approx({"x": 0.6, "y": 0.8, "z": 0.05})
    seg = msgs["/scene/nearest"]
    assert len(seg) == len(ts)
    k = len(ts) - 1
    line = seg[k][1]["entities"][0]["lines"][0]
    got = [[p[a] for a in "xyz"] for p in line["points"]]
    want = [ts[[f"nearest.table_avoidance.{s}.{a}" for a in "xyz"]].to_numpy()[k] for s in ("robot", "other")]
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_moving_obstacle_moves_in_both_recordings(panda):
    from test_recording import read_rrd

    d, ts, _ = panda
    t = ts["t"].to_numpy()
    y_want = 0.1 * t / 0.3  # the linear waypoints of moving_table()
    _, msgs, _ = read_mcap(d / "log.mcap")
    y_mcap = [next(x for x in m["transforms"] if x["child_frame_id"] == "obstacle/table")["translation"]["y"]
              for _, m in msgs["/tf"]]
    np.testing.assert_allclose(y_mcap, y_want, atol=1e-9)
    ent = read_rrd(d / "recording.rrd")["/continuous/world/obstacles/table"]
    y_rrd = np.array([p[0][1] for p in ent["Transform3D:translation"]])
    np.testing.assert_allclose(y_rrd, y_want, atol=1e-6)
    assert len(y_rrd) == len(t)


def test_a_rerun_of_the_folder_without_recordings_removes_them(tmp_path):
    d = tmp_path / "slider_wall" / "continuous"
    assert invoke("run", SCEN / "slider_wall.yaml", "--out", tmp_path, "--duration", 0.2, "--rerun",
                  "--mcap").exit_code == 0
    assert (d / "recording.rrd").is_file() and (d / "log.mcap").is_file()
    old = (d / "recording.rrd").read_bytes()
    r = invoke("run", SCEN / "slider_wall.yaml", "--out", tmp_path, "--duration", 0.3)
    assert r.exit_code == 0
    assert not (d / "recording.rrd").exists() and not (d / "log.mcap").exists()
    assert "removed" in r.output and "earlier run" in r.output
    # a recording of another run put back: view refuses it, --make rebuilds it from this run
    (d / "recording.rrd").write_bytes(old)
    r = invoke("view", d, "--no-viewer")
    assert r.exit_code == 1 and "stale recording" in r.output and "--make" in r.output
    r = invoke("view", d, "--make", "--no-viewer")
    assert r.exit_code == 0, r.output
    from nscli.recording.artifacts import rrd_run_ids

    assert rrd_run_ids(d / "recording.rrd") == [json.loads((d / "metrics.json").read_text())["run_id"]]


def test_compare_without_rerun_removes_the_old_comparison(tmp_path):
    args = ("compare", SCEN / "slider_wall.yaml", "--methods", "continuous,dls", "--out", tmp_path,
            "--duration", 0.1, "--no-figure")
    assert invoke(*args, "--rerun").exit_code == 0
    assert invoke("view", tmp_path / "slider_wall", "--no-viewer").exit_code == 0
    invoke("run", SCEN / "slider_wall.yaml", "--out", tmp_path, "--duration", 0.1, "--method", "dls")
    r = invoke("view", tmp_path / "slider_wall", "--no-viewer")  # dls was run again: the comparison is stale
    assert r.exit_code == 1 and "stale" in r.output
    assert invoke(*args).exit_code == 0
    assert not (tmp_path / "slider_wall" / "comparison.rrd").exists()


def test_levels_labelled_by_level_number_under_shared_levels(tmp_path):
    """Two constraints on level 1: figures and the recording say L1, L1, L2, L3 like metrics.json."""
    from nscli.plots import plot_comparison
    from nscli.recording import RunData

    raw = yaml.safe_load((SCEN / "panda_table.yaml").read_text())
    raw["sim"]["duration"] = 0.1
    raw["world"].append({"name": "wall", "kind": "box", "size": [0.6, 0.05, 0.6], "position": [0.45, -0.25, 0.45]})
    raw["tasks"][0]["level"] = 1
    raw["tasks"].insert(1, {"name": "wall_avoidance", "kind": "collision", "level": 1, "links": ["panda_hand"],
                            "obstacles": ["wall"], "activation": {"start": 0.05, "full": 0.02},
                            "stiffness": 2000, "damping": 40})
    scen = tmp_path / "two.yaml"
    scen.write_text(yaml.safe_dump(raw))
    r = invoke("run", scen, "--out", tmp_path, "--rerun")
    assert r.exit_code == 0, r.output
    d = tmp_path / "panda_table" / "continuous"
    doc = json.loads((d / "metrics.json").read_text())
    want = {n: lv["level"] for n, lv in doc["metrics"]["levels"].items()}
    assert want == {"table_avoidance": 1, "wall_avoidance": 1, "tcp": 2, "posture": 3}
    run = RunData.from_dir(d)
    assert [lv.label for lv in run.levels] == [f"L{want[lv.name]} {lv.name}" for lv in run.levels]
    # the figures' text (SVG keeps it as text)
    import matplotlib

    matplotlib.rcParams["svg.fonttype"] = "none"
    plot_comparison([run], tmp_path / "fig")
    svg = (tmp_path / "fig" / "comparison.svg").read_text()
    assert "L1 table_avoidance: priority leak max" in svg and "L3 posture: error rms" in svg
    assert "L2 wall_avoidance" not in svg and "L4 posture" not in svg
    assert invoke("plot", d, "--only", "leak", "--out", tmp_path / "p").exit_code == 0
    svg = (tmp_path / "p" / "leak.svg").read_text()
    assert "L2 tcp" in svg and "L3 tcp" not in svg
    assert "(l&gt;2)" in svg and "(l&gt;3)" not in svg  # Σ_(l>2) under tcp (level 2), none under "L3"
    from test_recording import read_rrd

    ents = read_rrd(d / "recording.rrd")
    names = ents["/continuous/error/tcp"]["static"]["SeriesLines:names"]
    assert names == ["L2 tcp"]


def test_rerun_a_and_n_des_differ_units_deduplicated_camera_sees_the_base(panda):
    from test_recording import read_rrd

    from nscli.recording import RunData
    from nscli.recording.rerun_log import LEGEND_MAX, _units, camera

    d, _, _ = panda
    ents = read_rrd(d / "recording.rrd")
    a = ents["/continuous/activation/table_avoidance"]["static"]
    n = ents["/continuous/n_des/table_avoidance"]["static"]
    assert a["SeriesLines:names"] != n["SeriesLines:names"]
    assert a["SeriesLines:colors"] != n["SeriesLines:colors"]
    assert _units("m | rad", "rad") == "m | rad"
    run = RunData.from_dir(d)
    eye, target = camera(run)
    # the base (world origin) and the table lie in front of the eye, within the default 3D view's cone
    import numpy as np

    look = np.subtract(target, eye)
    look /= np.linalg.norm(look)
    for p in ([0.0, 0.0, 0.0], [0.45, 0.0, 0.147]):
        v = np.subtract(p, eye)
        assert np.dot(v, look) / np.linalg.norm(v) > np.cos(np.radians(30)), p
    assert LEGEND_MAX < 3 * 7  # a comparison's 21 torque series get no legend over the plot


def test_timing_setup_and_loop_apart(panda):
    _, ts, doc = panda
    tm = doc["timing"]
    assert tm["setup_time_s"] + tm["loop_time_s"] == pytest.approx(tm["wall_time_s"], rel=1e-6, abs=1e-6)
    assert tm["realtime_factor"] == pytest.approx(1e-3 / (tm["step_wall_us_median"] * 1e-6), rel=1e-9)
    assert tm["step_wall_us_median"] >= tm["step_time_us_median"]  # the whole step includes the controller


def test_compare_rows_z_max_and_both_leaks_where_they_differ():
    from nscli import comparison

    levels = {"wall": {"level": 1}, "pull": {"level": 2}}
    flats = [{"levels.wall.priority_leak_max": 17.0, "levels.wall.priority_leak_max_full": 1e-15,
              "levels.wall.z_min": 0.1, "levels.wall.z_max": 0.9,
              "levels.pull.priority_leak_max": 0.0, "levels.pull.priority_leak_max_full": 0.0},
             {"levels.wall.priority_leak_max": 42.0, "levels.wall.priority_leak_max_full": 2e-15,
              "levels.pull.priority_leak_max": 0.0, "levels.pull.priority_leak_max_full": 0.0}]
    keys = comparison.keys(flats, levels)
    assert "levels.wall.z_max" in keys and "levels.wall.z_min" in keys
    assert "levels.wall.priority_leak_max_full" in keys  # differs from the overall leak: both shown
    assert "levels.pull.priority_leak_max_full" not in keys  # equal: one row says it
    assert comparison.label("levels.wall.priority_leak_max", levels) == "L1 wall: priority_leak_max (all steps)"
    assert comparison.label("levels.wall.priority_leak_max_full", levels) == \
        "L1 wall: priority_leak_max_full (fully active)"


def test_sweep_figure_labels_units_ticks_and_title(tmp_path, monkeypatch):
    """Units on the axes, the key path in words, integer ticks for counts, no seed band with one seed,
    the symlog 0 tick a decade apart from the first decade's."""
    from matplotlib.figure import Figure

    from nscli.sweep import figures

    assert figures.metric_label("levels.wall.priority_leak_max") == "wall: priority_leak_max [units of x / s²]"
    assert figures.metric_label("torque_rate_violations") == "torque_rate_violations [count]"
    assert figures.key_label("tasks.wall.activation.n_max") == "wall activation n_max [1 / units of z]"
    ax = Figure().add_subplot()
    ax.plot([0, 1, 2, 3], [0.0, 0.13, 5.0, 20.0])
    figures._yscale(ax, [0.0, 0.13, 5.0, 20.0])
    to_px = lambda y: ax.transData.transform((0, y))[1]  # noqa: E731
    assert to_px(0.1) - to_px(0.0) == pytest.approx(to_px(1.0) - to_px(0.1), rel=1e-6)
    saved = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: saved.append((fig, path)) or path)
    r = invoke("sweep", SCEN / "slider_wall.yaml", "--grid", "tasks.wall.activation.n_max=2,5,20", "--methods",
               "continuous,discontinuous", "--duration", 0.3, "--workers", 1, "--out", tmp_path, "--name", "s")
    assert r.exit_code == 0, r.output
    fig = next(f for f, p in saved if p.name.startswith("vs_"))
    assert "band" not in fig.get_suptitle() and "one run per point" in fig.get_suptitle()
    axes = fig.get_axes()
    assert all("[" in a.get_ylabel() for a in axes if a.get_ylabel())
    assert axes[0].get_xlabel() == "wall activation n_max [1 / units of z]"
    counts = next(a for a in axes if a.get_ylabel().startswith("torque_rate_violations"))
    if counts.get_yscale() == "linear":
        assert all(float(t).is_integer() for t in counts.get_yticks())
