"""Progress display for long and multi-run commands: a rich bar on a terminal, nothing otherwise."""

from __future__ import annotations

import inspect
import os
import time
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, Progress, SpinnerColumn, TaskID, TaskProgressColumn, TextColumn, TimeElapsedColumn

#: set to any value to turn the progress display off on a terminal too
ENV_OFF = "NSCLI_NO_PROGRESS"


def enabled(console: Console) -> bool:
    return console.is_terminal and not os.environ.get(ENV_OFF)


class RunProgress:
    """``with RunProgress(console, runs) as p: res = p.simulate(sc); with p.phase("rerun"): ...``

    Shows an overall bar over the runs (when there are several) and one for the current
    simulation: the step count if :func:`nscli.runner.simulate` accepts a ``progress``
    callback, else a pulsing bar with the elapsed time. Transient: the bars vanish when
    done, leaving the tables. Disabled (no output at all) when not on a terminal.
    """

    def __init__(self, console: Console, runs: int = 1) -> None:
        self.on = enabled(console)
        self.progress = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                                 TaskProgressColumn(), TimeElapsedColumn(), console=console,
                                 disable=not self.on, transient=True)
        self.runs = runs
        self.overall: TaskID | None = None

    def __enter__(self) -> RunProgress:
        self.progress.__enter__()
        if self.runs > 1:
            self.overall = self.progress.add_task(f"{self.runs} runs", total=self.runs)
        return self

    def __exit__(self, *exc) -> None:
        self.progress.__exit__(*exc)

    def simulate(self, sc):
        from ..runner import simulate

        N = sc.sim.steps
        task = self.progress.add_task(f"simulating {sc.name} / {sc.method}", total=N if self.on else None)
        try:
            if self.on and "progress" in inspect.signature(simulate).parameters:
                last = [0.0]

                def tick(k: int, total: int | None = None) -> None:
                    now = time.monotonic()
                    if now - last[0] > 0.1:
                        last[0] = now
                        self.progress.update(task, completed=k)

                res = simulate(sc, progress=tick)
            else:
                if self.on:
                    self.progress.update(task, total=None)
                res = simulate(sc)
        finally:
            self.progress.remove_task(task)
        return res

    @contextmanager
    def phase(self, description: str):
        task = self.progress.add_task(description, total=None)
        try:
            yield
        finally:
            self.progress.remove_task(task)

    def advance(self) -> None:
        if self.overall is not None:
            self.progress.advance(self.overall)
