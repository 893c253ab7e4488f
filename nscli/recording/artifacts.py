"""Recordings belong to one run: which run wrote a ``.rrd``/``.mcap``, and stale ones removed.

Every ``metrics.json`` has a ``run_id``. A rerun recording carries the run ids of its
runs as its recording id (``+``-joined in method order for a comparison), an MCAP log
its run's id in the ``nscli`` metadata record. When a run writes a folder, the
recordings it does not write this time are removed (they belong to an earlier run);
``nscli view`` refuses a recording whose run id differs from the folder's metrics.
"""

from __future__ import annotations

import json
from pathlib import Path

from . import COMPARE_RERUN_FILE, MCAP_FILE, RERUN_FILE


def remove_stale(folder: Path, keep: set[Path]) -> list[Path]:
    """Delete ``recording.rrd``/``log.mcap`` in a run folder unless in ``keep``; returns what went."""
    gone = []
    for name in (RERUN_FILE, MCAP_FILE):
        p = Path(folder) / name
        if p.is_file() and p.resolve() not in {k.resolve() for k in keep}:
            p.unlink()
            gone.append(p)
    return gone


def remove_stale_comparison(folder: Path, keep: set[Path]) -> list[Path]:
    """The same for a scenario folder's ``comparison.rrd``."""
    p = Path(folder) / COMPARE_RERUN_FILE
    if p.is_file() and p.resolve() not in {k.resolve() for k in keep}:
        p.unlink()
        return [p]
    return []


def recording_id(docs: list[dict]) -> str:
    """The rerun recording id of runs (their run ids, method order)."""
    return "+".join(str(d.get("run_id") or d.get("created") or "") for d in docs)


def rrd_run_ids(path: Path) -> list[str] | None:
    """The run ids a rerun recording was written from (None: unreadable or not an nscli recording)."""
    try:
        from rerun.chunk import RrdReader

        recs = RrdReader(str(path)).recordings()
    except Exception:
        return None
    ids = [r.recording_id for r in recs if r.application_id == "nscli"]
    return ids[0].split("+") if ids else None


def mcap_run_id(path: Path) -> str | None:
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            for rec in make_reader(f).iter_metadata():
                if rec.name == "nscli":
                    return rec.metadata.get("run_id") or None
    except Exception:
        return None
    return None


def metrics_run_ids(folder: Path) -> list[str] | None:
    """Run ids of a run folder (one) or of the method folders of a scenario folder (method order)."""
    from ..cli.plot import expand  # the same method order as the recordings

    folder = Path(folder)
    try:
        dirs = [folder] if (folder / "metrics.json").is_file() else expand((folder,))
        return [str(json.loads((d / "metrics.json").read_text()).get("run_id") or "") for d in dirs]
    except Exception:
        return None


def mismatch(path: Path) -> str | None:
    """Why the recording at ``path`` does not belong to the run(s) beside it, or None when it does.

    A file with no metrics.json beside it (a copied recording) is not judged.
    """
    path = Path(path)
    folder = path.parent
    if path.suffix.lower() == ".mcap":
        if not (folder / "metrics.json").is_file():
            return None
        ids = metrics_run_ids(folder) or []
        got_id = mcap_run_id(path)
        if got_id is None or got_id not in ids:
            return f"{path.name} was written by run {got_id or '(unknown: older nscli)'}, metrics.json by run {ids[0]}"
        return None
    if not (folder / "metrics.json").is_file() and path.name != COMPARE_RERUN_FILE:
        return None
    want = metrics_run_ids(folder)
    if not want:
        return None
    got = rrd_run_ids(path)
    single = (folder / "metrics.json").is_file()
    if got is None or (got != want if single else not set(got) <= set(want)):
        shown = "+".join(got) if got else "(unknown: older nscli)"
        return f"{path.name} was written by run {shown}, the metrics.json beside it by run {'+'.join(want)}"
    return None
