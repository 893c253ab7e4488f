"""The CLI's standard streams: the console width, and a reader that went away.

- Width: on a terminal rich asks the terminal (``COLUMNS`` overrides it); off a terminal
  (CI logs, files, pipes) ``COLUMNS`` if set, else no wrapping at all, so paths and
  commands stay on one line.
- A closed pipe (``nscli sweep ... | head -1``): the command stops quietly with
  :data:`EXIT_BROKEN_PIPE` (141 = 128 + SIGPIPE, what a shell reports for ``yes | head -1``),
  not with an error status of its own and not with Python's flush error at exit.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import NoReturn

import rich.console

EXIT_BROKEN_PIPE = 128 + int(getattr(signal, "SIGPIPE", 13))
NO_WRAP = 10_000  # [columns] off a terminal without COLUMNS: longer lines than any output


def width() -> int | None:
    """The console width to use (None: let rich ask the terminal or read ``COLUMNS``)."""
    cols = os.environ.get("COLUMNS", "").strip()
    if (cols.isdigit() and int(cols) > 0) or sys.stdout.isatty():
        return None
    return NO_WRAP


def exit_on_broken_pipe() -> NoReturn:
    """Stop quietly: the reader of stdout or stderr is gone."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
    except OSError:  # pragma: no cover
        devnull = None
    for stream in (sys.stdout, sys.stderr):
        try:
            if devnull is not None:
                os.dup2(devnull, stream.fileno())  # the flush at exit goes nowhere instead of failing
        except (OSError, ValueError, AttributeError):
            pass
    raise SystemExit(EXIT_BROKEN_PIPE)


class Console(rich.console.Console):
    """rich's Console with the CLI's broken-pipe rule (rich's own exits 1)."""

    def on_broken_pipe(self) -> None:
        self.quiet = True
        exit_on_broken_pipe()


def console(stderr: bool = False) -> Console:
    return Console(stderr=stderr, highlight=False, width=width())
