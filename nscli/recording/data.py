"""What the exporters read: one run's time series with the names and units of its levels.

:class:`RunData` is built either from a finished :class:`~nscli.runner.RunResult` (right
after the loop, no copies) or from a run folder (``metrics.json`` + ``timeseries.parquet``,
the scenario rebuilt from ``resolved_scenario``). The rerun and MCAP exporters and the
figures all read it, so they show the same numbers as ``timeseries.parquet``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..activation import Activation
from ..errors import NscliError
from ..metrics import flatten  # noqa: F401 - re-exported for plots and recordings

if TYPE_CHECKING:
    from ..bodies import Body


@dataclass(frozen=True)
class Level:
    """One level of the stack as the exporters see it."""

    index: int  # 0-based position in the stack (level index + 1 in the papers)
    name: str
    kind: str
    constraint: bool
    activation: Activation | None
    unit: str  # of x_i or z (error, z)
    force_unit: str  # of F_i (leak_force)
    number: int = 0  # priority level (1 = highest); tasks with `level: N` share one (0: index + 1)

    @property
    def level(self) -> int:
        """The priority level as the run table and metrics.json number it (shared levels repeat)."""
        return self.number or self.index + 1

    @property
    def label(self) -> str:
        return f"L{self.level} {self.name}"


@dataclass
class RunData:
    """Time series of one run, step index first; see :class:`nscli.runner.Series`."""

    scenario: Any  # nscli.scenario.Scenario
    name: str
    method: str
    joints: list[str]
    joint_units: list[str]  # "rad" | "m" per joint
    levels: list[Level]
    t: np.ndarray  # (N,) [s]
    q: np.ndarray  # (N, n)
    v: np.ndarray  # (N, n)
    tau: np.ndarray  # (N, n) commanded
    gravity: np.ndarray  # (N, n)
    tau_mu: np.ndarray | None  # (N, n), only with coriolis_compensation
    tau_levels: np.ndarray  # (N, r, n) projected
    tau_raw: np.ndarray  # (N, r, n) J_i^T F_i
    error: np.ndarray  # (N, r)
    potential: np.ndarray  # (N, r)
    kinetic: np.ndarray  # (N, r)
    gate: np.ndarray  # (N, r) constraint activation (1 for regular levels)
    act_min: np.ndarray  # (N, r)
    z: np.ndarray  # (N, r) (nan: regular level)
    leak_acc: np.ndarray  # (N, r)
    leak_force: np.ndarray  # (N, r)
    step_us: np.ndarray  # (N,)
    points: np.ndarray | None = None  # (N, r, 2, 3) nearest points [robot, other] of distance constraints
    distance: np.ndarray | None = None  # (N, r) true minimum distance of distance constraints (nan otherwise)
    saturated: np.ndarray | None = None  # (N,) the applied torque was clipped at an effort limit
    contact_force: dict[str, np.ndarray] | None = None  # physical obstacle -> (N,) summed normal force [N]
    contact_penetration: dict[str, np.ndarray] | None = None  # physical obstacle -> (N,) deepest penetration [m]
    doc: dict | None = None  # metrics.json when known
    wall_s: float | None = None

    @property
    def energy(self) -> np.ndarray:
        """S_i = kinetic + potential (nan where the kinetic energy is not defined), (N, r)."""
        return self.kinetic + self.potential

    @property
    def torque_unit(self) -> str:
        units = {"m": "N", "rad": "Nm"}
        found = sorted({units[u] for u in self.joint_units}, reverse=True)
        return " | ".join(found) or "Nm"

    @property
    def constraints(self) -> list[Level]:
        return [lv for lv in self.levels if lv.constraint]

    @property
    def regular(self) -> list[Level]:
        return [lv for lv in self.levels if not lv.constraint]

    def distances(self) -> dict[int, np.ndarray]:
        """Level index -> (N,) true minimum distance, for levels with any finite value."""
        d = self.distance
        if d is None or np.ndim(d) != 2 or np.shape(d)[1] != len(self.levels):
            return {}
        return {i: d[:, i] for i in range(d.shape[1]) if np.isfinite(d[:, i]).any()}

    def nearest_points(self) -> dict[int, np.ndarray]:
        """Level index -> (N, 2, 3) nearest points, for levels with any finite data."""
        p = self.points
        if p is None:
            return {}
        p = np.asarray(p, dtype=float)
        if p.ndim != 4 or p.shape[1] != len(self.levels) or p.shape[2:] != (2, 3):
            return {}
        return {i: p[:, i] for i in range(p.shape[1]) if np.isfinite(p[:, i]).any()}

    # --- construction ----------------------------------------------------------------

    @classmethod
    def from_result(cls, res, doc: dict | None = None) -> RunData:
        """From a finished run (arrays are shared, not copied)."""
        sc = res.scenario
        s = res.series
        return cls(
            scenario=sc, name=sc.name, method=sc.method, joints=list(sc.robot.joint_names),
            joint_units=joint_units(sc.robot), levels=levels_of(sc),
            t=s.t, q=s.q, v=s.v, tau=s.tau, gravity=s.gravity,
            tau_mu=s.tau_mu if sc.controller.coriolis_compensation else None,
            tau_levels=s.tau_levels, tau_raw=s.tau_raw, error=s.error, potential=s.potential, kinetic=s.kinetic,
            gate=s.gate, act_min=s.act_min, z=s.z, leak_acc=s.leak_acc, leak_force=s.leak_force,
            step_us=s.step_ns / 1e3, points=getattr(s, "points", None), distance=getattr(s, "distance", None),
            saturated=getattr(s, "saturated", None), contact_force=_contacts(sc, getattr(s, "contact_force", None)),
            contact_penetration=_contacts(sc, getattr(s, "contact_depth", None)),
            doc=doc, wall_s=res.wall_s,
        )

    @classmethod
    def from_dir(cls, run_dir: Path) -> RunData:
        """From a run folder written by ``nscli run`` (metrics.json + timeseries.parquet)."""
        import pandas as pd

        run_dir = Path(run_dir)
        mpath, tpath = run_dir / "metrics.json", run_dir / "timeseries.parquet"
        for p in (mpath, tpath):
            if not p.is_file():
                raise NscliError(f"{run_dir}: not a run folder (no {p.name}); give a folder OUT/<scenario>/<method> "
                                 "written by `nscli run`")
        try:
            doc = json.loads(mpath.read_text())
            df = pd.read_parquet(tpath)
        except (OSError, ValueError) as exc:
            raise NscliError(f"{run_dir}: cannot read the run: {exc}") from exc
        sc = rebuild_scenario(doc, run_dir)
        joints = list(sc.robot.joint_names)
        r, n, N = len(sc.tasks), len(joints), len(df)

        def cols(fmt: str, names: list[str], fill: float = 0.0) -> np.ndarray:
            out = np.full((N, len(names)), fill)
            for k, nm in enumerate(names):
                c = fmt.format(nm)
                if c in df:
                    out[:, k] = df[c].to_numpy(dtype=float)
            return out

        tasks = [t.name for t in sc.tasks]
        tl = np.zeros((N, r, n))
        tr = np.zeros((N, r, n))
        for i, tn in enumerate(tasks):
            tl[:, i] = cols(f"tau_level.{tn}.{{}}", joints)
            tr[:, i] = cols(f"tau_unprojected.{tn}.{{}}", joints)
        has_mu = any(f"tau_mu.{j}" in df for j in joints)
        points = np.full((N, r, 2, 3), np.nan)
        for i, tn in enumerate(tasks):
            for w, side in enumerate(("robot", "other")):
                points[:, i, w] = cols(f"nearest.{tn}.{side}.{{}}", ["x", "y", "z"], np.nan)
        return cls(
            scenario=sc, name=doc.get("scenario", sc.name), method=doc.get("method", sc.method), joints=joints,
            joint_units=joint_units(sc.robot), levels=levels_of(sc),
            t=df["t"].to_numpy(dtype=float), q=cols("q.{}", joints), v=cols("qd.{}", joints),
            tau=cols("tau.{}", joints), gravity=cols("tau_gravity.{}", joints),
            tau_mu=cols("tau_mu.{}", joints) if has_mu else None, tau_levels=tl, tau_raw=tr,
            error=cols("error.{}", tasks), potential=cols("potential.{}", tasks),
            kinetic=cols("kinetic.{}", tasks, np.nan), gate=cols("activation.{}", tasks, 1.0),
            act_min=cols("activation_min.{}", tasks, 1.0), z=cols("z.{}", tasks, np.nan),
            leak_acc=cols("leak.{}", tasks), leak_force=cols("leak_force.{}", tasks),
            step_us=df["step_time_us"].to_numpy(dtype=float) if "step_time_us" in df else np.zeros(N),
            points=points, distance=cols("distance.{}", tasks, np.nan),
            saturated=df["saturated"].to_numpy(dtype=bool) if "saturated" in df else None,
            contact_force=_contact_columns(df, sc, "contact_force"),
            contact_penetration=_contact_columns(df, sc, "contact_penetration"),
            doc=doc,
        )


def _contact_columns(df, sc, prefix: str) -> dict[str, np.ndarray] | None:
    """Physical obstacle -> its ``<prefix>.<name>`` column of timeseries.parquet (None without any)."""
    return {ob.name: df[f"{prefix}.{ob.name}"].to_numpy(dtype=float) for ob in obstacles_of(sc)
            if getattr(ob, "physical", False) and f"{prefix}.{ob.name}" in df} or None


def _contacts(sc, force) -> dict[str, np.ndarray] | None:
    """Physical obstacle -> its column of Series.contact_force or .contact_depth (None without
    physical obstacles)."""
    from ..world import physical

    phys = physical(list(getattr(sc, "world", None) or []))
    if not phys or force is None or np.ndim(force) != 2 or np.shape(force)[1] != len(phys):
        return None
    return {ob.name: force[:, i] for i, ob in enumerate(phys)}


def constraint_bodies(sc) -> list:
    """The bodies the scenario's distance constraints use (their ``bodies`` and ``pairs``),
    once each in the order met: the robot's primitives, or the URDF geometry (meshes as
    hulls) of a ``geometry: convex`` constraint."""
    out, seen = [], set()
    for task in sc.tasks:
        group = list(getattr(task, "bodies", None) or [])
        for pair in getattr(task, "pairs", None) or []:
            group += list(pair)
        for b in group:
            if id(b) not in seen:
                seen.add(id(b))
                out.append(b)
    return out


def body_placements(robot, bodies=None) -> list[tuple[str, Body, Any]]:
    """(link, body, pose of the body's shape frame in the link's frame, a pinocchio.SE3) of every
    collision body of the controller (:attr:`nscli.robot.RobotModel.bodies`), or of ``bodies``.

    A body's placement is given in its joint's frame; the link's frame is the URDF link the
    viewers attach geometry to (the same joint carries both, so the pose is constant)."""
    import pinocchio as pin

    m = robot.model
    out = []
    for body in (getattr(robot, "bodies", []) or []) if bodies is None else bodies:
        fr = m.frames[m.getFrameId(body.link)]
        rel = pin.SE3(fr.placement).inverse() * pin.SE3(body.R, body.t) if fr.parentJoint == body.joint \
            else pin.SE3(body.R, body.t)
        out.append((body.link, body, rel))
    return out


def recorded_bodies(sc: Any) -> list[tuple[str, Body, Any]]:
    """What both recordings draw of the robot's collision geometry: :func:`body_placements` of
    the :func:`constraint_bodies` (none without distance constraints)."""
    return body_placements(sc.robot, constraint_bodies(sc))


def hull_in_link(shape, rel) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (k, 3) in the link's frame and triangles (m, 3, vertex indices) of a mesh
    body's convex hull, the one its distances use (coal's, :func:`nscli.geometry.mesh_hull`),
    placed by ``rel`` (the body's pose in the link's frame, from :func:`body_placements`)."""
    from ..geometry import load_mesh_hull

    V, T = load_mesh_hull(shape.mesh, getattr(shape, "scale", (1.0, 1.0, 1.0)))
    R, p = np.asarray(rel.rotation, dtype=float), np.asarray(rel.translation, dtype=float)
    return V @ R.T + p, np.asarray(T, dtype=np.int64)


def rebuild_scenario(doc: dict, where: Path | None = None):
    """The :class:`~nscli.scenario.Scenario` of a metrics.json (``resolved_scenario``)."""
    from ..scenario import load_dict

    raw = doc.get("resolved_scenario")
    if not isinstance(raw, dict):
        raise NscliError(f"{where or 'metrics.json'}: no resolved_scenario to rebuild the scenario from")
    name = f"{where}/metrics.json:resolved_scenario" if where else "metrics.json:resolved_scenario"
    return load_dict(raw, name, None)


def joint_units(robot) -> list[str]:
    """'m' for prismatic joints, 'rad' otherwise, in the order of ``robot.joint_names``."""
    m = robot.model
    out = []
    for j in range(1, m.njoints):
        short = m.joints[j].shortname()
        out.append("m" if short.startswith("JointModelP") else "rad")
    return out


def levels_of(sc) -> list[Level]:
    """The levels of ``sc`` with the units their kinds declare (Task.units: of x or z, of F)."""
    numbers = list(getattr(sc, "levels", None) or [])
    out = []
    for i, task in enumerate(sc.tasks):
        kind = getattr(task, "kind", "") or type(task).__name__
        unit, force = task.units(sc.robot)
        number = int(numbers[i]) if i < len(numbers) else i + 1
        out.append(Level(i, task.name, kind, task.is_constraint, task.activation, unit, force, number))
    return out


def link_poses(robot, q: np.ndarray) -> tuple[list[str], np.ndarray, np.ndarray]:
    """World poses of every link (BODY frame) of ``robot`` along q (N, n).

    Returns names, positions (N, L, 3) [m] and quaternions (N, L, 4) as x, y, z, w.
    """
    import pinocchio as pin

    m = robot.model
    data = m.createData()
    fids = [k for k, f in enumerate(m.frames) if f.type == pin.FrameType.BODY]
    names = [m.frames[k].name for k in fids]
    N, L = len(q), len(fids)
    pos = np.zeros((N, L, 3))
    rot = np.zeros((N, L, 3, 3))
    for k in range(N):
        pin.framesForwardKinematics(m, data, robot.to_pin(q[k]))
        oMf = data.oMf
        for c, fid in enumerate(fids):
            M = oMf[fid]
            pos[k, c] = M.translation
            rot[k, c] = M.rotation
    return names, pos, quaternions(rot)


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w), w >= 0, of rotation matrices (..., 3, 3) (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    tr = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    cand = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    pick = np.argmax(cand, axis=1)
    q = np.zeros((len(R), 4))
    for case in range(4):
        sel = pick == case
        if not sel.any():
            continue
        r = R[sel]
        if case == 0:
            s = 2.0 * np.sqrt(1.0 + tr[sel])
            q[sel] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s,
                               (r[:, 1, 0] - r[:, 0, 1]) / s, 0.25 * s], axis=1)
        else:
            i = case - 1
            j, k = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(1.0 + r[:, i, i] - r[:, j, j] - r[:, k, k])
            v = np.zeros((len(r), 4))
            v[:, i] = 0.25 * s
            v[:, j] = (r[:, j, i] + r[:, i, j]) / s
            v[:, k] = (r[:, k, i] + r[:, i, k]) / s
            v[:, 3] = (r[:, k, j] - r[:, j, k]) / s
            q[sel] = v
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
    return q.reshape(*shape, 4)


def obstacles_of(sc) -> list:
    """World obstacles of a scenario: ``sc.world``/``sc.obstacles`` if present, else those of its tasks."""
    found: list = []
    world = getattr(sc, "world", None)
    for src in (getattr(world, "obstacles", world if isinstance(world, (list, tuple)) else None),
                getattr(sc, "obstacles", None)):
        found += list(src or [])
    for task in sc.tasks:
        found += list(getattr(task, "obstacles", None) or [])
    out, seen = [], set()
    for ob in found:
        key = getattr(ob, "name", id(ob))
        if key not in seen:
            seen.add(key)
            out.append(ob)
    return out
