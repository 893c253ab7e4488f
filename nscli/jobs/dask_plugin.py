"""The Dask worker plugin of :class:`nscli.jobs.DaskEngine` (imports distributed: only loaded with it)."""

from __future__ import annotations

from collections.abc import Sequence

from distributed import WorkerPlugin


class WarmUp(WorkerPlugin):
    """Runs the warm-up (:mod:`nscli.jobs.worker`) once in every worker process, when it
    is registered and when a worker joins later."""

    name = "nscli-warm-up"

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)

    def setup(self, worker) -> None:  # noqa: ANN001 - distributed.Worker
        from . import worker as w

        w.warm_up(self.names)
