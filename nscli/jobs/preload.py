"""Imported by the local pool's forkserver (its one preload, ``engines.PRELOAD``): imports
:data:`IMPORTS` and runs the default warm-up (:data:`nscli.jobs.worker.WARM_UP`: the
simulation modules, the compiled kernels loaded from numba's cache) there, once.

Every pool worker forks from that server, so it starts with the kernels loaded and the
warm-up marked done (:func:`nscli.jobs.worker.warm_up` skips what its process has run);
names registered later with ``add_warm_up`` in the driver still run in each worker. The
forkserver starts when ``nscli sweep`` begins (:func:`nscli.jobs.start_forkserver`), so
this runs while the driver imports and plans, not after its workers have forked.
A forkserver's preload can only import modules, hence a module that does its work when
imported; nothing else imports it.

A Ctrl-C at the terminal goes to the whole process group, this server too: it is ignored
while this runs (the driver handles it; the forkserver ignores it itself once it serves),
instead of ending the server with a traceback on the user's terminal. The previous
handler is restored afterwards: the forkserver's children restore the handler it had.
"""

from __future__ import annotations

import atexit
import gc
import importlib
import signal
import threading

#: what the forkserver imports before its warm-up, so that forked workers start with them loaded
IMPORTS = ("nscli.jobs", "nscli.runner", "nscli.scenario", "nscli.results")

# the forkserver outlives the driver by its own exit; its last garbage collections over the
# warm-up's objects are skipped (as nscli sweep does for the driver), so the caller's pipes close sooner
atexit.register(gc.freeze)

_main = threading.current_thread() is threading.main_thread()
_sigint = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main else None
try:
    from .worker import warm_up

    for _name in IMPORTS:
        importlib.import_module(_name)
    warm_up()
except Exception:  # noqa: BLE001 - a warm-up only saves time; the forkserver must start whatever happens
    pass
finally:
    if _main:
        signal.signal(signal.SIGINT, _sigint)
