"""Running a shipped scenario in tests: simulate, refuse divergence, compute the metrics."""

from __future__ import annotations

from pathlib import Path

from nscli import metrics
from nscli.kernels import using
from nscli.runner import simulate
from nscli.scenario import load_scenario

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


def run(name: str, **overrides):
    """(RunResult, metrics) of scenarios/<name>.yaml with key-path ``overrides``."""
    sc = load_scenario(SCEN / f"{name}.yaml", overrides)
    res = simulate(sc)
    assert not res.diverged, res.diverged_reason
    return res, metrics.compute(res)


def twins(make):
    """(compiled, reference) results of make() built under each kernel mode (NSCLI_KERNELS)."""
    with using("compiled"):
        c = make()
    with using("numpy"):
        r = make()
    return c, r
