"""``nscli report``: one self-contained HTML page from results folders.

Not to be confused with :mod:`nscli.cli.report`, the terminal tables of ``run`` and
``compare``. This module finds what the given paths hold (:func:`collect`), then renders
one page (:func:`render`) that needs no network to view: figures inline as SVG (sweep
figures, written as PNG, as data URIs), tables sortable by a click on a column header
(a few lines of inline JavaScript; without it they are plain tables).

What it reads:

- run folders (``metrics.json``) and scenario folders (their method folders, and the
  ``comparison.svg`` of ``nscli compare``), grouped by scenario: the method comparison
  table with ratios to the first method, the comparison figure (drawn from the time
  series when the folder has none), the per-event table of schedules, and how to open
  each run's recordings;
- ``nscli check --json`` reports: the verdict, a table of runs, and every row that is
  not ok (regressions and broken expectations highlighted);
- sweep folders (``sweep.json``): the design, the table (``table.csv``) and the figures;
- any other folder: searched for the above (results/runs, results/ ...).

The environment of every source (nscli, Pinocchio, PyBullet versions, kernel mode,
machine) is listed once per distinct combination.
"""

from __future__ import annotations


import base64
import html
import io
import json
import math
import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import comparison
from .errors import NscliError
from .metrics import flatten

EVENT_KEYS = ["index", "kind", "tasks", "at", "over", "triggered", "torque_jump_max", "torque_rate_violations",
              "priority_leak_max_during", "priority_leak_max_after", "settling_time_after"]
SWEEP_ID_COLUMNS = ["run_id", "scenario", "method", "seed", "status"]
SWEEP_METRICS = ["torque_jump_max", "torque_rate_violations", "projected_torque_rate_max"]
MAX_SWEEP_ROWS = 2000


@dataclass
class Run:
    folder: Path
    doc: dict

    @property
    def method(self) -> str:
        return str(self.doc.get("method", self.folder.name))

    @property
    def scenario(self) -> str:
        return str(self.doc.get("scenario", self.folder.parent.name))


@dataclass
class Sources:
    runs: list[Run] = field(default_factory=list)
    comparison_svgs: dict[str, Path] = field(default_factory=dict)  # scenario -> comparison.svg
    checks: list[tuple[Path, dict]] = field(default_factory=list)
    sweeps: list[Path] = field(default_factory=list)


# --- finding the inputs --------------------------------------------------------------

def _read_json(path: Path) -> dict:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise NscliError(f"{path}: cannot read it as JSON ({exc}); give run folders, scenario folders, sweep folders "
                         "or a report of `nscli check --json FILE`") from exc
    if not isinstance(doc, dict):
        raise NscliError(f"{path}: not a JSON object")
    return doc


#: the sections of a metrics.json that the page reads as mappings
RUN_SECTIONS = ("metrics", "timing", "libraries", "host", "accuracy", "resolved_scenario")


def _run(folder: Path, doc: dict, path: Path) -> Run:
    """A run of ``doc`` (a metrics.json), refused by file and key when a section the page
    reads is not a mapping (a hand-edited or foreign file; it was an internal error)."""
    for key in RUN_SECTIONS:
        if doc.get(key) is not None and not isinstance(doc[key], dict):
            raise NscliError(f"{path}: `{key}` must be a mapping (an object), not {type(doc[key]).__name__}; "
                             "is this a metrics.json written by `nscli run`? (rewrite it with `nscli run`)")
    if not isinstance(doc.get("metrics"), dict):
        raise NscliError(f"{path}: no `metrics` mapping; is this a metrics.json written by `nscli run`?")
    return Run(folder, doc)


def _check_report(path: Path, doc: dict) -> tuple[Path, dict]:
    """A check report (``nscli check --json``), refused by file and key where the page
    would read a list of mappings or a mapping and finds something else."""
    def bad(key: str, what: str, value: Any) -> NscliError:
        return NscliError(f"{path}: `{key}` must be {what}, not {type(value).__name__}; is this a report written by "
                          "`nscli check --json FILE`? (write it again)")

    for key in ("libraries", "host"):
        if doc.get(key) is not None and not isinstance(doc[key], dict):
            raise bad(key, "a mapping", doc[key])
    runs = doc.get("runs")
    if runs is not None and not (isinstance(runs, list) and all(isinstance(r, dict) for r in runs)):
        raise bad("runs", "a list of mappings", runs)
    for i, r in enumerate(runs or []):
        for key in ("metrics", "expectations"):
            v = r.get(key)
            if v is not None and not (isinstance(v, list) and all(isinstance(x, dict) for x in v)):
                raise bad(f"runs[{i}].{key}", "a list of mappings", v)
    return path, doc


def collect(paths: list[Path]) -> Sources:
    """What the paths hold (a file: a check report; a folder: runs, a comparison, a sweep, or any of these below)."""
    src = Sources()
    seen: set[Path] = set()

    def visit(p: Path, depth: int, given: bool) -> None:
        rp = p.resolve()
        if rp in seen:
            return
        seen.add(rp)
        if p.is_file():
            doc = _read_json(p) if p.suffix == ".json" else None
            if doc is not None and "report_schema" in doc:
                src.checks.append(_check_report(p, doc))
            elif doc is not None and "metrics" in doc and given:
                src.runs.append(_run(p.parent, doc, p))
            elif given:
                raise NscliError(f"{p}: not a check report (`nscli check --json FILE`) or a metrics.json; give it, "
                                 "or run folders, scenario folders, sweep folders")
            return
        if (p / "sweep.json").is_file():
            src.sweeps.append(p)
            return
        if (p / "metrics.json").is_file():
            src.runs.append(_run(p, _read_json(p / "metrics.json"), p / "metrics.json"))
            return
        if (p / "comparison.svg").is_file():
            src.comparison_svgs[p.name] = p / "comparison.svg"
        if depth <= 0:
            return
        for child in sorted(p.iterdir()):
            if child.is_dir() and not child.name.startswith(".") and child.name != "figures":
                visit(child, depth - 1, False)
            elif given and child.suffix == ".json" and child.is_file():
                try:
                    doc = json.loads(child.read_text())
                except (OSError, ValueError):
                    continue
                if isinstance(doc, dict) and "report_schema" in doc:
                    src.checks.append(_check_report(child, doc))

    for p in paths:
        if not p.exists():
            raise NscliError(f"{p}: no such file or folder")
        visit(p, 4, True)
    if not (src.runs or src.checks or src.sweeps):
        raise NscliError(f"{', '.join(map(str, paths))}: no results found (no metrics.json, sweep.json or check "
                         "report); give folders written by `nscli run`, `compare`, `sweep` or a `nscli check --json` file")
    return src


# --- HTML helpers ----------------------------------------------------------------------

def esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def fmt(v: Any) -> str:
    """The tables' value format (:func:`nscli.comparison.fmt`), lists joined by commas."""
    if isinstance(v, (list, tuple)):
        return ", ".join(fmt(x) for x in v)
    return comparison.fmt(v)


def _sort_value(v: Any) -> str:
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, (int, float)) and math.isfinite(float(v)):
        return repr(float(v))
    return ""


def table(header: list[str], rows: list[list[Any]], cls: str = "", row_classes: list[str] | None = None,
          caption: str = "") -> str:
    """A sortable table; a cell is a value, or (value, html) to show html but sort by value."""
    out = [f'<div class="scroll"><table class="sortable {esc(cls)}">']
    if caption:
        out.append(f"<caption>{caption}</caption>")
    out.append("<thead><tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr></thead><tbody>")
    for k, row in enumerate(rows):
        rc = row_classes[k] if row_classes else ""
        out.append(f'<tr class="{esc(rc)}">' if rc else "<tr>")
        for cell in row:
            value, shown = cell if isinstance(cell, tuple) else (cell, esc(fmt(cell)))
            sv = _sort_value(value)
            out.append(f'<td data-v="{sv}">{shown}</td>' if sv else f"<td>{shown}</td>")
        out.append("</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def inline_svg(svg: str) -> str:
    """An SVG document as an element of the page (its XML prolog and DOCTYPE dropped)."""
    start = svg.find("<svg")
    return f'<div class="figure">{svg[start:] if start >= 0 else ""}</div>'


def figure_svg(fig) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg")
    return buf.getvalue()


def png_img(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<div class="figure"><img alt="{esc(alt)}" src="data:image/png;base64,{data}"></div>'


# --- sections -----------------------------------------------------------------------------

def _flat(doc: dict) -> dict[str, Any]:
    f = flatten(doc.get("metrics") or {})
    f.update({f"timing.{k}": v for k, v in (doc.get("timing") or {}).items()})
    return f


def compare_rows(runs: list[Run]) -> tuple[list[str], list[list[Any]], str]:
    """(header, rows, note) of the method comparison: metric, then per method the value (ratio
    to the first); note: :data:`nscli.comparison.NA_NOTE` where a ratio is left out, else ''."""
    methods = [r.method for r in runs]
    flats = [_flat(r.doc) for r in runs]
    levels = (runs[0].doc.get("metrics") or {}).get("levels") or {}
    rows = []
    na = False
    for key in comparison.keys(flats, levels):
        row: list[Any] = [comparison.label(key, levels)]
        b = flats[0].get(key)
        for k, f in enumerate(flats):
            v = f.get(key)
            shown = esc(comparison.cell(key, f))
            r = comparison.ratio(key, v, b) if k else None
            if r is not None:
                shown += f' <span class="ratio">({esc(r)})</span>'
                na |= r == comparison.NA
            row.append((v, shown))
        rows.append(row)
    return ["metric", *methods], rows, comparison.NA_NOTE if na else ""


def events_table(run: Run) -> str:
    events = (run.doc.get("metrics") or {}).get("events") or []
    if not events:
        return ""
    keys = [k for k in EVENT_KEYS if any(k in e for e in events)]
    rows = [[e.get(k) for k in keys] for e in events]
    return table(keys, rows, "events", caption=f"schedule events: {esc(run.method)}")


def environment(doc: dict) -> dict[str, Any]:
    libs = doc.get("libraries") or {}
    host = doc.get("host") or {}
    return {"nscli": doc.get("nscli_version"), "pin": libs.get("pin"), "pybullet": libs.get("pybullet"),
            "numpy": libs.get("numpy"), "kernels": doc.get("kernels"), "machine": host.get("machine"),
            "system": host.get("system"), "python": host.get("python"), "host": host.get("name")}


def page_path(p: Path, base: Path | None) -> str:
    """``p`` as the page's commands name it: relative to the page's folder ``base`` (so the
    commands work wherever the page and its results are copied together), else as given."""
    if base is None:
        return str(p)
    return os.path.relpath(Path(p).resolve(), Path(base).resolve())


def how_to_open(run: Run, base: Path | None = None) -> str:
    items = []
    d = page_path(run.folder, base)
    for name, how in (("recording.rrd", "rerun {p} (or nscli view {d})"), ("log.mcap", "Foxglove: open local file {f}")):
        p = run.folder / name
        if p.is_file():
            f = page_path(p, base)
            items.append(f"<li><code>{esc(how.format(p=shlex.quote(f), d=shlex.quote(d), f=f))}</code></li>")
    if not items:
        items.append(f"<li>no recording; build one from the time series: <code>nscli view {esc(shlex.quote(d))} --make"
                     "</code></li>")
    return f"<li><b>{esc(run.method)}</b> ({esc(d)})<ul>{''.join(items)}</ul></li>"


def _comparison_figure(scenario: str, runs: list[Run], svgs: dict[str, Path]) -> str:
    parents = {r.folder.parent.resolve() for r in runs}
    for p in [*(q / "comparison.svg" for q in parents), svgs.get(scenario)]:
        if p is not None and Path(p).is_file():
            return inline_svg(Path(p).read_text())
    try:
        from .plots import fig_comparison
        from .recording import RunData

        return inline_svg(figure_svg(fig_comparison([RunData.from_dir(r.folder) for r in runs])))
    except NscliError as exc:
        return f'<p class="note">no comparison figure: {esc(exc)}</p>'


def scenario_section(scenario: str, runs: list[Run], svgs: dict[str, Path], anchor: str,
                     base: Path | None = None) -> str:
    from .registry import methods

    order = list(methods())
    runs = sorted(runs, key=lambda r: (order.index(r.method) if r.method in order else len(order), r.method))
    header, rows, note = compare_rows(runs)
    desc = ((runs[0].doc.get("resolved_scenario") or {}).get("description") or "").strip()
    parts = [f'<section id="{anchor}"><h2>scenario {esc(scenario)}</h2>']
    if desc:
        parts.append(f'<p class="desc">{esc(desc)}</p>')
    parts.append(table(header, rows, "compare", caption=f"{esc(scenario)}: methods side by side "
                                                        f"(ratio to {esc(runs[0].method)})"))
    if note:
        parts.append(f'<p class="note">{esc(note)}</p>')
    parts.append(_comparison_figure(scenario, runs, svgs))
    parts += [events_table(r) for r in runs]
    rrd = [p for p in {r.folder.parent / "comparison.rrd" for r in runs} if p.is_file()]
    where = " (paths relative to this page's folder)" if base is not None else ""
    parts.append(f"<h3>recordings</h3><p class=\"note\">run these from a terminal{where}</p><ul>"
                 + "".join(how_to_open(r, base) for r in runs)
                 + "".join(f"<li>all methods: <code>rerun {esc(shlex.quote(page_path(p, base)))}</code></li>" for p in rrd)
                 + "</ul>")
    parts.append("</section>")
    return "".join(parts)


def check_section(path: Path, doc: dict, anchor: str) -> str:
    code = doc.get("exit_code")
    ok = code == 0
    parts = [f'<section id="{anchor}"><h2>check {esc(path.name)}</h2>',
             f'<p class="verdict {"pass" if ok else "fail"}">{esc(doc.get("verdict", ""))}</p>']
    runs = doc.get("runs") or []
    rows, classes = [], []
    for r in runs:
        bad = [m for m in r.get("metrics", []) if m.get("status") in ("regressed", "missing")]
        broken = [e for e in r.get("expectations", []) if e.get("status") == "broken"]
        rows.append([r.get("run"), r.get("method"), r.get("status"), len(bad), len(broken),
                     len(r.get("expectations", []))])
        classes.append("bad" if (bad or broken or r.get("status") in ("failed-to-run", "no-baseline")) else "")
    parts.append(table(["run", "method", "status", "regressed metrics", "broken expectations", "expectations"],
                       rows, "check-runs", classes, caption="runs"))
    rows, classes = [], []
    for r in runs:
        for m in r.get("metrics", []):
            if m.get("status") != "ok":
                rows.append([r.get("run"), r.get("method"), m.get("metric"), m.get("baseline"), m.get("now"),
                             m.get("change"), m.get("status")])
                classes.append("bad" if m.get("status") in ("regressed", "missing") else
                               "good" if m.get("status") == "improved" else "")
        for e in r.get("expectations", []):
            if e.get("status") != "ok":
                rows.append([r.get("run"), r.get("method"), e.get("metric"), f"{e.get('op')} {fmt(e.get('value'))}",
                             e.get("now"), e.get("why"), "broken"])
                classes.append("bad")
        if r.get("error"):
            rows.append([r.get("run"), r.get("method"), "(run)", "", "", r.get("error"), r.get("status")])
            classes.append("bad")
        elif r.get("skipped"):
            rows.append([r.get("run"), r.get("method"), "(run)", "", "", r.get("skipped"), "skipped"])
            classes.append("")
    if rows:
        parts.append(table(["run", "method", "metric / expectation", "baseline / claim", "now", "change / why",
                            "status"], rows, "check-rows", classes, caption="rows that are not ok"))
    else:
        parts.append('<p class="note">every metric within tolerance, every expectation holds</p>')
    parts.append("</section>")
    return "".join(parts)


def sweep_section(folder: Path, anchor: str) -> str:
    import pandas as pd

    design = _read_json(folder / "sweep.json")
    parts = [f'<section id="{anchor}"><h2>sweep {esc(design.get("name") or folder.name)}</h2>']
    grid = design.get("grid") or {}
    info: list[list[Any]] = [["methods", ", ".join(design.get("methods") or [])],
                             ["seeds", len(design.get("seeds") or [])], ["runs", len(design.get("runs") or [])]]
    info += [[f"grid {k}", fmt(v)] for k, v in grid.items()]
    parts.append(table(["", ""], info, "sweep-design", caption="design"))
    csv = folder / "table.csv"
    if csv.is_file():
        df = pd.read_csv(csv)
        metric_cols = [c for c in df.columns if c in SWEEP_METRICS or
                       (c.startswith("levels.") and c.endswith((".priority_leak_max", ".error_rms")))]
        cols = [c for c in SWEEP_ID_COLUMNS if c in df] + [c for c in grid if c in df] + metric_cols
        sub = df[cols].head(MAX_SWEEP_ROWS)
        rows = [[None if (isinstance(v, float) and math.isnan(v)) else (v.item() if hasattr(v, "item") else v)
                 for v in rec] for rec in sub.itertuples(index=False)]
        more = f" (first {MAX_SWEEP_ROWS} of {len(df)})" if len(df) > MAX_SWEEP_ROWS else ""
        parts.append(table(cols, rows, "sweep-table", [("bad" if r[cols.index("status")] != "ok" else "")
                                                        if "status" in cols else "" for r in rows],
                           caption=f"runs{more}; all columns in {esc(csv)}"))
    figs = folder / "figures"
    if figs.is_dir():
        for f in sorted(figs.iterdir()):
            if f.suffix == ".svg":
                parts.append(f"<h3>{esc(f.stem)}</h3>" + inline_svg(f.read_text()))
            elif f.suffix == ".png" and not f.with_suffix(".svg").is_file():
                parts.append(f"<h3>{esc(f.stem)}</h3>" + png_img(f, f.stem))
    parts.append("</section>")
    return "".join(parts)


def environment_section(src: Sources) -> str:
    envs: dict[tuple, list[str]] = {}
    for r in src.runs:
        envs.setdefault(tuple(environment(r.doc).items()), []).append(f"{r.scenario}/{r.method}")
    for p, doc in src.checks:
        envs.setdefault(tuple(environment({**doc, "nscli_version": doc.get("nscli_version")}).items()), []).append(
            f"check {p.name}")
    if not envs:
        return ""
    keys = list(environment({}).keys())
    rows = [[*[dict(e)[k] for k in keys], ", ".join(who[:6]) + (f" (+{len(who) - 6})" if len(who) > 6 else "")]
            for e, who in envs.items()]
    return '<section id="environment"><h2>environment</h2>' + table([*keys, "results"], rows, "environment") + \
        "</section>"


# --- the page --------------------------------------------------------------------------------

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:1.5em auto;max-width:1500px;color:#1d2330;
padding:0 1em;line-height:1.35}
h1{font-size:1.5em;margin-bottom:.2em}h2{border-bottom:2px solid #d8dce6;padding-bottom:.15em;margin-top:1.8em}
table{border-collapse:collapse;margin:.8em 0;font-size:.86em}caption{text-align:left;font-weight:600;padding:.3em 0}
th,td{border:1px solid #d3d7e0;padding:.22em .55em;text-align:right;white-space:nowrap}
th{background:#eef1f6;cursor:pointer;user-select:none}th.asc::after{content:' \\25B2'}th.desc::after{content:' \\25BC'}
td:first-child,th:first-child{text-align:left}tbody tr:nth-child(even){background:#f8f9fb}
tr.bad td{background:#fde2e1;color:#8a1c16;font-weight:600}tr.good td{background:#e2f4e4}
.ratio{color:#5a6275;font-size:.9em}.verdict{font-weight:700;padding:.5em .8em;border-radius:4px}
.verdict.pass{background:#e2f4e4;color:#1d5e27}.verdict.fail{background:#fde2e1;color:#8a1c16}
.figure svg,.figure img{max-width:100%;height:auto}.note,.desc{color:#4b5366}
nav a{margin-right:1em}.scroll{overflow-x:auto;max-width:100%}code{background:#f1f3f7;padding:0 .25em;border-radius:3px}
"""

JS = """
document.querySelectorAll('table.sortable').forEach(function(t){
  t.querySelectorAll('th').forEach(function(th,i){
    th.addEventListener('click',function(){
      var body=t.tBodies[0],rows=Array.from(body.rows),asc=!th.classList.contains('asc');
      t.querySelectorAll('th').forEach(function(h){h.classList.remove('asc','desc')});
      th.classList.add(asc?'asc':'desc');
      function key(r){var c=r.cells[i];if(!c)return '';var v=c.getAttribute('data-v');
        return v!==null&&v!==''?parseFloat(v):c.textContent.trim().toLowerCase()}
      rows.sort(function(a,b){var x=key(a),y=key(b);
        if(typeof x!==typeof y){return (typeof x==='number'?-1:1)*(asc?1:-1)}
        return (x<y?-1:x>y?1:0)*(asc?1:-1)});
      rows.forEach(function(r){body.appendChild(r)});
    });
  });
  t.classList.add('ready');
});
"""


def render(src: Sources, title: str = "nscli report", base: Path | None = None) -> str:
    import datetime as dt

    from . import __version__

    by_scenario: dict[str, list[Run]] = {}
    for r in src.runs:
        by_scenario.setdefault(r.scenario, []).append(r)
    sections, nav = [], []
    for k, (p, doc) in enumerate(src.checks):
        sections.append(check_section(p, doc, f"check-{k}"))
        nav.append((f"check-{k}", f"check {p.name}"))
    for k, (name, runs) in enumerate(by_scenario.items()):
        sections.append(scenario_section(name, runs, src.comparison_svgs, f"scenario-{k}", base))
        nav.append((f"scenario-{k}", name))
    for k, folder in enumerate(src.sweeps):
        sections.append(sweep_section(folder, f"sweep-{k}"))
        nav.append((f"sweep-{k}", f"sweep {folder.name}"))
    env = environment_section(src)
    if env:
        nav.append(("environment", "environment"))
    now = dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")
    head = (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{esc(title)}</title>"
            f"<meta name=\"generator\" content=\"nscli {esc(__version__)}\"><style>{CSS}</style></head><body>")
    intro = (f"<h1>{esc(title)}</h1><p class=\"note\">{len(src.runs)} run(s) of {len(by_scenario)} scenario(s), "
             f"{len(src.checks)} check report(s), {len(src.sweeps)} sweep(s); written {esc(now)} by nscli "
             f"{esc(__version__)}. Click a column header to sort.</p>"
             "<nav>" + "".join(f'<a href="#{a}">{esc(t)}</a>' for a, t in nav) + "</nav>")
    return head + intro + "".join(sections) + env + f"<script>{JS}</script></body></html>\n"


def write_report(paths: list[Path], out: Path, title: str = "nscli report") -> tuple[Path, Sources]:
    from .results import atomic_write

    src = collect(paths)
    atomic_write(out, render(src, title, base=Path(out).parent).encode())
    return out, src
