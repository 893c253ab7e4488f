"""One exception hierarchy for nscli.

Library code raises these; the CLI turns them into one-paragraph messages and exit
codes at the boundary (see :mod:`nscli.cli`).
"""

from __future__ import annotations

import difflib
import reprlib
from collections.abc import Iterable
from typing import Any

#: the longest message an error carries; longer ones are cut (a value quoted in full
#: could be megabytes: an expanded YAML alias, a long list)
MAX_MESSAGE = 2000


class NscliError(Exception):
    """Base class of every error nscli raises on purpose.

    The CLI prints ``str(error)`` as one paragraph and exits 1 (see :mod:`nscli.cli`);
    messages are cut at :data:`MAX_MESSAGE` characters.
    """

    def __str__(self) -> str:
        text = super().__str__()
        return text if len(text) <= MAX_MESSAGE else text[:MAX_MESSAGE] + f"... ({len(text) - MAX_MESSAGE} more characters)"


def short(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to about ``limit`` characters, for quoting a value in a message.

    Large containers are not rendered in full first (reprlib stops early)."""
    r = reprlib.Repr()
    r.maxstring = r.maxother = max(limit, 12)
    r.maxlist = r.maxtuple = r.maxdict = r.maxset = 6
    r.maxlevel = 3
    r.maxlong = 40
    text = r.repr(value)
    return text if len(text) <= limit + 10 else text[:limit] + "..."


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
    if not cands:
        return "there is nothing to choose from"
    close = difflib.get_close_matches(name, cands, n=3, cutoff=0.4)
    ordered = close + [c for c in cands if c not in close]
    shown = ", ".join(repr(c) for c in ordered[:limit])
    more = f" (+{len(ordered) - limit} more)" if len(ordered) > limit else ""
    if close:
        return f"did you mean {close[0]!r}? valid: {shown}{more}"
    return f"valid: {shown}{more}"
