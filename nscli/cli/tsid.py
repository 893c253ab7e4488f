"""``nscli tsid``: the separate environment that ``method: tsid`` runs TSID in."""

from __future__ import annotations

import json
from pathlib import Path

import click


@click.group("tsid")
def tsid_cmd() -> None:
    """TSID's own Python environment for `method: tsid` (TSID cannot be installed beside pin 4).

    \b
    Example:
      nscli tsid setup                 # a venv in ~/.cache/nscli/tsid-venv (a few minutes)
      nscli tsid setup --dir .venv-tsid && export NSCLI_TSID_PYTHON=.venv-tsid/bin/python
      nscli tsid status
    """


@tsid_cmd.command("setup")
@click.option("--dir", "folder", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder of the new venv (default: $XDG_CACHE_HOME/nscli/tsid-venv, i.e. ~/.cache/nscli/tsid-venv).")
@click.option("--python", "python", default=None, help="Interpreter to make the venv from (default: nscli's).")
def setup_cmd(folder: Path | None, python: str | None) -> None:
    """Create the TSID environment: a venv with tsid 1.7.1 on pin 3.4.0 (and the urdfdom/tinyxml2
    builds its libraries need), tsid's package layout fixed, `import tsid` checked.

    nscli finds the default folder by itself; for another one set NSCLI_TSID_PYTHON to its python.
    Running it again on an existing folder re-installs the pins and re-checks it.

    \b
    Example:
      nscli tsid setup --dir .venv-tsid
    """
    from ..tsid_env import setup

    setup(folder, python, log=lambda m: click.echo(f"nscli tsid setup: {m}", err=True))


@tsid_cmd.command("status")
def status_cmd() -> None:
    """Say which TSID environment `method: tsid` uses and what it imports (exit 1 if none).

    \b
    Example:
      nscli tsid status
    """
    from ..tsid_env import find_python, versions

    py = find_python()
    click.echo(f"{py}: {json.dumps(versions(py))}")
