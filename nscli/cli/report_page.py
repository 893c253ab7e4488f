"""``nscli report``: one self-contained HTML page of results (see :mod:`nscli.report_page`).

Not the terminal tables of ``run``/``compare`` (those are :mod:`nscli.cli.report`).
"""

from __future__ import annotations

from pathlib import Path

import click


@click.command("report")
@click.argument("paths", nargs=-1, required=True, type=click.Path(exists=True, path_type=Path))
@click.option("-o", "--output", "output", type=click.Path(dir_okay=False, path_type=Path), default=Path("report.html"),
              show_default=True, help="The HTML file to write.")
@click.option("--title", default="nscli report", show_default=True, help="Title of the page.")
def report_cmd(paths: tuple[Path, ...], output: Path, title: str) -> None:
    """Write one self-contained HTML page (no network needed) from RESULTS_DIR... .

    A path is a run folder, a scenario folder after `nscli compare`, a sweep folder, a
    report of `nscli check --json FILE`, or a folder holding any of these (results/).
    Per scenario: the methods side by side with ratios to the first, the comparison
    figure (inline SVG), schedule events, how to open the recordings; per check report
    the verdict with regressions highlighted; per sweep its table and figures; and the
    environment (nscli, Pinocchio, PyBullet versions, kernel mode, machine). Tables sort
    by a click on a column header.

    \b
    Example:
      nscli compare scenarios/planar3_singularity.yaml
      nscli check --jobs 2 --json reports/nscli.json
      nscli report results/runs/planar3_singularity reports/nscli.json -o report.html
    """
    from ..report_page import write_report
    from ..writing import named_file

    output = named_file(output, "--output")  # before reading anything: writable, a link followed
    out, src = write_report(list(paths), output, title)
    scen = len({r.scenario for r in src.runs})
    click.echo(f"wrote {out} ({len(src.runs)} run(s) of {scen} scenario(s), {len(src.checks)} check report(s), "
               f"{len(src.sweeps)} sweep(s)); open it in any browser")
