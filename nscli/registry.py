"""The task kinds and methods nscli knows: shipped ones and plugins.

**Shipped**: every class of a module of :mod:`nscli.tasks` that defines a ``kind`` (a
concrete :class:`~nscli.tasks.base.Task`), and every class of a module of
:mod:`nscli.projectors` that defines a ``name`` (a concrete
:class:`~nscli.projectors.base.Method`). Adding a shipped kind or method is one module
there; nothing else registers it. Order: by module name, then as defined.

**Plugins**: installed distributions declare entry points in the groups ``nscli.tasks``
and ``nscli.methods``, each naming a class (``my_kind = "my_pkg.module:MyTask"``). They
are loaded the first time a kind or method is looked up, after the shipped ones. A plugin
that fails to import, is not such a class, or declares a kind or name that is already
taken is left out with a one-paragraph problem naming the entry point and its
distribution (printed once on stderr, listed by ``nscli list methods|tasks``, and quoted
when a scenario asks for the missing name); everything else keeps working.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import sys
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Generic, TypeVar

from .projectors.base import Method
from .tasks.base import Task

TASK_GROUP = "nscli.tasks"
METHOD_GROUP = "nscli.methods"

#: the base class of an Entry: Task (task_kinds) or Method (methods)
T = TypeVar("T", Task, Method)


@dataclass(frozen=True)
class Entry(Generic[T]):
    """One kind or method: its name, class and where it comes from."""

    name: str
    cls: type[T]
    origin: str  # "nscli" or "plugin <entry point> (<distribution> <version>)"

    @property
    def description(self) -> str:
        return str(getattr(self.cls, "description", ""))


@dataclass(frozen=True)
class PluginProblem:
    """A plugin left out, and why."""

    group: str
    name: str  # the entry point's name
    origin: str
    message: str

    def __str__(self) -> str:
        return f"nscli: {self.origin} in entry point group {self.group!r} is left out: {self.message}"


class _Registry:
    def __init__(self) -> None:
        self.tasks: dict[str, Entry[Task]] = {}
        self.methods: dict[str, Entry[Method]] = {}
        self.problems: list[PluginProblem] = []


_REG: _Registry | None = None


# base: the abstract Task or Method, only an issubclass() filter (a type[T] parameter would
# take concrete classes only: mypy's type-abstract)
def _shipped(package: str, base: type, attr: str) -> list[type[Any]]:
    pkg = importlib.import_module(package)
    out: list[type[Any]] = []
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"{package}.{info.name}")
        for obj in vars(mod).values():
            if (inspect.isclass(obj) and obj.__module__ == mod.__name__ and issubclass(obj, base)
                    and obj.__dict__.get(attr) and not inspect.isabstract(obj)):
                out.append(obj)
    return out


def _origin(ep: Any) -> str:
    dist = getattr(ep, "dist", None)
    where = f"{dist.metadata['Name']} {dist.version}" if dist is not None else "unknown distribution"
    return f"plugin {ep.name!r} ({ep.value}, distribution {where})"


def _plugins(reg: _Registry, group: str, base: type, attr: str, table: dict[str, Entry[Any]]) -> None:
    try:
        eps = sorted(metadata.entry_points(group=group), key=lambda e: (e.name, e.value))
    except Exception as exc:  # a broken installed distribution's metadata
        reg.problems.append(PluginProblem(group, "*", "installed plugins", f"cannot read entry points: {exc}"))
        return
    for ep in eps:
        origin = _origin(ep)
        try:
            obj = ep.load()
        except (Exception, SystemExit) as exc:  # a plugin that exits at import must not end nscli
            reg.problems.append(PluginProblem(group, ep.name, origin,
                                              f"it fails to import ({type(exc).__name__}: {exc}); fix or uninstall that "
                                              "distribution"))
            continue
        if not (inspect.isclass(obj) and issubclass(obj, base)) or inspect.isabstract(obj):
            reg.problems.append(PluginProblem(group, ep.name, origin,
                                              f"{ep.value} is not a concrete subclass of {base.__module__}.{base.__name__}"))
            continue
        key = obj.__dict__.get(attr) or ""
        if not isinstance(key, str) or not key:
            reg.problems.append(PluginProblem(group, ep.name, origin, f"{obj.__name__} declares no `{attr}`"))
            continue
        if key in table:
            reg.problems.append(PluginProblem(group, ep.name, origin,
                                              f"its {attr} {key!r} is already taken by {table[key].origin}; "
                                              "rename it in the plugin"))
            continue
        table[key] = Entry(key, obj, origin)


def _load() -> _Registry:
    global _REG
    if _REG is None:
        reg = _Registry()
        for kind in _shipped("nscli.tasks", Task, "kind"):
            reg.tasks[kind.kind] = Entry(kind.kind, kind, "nscli")
        for method in _shipped("nscli.projectors", Method, "name"):
            reg.methods[method.name] = Entry(method.name, method, "nscli")
        _plugins(reg, TASK_GROUP, Task, "kind", reg.tasks)
        _plugins(reg, METHOD_GROUP, Method, "name", reg.methods)
        for p in reg.problems:
            print(str(p), file=sys.stderr)
        _REG = reg
    return _REG


def reload() -> None:
    """Forget what was loaded (tests that install or break a plugin)."""
    global _REG
    _REG = None


def task_kinds() -> dict[str, Entry[Task]]:
    """kind -> Entry of every task kind (shipped first)."""
    return _load().tasks


def methods() -> dict[str, Entry[Method]]:
    """name -> Entry of every method (shipped first)."""
    return _load().methods


def shipped_methods() -> list[str]:
    """The shipped methods' names (``tsid`` included)."""
    return [k for k, e in methods().items() if e.origin == "nscli"]


def default_methods() -> list[str]:
    """The default set of ``compare``, ``sweep`` and suite entries without ``methods``: the
    shipped methods that declare :attr:`~nscli.projectors.base.Method.in_default_set`
    (all but ``tsid``, which needs its own environment). Plugin methods run only when named."""
    return [k for k, e in methods().items() if e.origin == "nscli" and e.cls.in_default_set]


def problems() -> list[PluginProblem]:
    """Plugins left out (empty when every plugin loaded)."""
    return list(_load().problems)


def missing_hint(group: str, name: str) -> str:
    """' (plugin ... is left out: ...)' when a plugin entry point of that name failed, else ''."""
    for p in _load().problems:
        if p.group == group and p.name == name:
            return f" ({p.origin} would provide it but is left out: {p.message})"
    return ""


__all__ = ["METHOD_GROUP", "TASK_GROUP", "Entry", "PluginProblem", "default_methods", "methods", "missing_hint",
           "problems", "reload", "shipped_methods", "task_kinds"]
