"""Starting a project of one's own from the shipped data: ``nscli init``.

Copies shipped scenarios, or the shipped suite with the scenarios it names and its
baselines, into a folder laid out as nscli looks for things from there::

    DIR/scenarios/<name>.yaml          run by name (`nscli run <name>`, before the shipped one)
    DIR/scenarios/suite.yaml           the default suite of `nscli check`
    DIR/results/baselines/<run>/<method>.json
    DIR/results/constraints.txt        the library versions they were made with (pip install -c)

The plan is made and checked before anything is written: a file that exists with other
content is refused (unless ``force``), an identical one is left alone; DIR may be a
symbolic link, but nothing below it that would be written (``scenarios/``,
``results/baselines/<run>/``, a file) may be one (:func:`nscli.writing.check_output`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from . import _data
from .errors import NscliError, did_you_mean


class InitError(NscliError):
    """``nscli init`` cannot copy what was asked."""


@dataclass(frozen=True)
class Copy:
    source: Path
    target: Path  # relative to the destination folder
    state: str  # "new", "same" (identical file there), "replace" (other content, force), "conflict"


def plan(names: list[str], dest: Path, force: bool = False) -> list[Copy]:
    """What ``nscli init NAME...`` (or, without names, the suite) would copy into ``dest``."""
    src_dir = _data.folder("scenarios")
    pairs: list[tuple[Path, Path]] = []
    if names:
        shipped = _data.scenario_files()
        for n in names:
            stem = Path(n).stem if Path(n).suffix in (".yaml", ".yml") else n
            if stem not in shipped:
                raise InitError(f"{n}: not a shipped scenario; {did_you_mean(stem, list(shipped))} (`nscli list scenarios`)")
            pairs.append((shipped[stem], _data.USER_SCENARIOS / shipped[stem].name))
    else:
        suite = _data.suite_file()
        pairs.append((suite, _data.USER_SCENARIOS / suite.name))
        for f in _suite_scenarios(suite):
            pairs.append((f, _data.USER_SCENARIOS / f.relative_to(src_dir)))
        base = _data.baselines_dir()
        for f in sorted(base.glob("*/*.json")):
            pairs.append((f, Path("results") / "baselines" / f.relative_to(base)))
        pairs.append((_data.constraints_file(), Path("results") / _data.CONSTRAINTS))
    for src, rel in list(pairs):  # a scenario's own robot files (`robot.urdf:` beside the data)
        if src.suffix in (".yaml", ".yml") and rel.parent == _data.USER_SCENARIOS:
            pairs.extend(_robot_files(src, rel))
    from .writing import check_output

    rels = list(dict.fromkeys(rel for _, rel in pairs))
    check_output(dest, children=tuple(dict.fromkeys(str(r.parent) for r in rels if r.parent.parts)),
                 files=tuple(str(r) for r in rels), what="--dir")  # nothing through a link, nor into a file
    out: list[Copy] = []
    seen: set[Path] = set()
    for src, rel in pairs:
        if rel in seen:
            continue
        seen.add(rel)
        tgt = dest / rel
        if not tgt.exists():
            state = "new"
        elif tgt.is_file() and tgt.read_bytes() == src.read_bytes():
            state = "same"
        else:
            state = "replace" if force and tgt.is_file() else "conflict"
        out.append(Copy(src, rel, state))
    return out


def _robot_files(scenario: Path, rel: Path) -> list[tuple[Path, Path]]:
    """The URDF a shipped scenario names by path (``robot.urdf``) and the mesh files that URDF
    names by relative path, at the same places relative to the copied scenario."""
    import os
    import re

    try:
        raw = yaml.safe_load(scenario.read_text()) or {}
    except yaml.YAMLError:
        return []
    urdf = (raw.get("robot") or {}).get("urdf") if isinstance(raw.get("robot"), dict) else None
    if not isinstance(urdf, str) or Path(urdf).is_absolute():
        return []
    src = (scenario.parent / urdf).resolve()
    if not src.is_file():
        return []
    target = Path(os.path.normpath(rel.parent / urdf))
    if target.is_absolute() or target.parts[:1] == ("..",):
        return []  # it would land outside the destination folder
    out = [(src, target)]
    for m in re.findall(r'filename="([^":]+)"', src.read_text()):
        mf = (src.parent / m).resolve()
        mt = Path(os.path.normpath(target.parent / m))
        if mf.is_file() and not mt.is_absolute() and mt.parts[:1] != ("..",):
            out.append((mf, mt))
    return out


def _suite_scenarios(suite: Path) -> list[Path]:
    """The scenario files the shipped suite names (each inside the shipped scenarios folder)."""
    raw = yaml.safe_load(suite.read_text()) or {}
    folder = suite.parent.resolve()
    files: list[Path] = []
    for run in raw.get("runs") or []:
        f = (suite.parent / str(run["scenario"])).resolve()
        if not f.is_relative_to(folder):  # the layout of DIR/scenarios/ could not hold it
            raise InitError(f"{suite}: runs: {run['scenario']} lies outside the suite's folder; cannot copy it")
        files.append(f)
    return list(dict.fromkeys(files))


def copy(copies: list[Copy], dest: Path) -> list[Copy]:
    """Write the plan's new and replaced files (atomically, file by file); refuse on a conflict."""
    bad = [c for c in copies if c.state == "conflict"]
    if bad:
        shown = ", ".join(str(c.target) for c in bad[:5]) + (", ..." if len(bad) > 5 else "")
        raise InitError(f"{dest}: {len(bad)} file(s) exist with other content ({shown}); nothing was written. "
                        "Move them away, choose another folder (--dir), or overwrite them with --force")
    from .results import atomic_write  # (results imports the runner: not at import time of the CLI)

    written = [c for c in copies if c.state in ("new", "replace")]
    for c in written:
        atomic_write(dest / c.target, c.source.read_bytes(), root=dest, what="--dir")
    return written
