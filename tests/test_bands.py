"""Reversed or degenerate activation bands are refused at load (issue 14), in `validate` too.

A distance activates as it shrinks: full < start. A joint end stop lies on the side of
the limit it guards, between the initial posture and that limit. A reversed band would turn the repulsive
potential into an attraction (measured before this check: min distance -6.5 mm, 25 Nm jump).
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from nscli.cli import main

SCEN = Path(__file__).resolve().parent.parent / "scenarios"


def _validate(tmp_path: Path, scenario: str, edit) -> tuple[int, str]:
    raw = yaml.safe_load((SCEN / scenario).read_text())
    edit(raw)
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(raw))
    r = CliRunner().invoke(main, ["validate", str(f)])
    assert "Traceback" not in r.output
    return r.exit_code, r.output


def _set_act(i, act):
    return lambda raw: raw["tasks"][i].update(activation=act)


@pytest.mark.parametrize("scenario, edit, expect", [
    ("panda_table.yaml", _set_act(0, {"start": 0.02, "full": 0.05}), ["tasks[0].activation", "full < start", "reversed"]),
    ("panda_table.yaml", _set_act(0, {"start": 0.04, "full": 0.10}), ["tasks[0].activation", "full < start"]),
    ("panda_table.yaml", _set_act(0, {"full": 0.02, "n_max": 50, "direction": "increasing"}),
     ["tasks[0].activation", "full < start"]),
    ("baxter_hands.yaml", _set_act(0, {"start": 0.04, "full": 0.10}), ["tasks[0].activation", "full < start"]),
    ("panda_table.yaml", _set_act(0, {"start": 0.05, "full": 0.05}), ["tasks[0].activation.full", "differ"]),
    # joint end stops: panda_joint1 starts at 0, its limits are +-2.8973 rad
    ("panda_joint_limit.yaml", _set_act(0, {"start": 0.50, "full": 0.40}),
     ["tasks[0].activation", "lower end stop", "initial posture (q0 = 0)", "start past full"]),
    ("panda_joint_limit.yaml", _set_act(0, {"start": -0.50, "full": -0.40}),
     ["tasks[0].activation", "upper end stop", "q0 = 0"]),
    ("panda_joint_limit.yaml", _set_act(0, {"start": 2.8, "full": 3.0}),
     ["tasks[0].activation", "upper limit of panda_joint1", "2.8973"]),
    ("panda_joint_limit.yaml", _set_act(0, {"start": -2.8, "full": -3.0}),
     ["tasks[0].activation", "lower limit of panda_joint1", "-2.8973"]),
])
def test_reversed_band_refused(tmp_path, scenario, edit, expect):
    code, out = _validate(tmp_path, scenario, edit)
    assert code == 1, out
    for e in expect:
        assert e in out, (e, out)


@pytest.mark.parametrize("scenario, edit", [
    ("panda_joint_limit.yaml", _set_act(0, {"start": -0.40, "full": -0.50})),  # a lower stop below q0
    ("panda_joint_limit.yaml", _set_act(0, {"start": 2.7, "full": 2.85})),
    ("panda_table.yaml", _set_act(0, {"full": 0.02, "n_max": 100})),
])
def test_sound_band_accepted(tmp_path, scenario, edit):
    code, out = _validate(tmp_path, scenario, edit)
    assert code == 0, out
