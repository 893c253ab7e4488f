"""Imported by the local pool's forkserver (the last name of ``engines.PRELOAD``): runs the
default warm-up (:data:`nscli.jobs.worker.WARM_UP`: the simulation modules, the compiled
kernels loaded from numba's cache) there, once.

Every pool worker forks from that server, so it starts with the kernels loaded and the
warm-up marked done (:func:`nscli.jobs.worker.warm_up` skips what its process has run);
names registered later with ``add_warm_up`` in the driver still run in each worker. The
forkserver starts when ``nscli sweep`` begins (:func:`nscli.jobs.start_forkserver`), so
this runs while the driver imports and plans, not after its workers have forked.
A forkserver's preload can only import modules, hence a module that does its work when
imported; nothing else imports it.
"""

from __future__ import annotations

import atexit
import gc

from .worker import warm_up

# the forkserver outlives the driver by its own exit; its last garbage collections over the
# warm-up's objects are skipped (as nscli sweep does for the driver), so the caller's pipes close sooner
atexit.register(gc.freeze)

try:
    warm_up()
except Exception:  # noqa: BLE001 - a warm-up only saves time; the forkserver must start whatever happens
    pass
