"""``nscli check``: CI regression of a suite against stored baselines (logic in :mod:`nscli.check`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import click
from rich.markup import escape
from rich.table import Table

from .. import _data
from .. import check as chk
from . import report

if TYPE_CHECKING:
    from rich.console import JustifyMethod

    from ..jobs import Outcome

DEFAULT_SUITE = Path("scenarios") / "suite.yaml"
STYLE = {"ok": "", "improved": "green", "regressed": "bold red", "missing": "bold red", "new": "cyan",
         "broken": "bold red", "failed-to-run": "bold red", "no-baseline": "bold red",
         "skipped": "yellow"}


def _change(row: chk.Row) -> str:
    if not (row.in_baseline and row.in_now):
        return ""
    if row.change is None:
        return "" if row.baseline == row.now else "changed"
    if row.change == 0:
        return "0"
    if not row.relative:
        return f"{row.change:+.3g}"
    return f"{1 + row.change:.3g}x" if abs(row.change) >= 10 else f"{100 * row.change:+.3g}%"


def _styled(status: str) -> str:
    s = STYLE.get(status, "")
    return f"[{s}]{status}[/]" if s else status


def _shown(x: chk.Row, r: chk.RunCheck, brief: bool) -> bool:
    if brief:  # what is not ok (without a baseline everything is new: not worth a row each)
        return x.status not in ({"ok"} if r.compared else {"ok", "new"})
    return not (x.status == "ok" and x.metric.rsplit(".", 1)[-1] in ("level", "kind"))


def run_table(r: chk.RunCheck, brief: bool) -> Table | None:
    rows = [x for x in r.rows if _shown(x, r, brief)]
    exps = [e for e in r.expectations if not (brief and e.status == "ok")]
    if not rows and not exps:
        return None
    t = Table(title=f"{r.spec.key}: {_styled(r.status)}  ({r.wall_s:.1f} s)", title_justify="left")
    columns: list[tuple[str, JustifyMethod]] = [("metric", "left"), ("baseline", "right"), ("now", "right"),
                                                ("change", "right"), ("tolerance", "right"), ("better", "left"),
                                                ("status", "left")]
    for name, just in columns:
        t.add_column(name, justify=just)
    for i, x in enumerate(rows):
        t.add_row(escape(x.metric), escape(chk.fmt(x.baseline)) if x.in_baseline else "-",
                  escape(chk.fmt(x.now)) if x.in_now else "-", _change(x), x.tolerance.describe(),
                  x.tolerance.direction, _styled(x.status), end_section=i == len(rows) - 1 and bool(exps))
    for e in exps:
        t.add_row(escape(e.expectation.metric), "", escape(chk.fmt(e.now)), escape(e.why),
                  escape(f"expect {e.expectation.describe()}"), "", _styled(e.status))
    return t


def _baseline_message(rep: chk.CheckReport) -> str:
    bad = rep.baseline_problems
    missing = [r for r in bad if not r.baseline_file.exists()]
    if len(missing) == len(bad):
        names = ", ".join(r.spec.key for r in missing[:5]) + (", ..." if len(missing) > 5 else "")
        return (f"{len(missing)} baseline(s) missing in {rep.suite.baselines} ({names}): create them with "
                "`nscli check --update` and commit them")
    return "\n".join(r.baseline_problem or "" for r in bad)


def _check_targets(s: chk.Suite, json_out: Path | None, junit_out: Path | None,
                   update: bool) -> tuple[Path | None, Path | None]:
    """Before running anything: the report files and (with --update) the baselines folder of the
    runs ``s`` holds are writable, without a symbolic link below it where a baseline goes. Returns
    the report files to write (a link given as FILE followed: :func:`nscli.writing.named_file`)."""
    from ..writing import check_output, named_file

    json_out, junit_out = (named_file(f, opt) if f is not None else None
                           for opt, f in (("--json", json_out), ("--junit", junit_out)))
    if update:
        check_output(s.baselines, children=tuple(dict.fromkeys(r.id for r in s.runs)),
                     files=tuple(str(s.baseline_file(r).relative_to(s.baselines)) for r in s.runs),
                     what="--baselines folder")
    return json_out, junit_out


@click.command("check")
@click.argument("suite", required=False, default=DEFAULT_SUITE, type=click.Path(path_type=Path))
@click.option("--update", is_flag=True,
              help="Run the suite and (re)write its baselines; without it nothing in the baselines folder is written.")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Runs in parallel worker processes (results are identical to a serial run).")
@click.option("--only", multiple=True, metavar="GLOB",
              help="Only runs whose RUN/METHOD or RUN matches (repeatable), e.g. 'planar3*' or '*/continuous'.")
@click.option("--baselines", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Baselines folder instead of the suite's `baselines:`.")
@click.option("--json", "json_out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the full report as JSON to this file.")
@click.option("--junit", "junit_out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write a JUnit XML report (one testcase per run and method).")
@click.option("--brief", is_flag=True, help="Show only metrics and expectations that are not ok.")
def check_cmd(suite: Path, update: bool, jobs: int, only: tuple[str, ...], baselines: Path | None,
              json_out: Path | None, junit_out: Path | None, brief: bool) -> None:
    """Run a SUITE of scenarios x methods and compare their metrics with stored baselines.

    SUITE defaults to scenarios/suite.yaml, or where there is none the suite shipped with
    nscli (read-only: `nscli init` copies it and its baselines here). Each metric is compared within its tolerance
    and better direction (ok / improved / regressed / new / missing), and the suite's
    `expect:` claims are evaluated. Exit status: 0 all hold, 4 a metric regressed or an
    expectation is broken, 5 a run could not run (invalid scenario, divergence), 1 a
    baseline is missing, corrupt or of a newer schema. Runs of a method that cannot run
    here (tsid without its environment, `nscli tsid setup`) are skipped, with the reason.

    \b
    Example:
      nscli check
      nscli check --jobs 2 --junit reports/nscli.xml
      nscli check --update --only 'planar4_sim1/*'
    """
    fallback = not suite.exists() and suite == DEFAULT_SUITE
    if fallback:
        if update and baselines is None:
            raise click.ClickException(f"no {DEFAULT_SUITE} here to update: `nscli init` copies the shipped suite and "
                                       "its baselines here, then `nscli check --update` updates them")
        suite = _data.suite_file()
        click.echo(f"no {DEFAULT_SUITE} here: checking the suite shipped with nscli ({suite}); "
                   "`nscli init` copies it and its baselines here", err=True)
    s = chk.load_suite(suite, baselines)
    if update and _data.in_installed_package(s.baselines):
        raise click.ClickException(f"--update would write into the installed nscli package ({s.baselines}); copy the "
                                   "suite first (`nscli init`, then `nscli check --update` there) or give --baselines DIR")
    try:
        sel = s.select(only)
    except chk.SuiteError as exc:
        raise click.BadParameter(exc.message, param_hint="--only") from None
    json_out, junit_out = _check_targets(sel, json_out, junit_out, update)
    skips = chk.unavailable_runs(sel.runs)
    total = len(sel.runs) - len(skips)
    done = [0]

    def progress(o: Outcome) -> None:
        done[0] += 1
        state = "could not run" if o.error else "ran"
        click.echo(f"[{done[0]}/{total}] {state} {o.key} ({o.wall_s:.1f} s)", err=True)

    rep = chk.check(s, jobs=jobs, update=update, only=only, progress=progress, skips=skips)
    con = report.console()
    for r in rep.runs:
        if r.status == "skipped":
            con.print(f"{escape(r.spec.key)}: {_styled('skipped')} - {escape(r.skipped or '')}")
            continue
        if r.status == "failed-to-run":
            con.print(f"[bold red]{escape(r.spec.key)}: failed-to-run[/] - {escape(r.error or '')}")
            continue
        t = run_table(r, brief)
        if t is not None:
            con.print(t)
        else:
            con.print(f"{escape(r.spec.key)}: {_styled(r.status)} ({len(r.rows)} metrics, "
                      f"{len(r.expectations)} expectations, {r.wall_s:.1f} s)")
        if r.baseline_problem:
            con.print(f"[bold red]baseline:[/] {escape(r.baseline_problem)}")
        for n in r.notes:
            con.print(f"  note: {escape(n)}")
        if r.written:
            con.print(f"  wrote {escape(str(r.baseline_file))}")
    if rep.stale:
        con.print(f"note: {len(rep.stale)} baseline file(s) not in the suite: "
                  + ", ".join(escape(str(p)) for p in rep.stale))
    if json_out:
        chk.write_report(json_out, (json.dumps(rep.to_json(), indent=2) + "\n").encode())
        con.print(f"wrote {escape(str(json_out))}")
    if junit_out:
        chk.write_report(junit_out, rep.to_junit())
        con.print(f"wrote {escape(str(junit_out))}")
    code = rep.exit_code
    click.echo(rep.verdict())
    if code == 1:
        raise click.ClickException(_baseline_message(rep))
    if code:
        raise SystemExit(code)
