"""nscli as an installed package: the shipped data found through importlib.resources, user
folders before it, runs by name, `nscli init`, the version notes of `check`, the
constraints file and the package metadata. (The wheel itself is built, installed into a
fresh venv and smoke-tested outside the checkout by .ci/run.)"""

from __future__ import annotations

import fnmatch
import importlib.util
import json
import shutil
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from packaging.requirements import Requirement

import nscli
from nscli import _data, project
from nscli.check import environment_differences
from nscli.cli import main
from nscli.results import LIBRARIES
from nscli.robot import available_robots, robot_origins

ROOT = Path(__file__).resolve().parent.parent
CHECKOUT = Path(nscli.__file__).resolve().is_relative_to(ROOT)  # testing this checkout's code (editable install)
SHIPPED_ROBOTS = {"panda", "baxter", "ur5", "planar3", "planar4", "slider"}


def invoke(*args, env=None):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False, env=env)


# --------------------------------------------------------------------------- the shipped data


def test_shipped_data_is_package_data_found_through_importlib_resources():
    for name, pkg in _data.PACKAGES.items():
        spec = importlib.util.find_spec(pkg)
        assert spec is not None, f"{pkg} is not importable: reinstall nscli (pip install -e .)"
        assert Path(spec.origin).parent == _data.folder(name)
    assert SHIPPED_ROBOTS <= {p.stem for p in _data.folder("robots").glob("*.yaml")}
    assert {"panda_table", "planar4_sim1", "slider_wall"} <= set(_data.scenario_files())
    assert "suite" not in _data.scenario_files() and _data.suite_file().is_file()
    assert len(list(_data.baselines_dir().glob("*/*.json"))) >= 30
    if CHECKOUT:  # one copy: the editable install maps the checkout's own folders
        for name in _data.PACKAGES:
            assert _data.folder(name).samefile(ROOT / name)


def _globs() -> dict[str, list[str]]:
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return cfg["tool"]["setuptools"]["package-data"]


@pytest.mark.skipif(not CHECKOUT, reason="needs the checkout's folders")
def test_every_data_file_of_the_shipped_folders_is_in_the_wheel_globs():
    """A file added to robots/ or scenarios/ (a mesh, an SRDF, a sweep) must be shipped."""
    globs = _globs()
    ignored = {"__init__.py"}
    for name, pkg in _data.PACKAGES.items():
        top = ROOT / name
        files = [p for p in top.rglob("*") if p.is_file() and "__pycache__" not in p.parts and p.name not in ignored]
        if name == "results":  # only the baselines and the README are data; runs/, compare/ are output
            files = [p for p in files if p.relative_to(top).parts[0] in ("baselines", "README.md")]
        assert files
        for p in files:
            assert _shipped(p.relative_to(top).as_posix(), globs[pkg]), f"{name}/{p.relative_to(top)} is not in {pkg}'s globs"
    # data files inside the nscli package too (include-package-data is off: only the globs ship)
    for p in (ROOT / "nscli").rglob("*"):
        if not p.is_file() or p.suffix in (".py", ".pyc") or "__pycache__" in p.parts:
            continue
        pkg_dir = next(d for d in p.parents if (d / "__init__.py").is_file())
        pkg = ".".join(pkg_dir.relative_to(ROOT).parts)
        assert _shipped(p.relative_to(pkg_dir).as_posix(), globs.get(pkg, [])), f"{p.relative_to(ROOT)} is not in {pkg}'s globs"


def _shipped(rel: str, globs: list[str]) -> bool:
    """As setuptools' recursive globs: ``**`` matches zero or more folders."""
    def alts(g: str) -> list[str]:
        return [g, g[3:]] if g.startswith("**/") else [g, g.replace("/**/", "/")] if "/**/" in g else [g]
    return any(fnmatch.fnmatch(rel, a) for g in globs for a in alts(g))


# --------------------------------------------------------------------------- lookups


def test_run_a_shipped_scenario_by_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = invoke("run", "slider_wall", "--duration", 0.05, "--out", tmp_path / "out")
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "out" / "slider_wall" / "continuous" / "metrics.json").read_text())
    assert doc["metrics"]["steps"] == 50
    r = invoke("run", "slider_wal")
    assert r.exit_code == 1 and "did you mean 'slider_wall'" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "results").exists()


def test_user_scenario_folder_comes_before_the_shipped_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _data.resolve_scenario("slider_wall") == _data.scenario_files()["slider_wall"]
    r = invoke("init", "slider_wall")
    assert r.exit_code == 0, r.output
    mine = tmp_path / "scenarios" / "slider_wall.yaml"
    assert mine.read_bytes() == _data.scenario_files()["slider_wall"].read_bytes()
    assert _data.resolve_scenario("slider_wall") == Path("scenarios/slider_wall.yaml")
    assert _data.resolve_scenario("slider_wall.yaml") == Path("slider_wall.yaml")  # a path stays a path
    r = invoke("validate", "slider_wall")
    assert r.exit_code == 0 and r.output.split()[1] == "scenarios/slider_wall.yaml:", r.output
    out = invoke("list", "scenarios").output
    assert "scenarios/ (yours)" in out and "shipped with nscli" in out
    assert "`nscli run slider_wall` runs scenarios/slider_wall.yaml" in out
    assert "panda_table.yaml" in out.split("shipped with nscli")[1]


def _user_robot(folder: Path, description: str) -> None:
    folder.mkdir(parents=True)
    shutil.copy(_data.folder("robots") / "slider.urdf", folder)
    raw = yaml.safe_load((_data.folder("robots") / "slider.yaml").read_text())
    raw["description"] = description
    (folder / "slider.yaml").write_text(yaml.safe_dump(raw))


def test_user_robot_folders_come_before_the_shipped_robots(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    env_dir, beside = tmp_path / "env_robots", tmp_path / "proj" / "robots"
    _user_robot(env_dir, "from NSCLI_ROBOTS")
    _user_robot(beside, "beside the scenario")
    monkeypatch.setenv("NSCLI_ROBOTS", str(env_dir))
    assert available_robots()["slider"] == (env_dir / "slider.yaml").resolve()
    assert available_robots(tmp_path / "proj")["slider"] == (beside / "slider.yaml").resolve()
    assert available_robots()["panda"].parent == _data.folder("robots")
    origins = robot_origins()
    assert [s for s, _ in origins["slider"]] == ["NSCLI_ROBOTS", "shipped"]
    assert origins["panda"][0][0] == "shipped"
    out = invoke("list", "robots", env={"NSCLI_ROBOTS": str(env_dir)}).output
    block = out[out.index("slider  (from NSCLI_ROBOTS)"):]
    assert "source:  NSCLI_ROBOTS" in block.splitlines()[2] and "hides the one in shipped" in block.splitlines()[2]
    assert all(f"\n{name}  (" in "\n" + out for name in SHIPPED_ROBOTS), out


# --------------------------------------------------------------------------- nscli init and the suite


def test_init_copies_the_suite_and_check_runs_it_here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = invoke("init")
    assert r.exit_code == 0, r.output
    n_files = sum(1 for p in tmp_path.rglob("*") if p.is_file())
    suite = tmp_path / "scenarios" / "suite.yaml"
    assert suite.read_bytes() == _data.suite_file().read_bytes()
    copied = sorted(p.relative_to(tmp_path / "results" / "baselines") for p in (tmp_path / "results").rglob("*.json"))
    assert copied == sorted(p.relative_to(_data.baselines_dir()) for p in _data.baselines_dir().glob("*/*.json"))
    r = invoke("check", "--only", "slider_wall/continuous", "--json", tmp_path / "r.json")
    assert r.exit_code == 0, r.output
    rep = json.loads((tmp_path / "r.json").read_text())
    assert Path(rep["suite"]) == Path("scenarios/suite.yaml") and rep["counts"]["ok"] > 20
    assert (tmp_path / "results" / "constraints.txt").read_bytes() == _data.constraints_file().read_bytes()
    assert invoke("init").output.startswith(f"{n_files} file(s) already there and identical")


def test_init_refuses_to_overwrite_and_writes_nothing(tmp_path):
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "suite.yaml").write_text("suite: 1  # mine\n")
    r = invoke("init", "--dir", tmp_path)
    assert r.exit_code == 1 and "scenarios/suite.yaml" in r.output and "--force" in r.output
    assert (tmp_path / "scenarios" / "suite.yaml").read_text() == "suite: 1  # mine\n"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["scenarios", "suite.yaml"]
    r = invoke("init", "--dir", tmp_path, "--force")
    assert r.exit_code == 0 and "replaced" in r.output
    assert (tmp_path / "scenarios" / "suite.yaml").read_bytes() == _data.suite_file().read_bytes()
    r = invoke("init", "panda_tabel", "--dir", tmp_path)
    assert r.exit_code == 1 and "did you mean 'panda_table'" in r.output


def test_check_without_a_suite_here_checks_the_shipped_one_read_only(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = invoke("check", "--only", "slider_wall/dls")
    assert r.exit_code == 0 and "suite shipped with nscli" in r.output and "PASS" in r.output, r.output
    r = invoke("check", "--update")
    assert r.exit_code == 1 and "nscli init" in r.output
    assert list(tmp_path.iterdir()) == []
    assert _data.in_installed_package(Path(nscli.__file__).parent / "_data" / "results" / "baselines")
    assert not _data.in_installed_package(tmp_path)


def test_init_help_and_plan_of_names(tmp_path):
    r = invoke("init", "--help")
    assert r.exit_code == 0 and "Example" in r.output and "init" in invoke("--help").output
    plan = project.plan(["panda_table", "slider_wall.yaml"], tmp_path)
    assert [(str(c.target), c.state) for c in plan] == [("scenarios/panda_table.yaml", "new"),
                                                        ("scenarios/slider_wall.yaml", "new")]


# --------------------------------------------------------------------------- versions in check


def test_regression_names_the_versions_that_differ(tmp_path):
    slider = _data.scenario_files()["slider_wall"]
    f = tmp_path / "suite.yaml"
    f.write_text(yaml.safe_dump({"suite": 1, "baselines": "baselines", "runs": [
        {"scenario": str(slider), "set": {"sim.duration": 0.3}, "methods": ["continuous"]}]}))
    assert invoke("check", f, "--update").exit_code == 0
    b = tmp_path / "baselines" / "slider_wall" / "continuous.json"
    doc = json.loads(b.read_text())
    doc["libraries"]["pin"] = "0.0.1"
    doc["metrics"]["torque_max"] /= 2  # now twice the baseline: regressed
    b.write_text(json.dumps(doc))
    r = invoke("check", f, "--junit", tmp_path / "j.xml")
    pin = metadata.version("pin")
    assert r.exit_code == 4, r.output
    verdict = r.output.strip().splitlines()[-1]
    assert "FAIL" in verdict and f"pin 0.0.1 -> {pin}" in verdict and "constraints.txt" in verdict
    failure = ET.parse(tmp_path / "j.xml").getroot().find(".//failure")
    assert f"pin 0.0.1 -> {pin}" in failure.get("message")
    base = {"nscli_version": "0.1.0", "libraries": {"pin": "4.1.0", "numpy": "2.0"}, "host": {"python": "3.11.7"},
            "kernels": "compiled"}
    now = {"nscli_version": "0.2.0", "libraries": {"pin": "4.2.0", "numpy": "2.0"}, "host": {"python": "3.12.1"},
           "kernels": "numpy"}
    assert environment_differences(base, now) == ("nscli 0.1.0 -> 0.2.0", "pin 4.1.0 -> 4.2.0",
                                                   "python 3.11.7 -> 3.12.1", "kernels compiled -> numpy")
    assert environment_differences(base, base) == ()
    # a library the baseline does not record (daqp, recorded since the peers' solver was added)
    # is not a difference; one recorded as not installed (None) is
    later = {**base, "libraries": {**base["libraries"], "daqp": "0.11.0"}}
    assert environment_differences(base, later) == ()
    assert environment_differences({**base, "libraries": {**base["libraries"], "daqp": None}}, later) == \
        ("daqp None -> 0.11.0",)


# --------------------------------------------------------------------------- constraints and metadata


def _constraints() -> dict[str, Requirement]:
    lines = [ln.split("#")[0].strip() for ln in _data.constraints_file().read_text().splitlines()]
    reqs = [Requirement(ln) for ln in lines if ln]
    return {r.name: r for r in reqs}


def test_constraints_pin_the_versions_every_baseline_was_made_with():
    pins = _constraints()
    for r in pins.values():
        assert len(r.specifier) == 1 and next(iter(r.specifier)).operator == "==", r
    for f in sorted(_data.baselines_dir().glob("*/*.json")):
        libs = json.loads(f.read_text())["libraries"]
        assert set(libs) == set(LIBRARIES), f
        for lib, version in libs.items():
            assert pins[lib].specifier.contains(version, prereleases=True), (f, lib, version, pins[lib])


def test_version_of_the_package_and_the_cli_agree():
    assert metadata.version("nscli") == nscli.__version__
    assert invoke("--version").output.strip() == f"nscli, version {nscli.__version__}"
    meta = metadata.metadata("nscli")
    assert meta["License-Expression"] == "BSD-3-Clause"
    assert (Path(nscli.__file__).parent / "py.typed").is_file()


def test_init_copies_the_robot_files_a_scenario_names(tmp_path, monkeypatch):
    """A shipped scenario on a bare URDF (`robot.urdf: ../robots/arm4c.urdf`) is copied with
    that URDF and the meshes it names, so the copy validates on its own."""
    monkeypatch.chdir(tmp_path)
    r = invoke("init", "arm4c_circle")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "robots" / "arm4c.urdf").is_file()
    assert sorted(p.name for p in (tmp_path / "robots" / "meshes").iterdir()) == [
        f"arm4c_link{i}.obj" for i in range(1, 5)]
    r = invoke("validate", tmp_path / "scenarios" / "arm4c_circle.yaml")
    assert r.exit_code == 0, r.output
