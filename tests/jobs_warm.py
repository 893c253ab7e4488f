"""A warm-up function for tests/test_jobs.py: records each call in a file named by the
process id, in a folder of this test session (the process group), so that a test can
count how often each worker process warmed up."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def folder() -> Path:
    return Path(tempfile.gettempdir()) / f"nscli-test-warm-{os.getuid()}-{os.getpgrp()}"


def record() -> None:
    d = folder()
    d.mkdir(exist_ok=True)
    with open(d / str(os.getpid()), "a") as f:
        f.write("warm\n")
