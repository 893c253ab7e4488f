"""MCAP logs (``.mcap``) of a run: JSON-schema channels, log time = simulation time [ns].

Written after the loop from :class:`~nscli.recording.data.RunData`. Channels:

=====================  ==========================  ==========================================
topic                  schema                      one message
=====================  ==========================  ==========================================
``/joint_states``      ``foxglove.JointStates``    per step: q, q', commanded torque per joint
``/tf``                ``foxglove.FrameTransforms`` per step: world -> every link (Pinocchio FK)
``/torques``           ``nscli.Torques``           per step: commanded, gravity, tau_mu, and
                                                   the projected / unprojected torque per
                                                   level; saturated (0/1)
``/levels``            ``nscli.Levels``            per step, per level: error, leak, leak_force,
                                                   potential, kinetic, energy, activation_min
``/activations``       ``nscli.Activations``       per step, per constraint: a, N_des, z (and
                                                   distance and nearest points of distance
                                                   constraints)
``/metrics``           ``nscli.Metrics``           once, at the last step: metrics and timing
``/scenario``          ``nscli.Scenario``          once, at t = 0: the resolved scenario
=====================  ==========================  ==========================================

Foxglove recognises the two ``foxglove.*`` schemas by name; its Plot panel plots any
numeric path (``/levels.tcp.error``, ``/torques.commanded.j1``). Non-finite numbers are
written as ``null`` (JSON has no NaN); numbers carry 10 significant digits. Messages are
built from one template per channel filled with ``%`` (several times faster than
``json.dumps`` per message).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .data import RunData, link_poses

WORLD_FRAME = "world"
#: 10 significant digits (relative error <= 5e-11): 2.5x faster to format than ``repr``
NUMBER_FORMAT = "%.10g"

NUMBER = {"type": ["number", "null"]}
TIME = {"type": "object", "title": "time",
        "properties": {"sec": {"type": "integer", "minimum": 0},
                       "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}

JOINT_STATES_SCHEMA = {
    "title": "foxglove.JointStates", "description": "The state of a set of joints at a given time",
    "type": "object",
    "properties": {
        "timestamp": TIME,
        "joints": {"type": "array", "items": {
            "title": "foxglove.JointState", "type": "object",
            "properties": {"name": {"type": "string"}, "position": NUMBER, "velocity": NUMBER, "effort": NUMBER}}},
    },
}
FRAME_TRANSFORMS_SCHEMA = {
    "title": "foxglove.FrameTransforms", "description": "An array of FrameTransform messages", "type": "object",
    "properties": {"transforms": {"type": "array", "items": {
        "title": "foxglove.FrameTransform", "type": "object",
        "properties": {
            "timestamp": TIME, "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
            "translation": {"title": "foxglove.Vector3", "type": "object",
                            "properties": {k: {"type": "number"} for k in "xyz"}},
            "rotation": {"title": "foxglove.Quaternion", "type": "object",
                         "properties": {k: {"type": "number"} for k in "xyzw"}},
        }}}},
}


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
        return {"type": "integer"} if node.kind == "integer" else NUMBER
    if isinstance(node, dict):
        return {"type": "object", "properties": {str(k): _schema_of(v) for k, v in node.items()}}
    if isinstance(node, (list, tuple)):
        return {"type": "array", "items": _schema_of(node[0]) if node else {}}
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


def channels(run: RunData) -> dict[str, tuple[str, dict, list[bytes]]]:
    """topic -> (schema name, JSON schema, per-step messages) of the per-step channels."""
    N = len(run.t)
    ns = np.round(run.t * 1e9).astype(np.int64)
    stamp = {"sec": _Col(ns // 1_000_000_000, "integer"), "nsec": _Col(ns % 1_000_000_000, "integer")}
    out: dict[str, tuple[str, dict, list[bytes]]] = {}

    js = {"timestamp": stamp, "joints": [
        {"name": j, "position": _Col(run.q[:, k]), "velocity": _Col(run.v[:, k]), "effort": _Col(run.tau[:, k])}
        for k, j in enumerate(run.joints)]}
    out["/joint_states"] = ("foxglove.JointStates", JOINT_STATES_SCHEMA, messages(js, N))

    names, pos, quat = link_poses(run.scenario.robot, run.q)
    tf = {"transforms": [
        {"timestamp": stamp, "parent_frame_id": WORLD_FRAME, "child_frame_id": name,
         "translation": {a: _Col(pos[:, c, k]) for k, a in enumerate("xyz")},
         "rotation": {a: _Col(quat[:, c, k]) for k, a in enumerate("xyzw")}}
        for c, name in enumerate(names)]}
    out["/tf"] = ("foxglove.FrameTransforms", FRAME_TRANSFORMS_SCHEMA, messages(tf, N))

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
        "level": lv.index + 1, "error": _Col(run.error[:, lv.index]), "leak": _Col(run.leak_acc[:, lv.index]),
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
            c: dict[str, Any] = {"level": i + 1, "activation": _Col(run.gate[:, i]), "n_des": _Col(1.0 - run.gate[:, i]),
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
    return out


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
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    N = len(run.t)
    ns = np.round(run.t * 1e9).astype(np.int64).tolist()
    per_step = channels(run)
    try:
        with open(tmp, "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start(profile="", library=f"nscli {__version__}")
            w.add_metadata("nscli", {"scenario": run.name, "method": run.method, "robot": run.scenario.robot.name,
                                     "joints": ",".join(run.joints), "levels": ",".join(lv.name for lv in run.levels),
                                     "time": "log_time = simulation time [ns]"})
            cids: dict[str, int] = {}
            for topic, (name, schema, _) in per_step.items():
                sid = w.register_schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode())
                cids[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            doc = run.doc or {}
            once = {
                "/scenario": ("nscli.Scenario", 0, {"scenario": run.name, "method": run.method,
                                                     "resolved_scenario": doc.get("resolved_scenario")}),
                "/metrics": ("nscli.Metrics", ns[-1] if ns else 0,
                             {"scenario": run.name, "method": run.method, "metrics": doc.get("metrics"),
                              "timing": doc.get("timing")}),
            }
            for topic, (name, _, payload) in once.items():
                payload = _json_clean(payload)
                sid = w.register_schema(name=name, encoding="jsonschema",
                                        data=json.dumps(_titled(name, payload)).encode())
                cids[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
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
