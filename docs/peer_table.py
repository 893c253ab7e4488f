"""The tables of docs/findings.md "Continuous projection against QP controllers", generated
from the shipped suite (scenarios/suite.yaml) and its committed baselines
(results/baselines/<run>/<method>.json, written by ``nscli check --update``): the metrics
of every run and method, and the median step time of each. ``python docs/peer_table.py``
prints them; tests/test_peer_methods.py::test_findings_table_is_generated checks that the
document holds exactly these tables.

Where the suite has no tsid run, tsid cannot express the scenario: the footnotes say why,
from nscli's own refusal (:meth:`nscli.projectors.tsid.Tsid.refusal`).
"""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "results" / "baselines"
METHODS = ["continuous", "discontinuous", "dls", "hqp", "weighted", "tsid"]
START, END = "<!-- peer-table:start -->", "<!-- peer-table:end -->"
TIMING_START, TIMING_END = "<!-- step-time-table:start -->", "<!-- step-time-table:end -->"


def _g(x, fmt="{:.3g}") -> str:
    return "-" if x is None else fmt.format(x)


def _row(run: str, method: str, doc: dict) -> str:
    m = doc["metrics"]
    lv = m["levels"]
    top = min(lv, key=lambda k: lv[k]["level"])
    cons = [(k, v) for k, v in lv.items() if "z_min" in v]
    sat = "; ".join(
        f"{k} {_g(v.get('min_distance') if v.get('min_distance') is not None else v['z_min'])}"
        + ("" if v.get("min_distance") is not None else f"/{_g(v['z_max'])}")
        for k, v in cons) or "-"
    meth = m.get("method") or {}
    leak = lv[top].get("priority_leak_max")
    active = lv[top].get("priority_leak_max_full")
    if active is None:
        active = (meth.get("priority_leak_max_active") or {}).get(top)
    errs = [v["error_rms"] for v in lv.values() if v.get("error_rms") is not None]
    changes = meth.get("active_set_changes")
    sw = [v.get("activation_switches") for _, v in cons]
    switches = _g(changes, "{:d}") + " (active set)" if changes is not None else \
        (", ".join(_g(s, "{:d}") for s in sw) if sw else "-")
    return (f"| {run} | {method} | {_g(m['torque_jump_max'])} | {m['torque_rate_violations']} | {sat} | "
            f"{top} {_g(leak)} / {_g(active)} | {_g(errs[0]) if errs else '-'} | {switches} |")


def _runs() -> list[str]:
    return sorted(p.name for p in BASE.iterdir() if p.is_dir())


@functools.cache
def tsid_refusals() -> dict[str, str]:
    """run -> why tsid cannot express it (the kind of the task it refuses, or the key), for
    every run of the shipped suite without a tsid run."""
    from nscli.check import load_suite
    from nscli.projectors.tsid import Tsid
    from nscli.scenario import load_scenario

    suite = load_suite(ROOT / "scenarios" / "suite.yaml")
    with_tsid = {s.id for s in suite.runs if s.method == "tsid"}
    out: dict[str, str] = {}
    for s in suite.runs:
        if s.id in with_tsid or s.id in out:
            continue
        sc = load_scenario(s.scenario_file, dict(s.overrides))
        refused = Tsid().refusal(sc)
        if refused is None:
            raise SystemExit(f"{s.id}: tsid can express it, but the suite has no tsid run: add one")
        path = refused[0]
        if path.startswith("tasks["):
            t = sc.tasks[int(path[len("tasks["):path.index("]")])]
            out[s.id] = f"a {t.kind} task"
        else:
            out[s.id] = f"its {path}"
    return out


def _footnote(refusals: dict[str, str]) -> str:
    by: dict[str, list[str]] = {}
    for run, why in refusals.items():
        by.setdefault(why, []).append(run)
    groups = "; ".join(f"{', '.join(sorted(runs))}: {why}" for why, runs in sorted(by.items()))
    return (f"tsid cannot express these runs ({groups}): `nscli run SCENARIO --method tsid` refuses them at "
            f"load; the suite runs tsid on the other {len(_runs()) - len(refusals)}.")


def table() -> str:
    """The metrics table (its tsid rows where tsid can express the scenario) and its footnote."""
    head = ("| run | method | torque_jump_max [Nm] | rate violations (1000 Nm/s) | constraint: min distance "
            "[m] or z_min/z_max | top-level leak max, all steps / fully active or binding [m/s^2, rad/s^2] | "
            "first regular task error rms | activation switches or active-set changes |\n"
            "|---|---|---|---|---|---|---|---|")
    rows = []
    for run in _runs():
        for method in METHODS:
            f = BASE / run / f"{method}.json"
            if f.exists():
                rows.append(_row(run, method, json.loads(f.read_text())))
    return head + "\n" + "\n".join(rows) + "\n\nNo tsid row: " + _footnote(tsid_refusals())


def timing_table() -> str:
    """``timing.step_time_us_median`` [us] of every baseline, a column per method: "-" where
    tsid cannot express the scenario (footnote), blank where the suite does not run the method."""
    refusals = tsid_refusals()
    head = ("| run | " + " | ".join(METHODS) + " |\n"
            "|---|" + "---|" * len(METHODS))
    rows = []
    for run in _runs():
        cells = []
        for method in METHODS:
            f = BASE / run / f"{method}.json"
            if f.exists():
                cells.append(f"{json.loads(f.read_text())['timing']['step_time_us_median']:.0f}")
            else:
                cells.append("- (1)" if method == "tsid" and run in refusals else "")
        rows.append(f"| {run} | " + " | ".join(cells) + " |")
    return (head + "\n" + "\n".join(rows) + "\n\n(1) " + _footnote(refusals)
            + " Blank: the suite does not run the method there.")


def in_document(text: str, start: str = START, end: str = END) -> str:
    a, b = text.index(start) + len(start), text.index(end)
    return text[a:b].strip()


if __name__ == "__main__":
    sys.stdout.write(table() + "\n\n" + timing_table() + "\n")
