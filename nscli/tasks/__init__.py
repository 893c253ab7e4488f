"""Task and constraint kinds, one module each."""

from .base import Compliance, Task, TaskEval, UnilateralConstraint
from .cartesian import CartesianTask
from .collision import Collision, SelfCollision
from .joint import JointTask
from .joint_limit import JointLimit
from .manipulability import Manipulability

#: kind name -> one-line description (``nscli list tasks``)
KINDS = {
    "cartesian_position": "position of a frame origin, world axes subset [m]",
    "cartesian_orientation": "orientation of a frame, rotation vector log3(R Rd^T), axes rx/ry/rz [rad]",
    "cartesian_pose": "position and orientation of a frame, axes x y z rx ry rz",
    "joint": "joint positions of a subset of joints [rad or m]",
    "joint_limit": "unilateral: joint end stop, z = joint position",
    "manipulability": "unilateral: singularity avoidance, z = sqrt(det(J J^T)) of another task",
    "collision": "unilateral: robot links vs world obstacles, z = min signed distance [m]",
    "self_collision": "unilateral: robot links vs other robot links, z = min signed distance [m]",
}

__all__ = [
    "KINDS",
    "CartesianTask",
    "Collision",
    "SelfCollision",
    "Compliance",
    "JointLimit",
    "JointTask",
    "Manipulability",
    "Task",
    "TaskEval",
    "UnilateralConstraint",
]
