"""Where the data shipped with nscli lives: robot descriptions, scenarios, the suite and its baselines.

The repository's top-level folders ``robots/``, ``scenarios/`` and ``results/`` *are* the
packages ``nscli._data.robots``, ``nscli._data.scenarios`` and ``nscli._data.results``:
``setup.py`` maps them (``package_dir=DATA``; which files each one ships are the
package-data globs of ``pyproject.toml``, ``[tool.setuptools.package-data]``), so a wheel
holds them under ``nscli/_data/`` and an editable install finds them where they are in
the checkout, both through :mod:`importlib.resources`. There is one copy of each file.

(Importing a data package sets it as an attribute of this one: no function here is
named ``robots``, ``scenarios`` or ``results``.)

User folders come first wherever a name is looked up (see :func:`resolve_scenario`,
:func:`nscli.robot.robot_dirs`); these are the last resort.
"""

from __future__ import annotations

import importlib.resources
import importlib.util
from pathlib import Path

#: shipped folder -> the package it is installed as
PACKAGES = {"robots": "nscli._data.robots", "scenarios": "nscli._data.scenarios", "results": "nscli._data.results"}
#: the user's scenario folder, relative to the working directory (what `nscli init` writes)
USER_SCENARIOS = Path("scenarios")
SUITE = "suite.yaml"
CONSTRAINTS = "constraints.txt"  # in results/: the library versions the baselines were made with


def folder(name: str) -> Path:
    """The installed folder of ``robots``, ``scenarios`` or ``results``.

    Read through :func:`importlib.resources.files`; a source tree run without an install
    that knows the mapping (an editable install made before it, or ``PYTHONPATH=.``)
    falls back to the same folder of the checkout this package sits in.
    """
    pkg = PACKAGES[name]
    if importlib.util.find_spec(pkg) is not None:
        return Path(str(importlib.resources.files(pkg)))
    here = Path(__file__).resolve().parent.parent.parent / name
    if here.is_dir():
        return here
    raise FileNotFoundError(f"nscli's shipped {name}/ is not installed ({pkg}); reinstall nscli")


def scenario_files() -> dict[str, Path]:
    """Shipped scenario name -> file (the suite file is not a scenario)."""
    return {p.stem: p for p in sorted(folder("scenarios").glob("*.yaml")) if p.name != SUITE}


def suite_file() -> Path:
    return folder("scenarios") / SUITE


def baselines_dir() -> Path:
    return folder("results") / "baselines"


def constraints_file() -> Path:
    return folder("results") / CONSTRAINTS


def in_installed_package(path: Path) -> bool:
    """Whether ``path`` lies inside the installed nscli package (a wheel's ``nscli/_data/``):
    nscli writes nothing there. The folders of an editable install (a checkout) are not."""
    return Path(path).resolve().is_relative_to(Path(__file__).resolve().parent.parent)


def is_name(arg: str | Path) -> bool:
    """A bare scenario name: no folder part and no suffix (``panda_table``)."""
    s = str(arg)
    return bool(s) and "/" not in s and "\\" not in s and Path(s).suffix == "" and s not in (".", "..")


def resolve_scenario(arg: str | Path) -> Path:
    """A scenario argument as a file: an existing path as given; a bare name is
    ``scenarios/NAME.yaml`` of the working directory if that exists, else the shipped
    scenario NAME. Anything else comes back unchanged (the loader reports it)."""
    p = Path(arg)
    if p.exists() or not is_name(arg):
        return p
    for cand in (USER_SCENARIOS / f"{p.name}.yaml", folder("scenarios") / f"{p.name}.yaml"):
        if cand.is_file():
            return cand
    return p
