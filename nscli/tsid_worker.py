"""The TSID worker: TSID's inverse dynamics for ``method: tsid``, in TSID's own environment.

TSID's wheels are not ABI-compatible with the project's Pinocchio (issue 13, item 3), so
TSID runs in a separate Python environment (:mod:`nscli.tsid_env`) and this module is its
process: started once per run as ``<tsid python> -I tsid_worker.py``, it reads framed
messages on stdin and answers each on stdout. It imports only the standard library,
numpy, pinocchio and tsid (the latter two only in :func:`serve`), never nscli, so the
framing below is also what nscli's side imports.

**Framing**: every message is a little-endian uint32 byte count, then that many bytes.

1. nscli -> worker: the problem as JSON (plain data: URDF path, controlled and locked
   joints, gravity, dt, effort limits, the TSID tasks with their masks, gains and weights);
   worker -> nscli: JSON ``{"ok": true, "tsid": version, "pinocchio": version, ...}`` or
   ``{"error": message}``.
2. per control step, nscli -> worker: float64 ``[t, q (n), v (n), refs...]``, per task in
   the problem's order: SE3 tasks ``p_ref (3), R_ref (9, row-major), v_ref (6, world axes,
   linear then angular)``, posture tasks ``q_ref (n), v_ref (n)``, bound tasks nothing;
   worker -> nscli: float64 ``[status, tau (n), dv (n), active (one per bound task)]``
   (status: TSID's HQP status, 0 = optimal; active: 1.0 where the bound task's
   acceleration bound binds at the solution, on the joints it bounds).
3. an empty message (or end of input) ends the worker.

Anything TSID's C++ code prints on stdout is redirected to stderr, so it cannot corrupt
the replies.
"""

from __future__ import annotations

import json
import os
import struct
import sys
from typing import Any

import numpy as np

HEADER = struct.Struct("<I")
#: TSID's "no bound" is 1e10; bounds below this are the scenario's
BIG = 1e9
#: a bound counts as binding where the acceleration is this close to it (relative)
ACTIVE_TOL = 1e-9
#: floats per step of each task kind besides the (t, q, v) head: SE3 18, posture 2 n, bounds 0
SE3_REF = 18


def write_frame(stream, payload: bytes) -> None:
    stream.write(HEADER.pack(len(payload)))
    stream.write(payload)
    stream.flush()


def read_frame(stream) -> bytes | None:
    """The next message; None at end of input."""
    head = _read_exact(stream, HEADER.size)
    if head is None:
        return None
    (size,) = HEADER.unpack(head)
    body = _read_exact(stream, size) if size else b""
    if body is None:
        raise EOFError("the message ended early")
    return body


def _read_exact(stream, n: int) -> bytes | None:
    chunks = []
    got = 0
    while got < n:
        b = stream.read(n - got)
        if not b:
            if got == 0:
                return None
            raise EOFError("the message ended early")
        chunks.append(b)
        got += len(b)
    return b"".join(chunks)


def reply_size(spec: dict) -> int:
    """Floats of one step reply of ``spec`` (worker -> nscli)."""
    return 1 + 2 * len(spec["controlled"]) + sum(t["kind"] == "bounds" for t in spec["tasks"])


def step_size(spec: dict) -> int:
    """Floats of one step message of ``spec`` (nscli -> worker)."""
    n = len(spec["controlled"])
    size = 1 + 2 * n
    for task in spec["tasks"]:
        size += SE3_REF if task["kind"] == "se3" else 2 * n if task["kind"] == "posture" else 0
    return size


class Formulation:
    """TSID's InverseDynamicsFormulationAccForce of one problem (see nscli.projectors.tsid)."""

    def __init__(self, spec: dict) -> None:
        import pinocchio as pin
        import tsid

        self.pin, self.tsid = pin, tsid
        full = pin.buildModelFromUrdf(spec["urdf"])
        controlled = list(spec["controlled"])
        names = list(full.names)[1:]
        missing = [j for j in controlled if j not in names]
        if missing:
            raise ValueError(f"joints {missing} are not in {spec['urdf']}")
        locked = [j for j in names if j not in controlled]
        if locked:  # lock what nscli does not control (e.g. the Panda's fingers) where nscli locks it
            q_lock = pin.neutral(full)
            for j in locked:
                jm = full.joints[full.getJointId(j)]
                val = float(spec["locked"].get(j, 0.0))
                if jm.nq == 2:
                    q_lock[jm.idx_q:jm.idx_q + 2] = [np.cos(val), np.sin(val)]
                else:
                    q_lock[jm.idx_q] = val
            model = pin.buildReducedModel(full, [full.getJointId(j) for j in locked], q_lock)
        else:
            model = full
        if list(model.names)[1:] != controlled:
            raise ValueError(f"the reduced model's joints {list(model.names)[1:]} are not nscli's {controlled}")
        model.gravity.linear = np.asarray(spec["gravity"], dtype=float)
        self.n = model.nv
        self.nq = model.nq
        # nscli sends joint angles (one per velocity); Pinocchio's configuration of a
        # continuous joint is (cos, sin): (index in q, index in the angles, nq) per joint
        self.joints = [(int(j.idx_q), int(j.idx_v), int(j.nq)) for j in list(model.joints)[1:]]
        # the root type must be given: RobotWrapper(model, False) takes the first joint for a
        # floating base (na = nv - 6)
        self.robot = tsid.RobotWrapper(model, tsid.FIXED_BASE_SYSTEM, False)
        self.form = tsid.InverseDynamicsFormulationAccForce("nscli", self.robot, False)
        self.tasks = []  # (kind, task, TrajectorySample or None)
        self.bounded: list[tuple[Any, np.ndarray]] = []  # (bound task, the joints it bounds)
        for t in spec["tasks"]:
            self.tasks.append(self._add(t, spec))
        eff = spec.get("effort")
        if eff is not None:
            act = tsid.TaskActuationBounds("torque_limits", self.robot)
            e = np.asarray(eff, dtype=float)
            act.setBounds(-e, e)
            self.form.addActuationTask(act, 1.0, 0, 0.0)
            self.tasks.append(("actuation", act, None))
        self.solver = tsid.SolverHQuadProgFast("nscli-qp")
        self.solver.resize(self.form.nVar, self.form.nEq, self.form.nIn)
        self.out = np.zeros(1 + 2 * self.n + len(self.bounded))

    def _add(self, t: dict, spec: dict):
        tsid = self.tsid
        kind = t["kind"]
        if kind == "se3":
            task = tsid.TaskSE3Equality(t["name"], self.robot, t["frame"])
            task.useLocalFrame(False)  # errors, gains and Jacobian in world axes at the frame (LOCAL_WORLD_ALIGNED)
            task.setMask(np.asarray(t["mask"], dtype=float))
            task.setKp(np.asarray(t["kp"], dtype=float))
            task.setKd(np.asarray(t["kd"], dtype=float))
            self.form.addMotionTask(task, float(t["weight"]), 1, 0.0)
            return ("se3", task, tsid.TrajectorySample(12, 6))
        if kind == "posture":
            task = tsid.TaskJointPosture(t["name"], self.robot)
            task.setMask(np.asarray(t["mask"], dtype=float))
            task.setKp(np.asarray(t["kp"], dtype=float))
            task.setKd(np.asarray(t["kd"], dtype=float))
            self.form.addMotionTask(task, float(t["weight"]), 1, 0.0)
            return ("posture", task, tsid.TrajectorySample(self.nq, self.n))  # its reference is a configuration
        if kind == "bounds":
            task = tsid.TaskJointPosVelAccBounds(t["name"], self.robot, float(spec["dt"]), False)
            task.setPositionBounds(np.asarray(t["lower"], dtype=float), np.asarray(t["upper"], dtype=float))
            task.setAccelerationBounds(np.asarray(t["acc"], dtype=float))
            # position bounds and their viability (which uses the acceleration bound), not the
            # acceleration bound itself everywhere (nor velocity bounds)
            task.setImposeBounds(True, False, True, False)
            self.form.addMotionTask(task, 1.0, 0, 0.0)
            lo, hi = np.asarray(t["lower"], dtype=float), np.asarray(t["upper"], dtype=float)
            self.bounded.append((task, np.flatnonzero((np.abs(lo) < BIG) | (np.abs(hi) < BIG))))
            return ("bounds", task, None)
        raise ValueError(f"unknown task kind {kind!r}")

    def configuration(self, angles: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration of the joint angles (continuous joints as cos, sin)."""
        if self.nq == self.n:
            return angles.copy()
        q = np.empty(self.nq)
        for iq, iv, nq in self.joints:
            if nq == 2:
                q[iq], q[iq + 1] = np.cos(angles[iv]), np.sin(angles[iv])
            else:
                q[iq] = angles[iv]
        return q

    def step(self, x: np.ndarray) -> np.ndarray:
        pin = self.pin
        n = self.n
        t = float(x[0])
        q = x[1:1 + n]
        v = x[1 + n:1 + 2 * n]
        k = 1 + 2 * n
        zeros6 = np.zeros(6)
        for kind, task, sample in self.tasks:
            if kind == "se3":
                p, R, vref = x[k:k + 3], x[k + 3:k + 12].reshape(3, 3), x[k + 12:k + 18]
                sample.value(pin.SE3(R.copy(), p.copy()))
                sample.derivative(vref.copy())
                sample.second_derivative(zeros6)  # nscli's compliances have no acceleration feedforward
                task.setReference(sample)
                k += SE3_REF
            elif kind == "posture":  # TSID's error is Pinocchio's difference: the short way round a continuous joint
                sample.value(self.configuration(x[k:k + n]))
                sample.derivative(x[k + n:k + 2 * n].copy())
                sample.second_derivative(np.zeros(n))
                task.setReference(sample)
                k += 2 * n
        data = self.form.computeProblemData(t, self.configuration(q), v.copy())
        sol = self.solver.solve(data)
        out = self.out
        out[0] = float(sol.status)
        out[1:1 + n] = self.form.getActuatorForces(sol)
        dv = self.form.getAccelerations(sol)
        out[1 + n:1 + 2 * n] = dv
        for k, (task, js) in enumerate(self.bounded):
            c = task.getConstraint()  # the acceleration bounds of this step
            lb, ub = c.lowerBound[js], c.upperBound[js]
            tol = ACTIVE_TOL * (1.0 + np.maximum(np.abs(lb), np.abs(ub)))
            out[1 + 2 * n + k] = float(np.any((dv[js] <= lb + tol) | (dv[js] >= ub - tol)))
        return out


def versions() -> dict:
    """Versions of this environment (imports tsid: fails where it cannot be imported)."""
    from importlib import metadata

    import pinocchio as pin
    import tsid  # noqa: F401

    return {"tsid": metadata.version("tsid"), "pinocchio": pin.__version__, "numpy": np.__version__,
            "python": sys.version.split()[0]}


def serve(inp, out) -> None:
    """Answer messages on ``inp`` (binary) on ``out`` until an empty message or end of input."""
    raw = read_frame(inp)
    if raw is None:
        return
    try:
        spec = json.loads(raw)
        form = Formulation(spec)
        size = step_size(spec)
        write_frame(out, json.dumps({"ok": True, **versions(), "nv": form.n}).encode())
    except Exception as exc:  # the problem could not be built: say why, then end
        write_frame(out, json.dumps({"error": f"{type(exc).__name__}: {exc}"}).encode())
        return
    while True:
        raw = read_frame(inp)
        if not raw:
            return
        x = np.frombuffer(raw, dtype="<f8")
        if x.size != size:
            raise ValueError(f"step message of {x.size} floats, expected {size}")
        write_frame(out, form.step(x).astype("<f8").tobytes())


def main() -> None:
    if "--versions" in sys.argv:  # nscli tsid setup's check of a new environment
        print(json.dumps(versions()))
        return
    out = os.fdopen(os.dup(1), "wb", buffering=0)
    os.dup2(2, 1)  # C++ prints on stdout would corrupt the replies: send them to stderr
    serve(sys.stdin.buffer, out)


if __name__ == "__main__":
    main()
