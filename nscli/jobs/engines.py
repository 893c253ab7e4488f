"""Where jobs run: this process, a local process pool, or a Dask distributed cluster.

Every engine takes a sequence of :class:`~nscli.jobs.job.Job` and yields each job with
its :class:`~nscli.jobs.job.Outcome` (or :class:`~nscli.jobs.job.Lost`) as it completes,
in any order. Results do not depend on the engine (the simulation is deterministic and a
job carries everything that determines it). Worker processes are started once per
``run`` call, warmed up once (:mod:`nscli.jobs.worker`) and then take job after job.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Protocol

from ..errors import NscliError
from . import worker
from .job import Job, Lost, Outcome, execute

Result = tuple[Job, "Outcome | Lost"]

#: imported once in the forkserver: :mod:`nscli.jobs.preload` imports the simulation modules and
#: runs the warm-up there (the compiled kernels loaded once, not per worker), with Ctrl-C ignored
PRELOAD = ["nscli.jobs.preload"]


class EngineError(NscliError):
    """An engine cannot run (a Dask scheduler unreachable, no worker left)."""

    def __init__(self, where: str, what: str, message: str) -> None:
        self.where, self.what, self.message = where, what, message
        super().__init__(f"{where}: {what}: {message}")


class Engine(Protocol):
    name: str

    def run(self, jobs: Sequence[Job]) -> Iterator[Result]:
        """Yield each job with its outcome as it completes (any order)."""
        ...


class SerialEngine:
    """In this process, one job after the other (``--workers 1``, ``--jobs 1``)."""

    name = "serial"

    def run(self, jobs: Sequence[Job]) -> Iterator[Result]:
        names = tuple(worker.WARM_UP)
        for j in jobs:
            worker.warm_up(names)
            yield j, execute(j)


def pool_context() -> mp.context.BaseContext:
    """forkserver where there is one (workers fork from a process that imported nscli once), else spawn."""
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)  # only before the forkserver's first start
        return ctx
    return mp.get_context("spawn")  # pragma: no cover - not Linux


def start_forkserver() -> None:
    """Start the forkserver now, if the pool uses one: it imports :data:`PRELOAD` and warms
    up (~1.3 s) before it can fork the first worker, so starting it first lets that overlap with what
    the caller still imports and plans (``nscli sweep`` calls it before importing pandas).
    Later pools fork from the same server."""
    ctx = pool_context()
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


class PoolEngine:
    """A local process pool of ``workers`` processes, reused for every job of one ``run``.

    The workers ignore SIGINT (the driver handles Ctrl-C), die with the driver even if it
    is SIGKILLed (:func:`nscli.jobs.worker.init_pool_worker`) and run the warm-up once.
    Interrupting the iteration drops what has not started; a running job is lost.
    """

    name = "pool"

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def run(self, jobs: Sequence[Job]) -> Iterator[Result]:
        if not jobs:
            return
        ex = ProcessPoolExecutor(max_workers=min(self.workers, len(jobs)), mp_context=pool_context(),
                                 initializer=worker.init_pool_worker, initargs=(os.getpid(), tuple(worker.WARM_UP)))
        complete = False
        try:
            futs = {ex.submit(execute, j): j for j in jobs}
            for f in as_completed(futs):
                j = futs[f]
                try:
                    out: Outcome | Lost = f.result()
                except Exception as exc:  # noqa: BLE001 - BrokenProcessPool and the like
                    out = Lost(j.key, f"{type(exc).__name__}: {exc}")
                yield j, out
            complete = True
        finally:  # interrupted: drop what has not started; a running job is lost, not recorded
            ex.shutdown(wait=complete, cancel_futures=not complete)


class DaskEngine:
    """An existing Dask distributed cluster (``distributed.Client(address)``), one task per job.

    The workers need nscli installed (same version); they read no file when the jobs
    carry their scenario (sweeps), and the results come back to this process. If no
    worker is connected for ``worker_timeout`` seconds while jobs are pending, the run
    stops with :class:`EngineError` (what finished has been yielded).
    """

    name = "dask"

    def __init__(self, address: str, timeout: float = 20.0, worker_timeout: float = 60.0,
                 poll_s: float = 0.2) -> None:
        self.address = address
        self.timeout = timeout
        self.worker_timeout = worker_timeout
        self.poll_s = poll_s

    def run(self, jobs: Sequence[Job]) -> Iterator[Result]:
        try:
            from distributed import Client
            from distributed import as_completed as dask_completed
        except ImportError:
            raise EngineError("--scheduler", self.address, "needs Dask distributed: pip install 'nscli[sweep]'") from None
        if not jobs:
            return
        try:
            client = Client(self.address, set_as_default=False, timeout=self.timeout)
        except (OSError, TimeoutError) as exc:
            raise EngineError("--scheduler", self.address, f"cannot reach the Dask scheduler: {exc}") from None
        futures: list = []
        try:
            from .dask_plugin import WarmUp

            client.register_plugin(WarmUp(worker.WARM_UP))
            by_key = {f"nscli-job-{j.key}": j for j in jobs}
            futures = client.map(execute, list(jobs), key=list(by_key), pure=False)
            pending = dask_completed(futures, loop=client.loop)
            no_workers = _Idle(lambda: bool(client.nthreads()), self.worker_timeout)
            done = 0

            def stalled() -> EngineError:
                return EngineError("--scheduler", self.address,
                                   f"no Dask worker has been connected for {self.worker_timeout:g} s; "
                                   f"{len(jobs) - done} run(s) not finished (start workers, or raise --worker-timeout)")

            while not pending.is_empty():
                batch = pending.next_batch(block=False)
                if not batch:
                    if no_workers.expired():
                        raise stalled()
                    time.sleep(self.poll_s)
                    continue
                for f in batch:
                    j = by_key[f.key]
                    out: Outcome | Lost | None = None
                    while out is None:  # a result held by a worker that left is computed again: wait, bounded
                        try:
                            out = f.result(timeout=max(self.poll_s, 0.5))
                        except TimeoutError:
                            if no_workers.expired():
                                raise stalled() from None
                        except Exception as exc:  # noqa: BLE001 - KilledWorker, CancelledError, ...
                            out = Lost(j.key, f"{type(exc).__name__}: {exc}")
                    f.release()
                    done += 1
                    yield j, out
        finally:
            try:
                client.cancel([f for f in futures if not f.done()])
            finally:
                client.close()


class _Idle:
    """Whether ``present()`` has been false for ``limit`` seconds (checked at most once a second)."""

    def __init__(self, present: Callable[[], bool], limit: float) -> None:
        self.present, self.limit = present, limit
        self.since: float | None = None
        self.checked = -1e9

    def expired(self) -> bool:
        now = time.monotonic()
        if now - self.checked >= min(1.0, self.limit / 4):
            self.checked = now
            if self.present():
                self.since = None
            elif self.since is None:
                self.since = now
        return self.since is not None and now - self.since >= self.limit


def run_ordered(jobs: Sequence[Job], engine: Engine,
                progress: Callable[[Outcome | Lost], None] | None = None) -> list[Outcome | Lost]:
    """Run ``jobs`` on ``engine`` and return their outcomes in the order of ``jobs``
    (``progress`` sees each as it completes). Keys must be unique."""
    keys = [j.key for j in jobs]
    if len(set(keys)) != len(keys):
        raise ValueError("job keys must be unique")
    got: dict[str, Outcome | Lost] = {}
    for j, out in engine.run(jobs):
        got[j.key] = out
        if progress:
            progress(out)
    return [got.get(k, Lost(k, "not run")) for k in keys]
