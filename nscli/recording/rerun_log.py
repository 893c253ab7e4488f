"""rerun recordings (``.rrd``) of one run or of several methods of one scenario.

Written after the loop from :class:`~nscli.recording.data.RunData`, with one
``send_columns`` call per signal (never a per-step ``log``). Entity tree, one subtree per
method ``m`` (a single run is a tree of one)::

    /m/<robot>/...              URDF geometry of a single run (rerun's URDF importer, frames
                                "m/<link>"; the collision geometry is hidden in the default view)
    /robot_model/<robot>/...    a comparison's URDF geometry, stored once for all methods (the
                                meshes are most of the file) in the frames of the first method;
                                each method's 3D view draws it in its own frames "m/<link>"
                                through a blueprint override of every geometry entity's
                                CoordinateFrame
    /m/tf_root                  attaches the URDF root frame to the entity /m
    /m/joints/<joint>           Transform3D per URDF joint: fixed joints static, movable
                                joints over sim_time from the recorded q
    /m/collision_bodies/<link>/<body>   the controller's collision bodies of the collision and
                                self_collision constraints (spheres, capsules, boxes), each in
                                its link's frame (CoordinateFrame "m/<link>"), translucent orange
    /m/world/obstacles/<name>   obstacles (fixed: static; moving: Transform3D over time); virtual
                                ones translucent grey, physical ones (the plant collides with
                                them) opaque brick red, with ``physical`` as a property
    /m/world/nearest/<task>     nearest-point segment per distance constraint, coloured
                                by its activation (green 0 -> red 1)
    /m/world/target/<task>      the reference point of Cartesian position tasks (every 10 ms)
    /m/tau/cmd, /m/tau/gravity, /m/tau/mu     commanded torque etc., one scalar per joint
    /m/tau_level/<task>         projected torque of the level, one scalar per joint
    /m/activation/<task>, /m/n_des/<task>, /m/z/<task>   constraints
    /m/error/<task>, /m/leak/<task>, /m/leak_force/<task>, /m/energy/<task>
    /m/distance/<task>          true minimum distance of distance constraints
    /m/tau/saturated            1 where the applied torque was clipped at an effort limit
    /m/contact_force/<name>     summed normal force of the plant's contacts with a physical obstacle
    /m/q, /m/qd, /m/step_time_us
    /m/summary                  the metrics as a text document

Timeline: ``sim_time`` (a duration, seconds of simulated time). The default blueprint
puts the 3D view beside grouped time-series panels; a comparison has one 3D view per
method and overlays the methods in every panel.
"""

from __future__ import annotations

import colorsys
import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .data import RunData, flatten, hull_in_link, obstacles_of, recorded_bodies

if TYPE_CHECKING:
    from rerun.chunk import Chunk, LazyChunkStream

TIMELINE = "sim_time"
METHOD_HUES = {"continuous": 0.60, "discontinuous": 0.02, "dls": 0.33}
MOVABLE = ("revolute", "continuous", "prismatic")
TARGET_PERIOD = 0.01  # [s] sampling of the reference-point markers (the time series keep every step)
BODY_COLOR = [242, 140, 26, 110]  # the controller's collision bodies: translucent orange
VIRTUAL_COLOR = [150, 155, 170, 160]  # obstacles only the controller sees
PHYSICAL_COLOR = [184, 92, 56, 235]  # obstacles the plant collides with


def _rgb(h: float, light: float = 0.5, sat: float = 0.75) -> list[int]:
    r, g, b = colorsys.hls_to_rgb(h % 1.0, light, sat)
    return [int(255 * r), int(255 * g), int(255 * b), 255]


def _palette(count: int, method_index: int | None, method: str) -> list[list[int]]:
    """Distinct colours: hues around the circle (single run) or shades of the method's hue (comparison)."""
    if method_index is None:
        return [_rgb(k / max(count, 1) * 0.9 + 0.58) for k in range(count)]
    hue = METHOD_HUES.get(method, 0.13 + 0.21 * method_index)
    if count == 1:
        return [_rgb(hue)]
    return [_rgb(hue + 0.05 * (k - (count - 1) / 2), 0.32 + 0.36 * k / (count - 1)) for k in range(count)]


def activation_colors(a: np.ndarray) -> np.ndarray:
    """RGBA rows for activations in [0, 1]: green (0) -> yellow -> red (1)."""
    a = np.clip(np.nan_to_num(a, nan=0.0), 0.0, 1.0)
    r = np.clip(2.0 * a, 0.0, 1.0)
    g = np.clip(2.0 * (1.0 - a), 0.0, 1.0)
    out = np.zeros((len(a), 4), dtype=np.uint8)
    out[:, 0] = (230 * r).astype(np.uint8)
    out[:, 1] = (200 * g).astype(np.uint8)
    out[:, 2] = 40
    out[:, 3] = 255
    return out


@functools.lru_cache(maxsize=1)
def _package_path() -> str | None:
    try:
        from ..robot import erd_share_dir

        return str(erd_share_dir().parent)
    except Exception:  # example-robot-data missing: only plain paths resolve
        return None


class _Writer:
    def __init__(self, rr, rec, run: RunData, index: int | None) -> None:
        self.rr = rr
        self.rec = rec
        self.run = run
        self.m = run.method
        self.index = index  # method index in a comparison, None for a single run
        self.times = [rr.TimeColumn(TIMELINE, duration=run.t)]

    def label(self, name: str) -> str:
        return f"{self.m}: {name}" if self.index is not None else name

    def scalars(self, path: str, values: np.ndarray, names: list[str]) -> None:
        rr = self.rr
        values = np.asarray(values, dtype=float).reshape(len(self.run.t), -1)
        self.rec.send_columns(path, indexes=self.times, columns=rr.Scalars.columns(scalars=values))
        colors = _palette(len(names), self.index, self.m)
        self.rec.log(path, rr.SeriesLines(names=[self.label(n) for n in names], colors=colors), static=True)

    def level_scalar(self, group: str, values: np.ndarray, lv, prefix: str = "", light: bool = False) -> None:
        """One scalar of a level; ``prefix`` names the quantity where panels mix two (a, N_des),
        ``light`` draws it in a lighter, thinner line of the level's colour."""
        rr = self.rr
        path = f"/{self.m}/{group}/{_part(lv.name)}"
        self.rec.send_columns(path, indexes=self.times,
                              columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))
        color = _palette(len(self.run.levels), self.index, self.m)[lv.index]
        if light:
            color = [int(c + (255 - c) * 0.55) for c in color[:3]] + [255]
        self.rec.log(path, rr.SeriesLines(names=[self.label(prefix + lv.label)], colors=[color],
                                          widths=[1.0 if light else 2.0]), static=True)

    # --- 3D --------------------------------------------------------------------------

    def robot(self) -> None:
        """The method's kinematic tree: one Transform3D per URDF joint between frames "m/<link>"
        (the geometry is logged once, by :func:`_geometry`, and drawn in these frames)."""
        rr, rec, m = self.rr, self.rec, self.m
        robot = self.run.scenario.robot
        tree = _urdf_tree(robot.spec.urdf, m, f"{m}/")
        # attach the robot's root frame to the method's entity frame, so a view rooted at /m sees it
        rec.log(f"/{m}/tf_root", rr.Transform3D(translation=[0.0, 0.0, 0.0], quaternion=[0.0, 0.0, 0.0, 1.0],
                                                parent_frame=f"tf#/{m}", child_frame=f"{m}/{tree.root_link().name}"),
                static=True)
        q = self.run.q
        col = {j: q[:, k] for k, j in enumerate(self.run.joints)}
        locked = robot.spec.locked_joints
        joints = tree.joints()
        if len(q) == 0:  # diverged before the first step: the initial posture
            col = {j: np.array([v]) for j, v in zip(self.run.joints, self.run.scenario.q0, strict=False)}
        for joint in joints:
            path = f"/{m}/joints/{_part(joint.name)}"
            if joint.joint_type not in MOVABLE or len(q) == 0:
                value = float(_joint_values(joint, col, locked, joints, 1)[0]) if joint.joint_type in MOVABLE else 0.0
                rec.log(path, joint.compute_transform(value, clamp=False), static=True)
                continue
            values = _joint_values(joint, col, locked, joints, len(q))
            rec.send_columns(path, indexes=self.times,
                             columns=joint.compute_transform_columns(values.tolist(), clamp=False))

    def collision_bodies(self) -> None:
        """The bodies the collision / self_collision constraints use, each in its link's frame
        (those of a ``geometry: convex`` constraint as its hulls and URDF primitives)."""
        rr, rec, m = self.rr, self.rec, self.m
        sc = self.run.scenario
        for link, body, rel in recorded_bodies(sc):
            arch = _shape_archetype(rr, body.shape, rel, BODY_COLOR)
            if arch is None:
                continue
            path = f"/{m}/collision_bodies/{_part(link)}/{_part(body.name)}"
            rec.log(path, rr.CoordinateFrame(f"{m}/{link}"), static=True)
            rec.log(path, arch, static=True)

    def world(self) -> None:
        rr, rec, m, run = self.rr, self.rec, self.m, self.run
        for ob in obstacles_of(run.scenario):
            _log_obstacle(rr, rec, f"/{m}/world/obstacles/{_part(ob.name)}", ob, run.t, self.times)
        for i, pts in run.nearest_points().items():
            lv = run.levels[i]
            ok = np.isfinite(pts).all(axis=(1, 2))
            strips = pts[ok]
            cols = rr.LineStrips3D.columns(strips=list(strips), colors=activation_colors(run.gate[ok, i]),
                                           radii=np.full(len(strips), 0.004, dtype=np.float32))
            rec.send_columns(f"/{m}/world/nearest/{_part(lv.name)}", indexes=self.times,
                             columns=cols.partition(ok.astype(np.int32)))
        self._targets()

    def _targets(self) -> None:
        """Target markers of the tasks that have one (:meth:`Task.target_point`, e.g. the
        reference point of Cartesian position/pose tasks), one every TARGET_PERIOD."""
        import pinocchio as pin

        rr, run, sc = self.rr, self.run, self.run.scenario
        model = sc.robot.model
        data = model.createData()
        pin.framesForwardKinematics(model, data, sc.robot.to_pin(sc.q0))  # which tasks have one: ask at q0, t = 0
        tasks = [(i, t) for i, t in enumerate(sc.tasks) if t.target_point(data, 0.0) is not None]
        if not tasks:
            return
        dt = float(run.t[1] - run.t[0]) if len(run.t) > 1 else 1.0
        ks = np.arange(0, len(run.t), max(1, int(round(TARGET_PERIOD / dt))))  # a marker needs no 1 kHz
        N = len(ks)
        pos = {i: np.zeros((N, 3)) for i, _ in tasks}
        for row, k in enumerate(ks.tolist()):
            pin.framesForwardKinematics(model, data, sc.robot.to_pin(run.q[k]))
            for i, t in tasks:
                pos[i][row] = t.target_point(data, float(run.t[k]))
        times = [rr.TimeColumn(TIMELINE, duration=run.t[ks])]
        for i, t in tasks:
            color = _palette(len(run.levels), self.index, self.m)[i]
            path = f"/{self.m}/world/target/{_part(t.name)}"
            self.rec.send_columns(path, indexes=times,
                                  columns=rr.Points3D.columns(positions=pos[i]).partition(np.ones(N, dtype=np.int32)))
            self.rec.log(path, rr.Points3D.from_fields(radii=0.015, colors=[color]), static=True)

    # --- time series -----------------------------------------------------------------

    def series(self) -> None:
        run, m = self.run, self.m
        self.scalars(f"/{m}/tau/cmd", run.tau, run.joints)
        self.scalars(f"/{m}/tau/gravity", run.gravity, run.joints)
        if run.tau_mu is not None:
            self.scalars(f"/{m}/tau/mu", run.tau_mu, run.joints)
        for lv in run.levels:
            self.scalars(f"/{m}/tau_level/{_part(lv.name)}", run.tau_levels[:, lv.index], run.joints)
            i = lv.index
            self.level_scalar("error", run.error[:, i], lv)
            self.level_scalar("leak", run.leak_acc[:, i], lv)
            self.level_scalar("leak_force", run.leak_force[:, i], lv)
            self.level_scalar("energy", run.energy[:, i] if not lv.constraint else run.potential[:, i], lv)
            if lv.constraint:
                self.level_scalar("activation", run.gate[:, i], lv, "a: ")
                self.level_scalar("n_des", 1.0 - run.gate[:, i], lv, "N_des: ", light=True)
                self.level_scalar("z", run.z[:, i], lv)
        for i, d in run.distances().items():
            self.level_scalar("distance", d, run.levels[i])
        if run.saturated is not None:
            self.scalars(f"/{m}/tau/saturated", np.asarray(run.saturated, dtype=float), ["clipped at effort limit"])
        for name, f in (run.contact_force or {}).items():
            self.scalars(f"/{m}/contact_force/{_part(name)}", f, [f"contact force on {name}"])
        events = [e for e in ((run.doc or {}).get("metrics") or {}).get("events") or [] if e.get("at") is not None]
        if events:  # schedule events on the time axis: 1 inside an event's window
            win = np.zeros((len(run.t), len(events)))
            for k, e in enumerate(events):
                t0 = float(e["at"])
                t1 = t0 + max(float(e.get("over") or 0.0), float(run.t[1] - run.t[0]) if len(run.t) > 1 else 0.0)
                win[(run.t >= t0) & (run.t <= t1), k] = 1.0
            self.scalars(f"/{m}/events", win, [f"{e['kind']} {'/'.join(e.get('tasks', []))}" for e in events])
        self.scalars(f"/{m}/q", run.q, run.joints)
        self.scalars(f"/{m}/qd", run.v, run.joints)
        self.scalars(f"/{m}/step_time_us", run.step_us, ["controller step"])

    def summary(self) -> None:
        if self.run.doc is not None:
            self.rec.log(f"/{self.m}/summary", self.rr.TextDocument(_summary_markdown(self.run),
                                                                    media_type="text/markdown"), static=True)


#: entity of a comparison's robot geometry, stored once for all methods (each method's 3D view
#: draws it in the method's own frames through a blueprint override of its CoordinateFrame)
SHARED_GEOMETRY = "robot_model"


def _urdf_tree(urdf, prefix: str, frame_prefix: str):
    """rerun's URDF importer on the robot's URDF (example-robot-data ``package://`` URIs resolved)."""
    from rerun.urdf import UrdfTree

    pkg = _package_path()
    if pkg and pkg not in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        os.environ["ROS_PACKAGE_PATH"] = os.pathsep.join(p for p in (pkg, os.environ.get("ROS_PACKAGE_PATH")) if p)
    return UrdfTree.from_file_path(str(urdf), entity_path_prefix=prefix, frame_prefix=frame_prefix,
                                   static_transform_entity_path=f"/{prefix}/tf_static")


def _geometry(runs: list[RunData]) -> tuple[LazyChunkStream | list[Chunk], dict[str, str], str]:
    """The URDF geometry (visual meshes and collision shapes) as chunks, once: under /m/<robot> for a
    single run, under /robot_model/<robot> for a comparison; frames "m0/<link>" of the first method.
    Returns (chunks, {entity path: link frame it is drawn in} (a comparison's; {} for a single
    run, drawn where it is stored), the entity path of the robot)."""
    first = runs[0]
    prefix = SHARED_GEOMETRY if len(runs) > 1 else first.method
    robot = f"/{prefix}/{_part(_robot_name(first))}"
    tree = _urdf_tree(first.scenario.robot.spec.urdf, prefix, f"{first.method}/")
    # geometry only: every joint transform is logged by _Writer.robot, exactly once per method
    stream = tree.stream(include_joint_transforms=False)
    if len(runs) == 1:  # drawn where it is stored: no override to make
        return stream, {}, robot
    chunks = stream.to_chunks()
    frames: dict[str, str] = {}
    for ch in chunks:
        rb = ch.to_record_batch()
        if "CoordinateFrame:frame" in rb.schema.names:  # only this column: the others hold the meshes
            rows = [r for r in rb.column("CoordinateFrame:frame").to_pylist() if r]
            if rows:
                frames[ch.entity_path] = rows[-1][0]
    return chunks, frames, robot


def frame_overrides(frames: dict[str, str], first: str, method: str) -> dict[str, str]:
    """{geometry entity: the frame of ``method`` its link has}: the shared geometry, stored in the
    frames of method ``first``, drawn in those of ``method`` (a blueprint override per entity)."""
    head = f"{first}/"
    return {e: f"{method}/{f[len(head):]}" if f.startswith(head) else f for e, f in frames.items()}


def _part(name: str) -> str:
    """One entity path part (task and joint names may hold any character)."""
    import rerun as rr

    return rr.escape_entity_path_part(str(name))


def _robot_name(run: RunData) -> str:
    """The robot name of the URDF: the importer's entity below /m."""
    import xml.etree.ElementTree as ET

    try:
        return ET.parse(run.scenario.robot.spec.urdf).getroot().get("name") or "robot"
    except (OSError, ET.ParseError):
        return "robot"


def _joint_values(joint, col: dict, locked: dict, joints: list, N: int) -> np.ndarray:
    if joint.name in col:
        return np.asarray(col[joint.name], dtype=float)
    mimic = joint.mimic
    if mimic is not None:
        driver = next((j for j in joints if j.name == mimic.joint), None)
        if driver is not None and driver.name != joint.name:
            return mimic.multiplier * _joint_values(driver, col, locked, joints, N) + mimic.offset
    return np.full(N, float(locked.get(joint.name, 0.0)))


def _quat_z_to(d: np.ndarray) -> list[float]:
    """Quaternion (x, y, z, w) turning +z onto direction d."""
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        return [0.0, 0.0, 0.0, 1.0]
    d = d / n
    c = float(d[2])
    axis = np.cross([0.0, 0.0, 1.0], d)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return [0.0, 0.0, 0.0, 1.0] if c > 0 else [1.0, 0.0, 0.0, 0.0]
    ang = np.arctan2(s, c)
    ax = axis / s * np.sin(ang / 2)
    return [float(ax[0]), float(ax[1]), float(ax[2]), float(np.cos(ang / 2))]


def _rot_quat(R: np.ndarray) -> list[float]:
    import pinocchio as pin

    return [float(x) for x in pin.Quaternion(np.asarray(R, dtype=float)).coeffs()]


def _shape_archetype(rr, shape, rel, color: list[int]):
    """A robot body's shape (capsule, sphere = capsule with p0 == p1, box, cylinder along its z,
    mesh as the convex hull the distances use, :func:`~nscli.recording.data.hull_in_link`) posed
    by ``rel`` (pinocchio.SE3) in its link's frame; None for a kind without a drawing."""
    kind = getattr(shape, "kind", "")
    R, p = np.asarray(rel.rotation, dtype=float), np.asarray(rel.translation, dtype=float)
    if kind == "capsule":
        a0 = R @ np.asarray(shape.p0, dtype=float) + p
        a1 = R @ np.asarray(shape.p1, dtype=float) + p
        length = float(np.linalg.norm(a1 - a0))
        if length < 1e-12:
            r = float(shape.radius)
            return rr.Ellipsoids3D(centers=[a0], half_sizes=[[r, r, r]], colors=[color], fill_mode="solid")
        return rr.Capsules3D(lengths=[length], radii=[float(shape.radius)], translations=[a0],
                             quaternions=[_quat_z_to(a1 - a0)], colors=[color], fill_mode="solid")
    if kind == "box":
        return rr.Boxes3D(centers=[p], half_sizes=[list(shape.half)], quaternions=[_rot_quat(R)], colors=[color],
                          fill_mode="solid")
    if kind == "cylinder":
        r, _, hz = (float(x) for x in shape.half)
        return rr.Cylinders3D(lengths=[2.0 * hz], radii=[r], centers=[p], quaternions=[_rot_quat(R)],
                              colors=[color], fill_mode="solid")
    if kind == "mesh" and getattr(shape, "mesh", None):
        V, tri = hull_in_link(shape, rel)
        return rr.Mesh3D(vertex_positions=V, triangle_indices=tri, vertex_colors=[color] * len(V))
    return None


def _log_obstacle(rr, rec, path: str, ob, t: np.ndarray, times) -> None:
    """One obstacle (nscli.world.Obstacle: shape, R, position Reference) as a rerun primitive;
    physical ones (the plant collides with them) in another colour than virtual ones."""
    shape: Any = getattr(ob, "shape", None)  # a geometry.Shape where kind is one of those below
    kind = getattr(shape, "kind", "")
    phys = bool(getattr(ob, "physical", False))
    grey = PHYSICAL_COLOR if phys else VIRTUAL_COLOR
    if kind == "box":
        arch = rr.Boxes3D(half_sizes=[shape.half], colors=[grey], fill_mode="solid")
    elif kind == "capsule":
        p0, p1 = np.asarray(shape.p0, dtype=float), np.asarray(shape.p1, dtype=float)
        arch = rr.Capsules3D(lengths=[float(np.linalg.norm(p1 - p0))], radii=[shape.radius], translations=[p0],
                             quaternions=[_quat_z_to(p1 - p0)], colors=[grey], fill_mode="solid")
    elif kind == "cylinder":
        arch = rr.Cylinders3D(lengths=[2.0 * shape.half[2]], radii=[shape.half[0]], colors=[grey], fill_mode="solid")
    elif kind == "mesh" and getattr(shape, "mesh", None):
        mesh = str(shape.mesh)
        media = "model/vnd.collada+xml" if mesh.lower().endswith(".dae") else None
        arch = rr.Asset3D(path=mesh, media_type=media, albedo_factor=grey)
    else:
        return
    rec.log(path, arch, static=True)
    rec.log(path, rr.AnyValues(physical=[phys]), static=True)
    R = getattr(ob, "R", np.eye(3))
    moving = getattr(ob, "moving", None)
    if moving is None:  # nscli.world.Obstacle: moving when its position reference changes over the run
        from .foxglove import is_moving

        moving = is_moving(ob, t)
    if not moving:
        _, p, _ = ob.pose(0.0)
        rec.log(path, rr.Transform3D(translation=np.asarray(p, dtype=float), quaternion=_rot_quat(R)), static=True)
        return
    P = np.array([ob.pose(float(tk))[1] for tk in t], dtype=float)
    Q = np.tile(_rot_quat(R), (len(t), 1))
    rec.send_columns(path, indexes=times, columns=rr.Transform3D.columns(translation=P, quaternion=Q))


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _summary_markdown(run: RunData) -> str:
    doc = run.doc or {}
    lines = [f"# {run.name} - {run.method}", "", str(doc.get("resolved_scenario", {}).get("description", "")).strip(),
             "", "| metric | value |", "|---|---|"]
    for k, v in flatten(doc.get("metrics", {})).items():
        lines.append(f"| {k} | {_fmt(v)} |")
    return "\n".join(lines) + "\n"


# --- blueprint ---------------------------------------------------------------------------

#: a panel's legend shows when it has at most this many series (more would cover the plot)
LEGEND_MAX = 8


def _units(*groups: str) -> str:
    """' | '-joined distinct units ("m | rad" and "rad" -> "m | rad"), in first-seen order."""
    out: list[str] = []
    for g in groups:
        for u in str(g).split(" | "):
            if u and u not in out:
                out.append(u)
    return " | ".join(out)


def camera(run: RunData) -> tuple[list[float], list[float]]:
    """(eye position, look target) that frame the robot at its first posture and the obstacles."""
    from .data import link_poses

    q = run.q[:1] if len(run.q) else np.asarray(run.scenario.q0, dtype=float)[None]
    _, pos, _ = link_poses(run.scenario.robot, q)
    pts: Any = [pos[0]]  # a list of (k, 3) arrays, then their stack
    for ob in obstacles_of(run.scenario):
        try:
            pts.append(np.asarray(ob.pose(0.0)[1], dtype=float)[None])
        except Exception:  # an obstacle without a pose: not framed
            continue
    pts = np.vstack(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = 0.5 * (lo + hi)
    extent = max(float(np.max(hi - lo)), 0.5)
    eye = center + extent * np.array([1.4, -1.6, 0.9])
    return eye.tolist(), center.tolist()


def blueprint(runs: list[RunData], frames: dict[str, str], robot: str):
    """3D view(s) beside grouped time-series panels (the methods overlaid in each).

    ``frames``, ``robot``: the robot geometry's entities with their frames and its entity path, from
    :func:`_geometry`; in a comparison each method's 3D view shows that one copy in its own frames."""
    import rerun as rr
    import rerun.blueprint as rrb

    first = runs[0]
    ms = [r.method for r in runs]
    tu = first.torque_unit
    nj, nl = len(first.joints), len(first.levels)

    def ts(name: str, paths: list[str], series: int):
        """A panel; its legend (top right) only when it has few enough series not to cover the curves."""
        legend = rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=series * len(ms) <= LEGEND_MAX)
        return rrb.TimeSeriesView(name=name, origin="/", contents=paths, plot_legend=legend)

    def per_method(sub: str) -> list[str]:
        return [f"/{m}/{sub}" for m in ms]

    con = first.constraints
    overview = [ts(f"commanded torque [{tu}]", per_method("tau/cmd"), nj)]
    if con:
        overview.append(ts("constraint activation a (dark) and N_des = 1 - a (light) [-]",
                           per_method("activation/**") + per_method("n_des/**"), 2 * len(con)))
        overview.append(ts(f"activation variable z [{_units(*(lv.unit for lv in con))}]", per_method("z/**"), len(con)))
        if first.distances():
            overview.append(ts("distance (true minimum) [m]", per_method("distance/**"), len(first.distances())))
    if first.contact_force:
        overview.append(ts("contact force on physical obstacles (plant) [N]", per_method("contact_force/**"),
                           len(first.contact_force)))
    overview.append(ts(f"task error |x - x_d| [{_units(*(lv.unit for lv in first.regular))}] (constraints: z past "
                       "start)", per_method("error/**"), nl))
    overview.append(ts("priority leak |J_i M^-1 sum_{l>i} tau_l| [units of x_i / s^2]", per_method("leak/**"), nl))
    overview.append(ts("energies S_i = T_i + V_i [J]", per_method("energy/**"), nl))
    levels = [ts(f"{lv.label}: projected torque tau_{lv.level} [{tu}]", per_method(f"tau_level/{_part(lv.name)}"), nj)
              for lv in first.levels]
    levels.append(ts(f"gravity torque g(q) [{tu}]", per_method("tau/gravity"), nj))
    if first.tau_mu is not None:
        levels.append(ts(f"tau_mu (2013 eq. (22)) [{tu}]", per_method("tau/mu"), nj))
    ju = _units(*first.joint_units)
    vu = _units(*(f"{u}/s" for u in first.joint_units))
    joints = [ts(f"joint positions q [{ju}]", per_method("q"), nj), ts(f"joint velocities q' [{vu}]", per_method("qd"), nj),
              ts(f"leak force |J_i^+T sum_{{l>i}} tau_l| [{_units(*(lv.force_unit for lv in first.levels))}]",
                 per_method("leak_force/**"), nl),
              ts("controller step [us]", per_method("step_time_us"), 1)]
    if first.saturated is not None:
        joints.append(ts("torque clipped at an effort limit [0/1]", per_method("tau/saturated"), 1))
    shared = len(ms) > 1
    eye, target = camera(first)

    def view3d(m: str):
        contents = ["$origin/**", f"- /{m}/summary"]
        overrides: dict[Any, Any] | None = None  # entity path -> rr.CoordinateFrame
        if shared:  # the one copy of the geometry, drawn in this method's frames
            contents.append(f"{robot}/**")
            overrides = {e: rr.CoordinateFrame(f) for e, f in frame_overrides(frames, first.method, m).items()}
        # the URDF's collision geometry is logged too, hidden by default (nscli's own collision bodies may differ)
        contents.append(f"- {robot}/collision_geometries/**")
        return rrb.Spatial3DView(name=f"{m}: robot", origin=f"/{m}", contents=contents, overrides=overrides,
                                 eye_controls=rrb.EyeControls3D(position=eye, look_target=target, eye_up=[0, 0, 1]))

    views3d = [view3d(m) for m in ms]
    left = views3d[0] if len(views3d) == 1 else rrb.Vertical(*views3d)
    docs = [rrb.TextDocumentView(name=f"{m}: metrics", origin=f"/{m}/summary") for m in ms]
    right = rrb.Tabs(
        rrb.Grid(*overview, name="overview"),
        rrb.Grid(*levels, name="torque per level"),
        rrb.Grid(*joints, name="joints, leak force, timing"),
        *docs,
    )
    return rrb.Blueprint(rrb.Horizontal(left, right, column_shares=[2, 3]), collapse_panels=True)


# --- entry point ---------------------------------------------------------------------------

def write_rrd(runs: list[RunData], path: Path, recording_id: str | None = None) -> Path:
    """Write one recording with a subtree per run (methods must be distinct); atomic."""
    import rerun as rr

    if not runs:
        raise ValueError("no runs to record")
    ms = [r.method for r in runs]
    if len(set(ms)) != len(ms):
        raise ValueError(f"one entity tree per method: methods repeat in {ms}")
    if len(ms) > 1 and SHARED_GEOMETRY in ms:
        raise ValueError(f"a comparison keeps the robot geometry under /{SHARED_GEOMETRY}: no method may be named so")
    urdfs = {str(r.scenario.robot.spec.urdf) for r in runs}
    if len(urdfs) > 1:  # the geometry is stored once: every method must move the same robot
        raise ValueError(f"one recording holds the methods of one robot: {sorted(urdfs)}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    from .artifacts import recording_id as ids_of

    rid = recording_id or ids_of([r.doc or {} for r in runs])  # `nscli view` compares it with metrics.json
    rec = rr.RecordingStream("nscli", recording_id=rid)
    from ..writing import new_temp_file

    fd, tmp = new_temp_file(path)  # O_EXCL: never through a link planted at a guessable name
    os.close(fd)  # rerun opens it by name
    try:
        chunks, frames, robot_path = _geometry(runs)
        rec.save(str(tmp), default_blueprint=blueprint(runs, frames, robot_path))
        rec.send_recording_name(f"{runs[0].name}: {', '.join(ms)}")
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.send_chunks(chunks)  # the robot's meshes, once whatever the number of methods
        compare = len(runs) > 1
        for k, run in enumerate(runs):
            w = _Writer(rr, rec, run, k if compare else None)
            rec.log(f"/{run.method}", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            w.robot()
            w.collision_bodies()
            w.summary()
            if len(run.t):
                w.world()
                w.series()
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)
    except BaseException:
        try:
            rec.disconnect()
        finally:
            if tmp.exists():
                tmp.unlink()
        raise
    return path
