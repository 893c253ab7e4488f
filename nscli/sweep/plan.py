"""Planning: a design expanded into runs, each with a stable run id."""

from __future__ import annotations

import copy
import hashlib
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import NscliError
from ..jobs import Job, method_override
from ..loading import read_yaml
from ..scenario import get_key
from .design import SweepDesign, SweepError
from .values import MAX_RUNS, canon, canonical, slug


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep; everything a worker needs, nothing read from disk there."""

    run_id: str
    scenario: str  # the scenario's name
    file: str  # the scenario file (as given; names it in error messages)
    raw: dict  # the scenario file as parsed (nominal)
    method: str
    seed: int
    params: dict  # grid key -> value
    perturbed: dict  # variation key -> sampled value
    overrides: tuple[tuple[str, Any], ...]  # applied in order with set_key
    error: str | None = None  # planning failed (e.g. a variation's key does not exist): recorded as failed

    def job(self, kernels: str | None = None) -> Job:
        """What a worker runs: the parsed scenario travels with it (a remote worker reads no
        file); the driver adds the git revision of the scenario's checkout."""
        return Job(self.run_id, self.file, self.overrides, raw=self.raw, error=self.error, timeseries=True, git=False,
                   kernels=kernels)


def make_run_id(scenario: str, raw: dict, method: str, overrides: Sequence[tuple[str, Any]], seed: int) -> str:
    """``<scenario>-<method>-s<seed>-<12 hex>``; the hash covers the parsed scenario file,
    the overrides in application order (method and sampled perturbations included), their
    values in canonical form (:func:`~nscli.sweep.values.canonical`: ``5.0`` is ``5``), and the seed."""
    ov = [[k, canonical(v)] for k, v in overrides]
    h = hashlib.sha256(canon({"scenario": raw, "overrides": ov, "seed": seed}).encode())
    return f"{slug(scenario)}-{method}-s{seed}-{h.hexdigest()[:12]}"


def plan(design: SweepDesign) -> list[RunSpec]:
    """Expand ``design``: scenarios x grid (cartesian, in grid order) x methods x seeds."""
    from ..errors import ScenarioError
    from ..scenario import set_key

    design.check()
    total = len(design.scenarios) * len(design.methods) * len(design.seeds) * math.prod(len(a.values) for a in design.grid)
    if total > MAX_RUNS:
        raise SweepError("sweep", "grid", f"{total} runs (scenarios x grid x methods x seeds); a sweep has at most "
                         f"{MAX_RUNS}")
    specs: dict[str, RunSpec] = {}
    grid_keys = {a.key for a in design.grid}
    fixed = sorted(((k, canonical(v)) for k, v in dict(design.fixed).items() if k not in grid_keys),
                   key=lambda kv: kv[0])
    for path in design.scenarios:
        raw = read_yaml(path, ScenarioError, "scenario file")
        if not isinstance(raw, dict):
            raise ScenarioError(str(path), "", "must be a mapping (a scenario file)")
        name = str(raw.get("name") or Path(path).stem)
        resolved_cache: dict[str, Any] = {}
        for combo in itertools.product(*(a.values for a in design.grid)):
            params = {a.key: canonical(v) for a, v in zip(design.grid, combo, strict=True)}
            base = fixed + sorted(params.items(), key=lambda kv: kv[0])
            for method in design.methods:
                for seed in design.seeds:
                    overrides = [*base, method_override(method)]
                    perturbed: dict[str, Any] = {}
                    error = None
                    if design.variations:
                        try:
                            applied = raw
                            for k, v in overrides:
                                applied = set_key(applied, k, v, str(path))
                            for var in design.variations:
                                nominal = _nominal(applied, var.key, str(path), resolved_cache)
                                perturbed[var.key] = canonical(var.sample(nominal, design.base_seed, seed))
                        except (NscliError, KeyError, ValueError) as exc:
                            error = str(exc) if not isinstance(exc, KeyError) else \
                                f"{path}: {exc.args[0]}: no such key to perturb"
                    overrides += sorted(perturbed.items(), key=lambda kv: kv[0])
                    rid = make_run_id(name, raw, method, overrides, seed)
                    specs.setdefault(rid, RunSpec(rid, name, str(path), raw, method, seed, params, perturbed,
                                                  tuple(overrides), error))
    return list(specs.values())


def _nominal(applied: dict, key: str, file: str, cache: dict[str, Any]) -> Any:
    """The value a variation perturbs: from the file, else the default the loader fills in."""
    try:
        return copy.deepcopy(get_key(applied, key))
    except KeyError:
        pass
    from ..scenario import load_dict

    ck = canon(applied)
    if ck not in cache:
        cache[ck] = load_dict(applied, file, base=Path(file).parent).resolved
    return copy.deepcopy(get_key(cache[ck], key))
