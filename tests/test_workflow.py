"""The GitHub workflow (.github/workflows/nscli.yml): a step it calls optional cannot fail the job.

The TSID environment and the headless browser are optional (tests/test_tsid.py and the report
page test skip without them, as in .ci/run, which guards `nscli tsid setup` with an if); a
step whose setup fails (a download, a build) must not turn the check red."""

from __future__ import annotations

from pathlib import Path

import yaml

WORKFLOW = Path(__file__).resolve().parent.parent / ".github" / "workflows" / "nscli.yml"


def steps() -> list[dict]:
    doc = yaml.safe_load(WORKFLOW.read_text())
    return [s for job in doc["jobs"].values() for s in job["steps"]]


def test_optional_steps_cannot_fail_the_job():
    optional = [s for s in steps() if "optional" in str(s.get("name", "")).lower()]
    assert {"TSID", "browser"} <= {w for s in optional for w in ("TSID", "browser") if w in s["name"]}
    for s in optional:
        run = str(s.get("run", "")).strip()
        guarded = s.get("continue-on-error") is True or run.endswith("|| true")
        assert guarded, f"optional step {s['name']!r} fails the job when its setup fails"


def test_the_check_steps_are_not_optional():
    for s in steps():
        if "nscli check" in str(s.get("run", "")) or str(s.get("run", "")).startswith("mypy"):
            assert not s.get("continue-on-error"), s
