"""The job runner shared by ``nscli check`` and ``nscli sweep``.

- :mod:`nscli.jobs.job`: :class:`Job` (one run to simulate, plain data), :func:`execute`
  (runs it anywhere, never raises for a bad scenario) and its :class:`Outcome`;
- :mod:`nscli.jobs.engines`: where jobs run (this process, a local pool, a Dask cluster);
- :mod:`nscli.jobs.worker`: worker processes warmed up once and reused, dying with their driver.
"""

from .engines import DaskEngine, Engine, EngineError, PoolEngine, SerialEngine, pool_context, run_ordered, start_forkserver
from .job import DIVERGED, FAILED, METHOD_KEY, OK, Job, Lost, Outcome, execute, kernel_mode_here, method_override
from .worker import WARM_UP, add_warm_up

__all__ = [
    "DIVERGED", "FAILED", "METHOD_KEY", "OK", "WARM_UP", "DaskEngine", "Engine", "EngineError", "Job", "Lost",
    "Outcome", "PoolEngine", "SerialEngine", "add_warm_up", "execute", "kernel_mode_here", "method_override",
    "pool_context", "run_ordered", "start_forkserver",
]
