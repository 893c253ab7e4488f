"""Compiled kernels (numba) for the inner loops of a control step.

Every kernel here has a reference implementation in plain numpy next to the equations it
computes (:mod:`nscli.hierarchy`, :mod:`nscli.compensation`, :mod:`nscli.tasks.collision`);
the kernels do the same arithmetic without numpy's per-call overhead, which on 7 x 7
matrices is most of the cost (``nscli bench``). They are compiled once per machine and
cached beside the source (numba ``cache=True``).

Which one a run uses is a parameter (``kernels="compiled" | "numpy"``) of the objects that
evaluate: tasks, :class:`~nscli.state.State` and the method's resolver. A scenario is
loaded in one mode (``load_scenario(..., kernels=)``; its default is the environment,
``NSCLI_KERNELS``, read once there) and its run takes every object's mode from the
scenario, so a run never mixes the two:

- ``compiled`` (default): the kernels;
- ``numpy``: the numpy code beside each call (slow, the definition).

Each kernel module is self-contained: its kernels call only kernels of the same file.
numba's cache recognizes a change only in the file of the function it caches, not in
functions it calls from other files (numba docs, "Cache invalidation"), so a shared
helper module could leave stale compiled code behind after an edit. That is why the few
loops for small linear algebra (products, LU with partial pivoting, Cholesky) stand in
more than one module; tests/test_kernels.py checks that no module imports another's.

**Imported at first use.** numba itself (with the part of scipy it loads) takes about
0.3 s to import, so the modules that call kernels hold a :func:`lazy` handle
(``ks = kernels.lazy("step")``, then ``ks.compliance_force(...)``) that imports the kernel
module, and numba, the first time one of its names is read: ``nscli validate`` and runs
under ``NSCLI_KERNELS=numpy`` never import numba (tests/test_lazy_imports.py).

The two agree to rounding (tested per kernel in tests/test_kernel*.py, and on whole runs
in tests/test_kernels.py);
metrics and baselines are those of the compiled kernels. No ``fastmath``: IEEE
arithmetic, so runs stay bitwise deterministic on one machine.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
from pathlib import Path
from typing import Any

MODES = ("compiled", "numpy")


def mode() -> str:
    """The default kernel mode of scenarios loaded from now on (environment ``NSCLI_KERNELS``)."""
    value = os.environ.get("NSCLI_KERNELS", "compiled").strip().lower() or "compiled"
    if value not in MODES:
        from ..errors import NscliError

        raise NscliError(f"NSCLI_KERNELS={value!r} is not a kernel mode; valid: {', '.join(MODES)}")
    return value


def check_mode(value: str) -> str:
    """``value`` if it is a kernel mode (ValueError otherwise): for objects given a mode."""
    if value not in MODES:
        raise ValueError(f"kernels={value!r} is not a kernel mode; valid: {', '.join(MODES)}")
    return value


def compiled() -> bool:
    return mode() == "compiled"


@contextlib.contextmanager
def using(value: str):
    """Load scenarios with default kernel mode ``value`` inside the block (``nscli bench --reference``)."""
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


#: numba options of every kernel. numba's cache does not see a change of these (its index
#: is keyed on the kernel's own source file), so after editing them delete the cached
#: code: ``find nscli/kernels -name '*.nb[ci]' -delete`` (tests/test_kernels.py pins them).
OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}


def cache_is_warm() -> bool | None:
    """Whether this Python's compiled kernels are in numba's cache beside the source
    (None where that folder is not writable and numba caches elsewhere: cannot tell)."""
    here = Path(__file__).parent
    if not os.access(here, os.W_OK):
        return None
    tag = f"py{sys.version_info.major}{sys.version_info.minor}"
    return any((here / "__pycache__").glob(f"hierarchy.levels-*.{tag}.nbi"))


def njit(fn):
    """numba.njit with the project's settings: cached, IEEE math, numpy's error model."""
    import numba

    return numba.njit(**OPTIONS)(fn)


class Lazy:
    """A kernel module of this package, imported when one of its names is first read.

    After that first read the module's names are this object's own attributes, so a call
    through it (``kd.evaluate(...)``) costs one attribute lookup, as through the module.
    """

    def __init__(self, name: str) -> None:
        self.__dict__["_name"] = name

    def __getattr__(self, attr: str) -> Any:  # only for names not yet copied
        if attr == "_name" or (attr.startswith("__") and attr.endswith("__")):
            # probes of protocols (copy's __setstate__, inspect.unwrap's __wrapped__): no kernel
            # module defines them, so they import nothing (and an object made without
            # __init__ has no _name to recurse on)
            raise AttributeError(attr)
        module = importlib.import_module(f"{__name__}.{self._name}")
        self.__dict__.update((k, v) for k, v in vars(module).items() if not k.startswith("__"))
        try:
            return self.__dict__[attr]
        except KeyError:
            raise AttributeError(f"kernel module {self._name!r} has no {attr!r}") from None

    def __repr__(self) -> str:
        return f"<lazy kernel module {__name__}.{self._name}>"

    def __reduce__(self) -> tuple:  # copied or pickled by name, not with the module's names
        return (Lazy, (self._name,))


def lazy(name: str) -> Lazy:
    """The kernel module ``nscli.kernels.<name>``, imported at its first use (see the module doc)."""
    return Lazy(name)


__all__ = ["MODES", "OPTIONS", "Lazy", "cache_is_warm", "check_mode", "compiled", "lazy", "mode", "njit", "using"]
