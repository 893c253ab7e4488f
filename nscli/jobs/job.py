"""One simulation job and what it returns: the unit of work of ``check`` and ``sweep``.

A :class:`Job` is plain data (picklable, no open files): the scenario file that names it
in messages, optionally the parsed scenario itself (so that a remote worker reads no
file), and the key-path overrides applied in order, the method among them
(:func:`method_override`, the one place that key is spelled). :func:`execute` runs one
job in whatever process it lands in and never raises for a bad scenario or a failing
simulation: it returns an :class:`Outcome` (status ``ok | diverged | failed``, the
``metrics.json`` document, optionally the ``timeseries.parquet`` bytes). The driver
writes what it needs; a job writes nothing.
"""

from __future__ import annotations

import contextlib
import os
import socket
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

OK, DIVERGED, FAILED = "ok", "diverged", "failed"

#: the override key that selects a run's method (every caller builds it through method_override)
METHOD_KEY = "projector.method"
KERNELS_ENV = "NSCLI_KERNELS"


def method_override(method: str) -> tuple[str, str]:
    """The ``(key path, value)`` override that runs a scenario under ``method``."""
    return (METHOD_KEY, method)


def kernel_mode_here() -> str | None:
    """The driver's kernel mode setting (``NSCLI_KERNELS`` as given, None if unset); a job
    carries it so that every engine runs it in the same mode."""
    return os.environ.get(KERNELS_ENV)


@dataclass(frozen=True)
class Job:
    """One run to simulate; crosses into worker processes and Dask workers.

    Attributes:
        key: unique within one submission (a sweep's run id, a check's ``run/method``).
        file: the scenario file (names it in messages; relative paths resolve from its folder).
        overrides: ``(key path, value)`` pairs applied in this order (the method among them).
        raw: the parsed scenario file; None: the worker reads ``file``.
        error: the job could not be built (an invalid scenario, a bad variation): it is
            reported as failed without running.
        timeseries: also return the ``timeseries.parquet`` bytes.
        git: record the scenario checkout's git revision in the document (a local worker
            can; a remote one cannot, so sweeps leave it to the driver).
        kernels: ``NSCLI_KERNELS`` for the run (None: the worker's environment).
    """

    key: str
    file: str
    overrides: tuple[tuple[str, Any], ...] = ()
    raw: dict | None = None
    error: str | None = None
    timeseries: bool = False
    git: bool = True
    kernels: str | None = None


@dataclass(frozen=True)
class Outcome:
    """What a job produced (the driver writes it)."""

    key: str
    status: str  # ok | diverged | failed
    reason: str | None  # why it diverged or failed
    wall_s: float  # load + simulation + serialization in the worker [s]
    doc: dict | None  # metrics.json (nscli.results.summary); also for a diverged run
    timeseries: bytes | None = None  # timeseries.parquet, if the job asked for it
    worker: str = ""  # host:pid
    detail: str | None = None  # traceback of an unexpected exception
    diverged_at: float | None = None  # [s]

    @property
    def error(self) -> str | None:
        """Why the run has no valid result (None when it is ok)."""
        if self.status == DIVERGED:
            return f"diverged at t = {self.diverged_at:.3f} s: {self.reason}"
        return self.reason if self.status == FAILED else None


@dataclass(frozen=True)
class Lost:
    """A job the infrastructure lost (a worker died, the pool broke): no result; run it again."""

    key: str
    reason: str


@contextlib.contextmanager
def _environment(name: str, value: str | None) -> Iterator[None]:
    old = os.environ.get(name)
    if value is None or value == old:
        yield
        return
    os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


def execute(job: Job) -> Outcome:
    """Load and simulate one job (module level: picklable for any worker)."""
    from ..errors import NscliError
    from . import worker as _worker

    _worker.warm_up_once()
    t0 = time.perf_counter()
    where = f"{socket.gethostname()}:{os.getpid()}"
    if job.error:
        return Outcome(job.key, FAILED, job.error, 0.0, None, None, where)
    try:
        from .. import results
        from ..runner import simulate
        from ..scenario import load_dict, load_scenario, set_key

        with _environment(KERNELS_ENV, job.kernels):
            if job.raw is None:
                sc = load_scenario(job.file, dict(job.overrides))
            else:
                raw: Any = job.raw
                for k, v in job.overrides:
                    raw = set_key(raw, k, v, job.file)
                sc = load_dict(raw, job.file, base=Path(job.file).parent)
            res = simulate(sc)
        if job.timeseries:
            doc, parquet = results.render_run(res, git=job.git)
        else:
            doc, parquet = results.summary(res, git=job.git), None
    except NscliError as exc:
        return Outcome(job.key, FAILED, str(exc), time.perf_counter() - t0, None, None, where)
    except Exception as exc:  # noqa: BLE001 - a crash of one run must not hide the others
        return Outcome(job.key, FAILED, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0, None, None, where,
                       detail=traceback.format_exc())
    wall = time.perf_counter() - t0
    if res.diverged:
        return Outcome(job.key, DIVERGED, res.diverged_reason, wall, doc, parquet, where, diverged_at=res.diverged_at)
    return Outcome(job.key, OK, None, wall, doc, parquet, where)
