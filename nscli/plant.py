"""The simulated robot: PyBullet in DIRECT mode under pure torque control.

PyBullet is made to integrate the plant Pinocchio models (see docs/dependencies): no
link or joint damping, massless links without ``<inertial>`` (PyBullet would give them
1 kg), inertia from the URDF, no velocity clamp, and locked joints held by position
constraints. The one-step acceleration is tested against ``pin.aba``.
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
            folder = Path(tempfile.mkdtemp(dir=self._tmp.name))
            out = self.made[key] = plant_urdf(src, robot.spec.locked_joints, folder, geometry)
        return out


_URDF = _URDFs()


class Plant:
    """One PyBullet client simulating a robot; joint order is the model's.

    ``geometry=False`` (every obstacle today is virtual): the URDF is loaded without its
    ``<collision>`` and ``<visual>`` elements, which PyBullet would parse (meshes: 0.3-0.6
    s for the Panda) and never use; ``True`` keeps them (for obstacles the plant touches).
    Clients are reused within the process (:class:`_Clients`), the stripped URDF is written
    once per robot.
    """

    def __init__(self, robot: RobotModel, dt: float, gravity, q0: np.ndarray, geometry: bool = False) -> None:
        with _quiet_fd1():
            import pybullet as p

        self.p = p
        self.cid = cid = _CLIENTS.acquire(p)
        p.setGravity(*[float(x) for x in gravity], physicsClientId=cid)
        p.setTimeStep(float(dt), physicsClientId=cid)
        p.setPhysicsEngineParameter(numSubSteps=0, physicsClientId=cid)
        urdf = _URDF.get(robot, geometry)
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
    value; without ``geometry`` no ``<collision>``/``<visual>`` elements, with it their
    ``package://`` URIs made absolute (a copied URDF cannot resolve them otherwise)."""
    root = ET.parse(urdf).getroot()
    if not geometry:
        for link in root.iter("link"):
            for tag in ("collision", "visual"):
                for el in link.findall(tag):
                    link.remove(el)
    massless = frozenset(_links_without_inertial(root))
    if locked:
        _fix_locked(root, locked)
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
