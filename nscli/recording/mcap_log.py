"""MCAP logs (``.mcap``) of a run: JSON channels, log time = simulation time [ns].

Written after the loop from :class:`~nscli.recording.data.RunData`. Channels:

=======================  ============================  ========================================
topic                    schema                        messages
=======================  ============================  ========================================
``/joint_states``        ``foxglove.JointStates``      per step: q, q', commanded torque
``/tf``                  ``foxglove.FrameTransforms``  per step: the kinematic tree, parent link
                                                       -> child link along the URDF joints
                                                       (world -> root), and world ->
                                                       ``obstacle/<name>`` (moving ones move)
``/scene``               ``foxglove.SceneUpdate``      at t = 0: the links' URDF meshes
                                                       (embedded), the collision bodies the
                                                       distance constraints use
                                                       (``collision/<link>``; convex hulls as
                                                       triangle lists) and the obstacles
                                                       (metadata ``physical``), each locked to
                                                       its frame
``/scene/nearest``       ``foxglove.SceneUpdate``      per step (distance constraints): the
                                                       nearest-point segments, coloured by a
``/robot_description``   ``std_msgs/String``           at t = 0: the URDF text
``/torques``             ``nscli.Torques``             per step: commanded, gravity, tau_mu,
                                                       projected / unprojected torque per level;
                                                       saturated (0/1)
``/levels``              ``nscli.Levels``              per step, per level: error, leak,
                                                       leak_force, potential, kinetic, energy,
                                                       activation_min
``/activations``         ``nscli.Activations``         per step, per constraint: a, N_des, z
                                                       (distance and nearest points)
``/contact``             ``nscli.Contact``             per step (physical obstacles), per
                                                       obstacle: the plant's contact force [N]
                                                       and penetration [m]
``/metrics``             ``nscli.Metrics``             once, at the last step
``/scenario``            ``nscli.Scenario``            once, at t = 0: the resolved scenario
=======================  ============================  ========================================

The ``foxglove.*`` channels carry the official JSON schemas verbatim
(:mod:`nscli.recording.foxglove`); every field they require is written, none is null.
The ``nscli.*`` schemas list every key as required; there non-finite numbers are written
as ``null`` (JSON has no NaN). Numbers carry 10 significant digits. Messages are built
from one template per channel filled with ``%`` (several times faster than
``json.dumps`` per message). log_time = publish_time = simulation time, as the file's
``nscli`` metadata record says.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from . import foxglove as fg
from .data import RunData, obstacles_of

#: 10 significant digits (relative error <= 5e-11): 2.5x faster to format than ``repr``
NUMBER_FORMAT = "%.10g"

NUMBER = {"type": ["number", "null"]}  # nscli.* channels: non-finite values are null
ROBOT_DESCRIPTION_SCHEMA = {"title": "std_msgs/String", "type": "object",
                            "properties": {"data": {"type": "string", "description": "the robot's URDF"}},
                            "required": ["data"]}


class _Col:
    """A per-step leaf of a message: one value per step."""

    def __init__(self, values: np.ndarray, kind: str = "number") -> None:
        self.values = np.asarray(values)
        self.kind = kind


def _template(node: Any, cols: list[_Col]) -> str:
    """JSON text of ``node`` with a ``\x00`` marker where a per-step column goes (appended to ``cols``)."""
    if isinstance(node, _Col):
        cols.append(node)
        return "\x00"
    if isinstance(node, dict):
        return "{" + ",".join(json.dumps(str(k)).replace("%", "%%") + ":" + _template(v, cols)
                              for k, v in node.items()) + "}"
    if isinstance(node, (list, tuple)):
        return "[" + ",".join(_template(v, cols) for v in node) + "]"
    return json.dumps(node, allow_nan=False).replace("%", "%%")


def messages(node: Any, N: int) -> list[bytes]:
    """N JSON messages from a structure whose leaves are constants or :class:`_Col` of length N.

    Each row is formatted with one ``%`` from a float matrix: :data:`NUMBER_FORMAT` for
    numbers, ``%d`` for integers, a constant ``null`` for
    columns without any finite value; rows with other non-finite values take a slower
    path that writes them as ``null``.
    """
    cols: list[_Col] = []
    tmpl = _template(node, cols)
    if not cols:
        return [tmpl.replace("%%", "%").encode()] * N
    A = np.column_stack([np.asarray(c.values, dtype=float) for c in cols])
    finite = np.isfinite(A)
    dead = ~finite.any(axis=0)
    parts = tmpl.split("\x00")
    fast, slow, keep = [parts[0]], [parts[0]], []
    for k, c in enumerate(cols):
        if dead[k]:
            fast.append("null")
            slow.append("null")
        else:
            fast.append("%d" if c.kind == "integer" else NUMBER_FORMAT)
            slow.append("%s")
            keep.append(k)
        fast.append(parts[k + 1])
        slow.append(parts[k + 1])
    t_fast, t_slow = "".join(fast), "".join(slow)
    rows = A[:, keep].tolist()
    out = [(t_fast % tuple(row)).encode() for row in rows]
    bad = ~finite[:, keep].all(axis=1)
    if bad.any():
        ints = [cols[k].kind == "integer" for k in keep]
        for i in np.flatnonzero(bad).tolist():
            vals = tuple("null" if not np.isfinite(x) else (str(int(x)) if isint else NUMBER_FORMAT % x)
                         for x, isint in zip(rows[i], ints, strict=False))
            out[i] = (t_slow % vals).encode()
    return out


def _schema_of(node: Any) -> dict:
    if isinstance(node, _Col):
        return {"type": "integer"} if node.kind == "integer" else dict(NUMBER)  # a copy: descriptions go on it
    if isinstance(node, dict):
        return {"type": "object", "properties": {str(k): _schema_of(v) for k, v in node.items()},
                "required": [str(k) for k in node]}
    if isinstance(node, (list, tuple)):
        items = [_schema_of(v) for v in node]
        return {"type": "array", "items": items[0] if items and all(i == items[0] for i in items) else {}}
    if node is None:
        return {}
    if isinstance(node, bool):
        return {"type": "boolean"}
    if isinstance(node, (int, float)):
        return {"type": "number"}
    return {"type": "string"}


def _json_clean(x: Any) -> Any:
    """A JSON-able copy of metrics/scenario dicts (numpy scalars, NaN -> null)."""
    if isinstance(x, dict):
        return {str(k): _json_clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_clean(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _json_clean(x.tolist())
    return x


def channels(run: RunData) -> dict[str, tuple[str, str | dict, list[bytes]]]:
    """topic -> (schema name, JSON schema (its text or a dict), per-step messages) of the per-step channels."""
    N = len(run.t)
    ns = np.round(run.t * 1e9).astype(np.int64)
    stamp = {"sec": _Col(ns // 1_000_000_000, "integer"), "nsec": _Col(ns % 1_000_000_000, "integer")}
    out: dict[str, tuple[str, str | dict, list[bytes]]] = {}

    js = {"timestamp": stamp, "joints": [
        {"name": j, "position": _Col(run.q[:, k]), "velocity": _Col(run.v[:, k]), "effort": _Col(run.tau[:, k])}
        for k, j in enumerate(run.joints)]}
    out["/joint_states"] = ("foxglove.JointStates", fg.official_schema("foxglove.JointStates"), messages(js, N))

    # the kinematic tree (parent link -> child link) and every obstacle's frame (world -> obstacle/<name>)
    parents, names, pos, quat = fg.tree_transforms(run.scenario.robot, run.q)
    frames = [(parents[c], names[c], pos[:, c], quat[:, c]) for c in range(len(names))]
    for ob in obstacles_of(run.scenario):
        P, Q = fg.obstacle_poses(ob, run.t)
        frames.append((fg.WORLD_FRAME, fg.obstacle_frame(ob.name), P, Q))
    tf = {"transforms": [
        {"timestamp": stamp, "parent_frame_id": parent, "child_frame_id": child,
         "translation": {a: _Col(P[:, k]) for k, a in enumerate("xyz")},
         "rotation": {a: _Col(Q[:, k]) for k, a in enumerate("xyzw")}}
        for parent, child, P, Q in frames]}
    out["/tf"] = ("foxglove.FrameTransforms", fg.official_schema("foxglove.FrameTransforms"), messages(tf, N))

    near = run.nearest_points()
    if near:  # nearest-point segments as scene entities (non-finite steps: an invisible segment at 0)
        ents = []
        for i, p in near.items():
            ok = np.isfinite(p).all(axis=(1, 2))
            p = np.where(ok[:, None, None], p, 0.0)
            a = np.clip(np.nan_to_num(run.gate[:, i]), 0.0, 1.0)
            color = {"r": _Col(np.clip(2.0 * a, 0, 1) * 0.9), "g": _Col(np.clip(2.0 * (1 - a), 0, 1) * 0.8),
                     "b": 0.15, "a": _Col(ok.astype(float))}
            line = {"type": 0, "pose": fg.pose(), "thickness": 0.004, "scale_invariant": False,
                    "points": [{a_: _Col(p[:, s_, k]) for k, a_ in enumerate("xyz")} for s_ in (0, 1)],
                    "color": color, "colors": [], "indices": []}
            e = fg.entity(fg.WORLD_FRAME, f"nearest/{run.levels[i].name}", stamp, lines=[line])
            e["frame_locked"] = False
            ents.append(e)
        out["/scene/nearest"] = ("foxglove.SceneUpdate", fg.official_schema("foxglove.SceneUpdate"),
                                 messages({"deletions": [], "entities": ents}, N))

    def per_joint(a: np.ndarray) -> dict:
        return {j: _Col(a[:, k]) for k, j in enumerate(run.joints)}

    tq: dict[str, Any] = {"t": _Col(run.t), "commanded": per_joint(run.tau), "gravity": per_joint(run.gravity)}
    if run.tau_mu is not None:
        tq["tau_mu"] = per_joint(run.tau_mu)
    if run.saturated is not None:
        tq["saturated"] = _Col(np.asarray(run.saturated, dtype=float), "integer")
    tq["levels"] = {lv.name: {"projected": per_joint(run.tau_levels[:, lv.index]),
                              "unprojected": per_joint(run.tau_raw[:, lv.index])} for lv in run.levels}
    out["/torques"] = ("nscli.Torques", _titled("nscli.Torques", tq), messages(tq, N))

    energy = run.energy
    lvl = {"t": _Col(run.t), "levels": {lv.name: {
        "level": lv.level, "error": _Col(run.error[:, lv.index]), "leak": _Col(run.leak_acc[:, lv.index]),
        "leak_force": _Col(run.leak_force[:, lv.index]), "potential": _Col(run.potential[:, lv.index]),
        "kinetic": _Col(run.kinetic[:, lv.index]), "energy": _Col(energy[:, lv.index]),
        "activation_min": _Col(run.act_min[:, lv.index])} for lv in run.levels}}
    out["/levels"] = ("nscli.Levels", _titled("nscli.Levels", lvl), messages(lvl, N))

    if run.constraints:
        near = run.nearest_points()
        dist = run.distances()
        cons: dict[str, Any] = {}
        for lv in run.constraints:
            i = lv.index
            c: dict[str, Any] = {"level": lv.level, "activation": _Col(run.gate[:, i]), "n_des": _Col(1.0 - run.gate[:, i]),
                                 "z": _Col(run.z[:, i])}
            if i in dist:
                c["distance"] = _Col(dist[i])
            if i in near:
                p = near[i]
                c["nearest"] = {side: {a: _Col(p[:, s, k]) for k, a in enumerate("xyz")}
                                for s, side in enumerate(("robot", "other"))}
            cons[lv.name] = c
        act = {"t": _Col(run.t), "constraints": cons}
        out["/activations"] = ("nscli.Activations", _titled("nscli.Activations", act), messages(act, N))

    if run.contact_force:  # physical obstacles: what the plant measured (timeseries contact_force.*, contact_penetration.*)
        depth = run.contact_penetration or {}
        con = {"t": _Col(run.t), "obstacles": {
            name: {"force": _Col(f), "penetration": _Col(depth.get(name, np.full(N, np.nan)))}
            for name, f in run.contact_force.items()}}
        schema = _titled("nscli.Contact", con)
        for name in run.contact_force:
            node = schema["properties"]["obstacles"]["properties"][name]
            node["description"] = f"the plant's contacts between the robot and the physical obstacle {name}"
            node["properties"]["force"]["description"] = CONTACT_FORCE
            node["properties"]["penetration"]["description"] = CONTACT_PENETRATION
        schema["properties"]["t"]["description"] = "simulation time [s]"
        out["/contact"] = ("nscli.Contact", schema, messages(con, N))
    return out


CONTACT_FORCE = "sum of the normal forces the contact solver applied during the step [N]"
CONTACT_PENETRATION = "deepest penetration of the contact points after the step, max(0, -distance) [m]"


def _titled(title: str, node: Any) -> dict:
    s = _schema_of(node)
    s["title"] = title
    return s


def write_mcap(run: RunData, path: Path) -> Path:
    """Write the MCAP log of ``run`` to ``path`` (through a temporary file; atomic)."""
    from mcap.writer import CompressionType, Writer

    from .. import __version__

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    N = len(run.t)
    ns = np.round(run.t * 1e9).astype(np.int64).tolist()
    per_step = channels(run)
    from ..writing import new_temp_file

    fd, tmp = new_temp_file(path)  # O_EXCL: never through a link planted at a guessable name
    try:
        with os.fdopen(fd, "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start(profile="", library=f"nscli {__version__}")
            doc = run.doc or {}
            w.add_metadata("nscli", {"scenario": run.name, "method": run.method, "robot": run.scenario.robot.name,
                                     "joints": ",".join(run.joints), "levels": ",".join(lv.name for lv in run.levels),
                                     "run_id": str(doc.get("run_id") or ""),
                                     "time": "log_time = publish_time = simulation time [ns] since the first step "
                                             "(not wall-clock time)"})
            cids: dict[str, int] = {}
            schemas: dict[str, int] = {}

            def channel(topic: str, name: str, schema) -> None:
                if name not in schemas:
                    text = schema if isinstance(schema, str) else json.dumps(schema)
                    schemas[name] = w.register_schema(name=name, encoding="jsonschema", data=text.encode())
                cids[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=schemas[name])

            for topic, (name, schema, _) in per_step.items():
                channel(topic, name, schema)
            # at t = 0: the URDF (Foxglove's URDF layer can take it from a topic) and the scene: the robot's
            # meshes and collision bodies locked to their link frames, the obstacles locked to theirs
            channel("/robot_description", "std_msgs/String", ROBOT_DESCRIPTION_SCHEMA)
            w.add_message(channel_id=cids["/robot_description"], log_time=0, publish_time=0, sequence=0,
                          data=json.dumps({"data": fg.urdf_text(run.scenario.robot)}).encode())
            channel("/scene", "foxglove.SceneUpdate", fg.official_schema("foxglove.SceneUpdate"))
            zero = {"sec": 0, "nsec": 0}
            scene = fg.robot_entities(run.scenario, zero) + fg.obstacle_entities(run.scenario, zero)
            w.add_message(channel_id=cids["/scene"], log_time=0, publish_time=0, sequence=0,
                          data=fg.scene_update(scene))
            once = {
                "/scenario": ("nscli.Scenario", 0, {"scenario": run.name, "method": run.method,
                                                     "resolved_scenario": doc.get("resolved_scenario")}),
                "/metrics": ("nscli.Metrics", ns[-1] if ns else 0,
                             {"scenario": run.name, "method": run.method, "metrics": doc.get("metrics"),
                              "timing": doc.get("timing")}),
            }
            for topic, (name, _, payload) in once.items():
                channel(topic, name, _titled(name, _json_clean(payload)))
            w.add_message(channel_id=cids["/scenario"], log_time=0, publish_time=0, sequence=0,
                          data=json.dumps(_json_clean(once["/scenario"][2]), allow_nan=False).encode())
            # interleave per-step channels in time order (readers need not sort)
            topics = list(per_step)
            for k in range(N):
                t = ns[k]
                for topic in topics:
                    w.add_message(channel_id=cids[topic], log_time=t, publish_time=t, sequence=k,
                                  data=per_step[topic][2][k])
            t_end = once["/metrics"][1]
            w.add_message(channel_id=cids["/metrics"], log_time=t_end, publish_time=t_end, sequence=0,
                          data=json.dumps(_json_clean(once["/metrics"][2]), allow_nan=False).encode())
            w.finish()
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    return path
