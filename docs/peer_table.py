"""The table of docs/findings.md "Continuous projection against QP controllers", generated
from the committed baselines (results/baselines/<run>/<method>.json, written by
``nscli check --update``). ``python docs/peer_table.py`` prints it; the test
tests/test_peer_methods.py::test_findings_table_is_generated checks that the document
holds exactly this table.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "results" / "baselines"
METHODS = ["continuous", "discontinuous", "dls", "hqp", "weighted", "tsid"]
START, END = "<!-- peer-table:start -->", "<!-- peer-table:end -->"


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


def table() -> str:
    head = ("| run | method | torque_jump_max [Nm] | rate violations (1000 Nm/s) | constraint: min distance "
            "[m] or z_min/z_max | top-level leak max, all steps / fully active or binding [m/s^2, rad/s^2] | "
            "first regular task error rms | activation switches or active-set changes |\n"
            "|---|---|---|---|---|---|---|---|")
    rows = []
    for run in sorted(p.name for p in BASE.iterdir() if p.is_dir()):
        for method in METHODS:
            f = BASE / run / f"{method}.json"
            if f.exists():
                rows.append(_row(run, method, json.loads(f.read_text())))
    return head + "\n" + "\n".join(rows)


def in_document(text: str) -> str:
    a, b = text.index(START) + len(START), text.index(END)
    return text[a:b].strip()


if __name__ == "__main__":
    sys.stdout.write(table() + "\n")
