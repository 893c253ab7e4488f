"""Compiled kernels (numba) for the inner loops of a control step.

Every kernel here has a reference implementation in plain numpy next to the equations it
computes (:mod:`nscli.hierarchy`, :mod:`nscli.compensation`, :mod:`nscli.tasks.collision`);
the kernels do the same arithmetic without numpy's per-call overhead, which on 7 x 7
matrices is most of the cost (``nscli bench``). They are compiled once per machine and
cached beside the source (numba ``cache=True``).

Which one a run uses is chosen when a controller is built:

- ``NSCLI_KERNELS=compiled`` (default): the kernels;
- ``NSCLI_KERNELS=numpy``: the reference numpy code (slow, the definition).

The two agree to rounding (tested per kernel and on whole runs: tests/test_kernels.py);
metrics and baselines are those of the compiled kernels. No ``fastmath``: IEEE
arithmetic, so runs stay bitwise deterministic on one machine.
"""

from __future__ import annotations

import contextlib
import os

import numba

MODES = ("compiled", "numpy")


def mode() -> str:
    """The kernel mode of runs built from now on (environment ``NSCLI_KERNELS``)."""
    value = os.environ.get("NSCLI_KERNELS", "compiled").strip().lower() or "compiled"
    if value not in MODES:
        from ..errors import NscliError

        raise NscliError(f"NSCLI_KERNELS={value!r} is not a kernel mode; valid: {', '.join(MODES)}")
    return value


def compiled() -> bool:
    return mode() == "compiled"


@contextlib.contextmanager
def using(value: str):
    """Build (and run) controllers with kernel mode ``value`` inside the block (``nscli bench --reference``)."""
    if value not in MODES:
        raise ValueError(value)
    old = os.environ.get("NSCLI_KERNELS")
    os.environ["NSCLI_KERNELS"] = value
    try:
        yield
    finally:
        if old is None:
            del os.environ["NSCLI_KERNELS"]
        else:
            os.environ["NSCLI_KERNELS"] = old


def njit(fn):
    """numba.njit with the project's settings: cached, IEEE math, numpy's error model."""
    return numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")(fn)


__all__ = ["MODES", "compiled", "mode", "njit", "using"]
