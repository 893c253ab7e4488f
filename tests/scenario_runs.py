"""Running a shipped scenario in tests: simulate, refuse divergence, compute the metrics."""

from __future__ import annotations

from pathlib import Path

from nscli import metrics
from nscli.kernels import using
from nscli.runner import simulate
from nscli.scenario import load_scenario

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
ROBOTS = SCEN.parent / "robots"


def run(name: str, **overrides):
    """(RunResult, metrics) of scenarios/<name>.yaml with key-path ``overrides``."""
    sc = load_scenario(SCEN / f"{name}.yaml", overrides)
    res = simulate(sc)
    assert not res.diverged, res.diverged_reason
    return res, metrics.compute(res)


def twins(make):
    """(compiled, numpy) results of make(mode) for each kernel mode; a make() without a
    parameter is built with that mode as the default (NSCLI_KERNELS, as load_scenario reads it)."""
    import inspect

    out = []
    for mode in ("compiled", "numpy"):
        with using(mode):
            out.append(make(mode) if inspect.signature(make).parameters else make())
    return tuple(out)


def arm4c_urdf(folder: Path, replacements, name: str = "arm4c.urdf") -> Path:
    """robots/arm4c.urdf with each (old, new) text of ``replacements`` replaced (each old text
    must occur once), written as ``folder/name`` beside a link to the shipped meshes/ (the
    URDF names its meshes relative to itself)."""
    text = (ROBOTS / "arm4c.urdf").read_text()
    for old, new in replacements:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "meshes").exists():
        (folder / "meshes").symlink_to(ROBOTS / "meshes")
    urdf = folder / name
    urdf.write_text(text)
    return urdf
