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


def _links_without_inertial(urdf: Path) -> set[str]:
    root = ET.parse(urdf).getroot()
    return {ln.get("name", "") for ln in root.iter("link") if ln.find("inertial") is None}


class Plant:
    """One PyBullet client simulating a robot; joint order is the model's."""

    def __init__(self, robot: RobotModel, dt: float, gravity, q0: np.ndarray) -> None:
        with _quiet_fd1():
            import pybullet as p

            self.cid = p.connect(p.DIRECT)
        self.p = p
        cid = self.cid
        p.setGravity(*[float(x) for x in gravity], physicsClientId=cid)
        p.setTimeStep(float(dt), physicsClientId=cid)
        p.setPhysicsEngineParameter(numSubSteps=0, physicsClientId=cid)
        urdf = robot.spec.urdf
        self._tmp = None
        if robot.spec.locked_joints or "package://" in urdf.read_text():
            self._tmp = tempfile.TemporaryDirectory(prefix="nscli-urdf-")
            urdf = _plant_urdf(urdf, robot.spec.locked_joints, Path(self._tmp.name))
        with _quiet_fd1():
            self.body = p.loadURDF(str(urdf), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        nj = p.getNumJoints(self.body, physicsClientId=cid)
        by_name = {}
        massless = _links_without_inertial(urdf)
        for j in range(nj):
            info = p.getJointInfo(self.body, j, physicsClientId=cid)
            by_name[info[1].decode()] = j
            link = info[12].decode()
            p.changeDynamics(self.body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=cid)
            p.changeDynamics(self.body, j, maxJointVelocity=1e4, physicsClientId=cid)
            if link in massless:
                p.changeDynamics(self.body, j, mass=0.0, localInertiaDiagonal=[0.0, 0.0, 0.0], physicsClientId=cid)
        p.changeDynamics(self.body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        self.idx = [by_name[n] for n in robot.joint_names]
        movable = [j for j in range(nj) if p.getJointInfo(self.body, j, physicsClientId=cid)[2] != p.JOINT_FIXED]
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
        try:
            self.p.disconnect(physicsClientId=self.cid)
        except Exception:
            pass
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _plant_urdf(urdf: Path, locked: dict[str, float], folder: Path) -> Path:
    """A copy of ``urdf`` with locked joints made fixed at their value and
    ``package://`` URIs made absolute (a copied URDF cannot resolve them otherwise)."""
    import pinocchio as pin

    root = ET.parse(urdf).getroot()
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
    text = ET.tostring(root, encoding="unicode")
    if "package://" in text:
        share = erd_share_dir()
        text = text.replace("package://example-robot-data/", str(share) + "/")
    out = folder / urdf.name
    out.write_text(text)
    return out
