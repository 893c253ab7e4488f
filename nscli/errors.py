"""One exception hierarchy for nscli.

Library code raises these; the CLI turns them into one-paragraph messages and exit
codes at the boundary (see :mod:`nscli.cli`).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class NscliError(Exception):
    """Base class of every error nscli raises on purpose."""


class ScenarioError(NscliError):
    """A scenario (or robot description) file is invalid.

    Attributes:
        file: the file that holds the bad value.
        path: the key path inside it, e.g. ``tasks[2].frame``.
        message: what is wrong and what would be valid.
    """

    def __init__(self, file: str, path: str, message: str) -> None:
        self.file = str(file)
        self.path = path
        self.message = message
        where = f"{self.file}: {path}: " if path else f"{self.file}: "
        super().__init__(where + message)


class RobotError(NscliError):
    """A robot model cannot be built (missing URDF, unknown joint, ...)."""


def did_you_mean(name: str, candidates: Iterable[str], limit: int = 12) -> str:
    """A hint listing ``candidates``, the closest matches to ``name`` first."""
    cands = list(dict.fromkeys(candidates))
    close = difflib.get_close_matches(name, cands, n=3, cutoff=0.4)
    ordered = close + [c for c in cands if c not in close]
    shown = ", ".join(repr(c) for c in ordered[:limit])
    more = f" (+{len(ordered) - limit} more)" if len(ordered) > limit else ""
    if close:
        return f"did you mean {close[0]!r}? valid: {shown}{more}"
    return f"valid: {shown}{more}"
