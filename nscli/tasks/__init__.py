"""Task and constraint kinds, one module each (found by :mod:`nscli.registry`)."""

from .base import COMMON_KEYS, Compliance, Context, ScenarioContext, Task, TaskEval, UnilateralConstraint
from .cartesian import CartesianOrientation, CartesianPose, CartesianPosition, CartesianTask
from .collision import Collision, SelfCollision
from .joint import JointTask
from .joint_limit import JointLimit
from .manipulability import Manipulability

__all__ = [
    "COMMON_KEYS",
    "CartesianOrientation",
    "CartesianPose",
    "CartesianPosition",
    "CartesianTask",
    "Collision",
    "Compliance",
    "Context",
    "JointLimit",
    "JointTask",
    "Manipulability",
    "ScenarioContext",
    "SelfCollision",
    "Task",
    "TaskEval",
    "UnilateralConstraint",
]
