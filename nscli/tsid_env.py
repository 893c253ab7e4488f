"""TSID's own Python environment, and the worker process that runs in it (``method: tsid``).

TSID cannot be installed beside the project's Pinocchio 4 (its wheels crash against pin
4.x; issue 13, item 3). What works is a separate virtual environment with the pins of
:data:`PINS` (tsid 1.7.1 on pin 3.4.0, and the urdfdom/tinyxml2 builds its libraries
were linked against), where nscli starts :mod:`nscli.tsid_worker` and talks to it over a
pipe (:class:`Worker`).

- ``nscli tsid setup [--dir D]`` creates it (:func:`setup`): ``python -m venv D``, ``pip
  install`` the pins, and the layout fix tsid 1.7.1's wheel needs (its package is
  installed one folder too deep, ``tsid/tsid/__init__.py``: the file is copied up), then
  checks that ``import tsid`` works there. Default D: ``$XDG_CACHE_HOME/nscli/tsid-venv``
  (``~/.cache/nscli/tsid-venv``).
- An existing environment is used through ``NSCLI_TSID_PYTHON`` (its python
  executable); else the default folder, if set up.
"""

from __future__ import annotations

import collections
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from . import tsid_worker as proto
from .errors import NscliError

#: what ``nscli tsid setup`` installs (measured to import and solve together on CPython 3.10-3.12 x86_64)
PINS = ("tsid==1.7.1", "pin==3.4.0", "cmeel-urdfdom==4.0.1", "cmeel-tinyxml2==10.0.0")
PYTHON_ENV = "NSCLI_TSID_PYTHON"
#: written into a finished environment: the pins and the versions it imports
MARKER = "nscli-tsid.json"


class TsidUnavailable(NscliError):
    """No TSID environment (or a broken one)."""


def default_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "nscli" / "tsid-venv"


def _venv_python(d: Path) -> Path:
    return d / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def find_python() -> Path:
    """The python of the TSID environment: ``NSCLI_TSID_PYTHON``, else the default folder's."""
    env = os.environ.get(PYTHON_ENV)
    if env:
        p = Path(env)
        if not p.is_file():
            raise TsidUnavailable(f"{PYTHON_ENV}={env} is not a file; point it at the python executable of a TSID "
                                  "environment (made by `nscli tsid setup --dir DIR`: DIR/bin/python)")
        return p
    d = default_dir()
    py = _venv_python(d)
    if py.is_file() and (d / MARKER).is_file():
        return py
    raise TsidUnavailable("method tsid needs a TSID environment, and none was found: create one with "
                          f"`nscli tsid setup` (a separate venv in {d}, a few minutes), or set {PYTHON_ENV} to the "
                          "python of an existing one")


def available() -> tuple[bool, str]:
    """(a TSID environment is usable, why not / its python) - for tests that skip without one."""
    try:
        py = find_python()
    except TsidUnavailable as exc:
        return False, str(exc)
    try:
        return True, json.dumps(versions(py))
    except TsidUnavailable as exc:
        return False, str(exc)


def versions(python: Path) -> dict:
    """The versions the environment of ``python`` imports (tsid, pinocchio, numpy, python)."""
    r = subprocess.run([str(python), "-I", proto.__file__, "--versions"], capture_output=True, text=True)
    if r.returncode != 0:
        tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
        raise TsidUnavailable(f"the TSID environment of {python} cannot import tsid ({tail}); recreate it with "
                              "`nscli tsid setup`")
    return json.loads(r.stdout.strip().splitlines()[-1])


def setup(target: Path | None = None, python: str | None = None, log=print) -> Path:
    """Create the TSID environment in ``target`` (default :func:`default_dir`); its python.

    ``python``: the interpreter to make the venv from (default: the one running nscli).
    """
    d = (target or default_dir()).resolve()
    py = _venv_python(d)
    t0 = time.monotonic()

    def run(cmd: list[str], what: str) -> str:
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            tail = "\n".join((r.stderr or r.stdout).strip().splitlines()[-5:])
            raise TsidUnavailable(f"nscli tsid setup: {what} failed ({' '.join(cmd[:4])} ...):\n{tail}")
        return r.stdout

    if not py.is_file():
        log(f"creating the venv {d}")
        run([python or sys.executable, "-m", "venv", str(d)], "creating the venv")
    log(f"installing {' '.join(PINS)}")
    run([str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", *PINS], "pip install")
    fix_layout(py)
    v = versions(py)
    (d / MARKER).write_text(json.dumps({"pins": list(PINS), "versions": v}, indent=1) + "\n")
    log(f"TSID {v['tsid']} with Pinocchio {v['pinocchio']} ready in {d} ({time.monotonic() - t0:.0f} s); "
        f"nscli finds it there, or set {PYTHON_ENV}={py}")
    return py


def fix_layout(python: Path) -> bool:
    """tsid 1.7.1's wheel installs its package as ``tsid/tsid/__init__.py`` beside the
    extension module in ``tsid/``: copy the ``__init__.py`` one folder up (True if it did)."""
    code = ("import sysconfig, sys; v = 'python%d.%d' % sys.version_info[:2]; "
            "print(sysconfig.get_paths()['purelib'] + '/cmeel.prefix/lib/' + v + '/site-packages/tsid')")
    r = subprocess.run([str(python), "-I", "-c", code], capture_output=True, text=True, check=True)
    pkg = Path(r.stdout.strip())
    inner, outer = pkg / "tsid" / "__init__.py", pkg / "__init__.py"
    if inner.is_file() and not outer.is_file():
        shutil.copyfile(inner, outer)
        return True
    return False


class Worker:
    """One :mod:`nscli.tsid_worker` process: the problem once, then one step per message."""

    def __init__(self, spec: dict, python: Path | None = None) -> None:
        self.python = python or find_python()
        self.n = len(spec["controlled"])
        self.size = proto.step_size(spec)
        self._err: collections.deque[str] = collections.deque(maxlen=40)
        self.proc = subprocess.Popen([str(self.python), "-I", proto.__file__], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        threading.Thread(target=self._drain, daemon=True).start()
        proto.write_frame(self.proc.stdin, json.dumps(spec).encode())
        reply = self._read()
        info = json.loads(reply)
        if "error" in info:
            self.close()
            raise TsidUnavailable(f"TSID could not build the problem: {info['error']}")
        self.info = info
        self._buf = np.empty(self.size)

    def _drain(self) -> None:
        assert self.proc.stderr is not None  # a PIPE (__init__)
        for line in self.proc.stderr:
            self._err.append(line.decode(errors="replace").rstrip())

    def _read(self) -> bytes:
        try:
            raw = proto.read_frame(self.proc.stdout)
        except EOFError:
            raw = None
        if raw is None:
            self.proc.wait(timeout=10)
            time.sleep(0.05)  # let the drain thread take the last lines
            tail = " | ".join(list(self._err)[-5:]) or "no message"
            raise TsidUnavailable(f"the TSID worker ({self.python}) ended (exit status {self.proc.returncode}): {tail}")
        return raw

    def step(self, x: np.ndarray) -> np.ndarray:
        """Send one step message (``x``: float64 of :func:`nscli.tsid_worker.step_size`); the reply
        [status, tau, dv, active] (:func:`nscli.tsid_worker.reply_size`)."""
        assert x.size == self.size, (x.size, self.size)
        proto.write_frame(self.proc.stdin, np.ascontiguousarray(x, dtype="<f8").tobytes())
        return np.frombuffer(self._read(), dtype="<f8")

    def close(self) -> None:
        p = self.proc
        assert p.stdin is not None and p.stdout is not None  # PIPEs (__init__)
        if p.poll() is None:
            try:
                proto.write_frame(p.stdin, b"")
                p.stdin.close()
                p.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                p.kill()
                p.wait()
        for f in (p.stdin, p.stdout):
            try:
                f.close()
            except OSError:
                pass


__all__ = ["MARKER", "PINS", "PYTHON_ENV", "TsidUnavailable", "Worker", "available", "default_dir", "find_python",
           "fix_layout", "setup", "versions"]
