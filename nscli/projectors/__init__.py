"""Projector methods, one module each."""

from .base import Projector
from .continuous import Continuous
from .discontinuous import Discontinuous
from .dls import DampedLeastSquares

#: method name -> one-line description (``nscli list methods``)
METHODS = {
    "continuous": "shaped activations, N = I - V A_des V^T (Dietrich 2012, eq. (18)-(23))",
    "discontinuous": "classical projector, singular values < epsilon cancelled (2012, eq. (12))",
    "dls": "damped least squares inverse, J^T (J J^T + lambda I)^-1 (2012, eq. (7))",
}

__all__ = ["METHODS", "Continuous", "DampedLeastSquares", "Discontinuous", "Projector"]
