"""The sweep driver: plan, skip what is finished, run the rest, write each run as it arrives."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from .. import results
from ..jobs import FAILED, Engine, Lost, Outcome, kernel_mode_here
from ..jobs import execute as execute_job
from .design import SweepDesign
from .figures import make_figures
from .figures import preload as preload_figures
from .plan import RunSpec, plan
from .storage import read_record, runs_dir, sweep_root, write_outcome
from .sweepfile import SWEEP_SCHEMA
from .table import collect, write_table


def execute(spec: RunSpec) -> Outcome:
    """Run one spec in this process (what every engine does with its job)."""
    return execute_job(spec.job(kernel_mode_here()))


@dataclass
class Progress:
    """Counts of one invocation (``skipped``: finished before it started)."""

    planned: int = 0
    skipped: int = 0
    todo: int = 0
    ok: int = 0
    diverged: int = 0
    failed: int = 0
    lost: int = 0
    lost_reasons: list[str] = field(default_factory=list)

    @property
    def done(self) -> int:
        return self.ok + self.diverged + self.failed


@dataclass(frozen=True)
class SweepResult:
    root: Path
    progress: Progress
    table: pd.DataFrame  # every finished run of the plan, in plan order
    files: tuple[Path, ...]  # table.parquet, table.csv, figures
    wall_s: float
    warnings: tuple[str, ...] = ()


def run_sweep(design: SweepDesign, out: Path, engine: Engine, *, retry_failed: bool = False,
              figures: bool = True, on_start: Callable[[Progress], None] | None = None,
              on_result: Callable[[Progress, RunSpec, Outcome | Lost], None] | None = None) -> SweepResult:
    """Plan, skip what is finished, run the rest on ``engine``, write each run as it completes,
    then the table and the figures. An interruption (KeyboardInterrupt, or an engine that
    cannot go on: :class:`nscli.jobs.EngineError`) propagates after the finished runs are on disk."""
    t0 = time.perf_counter()
    specs = plan(design)
    root = sweep_root(out, design)
    rdir = runs_dir(root)
    prog = Progress(planned=len(specs))
    todo = []
    for s in specs:
        rec = read_record(rdir / s.run_id)
        if rec is None or (retry_failed and rec["status"] == FAILED):
            todo.append(s)
    prog.skipped, prog.todo = len(specs) - len(todo), len(todo)
    results.atomic_write(root / "sweep.json", (json.dumps(_design_doc(design, specs), indent=2, default=str) + "\n").encode(),
                         root=root)
    revs: dict[str, str | None] = {}
    if on_start:
        on_start(prog)
    by_id = {s.run_id: s for s in todo}
    kernels = kernel_mode_here()
    it = engine.run([s.job(kernels) for s in todo])
    # matplotlib imported while the first runs start (a local pool's workers fork once its
    # forkserver has warmed up), not after the last one
    pre = threading.Thread(target=preload_figures, name="nscli-figures-import", daemon=True) if figures else None
    if pre is not None:
        pre.start()
    try:
        for job, outcome in it:
            spec = by_id[job.key]
            if isinstance(outcome, Lost):
                prog.lost += 1
                prog.lost_reasons.append(outcome.reason)
            else:
                folder = str(Path(spec.file).resolve().parent)
                if folder not in revs:
                    revs[folder] = results.git_revision(Path(folder))
                write_outcome(root, design.name, spec, outcome, engine.name, revs[folder])
                setattr(prog, outcome.status, getattr(prog, outcome.status) + 1)
            if on_result:
                on_result(prog, spec, outcome)
    finally:
        close = getattr(it, "close", None)
        if close:
            close()
    table = collect(root, specs)
    files = list(write_table(table, root))
    warnings: list[str] = []
    if figures and len(table):
        if pre is not None:
            pre.join()
        # the pool's processes are idle now: they draw the figures side by side
        processes = getattr(engine, "workers", 1) if engine.name == "pool" else 1
        figs, warnings = make_figures(table, design, root, processes=processes)
        files += figs
    return SweepResult(root, prog, table, tuple(files), time.perf_counter() - t0, tuple(warnings))


def _design_doc(design: SweepDesign, specs: list[RunSpec]) -> dict:
    return {
        "sweep_schema": SWEEP_SCHEMA,
        "name": design.name,
        "description": design.description,
        "source": design.source,
        "scenarios": [str(p) for p in design.scenarios],
        "methods": list(design.methods),
        "seeds": list(design.seeds),
        "seed": design.base_seed,
        "set": [list(o) for o in design.fixed],
        "grid": {a.key: list(a.values) for a in design.grid},
        "variations": [vars(v) for v in design.variations],
        "runs": [s.run_id for s in specs],
        "written": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
