"""Typed access to a scenario's YAML nodes, with the file and key path in every error.

The scenario loader (:mod:`nscli.scenario`) reads the top-level sections with a
:class:`Reader`; each task kind (:mod:`nscli.tasks`) and each method
(:mod:`nscli.projectors`) reads its own node with the same reader, so a bad value always
raises :class:`~nscli.errors.ScenarioError` naming the file, the key path and what would
be valid. Defaults are written into the node (the loader stores the filled-in copy as
``resolved_scenario``).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Collection
from typing import Any, NoReturn

import numpy as np

from .errors import ScenarioError, did_you_mean, short
from .trajectory import Reference, parse_trajectory

MISSING = object()


def join(path: str, key: str | int) -> str:
    """``path.key`` (``key`` alone at the top), ``path[i]`` for an index."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


class Reader:
    """Typed access to a YAML node that fills defaults into the resolved copy."""

    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, path: str, msg: str) -> NoReturn:
        raise ScenarioError(self.file, path, msg)

    def mapping(self, node: Any, path: str, known: set[str] | frozenset[str]) -> dict[str, Any]:
        if not isinstance(node, dict):
            self.fail(path, f"must be a mapping with keys {sorted(known)}, got {type(node).__name__}")
        for k in node:
            if k not in known:
                self.fail(f"{path}.{k}" if path else str(k), f"unknown key; {did_you_mean(str(k), sorted(known))}")
        return node

    def get(self, node: dict[str, Any], key: str, path: str, default: Any = MISSING) -> Any:
        if key not in node or node[key] is None:
            if default is MISSING:
                self.fail(join(path, key), "is required")
            node[key] = copy.deepcopy(default)
        return node[key]

    def number(self, node: dict[str, Any], key: str, path: str, default: Any = MISSING, *, positive: bool = False,
               nonneg: bool = False) -> float:
        v = self.get(node, key, path, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(join(path, key), f"must be a finite number, got {short(v)}")
        if positive and v <= 0:
            self.fail(join(path, key), f"must be > 0, got {short(v)}")
        if nonneg and v < 0:
            self.fail(join(path, key), f"must be >= 0, got {short(v)}")
        return float(v)

    def vector(self, node: dict[str, Any], key: str, path: str, length: int | None = None, default: Any = MISSING, *,
               nonneg: bool = False, what: str = "") -> np.ndarray:
        v = self.get(node, key, path, default)
        p = join(path, key)
        if not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            self.fail(p, f"must be a list of numbers, got {short(v)}")
        if length is not None and len(v) != length:
            self.fail(p, f"has {len(v)} values, expected {length}{what}")
        arr = np.array(v, dtype=float)
        if not np.all(np.isfinite(arr)):
            self.fail(p, "values must be finite")
        if nonneg and np.any(arr < 0):
            self.fail(p, f"values must be >= 0, got {v}")
        return arr

    def gains(self, node: dict[str, Any], key: str, path: str, dim: int, default: Any = MISSING,
              what: str = "") -> np.ndarray:
        """A scalar (same for every coordinate) or one value per coordinate, >= 0."""
        v = self.get(node, key, path, default)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if v < 0 or not math.isfinite(v):
                self.fail(join(path, key), f"must be >= 0, got {short(v)}")
            return np.full(dim, float(v))
        return self.vector(node, key, path, dim, nonneg=True, what=what)

    def choice(self, node: dict[str, Any], key: str, path: str, choices: Collection[str], default: Any = MISSING) -> str:
        v = self.get(node, key, path, default)
        if v not in choices:
            self.fail(join(path, key), f"{short(v)} is not valid; {did_you_mean(str(v), list(choices))}")
        return str(v)

    def boolean(self, node: dict[str, Any], key: str, path: str, default: Any = MISSING) -> bool:
        v = self.get(node, key, path, default)
        if not isinstance(v, bool):
            self.fail(join(path, key), f"must be true or false, got {short(v)}")
        return v

    def string(self, node: dict[str, Any], key: str, path: str, default: Any = MISSING) -> str:
        v = self.get(node, key, path, default)
        if not isinstance(v, str) or not v:
            self.fail(join(path, key), f"must be a non-empty string, got {short(v)}")
        return v

    def reference(self, node: dict[str, Any], path: str, dim: int, what: str, rpy_at: int | None = None) -> Reference:
        """``target`` (constant) or ``trajectory`` of ``dim`` values (its kinds:
        :func:`nscli.trajectory.parse_trajectory`); rpy_at: index of an rpy triple in them."""
        if ("target" in node) == ("trajectory" in node):
            self.fail(path, "give exactly one of `target` (constant) or `trajectory`")
        if "target" in node:
            return Reference.constant(self.vector(node, "target", path, dim, what=what))
        return parse_trajectory(self, node["trajectory"], f"{path}.trajectory", dim, what, rpy_at)


__all__ = ["MISSING", "Reader", "join"]
