"""Checks of a loaded scenario that need its robot model: is the run meaningful and can it run?

Called at the end of loading (:func:`nscli.scenario.load_dict`), so ``validate``, ``run``,
``compare``, ``sweep`` and ``check`` refuse the same scenarios:

- q0 outside the URDF joint limits (PyBullet keeps them as hard end stops: the run would
  start against a stop and saturate every step);
- more than :data:`MAX_STEPS` steps, or a time series larger than this machine's memory
  (said before anything is allocated);
- a time step the integrator cannot follow (:mod:`nscli.accuracy`): ``unstable`` is
  refused unless ``sim.allow_coarse`` (``--allow-coarse``); ``coarse`` is kept with a
  warning and recorded in metrics.json.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from . import accuracy
from .errors import ScenarioError

if TYPE_CHECKING:
    from .scenario import Scenario

#: the most steps of one run (10^4 s at 1 kHz)
MAX_STEPS = 10_000_000
#: joint limits are checked to this [rad, m]
LIMIT_TOL = 1e-9


def series_bytes(sc: Scenario) -> int:
    """Memory of a run's time series and of its rendering (about three copies of the columns)."""
    n, r = sc.robot.nv, len(sc.tasks)
    per_step = 8 * (1 + 5 * n + 2 * r * n + 15 * r + 11) + 1
    per_step += 8 * (n * n + sum(t.dim for t in sc.tasks) * n)  # M and J per step for the 2013 energies
    return 3 * per_step * sc.sim.steps


def _memory() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def check(sc: Scenario, allow_coarse: bool = False) -> accuracy.Accuracy:
    """Refuse what cannot give a meaningful run (ScenarioError); the accuracy estimate."""
    f = sc.file
    robot = sc.robot
    q0 = np.asarray(sc.q0, dtype=float)
    lo, hi = np.asarray(robot.lower, dtype=float), np.asarray(robot.upper, dtype=float)
    for j, name in enumerate(robot.joint_names):
        if (np.isfinite(lo[j]) and q0[j] < lo[j] - LIMIT_TOL) or (np.isfinite(hi[j]) and q0[j] > hi[j] + LIMIT_TOL):
            raise ScenarioError(f, f"robot.q0[{j}]", f"{q0[j]:.6g} is outside the limits of joint {name!r}, "
                                f"[{lo[j]:.6g}, {hi[j]:.6g}] (URDF; PyBullet keeps them as hard end stops, so the "
                                "run would start against one)")
    steps = sc.sim.steps
    if steps > MAX_STEPS:
        raise ScenarioError(f, "sim.duration", f"{sc.sim.duration:g} s at dt = {sc.sim.dt:g} s are {steps} steps; "
                            f"at most {MAX_STEPS} are run")
    need, have = series_bytes(sc), _memory()
    if have is not None and need > have:
        raise ScenarioError(f, "sim.duration", f"{steps} steps need about {need / 2**30:.1f} GiB for the time series; "
                            f"this machine has {have / 2**30:.1f} GiB (a shorter duration or a larger dt needs less)")
    try:
        est = accuracy.assess(sc)
    except np.linalg.LinAlgError as exc:
        raise ScenarioError(f, "robot", f"the model of {robot.name} cannot be evaluated at q0 ({exc}): a link "
                            "without mass or inertia in the URDF?") from None
    if est.status == "unstable" and not allow_coarse:
        raise ScenarioError(f, "sim.dt", est.describe() + ". The results would not mean anything; set a smaller "
                            "sim.dt, or run it anyway with --allow-coarse (sim.allow_coarse: true)")
    return est


__all__ = ["LIMIT_TOL", "MAX_STEPS", "check", "series_bytes"]
