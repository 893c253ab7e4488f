"""Methods, one module each (found by :mod:`nscli.registry`): the interface in
:mod:`~nscli.projectors.base`, the activation-rule hierarchy in
:mod:`~nscli.projectors.hierarchy`, and the shipped rules."""

from .base import DIAGNOSTICS, LevelsOut, Method, Problem, Resolver
from .continuous import Continuous
from .discontinuous import Discontinuous
from .dls import DampedLeastSquares
from .hierarchy import ActivationRule, Hierarchy, Projector

__all__ = ["DIAGNOSTICS", "ActivationRule", "Continuous", "DampedLeastSquares", "Discontinuous", "Hierarchy",
           "LevelsOut", "Method", "Problem", "Projector", "Resolver"]
