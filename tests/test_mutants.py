"""tools/mutate.py stays applicable: every hand-written mutant's original text occurs exactly
once in its file (a refactor that moves or rewrites the code must move the mutant with it,
or mutation testing silently tests nothing), and its selection of tests exists; docs/mutation.md's
table has a row for each mutant."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _tool():
    spec = importlib.util.spec_from_file_location("nscli_mutate", ROOT / "tools" / "mutate.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


TOOL = _tool()


@pytest.mark.parametrize("m", TOOL.MUTANTS, ids=lambda m: m.name)
def test_mutant_applies_once(m):
    text = (ROOT / m.file).read_text()
    assert text.count(m.old) == 1, f"{m.name}: its original text occurs {text.count(m.old)} times in {m.file}"
    assert m.old != m.new
    for sel in TOOL.SELECTIONS[m.selection]:
        assert (ROOT / sel.split("::")[0]).is_file(), sel


def test_docs_table_lists_every_mutant():
    """docs/mutation.md's result table has one row per mutant of the tool, no other."""
    import re

    text = (ROOT / "docs" / "mutation.md").read_text()
    rows = re.findall(r"^\| ([A-Z]+\d+) \| `([^`]+)` \|", text, flags=re.M)
    assert sorted(rows) == sorted((m.name, m.file) for m in TOOL.MUTANTS)
