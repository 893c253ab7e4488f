"""The hierarchy's former place: see :mod:`nscli.projectors.hierarchy`."""

from .projectors.base import LevelsOut
from .projectors.hierarchy import ActivationRule, Hierarchy

__all__ = ["ActivationRule", "Hierarchy", "LevelsOut"]
