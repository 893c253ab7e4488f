"""Worker processes: warmed up once, then reused for many jobs; they die with their driver.

**Warm-up.** :data:`WARM_UP` lists ``"module:function"`` names that every worker process
runs once, before its first job (a pool worker when it starts, a Dask worker when the
engine registers with it, this process before its first in-process job). The default
imports the simulation modules; per-process caches (models, plants, kernels) add their
own function with :func:`add_warm_up`. Engines snapshot the list when they start, so a
name added later takes effect with the next engine.

**No orphans.** A local pool worker must not outlive the process that started it: a
SIGKILLed ``nscli sweep`` would otherwise leave its workers (and through them the
forkserver and multiprocessing's resource tracker, which live as long as some process
holds their pipes) running and holding the caller's stdout/stderr open, so a CI step
that waits for the pipe to close hangs. :func:`init_pool_worker` therefore

- on Linux asks the kernel to SIGKILL the worker when its parent dies
  (``prctl(PR_SET_PDEATHSIG)``; the parent is the forkserver or, with spawn, the driver);
- starts a daemon thread that waits for the *driver* to exit (a pidfd on Linux >= 5.3,
  else polling its pid twice a second) and then kills the worker. With the workers gone,
  the forkserver sees its last client go and exits, and so does the resource tracker.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence

#: run once per worker process before its first job ("module:function", no arguments)
WARM_UP: list[str] = ["nscli.jobs.worker:import_simulation", "nscli.warmup:load_kernels"]
_done: set[str] = set()
_lock = threading.Lock()
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def add_warm_up(name: str) -> None:
    """Register ``"module:function"`` to run once in every worker process (idempotent)."""
    module, sep, func = name.partition(":")
    if not sep or not module or not func:
        raise ValueError(f"expected 'module:function', got {name!r}")
    if name not in WARM_UP:
        WARM_UP.append(name)


def import_simulation() -> None:
    """The default warm-up: import what every job needs (numba, pinocchio, pybullet, nscli)."""
    from .. import results, runner, scenario  # noqa: F401


def warm_up(names: Sequence[str] | None = None) -> None:
    """Run the warm-up functions of ``names`` (default :data:`WARM_UP`) not yet run here."""
    for name in WARM_UP if names is None else names:
        with _lock:
            if name in _done:
                continue
            _done.add(name)
        module, _, func = name.partition(":")
        getattr(importlib.import_module(module), func)()


def warm_up_once() -> None:
    """Before a job: the registered warm-up, once per process (a no-op after the first)."""
    if len(_done) < len(WARM_UP):
        warm_up()


def init_pool_worker(driver_pid: int, names: Sequence[str]) -> None:
    """Initializer of a local pool worker: die with the driver, leave Ctrl-C to it, warm up."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle
    die_with_parent()
    watch_driver(driver_pid)
    warm_up(names)


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def die_with_parent() -> bool:
    """Linux: SIGKILL this process when its parent exits (``PR_SET_PDEATHSIG``). Whether it could."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() == 1:  # the parent died before the request took effect
        _die()
    return True


def watch_driver(pid: int, poll_s: float = 0.5) -> threading.Thread | None:
    """Kill this process as soon as process ``pid`` (the driver) exits; None if ``pid`` is this process."""
    if pid == os.getpid():
        return None
    fd = None
    with contextlib.suppress(AttributeError, OSError):
        fd = os.pidfd_open(pid)  # Linux >= 5.3, Python >= 3.9
    if fd is None and not _alive(pid):
        _die()

    def wait_pidfd() -> None:
        import select

        assert fd is not None  # this thread runs only with a pidfd
        select.select([fd], [], [])  # readable once the process has exited
        _die()

    def poll() -> None:
        while _alive(pid):
            time.sleep(poll_s)
        _die()

    t = threading.Thread(target=wait_pidfd if fd is not None else poll, name="nscli-driver-watchdog", daemon=True)
    t.start()
    return t


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else (the pid was reused): the driver is gone
        return False
    return True
