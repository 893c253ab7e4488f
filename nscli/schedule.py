"""Dynamic hierarchies: timed events that change the stack during a run.

Events (``schedule:`` in a scenario), each over a window [at, at + over]:

- ``activate: TASK`` / ``deactivate: TASK`` - the task enters or leaves the hierarchy
  (a task whose first event is ``activate`` starts outside it);
- ``swap: [A, B]`` - the two tasks exchange their priority levels;
- ``move: {task: X, level: L}`` - X moves to level L (1 = highest) of the present stack;
- ``set: {task: X, target: [...], stiffness: ..., damping: ...}`` - new reference or gains.

**How transitions are realised.** Every entry of the stack carries a *presence*
p in [0, 1]. An entry's torque is p N_i J_i^T F_i and the activations of its singular
directions are p a_k (so the levels below gain or lose those directions gradually; see
:mod:`nscli.hierarchy`). Under ``continuous`` the event variable is time: s(t) goes from 0
at ``at`` to 1 at ``at + over`` through the same shape as the constraint activations
(cubic 3u^2 - 2u^3 or linear); under ``discontinuous`` and ``dls`` s jumps to 1 at ``at``,
as in classical stacks.

- activate: the entering task has p = s; deactivate: p = 1 - s.
- move and swap: for the duration of the window each moved task stands in the stack
  twice, at its old level with p = 1 - s and at its new level with p = s. For a swap of
  A (level i) and B (level j > i) the stack is
  (..., B[s], A[1-s], ..., A[s], B[1-s], ...): at s = 0 it is the old order, at s = 1
  the new one, and in between A is restricted by a growing share of B's directions.
- set: x_d = (1 - s) x_old + s x_new (with x_d' including s' (x_new - x_old)), and
  K, D interpolated the same way.

Outside the windows every presence is 0 or 1, so the hierarchy is exactly the strict one.
Windows must not overlap (checked when the scenario is loaded, by :func:`read_schedule`,
which reads the ``schedule:`` section that the loader :mod:`nscli.scenario` hands it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .activation import shape_value
from .errors import did_you_mean
from .tasks.base import Compliance
from .trajectory import Reference

if TYPE_CHECKING:
    from .reader import Reader
    from .tasks.base import Task

KINDS = ("activate", "deactivate", "swap", "move", "set")


@dataclass(frozen=True)
class Event:
    index: int
    kind: str
    at: float  # [s]
    over: float  # [s]
    tasks: tuple[int, ...]  # affected task indices (activate/deactivate/set: one; swap: two)
    level: int | None = None  # move: new level, 0-based in the present stack
    changes: dict = field(default_factory=dict)  # set: {"target": Reference, "stiffness": arr, "damping": arr}
    #: instead of a time: (task index, "activation" | "z", "above" | "below", value)
    when: tuple[int, str, str, float] | None = None

    @property
    def end(self) -> float:
        """End of the window of a timed event as declared (nan for a triggered one)."""
        return self.at + self.over

    def holds(self, gate: np.ndarray, z: np.ndarray) -> bool:
        """Does the trigger condition hold for the recorded activations / z of a step?"""
        assert self.when is not None  # asked of triggered events only
        i, quantity, op, value = self.when
        x = float(gate[i] if quantity == "activation" else z[i])
        return x > value if op == "above" else x < value


class ScheduleError(ValueError):
    """An event that cannot happen (its key is ``key`` inside schedule[index])."""

    def __init__(self, index: int, key: str, message: str) -> None:
        self.index, self.key, self.message = index, key, message
        super().__init__(message)


class BlendedReference:
    """x_d(t) = (1 - s) old(t) + s new(t) over an event window."""

    def __init__(self, old, new, progress) -> None:
        self.old, self.new, self.progress = old, new, progress
        self.kind = "blend"

    @property
    def dim(self) -> int:
        return self.old.dim

    def __call__(self, t: float):
        s, ds = self.progress(t)
        xo, vo = self.old(t)
        xn, vn = self.new(t)
        return (1.0 - s) * xo + s * xn, (1.0 - s) * vo + s * vn + ds * (xn - xo)


class Schedule:
    """The stack (task index, presence) at any time, and the time-varying task parameters."""

    def __init__(self, events: list[Event], ntasks: int, continuous: bool, shape: str, tasks) -> None:
        self.events = sorted(events, key=lambda e: e.index)  # in the order declared (= time order)
        self.n = ntasks
        self.continuous = continuous
        self.shape = shape
        self.tasks = tasks
        first: dict[int, str] = {}
        for e in self.events:
            for i in e.tasks:
                first.setdefault(i, e.kind)
        # a task whose first event is `activate` starts outside the hierarchy
        self.initial = [i for i in range(ntasks) if first.get(i) != "activate"]
        # orders before each event (and after the last)
        self.orders = [list(self.initial)]
        for e in self.events:
            self._check(self.orders[-1], e)
            self.orders.append(self._apply(self.orders[-1], e))
        self._gains = self._gain_tables()
        self.reset()

    # --- start times --------------------------------------------------------------------
    def reset(self) -> None:
        """Forget triggered start times (a new run). Timed events before any triggered one
        start at their ``at``; the others are decided by :meth:`observe` during the run."""
        self.start: list[float] = []
        dynamic = False
        for e in self.events:
            dynamic = dynamic or e.when is not None
            self.start.append(math.inf if dynamic else e.at)

    def end(self, k: int) -> float:
        """End of the window of the k-th event (its start for instantaneous transitions)."""
        e = self.events[k]
        return self.start[k] + (e.over if self.continuous else 0.0)

    def observe(self, t: float, gate: np.ndarray, z: np.ndarray) -> None:
        """Decide the next undecided start from the previous step's activations / z.

        Events happen one after the other: a timed event starts at max(at, end of the
        previous window); a triggered one at the first step after that end where its
        condition holds.
        """
        for k, e in enumerate(self.events):
            if self.start[k] != math.inf:
                continue
            ready = self.end(k - 1) if k > 0 else 0.0
            if t < ready:
                return
            if e.when is None:
                begin = max(e.at, ready)
                if t >= begin:
                    self.start[k] = begin
            elif e.holds(gate, z):
                self.start[k] = t
            return

    # --- event variable -----------------------------------------------------------------
    def progress(self, e: Event, t: float) -> tuple[float, float]:
        """(s, ds/dt) of event e at time t."""
        at = self.start[e.index]  # events are kept in declared order: position == index
        if not self.continuous or e.over <= 0.0:
            return (1.0, 0.0) if t >= at else (0.0, 0.0)
        u = (t - at) / e.over
        if u <= 0.0:
            return 0.0, 0.0
        if u >= 1.0:
            return 1.0, 0.0
        if self.shape == "linear":
            return u, 1.0 / e.over
        return shape_value("cubic", u), 6.0 * u * (1.0 - u) / e.over

    # --- orders ----------------------------------------------------------------------------
    def _check(self, order: list[int], e: Event) -> None:
        names = [t.name for t in self.tasks]
        if e.kind == "activate" and e.tasks[0] in order:
            raise ScheduleError(e.index, "activate", f"{names[e.tasks[0]]!r} is already in the hierarchy at {e.at:g} s")
        if e.kind in ("deactivate", "swap", "move", "set") and any(i not in order for i in e.tasks):
            raise ScheduleError(e.index, e.kind, f"{[names[i] for i in e.tasks]} must be in the hierarchy at {e.at:g} s")
        if e.kind == "move" and (e.level or 0) >= len(order):
            raise ScheduleError(e.index, "move.level", f"the hierarchy has {len(order)} levels at {e.at:g} s")

    def _apply(self, order: list[int], e: Event) -> list[int]:
        o = list(order)
        if e.kind == "activate":
            x = e.tasks[0]
            if x not in o:  # after the last present task declared before it
                pos = 0
                for k, i in enumerate(o):
                    if i < x:
                        pos = k + 1
                o.insert(pos, x)
            return o
        if e.kind == "deactivate":
            return [i for i in o if i != e.tasks[0]]
        if e.kind == "swap":
            a, b = e.tasks
            ia, ib = o.index(a), o.index(b)
            o[ia], o[ib] = b, a
            return o
        if e.kind == "move":
            x = e.tasks[0]
            o.remove(x)
            o.insert(min(e.level or 0, len(o)), x)
            return o
        return o

    def stack(self, t: float) -> list[tuple[int, float]]:
        """(task index, presence) from the highest level down, at time t."""
        k = 0
        while k < len(self.events) and t >= self.end(k):
            k += 1
        base = self.orders[k]
        if k < len(self.events) and self.continuous and t >= self.start[k]:
            e = self.events[k]
            s, _ = self.progress(e, t)
            return [(i, p) for i, p in self._transition(base, self.orders[k + 1], e, s) if p > 0.0]
        return [(i, 1.0) for i in base]

    def _transition(self, old: list[int], new: list[int], e: Event, s: float) -> list[tuple[int, float]]:
        if e.kind == "activate":
            return [(i, s if i == e.tasks[0] else 1.0) for i in new]
        if e.kind == "deactivate":
            return [(i, 1.0 - s if i == e.tasks[0] else 1.0) for i in old]
        if e.kind == "set":
            return [(i, 1.0) for i in old]
        if e.kind == "swap":  # (..., B[s], A[1-s], ..., A[s], B[1-s], ...)
            a, b = e.tasks
            i, j = sorted((old.index(a), old.index(b)))
            hi, lo = old[i], old[j]
            return ([(x, 1.0) for x in old[:i]] + [(lo, s), (hi, 1.0 - s)] + [(x, 1.0) for x in old[i + 1:j]]
                    + [(hi, s), (lo, 1.0 - s)] + [(x, 1.0) for x in old[j + 1:]])
        # move: X at its old level with 1 - s and at its new level with s
        x = e.tasks[0]
        i, L = old.index(x), new.index(x)
        rest = [(y, 1.0) for y in old if y != x]
        if L <= i:
            return rest[:L] + [(x, s)] + rest[L:i] + [(x, 1.0 - s)] + rest[i:]
        return rest[:i] + [(x, 1.0 - s)] + rest[i:L] + [(x, s)] + rest[L:]

    # --- task parameters --------------------------------------------------------------------
    def _gain_tables(self):
        """Per `set` event: the (K, D, reference) before it, in event order."""
        table = {}
        current: dict[int, tuple[Any, Any, Any]] = {}  # task -> its (K, D, reference) after the last set
        for e in self.events:
            if e.kind != "set":
                continue
            ti = e.tasks[0]
            task = self.tasks[ti]
            K0, D0, R0 = current.get(ti, (task.K.copy(), task.D.copy(), task.reference))
            K1 = e.changes.get("stiffness", K0)
            D1 = e.changes.get("damping", D0)
            R1 = e.changes.get("target", R0)
            table[e.index] = (K0, D0, R0, K1, D1, R1)
            current[ti] = (K1, D1, R1)
        return table

    def apply_parameters(self, t: float) -> None:
        """Set gains and references of tasks with `set` events for time t."""
        for e in self.events:
            if e.kind != "set":
                continue
            K0, D0, R0, K1, D1, R1 = self._gains[e.index]
            task = self.tasks[e.tasks[0]]
            if t < self.start[e.index]:
                if e is self._first_set(e.tasks[0]):
                    task.K, task.D, task.reference = K0, D0, R0
                continue
            s, _ = self.progress(e, t)
            task.K = (1.0 - s) * K0 + s * K1
            task.D = (1.0 - s) * D0 + s * D1
            if s >= 1.0:
                task.reference = R1
            else:
                task.reference = BlendedReference(R0, R1, lambda tt, e=e: self.progress(e, tt))

    def _first_set(self, ti: int) -> Event:
        return next(e for e in self.events if e.kind == "set" and e.tasks[0] == ti)


def read_schedule(rd: Reader, items: object, tasks: list[Task], blends: bool, shape: str) -> Schedule | None:
    """The events of the ``schedule:`` section ``items`` (a list) over the scenario's ``tasks``
    (None when empty), each checked with its key path ``schedule[k]``; ``blends``: the method
    blends transitions over ``over`` (``Method.blends_schedule``), ``shape``: projector.shape."""
    if not isinstance(items, list):
        rd.fail("schedule", "must be a list of events")
    if not items:
        return None
    names = [t.name for t in tasks]
    events: list[Event] = []
    for k, node in enumerate(items):
        path = f"schedule[{k}]"
        if not isinstance(node, dict):
            rd.fail(path, f"must be a mapping: at, over and one of {list(KINDS)}")
        rd.mapping(node, path, {"at", "when", "over", *KINDS})
        act = [a for a in KINDS if a in node]
        if len(act) != 1:
            rd.fail(path, f"give exactly one of {list(KINDS)}")
        kind = act[0]
        if ("at" in node) == ("when" in node):
            rd.fail(path, "give exactly one of `at` (a time [s]) or `when` (a condition, e.g. "
                          "{task: table_avoidance, activation_above: 0.5})")
        when = None
        if "when" in node:
            wp = f"{path}.when"
            conds = ("activation_above", "activation_below", "z_above", "z_below")
            w = rd.mapping(node["when"], wp, {"task", *conds})
            wname = rd.string(w, "task", wp)
            if wname not in names:
                rd.fail(f"{wp}.task", f"{wname!r} is not a task of this scenario; {did_you_mean(wname, names)}")
            given = [c for c in conds if c in w]
            if len(given) != 1:
                rd.fail(wp, f"give exactly one of {list(conds)}")
            quantity, op = given[0].split("_")
            when = (names.index(wname), quantity, op, rd.number(w, given[0], wp))
            at = float("nan")
        else:
            at = rd.number(node, "at", path, nonneg=True)
        over = rd.number(node, "over", path, 0.0, nonneg=True)
        val = node[kind]

        def task_index(name, p):
            if name not in names:
                rd.fail(p, f"{name!r} is not a task of this scenario; {did_you_mean(str(name), names)}")
            return names.index(name)

        level: int | None = None
        changes: dict[str, Any] = {}
        idx: tuple[int, ...]
        if kind in ("activate", "deactivate"):
            idx = (task_index(val, f"{path}.{kind}"),)
        elif kind == "swap":
            if not isinstance(val, list) or len(val) != 2 or val[0] == val[1]:
                rd.fail(f"{path}.swap", "must name two different tasks, e.g. [rotation, joint1]")
            idx = (task_index(val[0], f"{path}.swap[0]"), task_index(val[1], f"{path}.swap[1]"))
        elif kind == "move":
            m = rd.mapping(val, f"{path}.move", {"task", "level"})
            idx = (task_index(rd.string(m, "task", f"{path}.move"), f"{path}.move.task"),)
            lv = rd.get(m, "level", f"{path}.move")
            if not isinstance(lv, int) or isinstance(lv, bool) or lv < 1:
                rd.fail(f"{path}.move.level", f"must be a level number >= 1 (1 = highest), got {lv!r}")
            level = lv - 1
        else:
            m = rd.mapping(val, f"{path}.set", {"task", "target", "stiffness", "damping"})
            ti = task_index(rd.string(m, "task", f"{path}.set"), f"{path}.set.task")
            task = tasks[ti]
            if not isinstance(task, Compliance):
                rd.fail(f"{path}.set.task", f"{task.name!r} is a constraint; `set` changes targets and gains of regular tasks")
            idx = (ti,)
            if "target" in m:
                changes["target"] = Reference.constant(rd.vector(m, "target", f"{path}.set", task.reference.dim))
            for g in ("stiffness", "damping"):
                if g in m:
                    changes[g] = rd.gains(m, g, f"{path}.set", task.dim)
            if not changes:
                rd.fail(f"{path}.set", "give at least one of target, stiffness, damping")
        if events and when is None and events[-1].when is None and at < events[-1].end - 1e-12:
            rd.fail(f"{path}.at", f"starts at {at:g} s, inside the window of schedule[{k - 1}] (until {events[-1].end:g} s); "
                                  "events must come in time order without overlapping")
        events.append(Event(k, kind, at, over, idx, level, changes, when))
    try:
        sched = Schedule(events, len(tasks), blends, shape, tasks)
    except ScheduleError as exc:
        rd.fail(f"schedule[{exc.index}].{exc.key}", exc.message)
    return sched
