"""Fuzz test of the CLI's input handling (issue 15): mutations of the shipped files.

A seeded generator (no new dependency; the same cases on every run) mutates the shipped
scenarios, robot descriptions and URDFs, the check suite and the sweep file: values of
the wrong type, extreme numbers, deleted and duplicated keys, lines and list items,
unknown keys, truncation, other encodings, NUL bytes, alias bombs, deep nesting. Each
case runs ``nscli validate`` on the mutated file (or on a scenario using the mutated
robot), and every eighth light scenario also ``nscli run --duration 0.02``, in process,
in a copy of the project, and asserts:

- the exit status is 0, 1, 2 or 3;
- no traceback, no exception escaped the CLI boundary, no "internal error" message;
- nothing is written outside --out (the copy of the project is unchanged);
- nothing is written at all for exit 1 or 2.

:data:`CASES` cases (``NSCLI_FUZZ_CASES`` overrides it, ``NSCLI_FUZZ_SEED`` the seed);
about 30-60 s on two shared cores. A case that takes longer than :data:`HANG_S` fails as
a hang (a guard, not a timing claim).
"""

from __future__ import annotations

import copy
import math
import os
import random
import shutil
import signal
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from nscli.cli import main

ROOT = Path(__file__).resolve().parent.parent
CASES = int(os.environ.get("NSCLI_FUZZ_CASES", "240"))
SEED = int(os.environ.get("NSCLI_FUZZ_SEED", "15"))
HANG_S = 60

#: (file, weight, how to exercise it): light files more often, they are faster
SCENARIOS = {"slider_wall.yaml": 6, "planar3_singularity.yaml": 5, "planar4_sim1.yaml": 4, "planar4_sim2.yaml": 2,
             "planar4_priority_swap.yaml": 3, "panda_table.yaml": 2, "panda_task_switch.yaml": 2,
             "panda_joint_limit.yaml": 2, "ur5_singularity.yaml": 1, "baxter_hands.yaml": 1}
LIGHT = {"slider_wall.yaml", "planar3_singularity.yaml", "planar4_sim1.yaml", "planar4_priority_swap.yaml"}
ROBOTS = {"slider.yaml": ("slider_wall.yaml", 3), "planar3.yaml": ("planar3_singularity.yaml", 3),
          "planar4.yaml": ("planar4_sim1.yaml", 2), "panda.yaml": ("panda_table.yaml", 2),
          "ur5.yaml": ("ur5_singularity.yaml", 1), "slider.urdf": ("slider_wall.yaml", 2),
          "planar3.urdf": ("planar3_singularity.yaml", 2)}

WRONG = ["text", "", [], {}, [1, "a"], {"a": 1}, True, False, None, "1:30", "0x1F", "1e-3", "yes", "~",
         "../../escape", "/abs/escape", "a/b", ".", "x" * 300, [[1, 2], [3]], "é€", "\t"]
EXTREME = [0, -1, 1, 3, -0.0, 1e308, -1e308, 1e-320, 5e-324, math.nan, math.inf, -math.inf, 10 ** 40, 2 ** 63,
           1e17, 1e-300, 1e12, 1e300, 0.5, 1e-9, -1e9]


def _bomb() -> str:
    return "a0: &a0 [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 9))


def _nodes(doc, path=()):
    """(container, key) of every value in the tree."""
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append((doc, k))
            out += _nodes(v)
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.append((doc, i))
            out += _nodes(v)
    return out


def mutate_tree(rng: random.Random, doc):
    doc = copy.deepcopy(doc)
    nodes = _nodes(doc)
    if not nodes:
        return rng.choice(WRONG)
    parent, key = rng.choice(nodes)
    op = rng.choice(["wrong", "extreme", "extreme", "delete", "duplicate", "unknown", "nest", "swap"])
    if op == "wrong":
        parent[key] = copy.deepcopy(rng.choice(WRONG))
    elif op == "extreme":
        v = parent[key]
        if isinstance(v, list) and v and rng.random() < 0.5:
            v[rng.randrange(len(v))] = rng.choice(EXTREME)
        else:
            parent[key] = rng.choice(EXTREME)
    elif op == "delete":
        del parent[key]
    elif op == "duplicate":
        if isinstance(parent, list):
            parent.insert(key, copy.deepcopy(parent[key]))
        else:
            parent[f"{key}"] = copy.deepcopy(parent[key])
            if isinstance(parent[key], list):
                parent[key] = parent[key] * rng.choice([2, 50])
    elif op == "unknown":
        target = parent[key] if isinstance(parent[key], dict) else parent
        if isinstance(target, dict):
            target[rng.choice(["nmae", "extra", "dt", "tasks", "sim", "kind"])] = rng.choice(EXTREME + WRONG[:6])
    elif op == "nest":
        parent[key] = rng.choice([[parent[key]], {"value": parent[key]}])
    else:  # swap two values
        p2, k2 = rng.choice(nodes)
        try:
            parent[key], p2[k2] = copy.deepcopy(p2[k2]), copy.deepcopy(parent[key])
        except (KeyError, IndexError):
            pass
    return doc


def mutate_text(rng: random.Random, text: str) -> bytes:
    lines = text.splitlines(keepends=True) or [""]
    op = rng.choice(["dupline", "dupline", "delline", "truncate", "latin1", "utf16", "nul", "bomb", "flip", "deep",
                     "tab", "binary", "anchor"])
    if op == "dupline":
        i = rng.randrange(len(lines))
        lines.insert(i, lines[i])
    elif op == "delline":
        del lines[rng.randrange(len(lines))]
    elif op == "truncate":
        return text[:rng.randrange(len(text) + 1)].encode()
    elif op == "latin1":
        i = rng.randrange(len(lines))
        lines[i] = lines[i].rstrip("\n") + " # café\n"
        return "".join(lines).encode("latin-1", "replace")
    elif op == "utf16":
        return text.encode(rng.choice(["utf-16", "utf-16-le", "utf-32"]))
    elif op == "nul":
        i = rng.randrange(len(text) + 1)
        return (text[:i] + "\x00" + text[i:]).encode()
    elif op == "bomb":
        return (_bomb() + text.replace("description:", "description: *a8\nx_desc:", 1)).encode()
    elif op == "flip":
        chars = list(text)
        for _ in range(rng.randint(1, 5)):
            if chars:
                chars[rng.randrange(len(chars))] = rng.choice(":-[]{}&*!|>'\"#%@`,? \n\t0e.")
        return "".join(chars).encode()
    elif op == "deep":
        n = rng.choice([70, 500, 5000])
        lines.append("deep: " + "[" * n + "]" * n + "\n")
    elif op == "tab":
        i = rng.randrange(len(lines))
        lines[i] = "\t" + lines[i]
    elif op == "binary":
        return bytes(rng.randrange(256) for _ in range(rng.choice([1, 64, 4096])))
    else:  # a recursive alias
        lines.append("loop: &loop [1, *loop]\n")
    return "".join(lines).encode()


def mutate(rng: random.Random, path: Path) -> bytes:
    text = path.read_text()
    if path.suffix == ".yaml" and rng.random() < 0.65:
        doc = mutate_tree(rng, yaml.safe_load(text))
        if rng.random() < 0.3:
            doc = mutate_tree(rng, doc)
        return yaml.safe_dump(doc, allow_unicode=True, sort_keys=False).encode()
    return mutate_text(rng, text)


def snapshot(root: Path, skip: Path, mutated: Path) -> dict[str, tuple[int, int]]:
    """Every folder and file below ``root`` except ``skip`` (--out), with size and mtime
    (``mutated``, which the test itself rewrites, by name only)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        if Path(dirpath) == skip or skip in Path(dirpath).parents:
            continue
        dirnames[:] = [d for d in dirnames if Path(dirpath, d) != skip]
        out[dirpath] = (0, 0)
        for f in filenames:
            p = os.path.join(dirpath, f)
            st = os.stat(p)
            out[p] = (0, 0) if p == str(mutated) else (st.st_size, st.st_mtime_ns)
    return out


def plan_cases(n: int, seed: int) -> list[tuple[str, str, int]]:
    """(kind, file, case seed): scenarios 55 %, robots 20 %, sweep file 15 %, suite 10 %."""
    rng = random.Random(seed)
    out = []
    for _i in range(n):
        u = rng.random()
        if u < 0.55:
            kind, f = "scenario", rng.choices(list(SCENARIOS), weights=list(SCENARIOS.values()))[0]
        elif u < 0.75:
            kind, f = "robot", rng.choices(list(ROBOTS), weights=[w for _, w in ROBOTS.values()])[0]
        elif u < 0.9:
            kind, f = "sweep", "sweeps/slider_nmax.yaml"
        else:
            kind, f = "suite", "suite.yaml"
        out.append((kind, f, rng.randrange(2 ** 31)))
    return out


class Hang(BaseException):
    pass


def _alarm(signum, frame):
    raise Hang


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A copy of the project's scenarios/ and robots/ to mutate."""
    d = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(ROOT / "scenarios", d / "scenarios")
    shutil.copytree(ROOT / "robots", d / "robots")
    return d


def test_fuzz_cli_inputs(project):
    runner = CliRunner()
    cwd = os.getcwd()
    os.chdir(project)
    old = signal.signal(signal.SIGALRM, _alarm)
    codes: dict[int, int] = {}
    try:
        for k, (kind, name, seed) in enumerate(plan_cases(CASES, SEED)):
            rng = random.Random(seed)
            src = project / ("robots" if kind == "robot" else "scenarios") / name
            original = src.read_bytes()
            out = project / "out"
            before = snapshot(project, out, src)
            src.write_bytes(mutate(rng, src))
            target = project / "scenarios" / (ROBOTS[name][0] if kind == "robot" else name)
            args = ["validate", str(target)]
            if kind == "scenario" and name in LIGHT and k % 8 == 0:
                args = ["run", str(target), "--duration", "0.02", "--out", str(out)]
            signal.alarm(HANG_S)
            try:
                r = runner.invoke(main, args)
            except Hang:
                pytest.fail(f"case {k} ({kind} {name}, seed {seed}) hung: {args}")
            finally:
                signal.alarm(0)
                src.write_bytes(original)
            what = f"case {k}: {kind} {name} (seed {seed}), {' '.join(args[:1])}, exit {r.exit_code}:\n{r.output[-2000:]}"
            assert not isinstance(r.exception, Hang), what
            assert r.exit_code in (0, 1, 2, 3), what
            assert r.exception is None or isinstance(r.exception, SystemExit), what + repr(r.exception)
            assert "Traceback" not in r.output, what
            assert "internal error" not in r.output, what  # every bad input gets its own message
            assert snapshot(project, out, src) == before, what  # nothing written outside --out
            if r.exit_code in (1, 2):
                assert not out.exists(), what  # nothing written at all
            shutil.rmtree(out, ignore_errors=True)
            codes[r.exit_code] = codes.get(r.exit_code, 0) + 1
    finally:
        signal.signal(signal.SIGALRM, old)
        os.chdir(cwd)
    print(f"fuzz: {CASES} cases, exit codes {dict(sorted(codes.items()))}")
    assert sum(codes.values()) == CASES
    assert codes.get(1, 0) > CASES // 4  # the mutations do make invalid files (the test can fail)
