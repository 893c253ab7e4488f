"""`nscli --help`, `--version` and `validate` do not import the simulation stack; numba is
imported only when a compiled kernel is used."""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import click
import pytest

from nscli import cli

ROOT = Path(__file__).resolve().parent.parent
STACK = ("pybullet", "rerun", "matplotlib", "pandas", "pyarrow", "mcap")
#: what validate does not need either: the compiled kernels (numba, and the scipy it loads),
#: the runner and nscli.check (imported only for suite files)
COMPILED = ("numba", "scipy", "nscli.runner", "nscli.check", "nscli.kernels.hierarchy", "nscli.kernels.step")


def _modules(code: str, modules, env=None) -> dict[str, bool]:
    code = f"import sys, json\n{code}\nprint(json.dumps({{m: m in sys.modules for m in {list(modules)!r}}}))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _imported(*args: str) -> dict[str, bool]:
    code = f"from nscli.cli import main\ntry:\n    main({list(args)!r})\nexcept SystemExit:\n    pass"
    return _modules(code, list(STACK) + list(COMPILED) + ["pinocchio"])


@pytest.mark.parametrize("args", [["--help"], ["--version"]])
def test_help_and_version_import_nothing_heavy(args):
    got = _imported(*args)
    assert not any(got.values()), got


def test_validate_imports_no_simulation_or_recording():
    got = _imported("validate", "scenarios/panda_table.yaml")
    assert not any(got[m] for m in STACK), got


@pytest.mark.parametrize("name", ["panda_table", "baxter_hands", "planar4_sim1"])
def test_validate_imports_no_compiled_kernels(name):
    """validate estimates the time step with the numpy reference kernels (nscli.cli.validate)."""
    got = _imported("validate", f"scenarios/{name}.yaml")
    assert got["pinocchio"] and not any(got[m] for m in COMPILED), got


def test_numpy_kernel_runs_never_import_numba():
    """NSCLI_KERNELS=numpy: every object takes the numpy path, so numba is never imported
    (the kernel modules are imported at their first use, nscli.kernels.lazy)."""
    code = ("from nscli.scenario import load_scenario\nfrom nscli.runner import simulate\n"
            "for f in ('panda_table', 'planar4_sim1', 'baxter_hands', 'planar3_singularity', 'slider_wall'):\n"
            "    simulate(load_scenario(f'scenarios/{f}.yaml', {'sim.duration': 0.01}))")
    env = dict(os.environ, NSCLI_KERNELS="numpy")
    got = _modules(code, ["numba", "nscli.runner"], env=env)
    assert got == {"numba": False, "nscli.runner": True}, got
    got = _modules(code, ["numba"], env=dict(os.environ, NSCLI_KERNELS="compiled"))
    assert got == {"numba": True}, got  # the check can fail: a compiled run does import it


def test_lazy_kernel_module_is_the_module():
    from nscli import kernels
    from nscli.kernels import step

    lazy = kernels.lazy("step")
    assert lazy.compliance_force is step.compliance_force and lazy.cholesky_inverse is step.cholesky_inverse
    with pytest.raises(AttributeError):
        lazy.no_such_kernel  # noqa: B018


def test_validate_time_step_estimate_is_the_runs():
    """validate's estimate (numpy kernels) and run's (compiled, recorded in metrics.json)
    agree to rounding and in status on every shipped scenario."""
    from nscli.cli.validate import KERNELS
    from nscli.scenario import load_scenario

    assert KERNELS == "numpy"
    files = sorted(p for p in (ROOT / "scenarios").glob("*.yaml") if p.name != "suite.yaml")
    assert len(files) >= 10
    for f in files:
        a, b = load_scenario(f, kernels="numpy").accuracy, load_scenario(f, kernels="compiled").accuracy
        assert a.status == b.status, f
        for k in ("fastest_mode", "h", "rho", "dt_ok"):
            assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-12, abs=1e-300), (f, k)


def test_listed_help_is_the_commands_own():
    """cli.COMMANDS holds the first paragraph of each command's help, for the listing of
    `nscli --help` without importing the commands."""
    ctx = click.Context(cli.main)
    for name, (_, _, text) in cli.COMMANDS.items():
        cmd = cli.main.get_command(ctx, name)
        assert cmd is not None and cmd.name == name
        assert inspect.cleandoc(cmd.help).split("\n\n")[0].replace("\n", " ") == text, name


def test_lazy_kernel_module_copies_and_probes_without_recursion():
    """copy/pickle make the object without __init__ and probe it for __setstate__ and the
    like: such probes answer AttributeError without importing the module (they used to
    recurse on the missing _name until RecursionError)."""
    import copy
    import pickle

    from nscli import kernels

    lazy = kernels.lazy("step")
    assert not hasattr(lazy, "__wrapped__")  # inspect.unwrap's probe (doctest, pytest)
    assert "compliance_force" not in vars(lazy)  # a dunder probe imports nothing
    for dup in (copy.copy(lazy), copy.deepcopy(lazy), pickle.loads(pickle.dumps(lazy))):
        assert dup.compliance_force is lazy.compliance_force
