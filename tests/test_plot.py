"""Figures: `nscli plot` and the comparison figure write PNG + SVG with titles, units, legends."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from nscli import plots
from nscli.cli import main
from nscli.recording import RunData

SCEN = Path(__file__).resolve().parent.parent / "scenarios"
ALL = ["activation", "torques", "leak", "errors", "energies"]


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("plot")
    r = invoke("compare", SCEN / "slider_wall.yaml", "--methods", "continuous,discontinuous", "--out", out,
               "--duration", 0.6)
    assert r.exit_code == 0, r.output
    return out / "slider_wall", r.output


def _check_files(folder: Path, stems):
    for stem in stems:
        png, svg = folder / f"{stem}.png", folder / f"{stem}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000, stem
        assert b"<svg" in svg.read_bytes()[:2000], stem


def test_compare_writes_the_comparison_figure(compared):
    folder, output = compared
    _check_files(folder, ["comparison"])
    assert (folder / "comparison.csv").is_file() and "comparison.png" in output


def test_plot_scenario_folder_stacks_the_methods(compared):
    folder, _ = compared
    r = invoke("plot", folder)
    assert r.exit_code == 0, r.output
    _check_files(folder / "figures", ALL)
    assert "2 run(s)" in r.output


def test_plot_one_run_into_its_folder(compared, tmp_path):
    folder, _ = compared
    run = folder / "continuous"
    r = invoke("plot", run, "--only", "torques,errors")
    assert r.exit_code == 0, r.output
    _check_files(run / "figures", ["torques", "errors"])
    assert not (run / "figures" / "leak.png").exists()
    r = invoke("plot", run, "--out", tmp_path / "figs", "--only", "energies")
    assert r.exit_code == 0 and (tmp_path / "figs" / "energies.svg").is_file()


def test_plot_results_folder_takes_every_scenario(compared, tmp_path):
    """`nscli plot results/runs`: the folder above the scenario folders (two levels down)."""
    from nscli.cli.plot import expand

    folder, _ = compared
    runs = expand((folder.parent,))
    assert [(d.parent.name, d.name) for d in runs] == [("slider_wall", "continuous"), ("slider_wall", "discontinuous")]
    r = invoke("plot", folder.parent, "--only", "torques", "--out", tmp_path / "figs")
    assert r.exit_code == 0 and "slider_wall: 2 run(s)" in r.output, r.output
    assert (tmp_path / "figs" / "torques.png").is_file()


def test_plot_bad_input(compared, tmp_path):
    folder, _ = compared
    r = invoke("plot", folder, "--only", "torque")
    assert r.exit_code == 2 and "torques" in r.output
    r = invoke("plot", tmp_path)
    assert r.exit_code == 1 and "metrics.json" in r.output


def _labels(fig):
    axes = fig.get_axes()
    titles = [fig.get_suptitle()] + [a.get_title(loc) for a in axes for loc in ("left", "center", "right")]
    xlabels = [a.get_xlabel() for a in axes]
    ylabels = [a.get_ylabel() for a in axes]
    legends = [t.get_text() for a in axes if a.get_legend() for t in a.get_legend().get_texts()]
    return " ".join(titles), xlabels, ylabels, legends


def test_figures_carry_titles_units_and_joint_legends(compared):
    folder, _ = compared
    runs = [RunData.from_dir(folder / m) for m in ("continuous", "discontinuous")]
    fig = plots.fig_torques(runs)
    title, xl, yl, leg = _labels(fig)
    assert "slider_wall" in title and "2012 Fig. 7" in title and "continuous" in title and "discontinuous" in title
    assert "time t [s]" in xl and all("[N]" in y for y in yl if y)  # the slider's joint is prismatic: N
    assert leg.count("x") == 2  # joint names
    for make, unit in ((plots.fig_errors, "[m]"), (plots.fig_energies, "[J]"), (plots.fig_leak, "[N]")):
        title, xl, yl, leg = _labels(make(runs))
        assert "slider_wall" in title and "time t [s]" in xl
        assert any(unit in y for y in yl), (make.__name__, yl)
        assert {"continuous", "discontinuous"} <= set(leg)


def test_activation_figure_draws_the_shaped_curve(compared):
    folder, _ = compared
    runs = [RunData.from_dir(folder / m) for m in ("continuous", "discontinuous")]
    fig = plots.fig_activation(runs)
    (ax,) = fig.get_axes()
    title, xl, yl, leg = _labels(fig)
    assert "2012 Fig. 3" in title and "[m]" in xl[0] and "activation a" in yl[0]
    act = runs[0].levels[0].activation
    curve = ax.get_lines()[0]
    x, y = curve.get_data()
    assert np.allclose(y, [act.value(float(z)) for z in x])
    assert "N'_max = 5" in leg[0]
    # the recorded samples are those of the runs
    rec = ax.get_lines()[2]
    zx, ay = rec.get_data()
    assert np.allclose(ay, [act.value(float(z)) for z in zx], atol=1e-12)  # continuous: on the curve


def test_no_constraints_no_activation_figure(tmp_path):
    r = invoke("run", SCEN / "planar4_sim1.yaml", "--out", tmp_path, "--duration", 0.2)
    assert r.exit_code == 0, r.output
    d = tmp_path / "planar4_sim1" / "continuous"
    run = RunData.from_dir(d)
    assert plots.fig_activation([run]) is None
    title, xl, yl, leg = _labels(plots.fig_errors([run]))
    assert "2013 Fig. 3" in title and any("[rad]" in y for y in yl) and any("[m]" in y for y in yl)
    r = invoke("plot", d, "--only", "energies,activation")
    assert r.exit_code == 0, r.output
    _check_files(d / "figures", ["energies"])
    assert not (d / "figures" / "activation.png").exists()
