"""Numbers the README states about the code are the code's (so they cannot drift)."""

from __future__ import annotations

import re
from importlib.metadata import version
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def test_suite_size_matches_the_suite_file():
    from nscli.check import load_suite

    suite = load_suite(ROOT / "scenarios" / "suite.yaml")
    m = re.search(r"\(`scenarios/suite\.yaml`, (\d+) runs\)", README)
    n = re.search(r"and (\d+)\s+expectations \(both numbers tested", README)
    assert m and n, "README: the shipped suite's sentence changed; keep its numbers tested"
    assert int(m.group(1)) == len(suite.runs)
    assert int(n.group(1)) == sum(len(r.expectations) for r in suite.runs)


def test_rerun_version_is_the_installed_one():
    m = re.search(r"`recording\.rrd`, rerun-sdk (\d+\.\d+)", README)
    assert m, "README: the rerun paragraph no longer names the rerun-sdk version"
    assert version("rerun-sdk").startswith(m.group(1) + ".")
