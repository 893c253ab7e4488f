"""The simulated robot: PyBullet in DIRECT mode under pure torque control.

PyBullet is made to integrate the plant Pinocchio models (see docs/dependencies): no
link or joint damping, massless links without ``<inertial>`` (PyBullet would give them
1 kg), inertia from the URDF, no velocity clamp, and locked joints held by position
constraints. The one-step acceleration is tested against ``pin.aba``.

Physical obstacles (``physical: true``, :mod:`nscli.world`) become static PyBullet bodies
of the same shape at the same pose (moving ones are moved to their pose, with their
velocity, before every step); the robot is then loaded with its URDF collision geometry (no self collision:
PyBullet collides the links of one body only with ``URDF_USE_SELF_COLLISION``, which is
not given) and :meth:`Plant.contacts` reads the contact solver's normal forces.
"""

from __future__ import annotations

import ctypes
import os
import tempfile
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .robot import RobotModel, erd_share_dir


@contextmanager
def _quiet_fd1():
    """PyBullet prints C-level banners (fd 1 and 2); keep the CLI output clean."""
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            try:
                yield
            finally:
                _flush_c_stdout()
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


def _flush_c_stdout() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _links_without_inertial(root: ET.Element) -> set[str]:
    return {ln.get("name", "") for ln in root.iter("link") if ln.find("inertial") is None}


class _Clients:
    """PyBullet DIRECT clients of this process, kept for the next plant (a connect costs
    ~15 ms; ``resetSimulation`` on a kept one ~1 ms and leaves nothing of the last run)."""

    def __init__(self) -> None:
        self.free: list[int] = []

    def acquire(self, p) -> int:
        if self.free:
            cid = self.free.pop()
            if p.isConnected(physicsClientId=cid):
                p.resetSimulation(physicsClientId=cid)
                return cid
        with _quiet_fd1():
            return p.connect(p.DIRECT)

    def release(self, p, cid: int) -> None:
        if p.isConnected(physicsClientId=cid):
            p.resetSimulation(physicsClientId=cid)  # drop the robot now, not at the next acquire
            self.free.append(cid)


_CLIENTS = _Clients()


#: a link may start at most this deep inside a physical obstacle [m]: the contact solver
#: pushes a start overlap out in the first steps with a force ~ depth / dt^2 (a 1 kg body
#: 10 mm deep: 800 N; a UR5 upper arm 21 mm deep: 2e9 N), which no method caused
START_OVERLAP_TOL = 1e-4


def start_overlaps(robot: RobotModel, q0: np.ndarray, obstacles: tuple) -> list[tuple[int, str, float]]:
    """:meth:`Plant.overlaps` of the robot at q0 and the physical ``obstacles`` at t = 0."""
    with Plant(robot, 1e-3, (0.0, 0.0, 0.0), q0, obstacles=obstacles) as pl:
        return pl.overlaps()


class PlantURDF(NamedTuple):
    path: Path  # the file PyBullet loads
    massless: frozenset[str]  # links without <inertial> (PyBullet would give them 1 kg)


class _URDFs:
    """The plant's URDF per robot, written once per process into a temporary folder."""

    def __init__(self) -> None:
        self.made: dict[tuple, PlantURDF] = {}
        self._tmp: tempfile.TemporaryDirectory | None = None

    def get(self, robot: RobotModel, geometry: bool) -> PlantURDF:
        src = robot.spec.urdf
        locked = tuple(sorted(robot.spec.locked_joints.items()))
        key = (str(src), src.stat().st_mtime_ns, locked, geometry)
        out = self.made.get(key)
        if out is None:
            if self._tmp is None:
                self._tmp = tempfile.TemporaryDirectory(prefix="nscli-urdf-")
                _remove_at_process_exit(self._tmp)
            folder = Path(tempfile.mkdtemp(dir=self._tmp.name))
            out = self.made[key] = plant_urdf(src, robot.spec.locked_joints, folder, geometry)
        return out


def _remove_at_process_exit(tmp: tempfile.TemporaryDirectory) -> None:
    """A multiprocessing child (a pool worker) ends with os._exit, which skips the atexit
    clean-up of ``tmp``; multiprocessing's own exit finalizers still run there. (A folder
    inherited from the forkserver is the forkserver's to remove: only one made here.)"""
    import multiprocessing as mp

    if mp.parent_process() is not None:
        from multiprocessing import util

        util.Finalize(tmp, tmp.cleanup, exitpriority=0)


_URDF = _URDFs()


class Plant:
    """One PyBullet client simulating a robot; joint order is the model's.

    ``geometry=False`` (every obstacle virtual): the URDF is loaded without its
    ``<collision>`` and ``<visual>`` elements, which PyBullet would parse (meshes: 0.3-0.6
    s for the Panda) and never use; ``True`` keeps the ``<collision>`` elements (for
    obstacles the plant touches; ``<visual>`` is never needed in DIRECT mode).
    ``obstacles``: the physical obstacles (:class:`nscli.world.Obstacle`), each made a
    static body; given any, the robot is loaded with its geometry.
    Clients are reused within the process (:class:`_Clients`), the stripped URDF is written
    once per robot.
    """

    cid: int | None  # the PyBullet client (None once closed)

    def __init__(self, robot: RobotModel, dt: float, gravity, q0: np.ndarray, geometry: bool = False,
                 obstacles: tuple = ()) -> None:
        with _quiet_fd1():
            import pybullet as p

        self.p = p
        self.cid = cid = _CLIENTS.acquire(p)
        p.setGravity(*[float(x) for x in gravity], physicsClientId=cid)
        p.setTimeStep(float(dt), physicsClientId=cid)
        p.setPhysicsEngineParameter(numSubSteps=0, physicsClientId=cid)
        urdf = _URDF.get(robot, geometry or bool(obstacles))
        with _quiet_fd1():
            self.body = p.loadURDF(str(urdf.path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                                   physicsClientId=cid)
        nj = p.getNumJoints(self.body, physicsClientId=cid)
        by_name = {}
        movable = []
        for j in range(nj):
            info = p.getJointInfo(self.body, j, physicsClientId=cid)
            by_name[info[1].decode()] = j
            if info[2] != p.JOINT_FIXED:
                movable.append(j)
            p.changeDynamics(self.body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=cid)
            p.changeDynamics(self.body, j, maxJointVelocity=1e4, physicsClientId=cid)
            if info[12].decode() in urdf.massless:
                p.changeDynamics(self.body, j, mass=0.0, localInertiaDiagonal=[0.0, 0.0, 0.0], physicsClientId=cid)
        p.changeDynamics(self.body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        self.idx = [by_name[n] for n in robot.joint_names]
        # free every motor (pybullet's default velocity motors would act as brakes)
        p.setJointMotorControlArray(self.body, movable, p.VELOCITY_CONTROL, forces=[0.0] * len(movable), physicsClientId=cid)
        for j, qj in zip(self.idx, q0):
            p.resetJointState(self.body, j, float(qj), 0.0, physicsClientId=cid)
        self.obstacles = list(obstacles)
        self.obstacle_bodies = [_obstacle_body(p, cid, ob) for ob in self.obstacles]
        for link in self.rigid_links() if self.obstacles else ():  # they cannot move: no contact to measure
            for ob in self.obstacle_bodies:
                p.setCollisionFilterPair(self.body, ob, link, -1, 0, physicsClientId=cid)
        self._moving = [(b, ob) for b, ob in zip(self.obstacle_bodies, self.obstacles, strict=True)
                        if ob.follows_trajectory]

    def rigid_links(self) -> list[int]:
        """PyBullet's indices of the links rigidly fixed to the world: the base (-1) and those
        joined to it by fixed joints (locked ones included). Their contacts with a static
        obstacle carry no force (neither body can move), so the plant does not collide them
        with the obstacles: a robot base standing on or in a physical table or floor would
        otherwise report its overlap as a penetration every step (the UR5's base_link mesh
        reaches 5 mm below its mounting plane z = 0)."""
        p, out = self.p, [-1]
        for j in range(p.getNumJoints(self.body, physicsClientId=self.cid)):  # parents come first
            info = p.getJointInfo(self.body, j, physicsClientId=self.cid)
            if info[2] == p.JOINT_FIXED and info[16] in out:
                out.append(j)
        return out

    def overlaps(self, tol: float = START_OVERLAP_TOL) -> list[tuple[int, str, float]]:
        """(obstacle index, link name, depth [m]) of every link that can move and is more than
        ``tol`` inside a physical obstacle now (PyBullet's closest points), deepest first."""
        p, cid, rigid = self.p, self.cid, set(self.rigid_links())
        out: dict[tuple[int, int], float] = {}
        for i, ob in enumerate(self.obstacle_bodies):
            for c in p.getClosestPoints(self.body, ob, 0.0, physicsClientId=cid):
                if c[3] not in rigid and -c[8] > tol:
                    out[(i, c[3])] = max(out.get((i, c[3]), 0.0), -c[8])
        names = {j: p.getJointInfo(self.body, j, physicsClientId=cid)[12].decode()
                 for j in {j for _, j in out}}
        return sorted(((i, names[j], d) for (i, j), d in out.items()), key=lambda x: -x[2])

    def move_obstacles(self, t: float) -> None:
        """Moving physical obstacles to their pose at t, with the velocity of their reference
        there (kinematic bodies: the contact solver takes their velocity into the contact, so a
        moving obstacle pushes the robot at its own speed instead of by position correction
        alone, which let a sphere pushed at 0.45 m/s sink 5.2 mm into it)."""
        p = self.p
        for body, ob in self._moving:
            R, pos, vel = ob.pose(t)
            p.resetBasePositionAndOrientation(body, [float(x) for x in pos], _quat(R), physicsClientId=self.cid)
            p.resetBaseVelocity(body, [float(x) for x in vel], [0.0, 0.0, 0.0], physicsClientId=self.cid)

    def contacts(self, force: np.ndarray, depth: np.ndarray) -> None:
        """Per physical obstacle, after a step: ``force`` the sum of the normal forces the
        contact solver applied between the robot and it during the step [N]; ``depth`` the
        deepest penetration of their contact points, max(0, -contactDistance) [m]."""
        p = self.p
        for i, body in enumerate(self.obstacle_bodies):
            pts = p.getContactPoints(bodyA=self.body, bodyB=body, physicsClientId=self.cid)
            f = 0.0
            d = 0.0
            for c in pts:
                f += c[9]
                if -c[8] > d:
                    d = -c[8]
            force[i] = f
            depth[i] = d

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        states = self.p.getJointStates(self.body, self.idx, physicsClientId=self.cid)
        q = np.array([s[0] for s in states])
        v = np.array([s[1] for s in states])
        return q, v

    def step(self, tau: np.ndarray) -> None:
        p = self.p
        p.setJointMotorControlArray(self.body, self.idx, p.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=self.cid)
        p.stepSimulation(physicsClientId=self.cid)

    def close(self) -> None:
        if self.cid is not None:
            try:
                _CLIENTS.release(self.p, self.cid)
            except Exception:
                pass
            self.cid = None

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def plant_urdf(urdf: Path, locked: dict[str, float], folder: Path, geometry: bool = False) -> PlantURDF:
    """A copy of ``urdf`` in ``folder`` for PyBullet: locked joints made fixed at their
    value; no ``<visual>`` elements; without ``geometry`` no ``<collision>`` elements, with
    it their ``package://`` URIs made absolute (a copied URDF cannot resolve them otherwise)."""
    root = ET.parse(urdf).getroot()
    for link in root.iter("link"):
        for tag in ("visual",) if geometry else ("collision", "visual"):
            for el in link.findall(tag):
                link.remove(el)
    massless = frozenset(_links_without_inertial(root))
    if locked:
        _fix_locked(root, locked)
    if geometry:  # the copy lives elsewhere: relative mesh paths would resolve against its folder
        for _, el, found in _collision_meshes(root, urdf):
            if found is not None:
                el.set("filename", str(found))
    text = ET.tostring(root, encoding="unicode")
    if "package://" in text:
        share = erd_share_dir()
        text = text.replace("package://example-robot-data/", str(share) + "/")
    out = folder / urdf.name
    out.write_text(text)
    return PlantURDF(out, massless)


def _fix_locked(root: ET.Element, locked: dict[str, float]) -> None:
    """Locked joints of ``root`` made fixed joints at their value (origin times the joint motion)."""
    import pinocchio as pin

    for j in root.iter("joint"):
        name = j.get("name")
        if name not in locked or j.get("type") == "fixed":
            continue
        q = float(locked[name])
        org = j.find("origin")
        xyz = np.array([float(x) for x in (org.get("xyz", "0 0 0") if org is not None else "0 0 0").split()])
        rpy = np.array([float(x) for x in (org.get("rpy", "0 0 0") if org is not None else "0 0 0").split()])
        ax_el = j.find("axis")
        axis = np.array([float(x) for x in (ax_el.get("xyz", "1 0 0") if ax_el is not None else "1 0 0").split()])
        axis /= np.linalg.norm(axis)
        M = pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)
        if j.get("type") == "prismatic":
            motion = pin.SE3(np.eye(3), q * axis)
        else:
            motion = pin.SE3(pin.AngleAxis(q, axis).matrix(), np.zeros(3))
        M = M * motion
        if org is None:
            org = ET.SubElement(j, "origin")
        org.set("xyz", " ".join(repr(float(x)) for x in M.translation))
        org.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(M.rotation)))
        j.set("type", "fixed")
        for tag in ("axis", "limit", "dynamics", "mimic", "calibration", "safety_controller"):
            for el in j.findall(tag):
                j.remove(el)


def urdf_collision_links(urdf: Path) -> list[str]:
    """Links of ``urdf`` with ``<collision>`` elements (what the plant can touch obstacles with)."""
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError):
        return []
    return [ln.get("name", "") for ln in root.iter("link") if ln.find("collision") is not None]


#: mesh files PyBullet's URDF importer makes collision shapes of; of any other (or an ASCII
#: STL, which its STL loader cannot read) it makes none and only prints a warning
COLLISION_MESH_SUFFIXES = (".obj", ".stl", ".dae")


def urdf_collision_mesh_problems(urdf: Path) -> list[str]:
    """What keeps the plant from colliding a link of ``urdf`` as its ``<collision>`` says:
    mesh files that cannot be found, or that PyBullet cannot read (one line each)."""
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError):
        return []
    out = []
    for link, el, found in _collision_meshes(root, urdf):
        name = el.get("filename", "")
        if found is None:
            out.append(f"link {link}: mesh {name!r} not found")
        elif found.suffix.lower() not in COLLISION_MESH_SUFFIXES:
            out.append(f"link {link}: mesh {found.name} is not OBJ, STL or COLLADA (PyBullet reads no other)")
        elif found.suffix.lower() == ".stl" and not _binary_stl(found):
            out.append(f"link {link}: mesh {found.name} is an ASCII STL (PyBullet reads binary STL only)")
    return out


def _collision_meshes(root: ET.Element, urdf: Path):
    """(link name, <mesh> element, the file it names or None) of every collision mesh: a
    ``package://`` URI resolved as the robot model resolves it (against the example-robot-data
    share, the URDF's folder and the folder above), a relative path against the URDF's folder."""
    for link in root.iter("link"):
        for col in link.findall("collision"):
            for el in col.iter("mesh"):
                yield link.get("name", ""), el, _mesh_file(el.get("filename", ""), urdf)


def _mesh_file(uri: str, urdf: Path) -> Path | None:
    if uri.startswith("package://"):
        rest = uri[len("package://"):]
        dirs = [urdf.parent, urdf.parent.parent]
        try:
            dirs.insert(0, erd_share_dir().parent)
        except Exception:  # no example-robot-data installed: the URDF's own folders only
            pass
        cands = [d / rest for d in dirs]
        if rest.startswith("example-robot-data/"):
            try:
                cands.insert(0, erd_share_dir() / rest.split("/", 1)[1])
            except Exception:
                pass
    elif uri.startswith("file://"):
        cands = [Path(uri[len("file://"):])]
    else:
        cands = [urdf.parent / uri]
    return next((c.resolve() for c in cands if uri and c.is_file()), None)


def _binary_stl(path: Path) -> bool:
    """A binary STL is an 80-byte header, a triangle count n and n records of 50 bytes."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(84)
        return len(head) == 84 and path.stat().st_size == 84 + 50 * int.from_bytes(head[80:84], "little")
    except OSError:
        return False


def _quat(R) -> list[float]:
    """x, y, z, w of a rotation matrix (PyBullet's order; Pinocchio's coeffs)."""
    import pinocchio as pin

    return [float(x) for x in pin.Quaternion(np.asarray(R, dtype=float)).coeffs()]


def _obstacle_body(p, cid: int, ob) -> int:
    """A static PyBullet body (mass 0) of the obstacle's shape at its pose at t = 0.

    Box, sphere (a capsule with p0 == p1), capsule (PyBullet's along z, placed and turned
    onto the segment p0-p1), cylinder; a mesh as the convex hull of its vertices (GEOM_MESH
    given the vertices of :func:`nscli.geometry.load_mesh_hull`: the hull the controller's
    distances use, from any file they read)."""
    sh = ob.shape
    frame_pos, frame_quat = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]
    if sh.kind == "box":
        kw = {"shapeType": p.GEOM_BOX, "halfExtents": [float(x) for x in sh.half]}
    elif sh.kind == "capsule":
        a, b = np.asarray(sh.p0, dtype=float), np.asarray(sh.p1, dtype=float)
        length = float(np.linalg.norm(b - a))
        frame_pos = [float(x) for x in 0.5 * (a + b)]
        if length == 0.0:
            kw = {"shapeType": p.GEOM_SPHERE, "radius": float(sh.radius)}
        else:
            kw = {"shapeType": p.GEOM_CAPSULE, "radius": float(sh.radius), "height": length}
            frame_quat = _quat(_z_onto((b - a) / length))
    elif sh.kind == "cylinder":
        kw = {"shapeType": p.GEOM_CYLINDER, "radius": float(sh.half[0]), "height": 2.0 * float(sh.half[2])}
    elif sh.kind == "mesh":  # the hull's vertices, read as the distances read them (PyBullet's own STL
        # loader reads binary STL only and crashed the process on an ASCII one)
        from .geometry import load_mesh_hull

        kw = {"shapeType": p.GEOM_MESH, "vertices": load_mesh_hull(str(sh.mesh))[0].tolist()}
    else:  # pragma: no cover - the scenario loader knows no other kinds
        raise ValueError(f"obstacle {ob.name}: no physical body for shape kind {sh.kind!r}")
    with _quiet_fd1():
        shape = p.createCollisionShape(collisionFramePosition=frame_pos, collisionFrameOrientation=frame_quat,
                                       physicsClientId=cid, **kw)
    if shape < 0:
        raise RuntimeError(f"PyBullet could not make a collision shape of obstacle {ob.name} ({sh.kind})")
    R, pos, _ = ob.pose(0.0)
    body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape, basePosition=[float(x) for x in pos],
                             baseOrientation=_quat(R), physicsClientId=cid)
    if sh.kind == "mesh":  # a convex hull's collision margin (PyBullet: 1 mm) lies outside its points: the
        p.changeDynamics(body, -1, collisionMargin=0.0, physicsClientId=cid)  # body was 1 mm larger
    return body


def _z_onto(d: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector d."""
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, d)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(d, x), d])
