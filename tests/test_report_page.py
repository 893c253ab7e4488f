"""``nscli report``: the HTML page, loaded in a real headless browser (Chromium)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest
from click.testing import CliRunner

from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)
needs_browser = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium here (Debian: apt-get install chromium; "
                                                            ".ci/run installs it)")


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


class Tables(HTMLParser):
    """Tables of a DOM: per table its class, header cells and rows (cell texts, row class)."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[dict] = []
        self.cell: list[str] | None = None
        self.svgs = 0
        self.external: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if re.match(r"^(https?:)?//", a.get(key) or ""):
                self.external.append(a[key])
        if tag == "svg":
            self.svgs += 1
        if tag == "table":
            self.tables.append({"class": a.get("class", ""), "head": [], "rows": []})
        elif tag == "tr" and self.tables:
            self.tables[-1]["rows"].append({"class": a.get("class") or "", "cells": []})
        elif tag in ("td", "th") and self.tables:
            self.cell = []

    def handle_data(self, data):
        if self.cell is not None:
            self.cell.append(data)

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self.cell is not None and self.tables:
            text = "".join(self.cell).strip()
            row = self.tables[-1]["rows"][-1]
            row["cells"].append(text)
            if tag == "th":
                self.tables[-1]["head"].append(text)
            self.cell = None


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A compare folder, a scheduled run, a tiny sweep and a check report with one regression."""
    tmp = tmp_path_factory.mktemp("report")
    runs = tmp / "runs"
    r = invoke("compare", SCEN / "slider_wall.yaml", "--methods", "continuous,discontinuous", "--out", runs,
               "--duration", 1.0, "--rerun")
    assert r.exit_code == 0, r.output
    r = invoke("run", SCEN / "planar4_priority_swap.yaml", "--out", runs)
    assert r.exit_code == 0, r.output
    r = invoke("sweep", SCEN / "slider_wall.yaml", "--grid", "tasks.wall.activation.n_max=2,5", "--methods",
               "continuous", "--duration", 0.3, "--workers", 1, "--out", tmp / "sweeps", "--name", "nmax")
    assert r.exit_code == 0, r.output
    r = invoke("check", "--only", "slider*", "--json", tmp / "check.json")
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp / "check.json").read_text())
    # a regressed metric, as a check against a better baseline reports it (the page must highlight it)
    row = doc["runs"][0]["metrics"][0]
    row.update(status="regressed", baseline=0.5 * (row["now"] or 1.0))
    doc["exit_code"], doc["verdict"] = 4, "nscli check: FAIL - 1 metric regressed"
    (tmp / "check.json").write_text(json.dumps(doc))
    return tmp, row["metric"]


@pytest.fixture(scope="module")
def page(results):
    tmp, _ = results
    out = tmp / "report.html"
    r = invoke("report", tmp / "runs", tmp / "sweeps" / "nmax", tmp / "check.json", "-o", out)
    assert r.exit_code == 0, r.output
    assert "2 scenario(s)" in r.output and "1 check report(s)" in r.output and "1 sweep(s)" in r.output
    return out


def test_page_is_self_contained(page):
    text = page.read_text()
    p = Tables()
    p.feed(text)
    assert p.external == []  # no network needed to view it
    assert p.svgs >= 2  # comparison figures inline
    assert "<img" not in text or "data:image/png;base64," in text


def test_open_commands_name_paths_relative_to_the_page(results, tmp_path):
    """The page's "how to open" commands work from the page's folder wherever the page is
    written (and wherever nscli report ran): the paths are relative to the page."""
    import html as html_mod
    import re

    tmp, _ = results
    for out in (tmp / "report_relative.html", tmp / "pages" / "deeper" / "report.html"):  # not the page fixture's file
        out.parent.mkdir(parents=True, exist_ok=True)
        r = invoke("report", tmp / "runs", "-o", out)
        assert r.exit_code == 0, r.output
        text = html_mod.unescape(out.read_text())
        rrds = re.findall(r"<code>rerun (\S+?)[<\s]", text)
        folders = re.findall(r"nscli view (\S+?)[<\s]", text)
        assert len(rrds) == 1, rrds  # compare --rerun writes one comparison.rrd
        assert len(folders) == 3, folders  # compare's two runs and the scheduled run
        for rel in rrds + folders:
            assert not Path(rel).is_absolute(), rel
        assert all((out.parent / f).is_file() and f.endswith("comparison.rrd") for f in rrds), (out, rrds)
        assert all((out.parent / f / "metrics.json").is_file() for f in folders), (out, folders)


def test_open_commands_are_shell_words(results):
    """A results folder whose path has a space: each command on the page splits (as a shell
    would) into the program and paths that exist relative to the page."""
    import html as html_mod
    import re
    import shlex
    import shutil

    tmp, _ = results
    spaced = tmp / "my runs"
    if not spaced.exists():
        shutil.copytree(tmp / "runs", spaced)
    out = tmp / "report_spaced.html"
    r = invoke("report", spaced, "-o", out)
    assert r.exit_code == 0, r.output
    codes = [html_mod.unescape(c) for c in re.findall(r"<code>(.*?)</code>", out.read_text())]
    cmds = [c for c in codes if c.startswith(("rerun ", "nscli view "))]
    assert len(cmds) >= 3, codes
    for c in cmds:
        words = shlex.split(c.split(" (or ")[0])
        path = words[1] if words[0] == "rerun" else words[2]
        assert path.startswith("my runs/") and (out.parent / path).exists(), (c, words)


@needs_browser
def test_page_renders_in_headless_chromium(page, results, tmp_path):
    _, regressed = results
    url = page.resolve().as_uri()
    base = [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([*base, "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    p = Tables()
    p.feed(dom)
    # the script ran (every table made sortable) and the tables are there
    assert p.tables and all("ready" in t["class"].split() for t in p.tables), [t["class"] for t in p.tables]
    kinds = {c for t in p.tables for c in t["class"].split()}
    assert {"compare", "events", "check-runs", "check-rows", "sweep-table", "environment"} <= kinds
    cmp = next(t for t in p.tables if "compare" in t["class"] and t["head"][1:] == ["continuous", "discontinuous"])
    jump = next(r for r in cmp["rows"] if r["cells"] and r["cells"][0] == "torque_jump_max")
    assert jump["cells"][2].endswith("x)")  # ratio to the first method
    assert any(r["cells"][0] == "L1 wall: z_max" for r in cmp["rows"])
    bad = next(t for t in p.tables if "check-rows" in t["class"])
    hit = [r for r in bad["rows"] if regressed in r["cells"]]
    assert hit and hit[0]["class"] == "bad"  # the regression is highlighted
    events = next(t for t in p.tables if "events" in t["class"])
    assert "priority_leak_max_during" in events["head"] and len(events["rows"]) >= 3
    env = next(t for t in p.tables if "environment" in t["class"])
    assert {"nscli", "pin", "pybullet", "kernels", "machine"} <= set(env["head"])
    assert "rerun " in dom and "comparison.rrd" in dom  # how to open the recordings
    shot = tmp_path / "shot.png"
    subprocess.run([*base, "--window-size=1280,2000", f"--screenshot={shot}", url], capture_output=True,
                   timeout=120, check=True)
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[:2] == (2000, 1280)
    ink = (img[..., :3].mean(axis=2) < 0.8).mean()  # not a blank page: text, tables, figures
    assert 0.01 < ink < 0.6, ink


@pytest.mark.parametrize("section", ["metrics", "timing", "libraries", "host"])
def test_a_malformed_metrics_json_is_refused_by_file_and_key(results, tmp_path, section):
    """A section the page reads as a mapping that is something else: a one-line error
    naming the file and the key (it was an internal error)."""
    tmp, _ = results
    src = next((tmp / "runs").glob("*/continuous/metrics.json"))
    doc = json.loads(src.read_text())
    doc[section] = [1, 2]
    bad = tmp_path / "s" / "continuous"
    bad.mkdir(parents=True)
    (bad / "metrics.json").write_text(json.dumps(doc))
    r = invoke("report", tmp_path, "-o", tmp_path / "r.html")
    assert r.exit_code == 1 and f"`{section}` must be a mapping" in r.output and "metrics.json" in r.output, r.output
    assert "internal error" not in r.output and not (tmp_path / "r.html").exists()


@pytest.mark.parametrize("edit, key", [(lambda d: d.update(runs="x"), "runs"),
                                       (lambda d: d["runs"][0].update(metrics=5), "runs[0].metrics"),
                                       (lambda d: d.update(host=[1]), "host")])
def test_a_malformed_check_report_is_refused_by_key(results, tmp_path, edit, key):
    tmp, _ = results
    doc = json.loads((tmp / "check.json").read_text())
    edit(doc)
    (tmp_path / "c.json").write_text(json.dumps(doc))
    r = invoke("report", tmp_path / "c.json", "-o", tmp_path / "r.html")
    assert r.exit_code == 1 and f"`{key}` must be" in r.output and "internal error" not in r.output, r.output
