"""`nscli --help`, `--version` and `validate` do not import the simulation stack."""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
from pathlib import Path

import click
import pytest

from nscli import cli

ROOT = Path(__file__).resolve().parent.parent
STACK = ("pybullet", "rerun", "matplotlib", "pandas", "pyarrow", "mcap")


def _imported(*args: str) -> dict[str, bool]:
    code = ("import sys, json\nfrom nscli.cli import main\n"
            f"try:\n    main({list(args)!r})\nexcept SystemExit:\n    pass\n"
            f"print(json.dumps({{m: m in sys.modules for m in {list(STACK) + ['numba', 'pinocchio']!r}}}))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("args", [["--help"], ["--version"]])
def test_help_and_version_import_nothing_heavy(args):
    got = _imported(*args)
    assert not any(got.values()), got


def test_validate_imports_no_simulation_or_recording():
    got = _imported("validate", "scenarios/panda_table.yaml")
    assert not any(got[m] for m in STACK), got


def test_listed_help_is_the_commands_own():
    """cli.COMMANDS holds the first paragraph of each command's help, for the listing of
    `nscli --help` without importing the commands."""
    ctx = click.Context(cli.main)
    for name, (_, _, text) in cli.COMMANDS.items():
        cmd = cli.main.get_command(ctx, name)
        assert cmd is not None and cmd.name == name
        assert inspect.cleandoc(cmd.help).split("\n\n")[0].replace("\n", " ") == text, name
