"""A comparison recording stores the robot's meshes once, and each method's 3D view still
draws them at that method's poses (issue 16: recordings that tell the truth).

Read back from comparison.rrd with rerun's own reader; the expectations come from outside
the writer: the mesh files the URDF names, the q of each method's timeseries.parquet and
Pinocchio's placement of the URDF's visual geometry."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from nscli.cli import main

from test_recording import SCEN, _pose, invoke

METHODS = ("continuous", "discontinuous", "dls")


def read(path: Path) -> dict:
    """entity -> {"static": {column: last row}, column: {time ns: row}}; mesh blobs as bytes."""
    from rerun.chunk import RrdReader

    out: dict = defaultdict(lambda: {"static": {}})
    for ch in RrdReader(str(path)).stream().to_chunks():
        rb = ch.to_record_batch()
        e = out[ch.entity_path]
        for name in rb.schema.names:
            if name.startswith("rerun.controls") or name == "sim_time":
                continue
            col = rb.column(name)
            if name == "Asset3D:blob":  # one mesh file per row; bytes, not a list of ints
                rows = [np.asarray(col[i].values.flatten(), dtype=np.uint8).tobytes() for i in range(len(col))]
            else:
                rows = col.to_pylist()
            if ch.is_static:
                e["static"][name] = rows[-1]
                e.setdefault("blobs", []).extend(rows if name == "Asset3D:blob" else [])
            else:
                t = [v.value for v in rb.column("sim_time").to_pylist()]
                e.setdefault(name, {}).update(zip(t, rows, strict=True))
    return dict(out)


def overrides_per_view(path: Path) -> dict[str, dict[str, str]]:
    """The default blueprint's 3D views: origin -> {entity: CoordinateFrame override}."""
    from rerun.chunk import RrdReader

    r = RrdReader(str(path))
    (bp,) = r.blueprints()
    origin: dict[str, str] = {}
    frames: dict[str, dict[str, str]] = defaultdict(dict)
    for ch in r.stream(store=bp).to_chunks():
        d = ch.to_record_batch().to_pydict()
        parts = ch.entity_path.strip("/").split("/")
        if len(parts) == 2 and parts[0] == "view" and d.get("ViewBlueprint:class_identifier", [[None]])[-1] == ["3D"]:
            origin[parts[1]] = d["ViewBlueprint:space_origin"][-1][0]
        marker = "/ViewContents/overrides/"
        if marker in ch.entity_path and d.get("CoordinateFrame:frame"):
            view = parts[1]
            ent = "/" + ch.entity_path.split(marker, 1)[1].removesuffix("/visualizers")
            frames[view][ent] = d["CoordinateFrame:frame"][-1][0]
    return {o: frames.get(v, {}) for v, o in origin.items()}


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """panda_table with the table 0.27 m higher: the avoidance is partly active from the start,
    so the three methods' joint trajectories part within 0.1 s (by 0.01-0.02 rad at 0.1-0.2 s)."""
    out = tmp_path_factory.mktemp("shared")
    raw = yaml.safe_load((SCEN / "panda_table.yaml").read_text())
    raw["world"][0]["position"][2] += 0.27
    scen = out / "near_table.yaml"
    scen.write_text(yaml.safe_dump(raw))
    r = invoke("compare", scen, "--methods", ",".join(METHODS), "--out", out, "--duration", 0.2, "--rerun",
               "--no-figure")
    assert r.exit_code == 0, r.output
    d = out / "panda_table"
    r = invoke("view", d / "continuous", "--make", "--no-viewer")  # one method's recording, for its size
    assert r.exit_code == 0, r.output
    return d, read(d / "comparison.rrd")


def _urdf_meshes(urdf: Path) -> list[tuple[str, Path]]:
    """(link, mesh file) of every <visual> mesh of the URDF, package:// resolved."""
    from nscli.robot import erd_share_dir

    out = []
    for link in ET.parse(urdf).getroot().iter("link"):
        for vis in link.iter("visual"):
            for mesh in vis.iter("mesh"):
                fn = mesh.get("filename")
                path = erd_share_dir().parent / fn.removeprefix("package://") if fn.startswith("package://") else Path(fn)
                out.append((link.get("name"), path))
    return out


def test_the_meshes_are_stored_once_for_all_methods(compared):
    """Every URDF visual mesh is in comparison.rrd exactly once (as before in one run's
    recording, not once per method), under the shared /robot_model, none under a method; the
    file is about one run's size rather than three."""
    from nscli.scenario import load_scenario

    d, ents = compared
    urdf = load_scenario(SCEN / "panda_table.yaml").robot.spec.urdf
    files = _urdf_meshes(urdf)
    assert len(files) == 11  # panda_link0..7, hand, two fingers
    blobs = {e: v["blobs"] for e, v in ents.items() if v.get("blobs")}
    assert all(e.startswith("/robot_model/panda/") for e in blobs), sorted(blobs)
    assert Counter(b for rows in blobs.values() for b in rows) == Counter(p.read_bytes() for _, p in files)
    one = (d / "continuous" / "recording.rrd").stat().st_size
    both = (d / "comparison.rrd").stat().st_size
    assert both < 1.5 * one, (both, one)  # three copies of the meshes: ~3x (25.7 vs 8.7 MB for 1 s)


def _frame_pose(ents: dict, m: str, frame: str, k: int, n: int) -> np.ndarray:
    """Pose of ``frame`` in the view root tf#/m: the recorded joint transforms (static or of step k
    of the n steps) composed."""
    edges = {}
    for ent, v in ents.items():
        if not (ent.startswith(f"/{m}/joints/") or ent == f"/{m}/tf_root"):
            continue
        if "Transform3D:child_frame" in v["static"]:
            st = v["static"]
            edges[st["Transform3D:child_frame"][0]] = (st["Transform3D:parent_frame"][0],
                                                      _pose(st["Transform3D:translation"][0], st["Transform3D:quaternion"][0]))
        else:
            assert len(v["Transform3D:translation"]) == n, ent  # one row per step
            t = sorted(v["Transform3D:translation"])[k]
            edges[v["Transform3D:child_frame"][t][0]] = (v["Transform3D:parent_frame"][t][0],
                                                        _pose(v["Transform3D:translation"][t][0],
                                                              v["Transform3D:quaternion"][t][0]))
    T = np.eye(4)
    while frame != f"tf#/{m}":
        assert frame in edges, f"{frame} is not connected to the view root of /{m}"
        frame, M = edges[frame]
        T = M @ T
    return T


def test_each_method_view_draws_the_meshes_at_its_own_poses(compared):
    """In each method's 3D view, every mesh (in the frame the viewer resolves for it: the view's
    CoordinateFrame override, else the stored one) composed with its visual origin sits where
    Pinocchio puts that URDF visual for the method's own q (timeseries.parquet), at the first,
    a middle and the last step; the methods' poses differ there, so a mix-up would show."""
    import pinocchio as pin

    from nscli.robot import _package_root
    from nscli.scenario import load_scenario

    d, ents = compared
    rm = load_scenario(SCEN / "panda_table.yaml").robot
    geom = pin.buildGeomFromUrdf(rm._full, str(rm.spec.urdf), pin.VISUAL, package_dirs=[str(_package_root())])
    if rm._lock is not None:
        _, (geom,) = pin.buildReducedModel(rm._full, [geom], *rm._lock)
    model, data, gdata = rm.model, rm.model.createData(), geom.createData()
    by_link = {(model.frames[g.parentFrame].name, Path(g.meshPath).read_bytes()): k
               for k, g in enumerate(geom.geometryObjects)}
    views = overrides_per_view(d / "comparison.rrd")
    meshes = {e: v for e, v in ents.items() if v.get("blobs")}
    qcols = [f"q.{j}" for j in rm.joint_names]
    placed: dict[tuple[str, int], dict[str, np.ndarray]] = {}
    for m in METHODS:
        ts = pd.read_parquet(d / m / "timeseries.parquet")
        over = views[f"/{m}"]
        for k in (0, len(ts) // 2, len(ts) - 1):
            pin.forwardKinematics(model, data, rm.to_pin(ts[qcols].to_numpy()[k]))
            pin.updateGeometryPlacements(model, data, geom, gdata)
            got = {}
            for e, v in meshes.items():
                st = v["static"]
                frame = over.get(e, st["CoordinateFrame:frame"][0])
                T = _frame_pose(ents, m, frame, k, len(ts))
                if "InstancePoses3D:translations" in st:  # the URDF <visual><origin>
                    T = T @ _pose(st["InstancePoses3D:translations"][0], st["InstancePoses3D:quaternions"][0])
                link = e.split("/visual_geometries/")[1].split("/")[0]
                want = gdata.oMg[by_link[(link, v["blobs"][0])]]
                np.testing.assert_allclose(T[:3, 3], want.translation, atol=2e-6, err_msg=f"{m} {e} step {k}")
                np.testing.assert_allclose(T[:3, :3], want.rotation, atol=2e-6, err_msg=f"{m} {e} step {k}")
                got[e] = T
            placed[(m, k)] = got
    k = len(ts) - 1
    for a, b in (("continuous", "discontinuous"), ("continuous", "dls"), ("discontinuous", "dls")):
        gap = max(np.abs(placed[(a, k)][e][:3, 3] - placed[(b, k)][e][:3, 3]).max() for e in meshes)
        assert gap > 1e-3, (a, b, gap)  # [m]: far above the tolerance, a method drawn at another's pose fails


def test_one_recording_of_one_robot_and_no_method_named_like_the_shared_geometry(compared, tmp_path):
    """The geometry is stored once, so write_rrd refuses the methods of two robots, and a method
    named robot_model (the shared geometry's entity); neither leaves a file behind."""
    from nscli.recording import RunData
    from nscli.recording.rerun_log import write_rrd

    d, _ = compared
    r = invoke("run", SCEN / "slider_wall.yaml", "--out", tmp_path, "--duration", 0.05)
    assert r.exit_code == 0, r.output
    panda = RunData.from_dir(d / "continuous")
    slider = RunData.from_dir(tmp_path / "slider_wall" / "continuous")
    slider.method = "dls"
    with pytest.raises(ValueError, match="one robot"):
        write_rrd([panda, slider], tmp_path / "mixed.rrd")
    other = RunData.from_dir(d / "dls")
    other.method = "robot_model"
    with pytest.raises(ValueError, match="robot_model"):
        write_rrd([panda, other], tmp_path / "named.rrd")
    assert not list(tmp_path.glob("*.rrd")) and not list(tmp_path.glob(".*.tmp"))
    # `nscli view DIR --make` on such a folder: a clear error, no recording
    import json
    import shutil

    mixed = tmp_path / "mixed" / "panda_table"
    shutil.copytree(d / "continuous", mixed / "continuous")
    shutil.copytree(tmp_path / "slider_wall" / "continuous", mixed / "dls")
    doc = json.loads((mixed / "dls" / "metrics.json").read_text())
    doc["scenario"], doc["method"] = "panda_table", "dls"
    (mixed / "dls" / "metrics.json").write_text(json.dumps(doc))
    r = CliRunner().invoke(main, ["view", str(mixed), "--make", "--no-viewer"])
    assert r.exit_code != 0 and "runs of several robots" in r.output and "Traceback" not in r.output, r.output
    assert not (mixed / "comparison.rrd").exists()
