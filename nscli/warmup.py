"""Warm-up of a worker process: the compiled kernels loaded from numba's cache once.

numba loads a kernel's cached machine code on the kernel's first call in a process
(~0.5 s for all of them, up to several seconds on a loaded machine); without a warm-up
that lands in the first step of a worker's first run. :func:`load_kernels` (registered
with :func:`nscli.jobs.add_warm_up`, run once per pool or Dask worker before its first
job) simulates two steps of two small stacks that call every kernel: a planar arm with
position, orientation and joint tasks, a manipulability constraint and tau_mu; a Panda
with a collision constraint against a box, a Cartesian pose, a joint limit and a posture.
It writes nothing; where a robot is missing it does what it can (a warm-up only saves time).

:func:`before_timing` is the warm-up of runs timed against each other in one process
(``nscli compare``): without it the first method paid the process's first calls (the
kernels loaded from numba's cache, the first PyBullet client, a solver's first setup) and
the others showed a "speed-up" of 0.3x to 0.7x in ``loop_time_s`` and ``setup_time_s``.
"""

from __future__ import annotations

PLANAR = {
    "schema": 1, "name": "warm_up_planar", "robot": {"name": "planar4", "q0": [0.4, -0.509, -1.658, 0.397]},
    "sim": {"duration": 0.002},
    "tasks": [
        {"name": "tcp", "kind": "cartesian_position", "frame": "tcp", "axes": ["x", "z"], "stiffness": 100,
         "damping": 10, "target": [0.9, 0.8]},
        {"name": "rotation", "kind": "cartesian_orientation", "frame": "tcp", "axes": ["ry"], "stiffness": 10,
         "damping": 1, "target": [0.0, 1.57, 0.0]},
        {"name": "joint1", "kind": "joint", "joints": ["j1"], "stiffness": 10, "damping": 1, "target": [0.35]},
    ],
    "controller": {"coriolis_compensation": True},
}
PLANAR_MANIPULABILITY = {
    "schema": 1, "name": "warm_up_manipulability", "robot": {"name": "planar4"}, "sim": {"duration": 0.002},
    "tasks": [
        {"name": "singularity", "kind": "manipulability", "of": "tcp",
         "activation": {"start": 0.15, "full": 0.1}, "stiffness": 1, "damping": 1},
        {"name": "tcp", "kind": "cartesian_position", "frame": "tcp", "axes": ["x", "z"], "stiffness": 100,
         "damping": 10, "target": [0.9, 0.8]},
    ],
}
PANDA = {
    "schema": 1, "name": "warm_up_panda", "robot": {"name": "panda"}, "sim": {"duration": 0.002},
    "world": [{"name": "table", "kind": "box", "size": [0.6, 0.8, 0.05], "position": [0.45, 0.0, 0.147]}],
    "tasks": [
        {"name": "table", "kind": "collision", "links": ["panda_hand"], "obstacles": ["table"],
         "activation": {"start": 0.05, "full": 0.02}, "stiffness": 100, "damping": 10},
        {"name": "limit", "kind": "joint_limit", "joint": "panda_joint4", "activation": {"start": -2.8, "full": -2.9},
         "stiffness": 10, "damping": 1},
        {"name": "tcp", "kind": "cartesian_pose", "frame": "tcp", "stiffness": 100, "damping": 10,
         "target": [0.3, 0.0, 0.49, 3.14159, 0.0, 0.0]},
        {"name": "posture", "kind": "joint", "stiffness": 10, "damping": 2,
         "target": [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]},
    ],
}
RUNS = (PLANAR, PLANAR_MANIPULABILITY, PANDA)


def load_kernels() -> None:
    """Two steps of each of :data:`RUNS` (compiled kernel mode only)."""
    from . import kernels
    from .errors import NscliError
    from .runner import simulate
    from .scenario import load_dict

    if not kernels.compiled():
        return
    for raw in RUNS:
        try:
            simulate(load_dict(raw, f"<{raw['name']}>"))
        except NscliError:
            pass


#: untimed steps of each scenario in :func:`before_timing` (the first calls of every step phase:
#: tau_mu is zero at rest, so the compensation's kernels are first called in the second step)
STEPS = 2


def before_timing(scenarios) -> None:
    """Warm this process up for timing ``scenarios`` against each other: the registered
    warm-up of a worker process (:func:`nscli.jobs.worker.warm_up_once`: the simulation
    modules and :func:`load_kernels`, as every ``check`` and ``sweep`` worker runs before its
    first job), then :data:`STEPS` untimed steps of each scenario (its method's and its
    tasks' first calls: a QP solver's setup, a plugin's kernels, its robot in PyBullet).

    The runs share nothing with the timed ones but the process (each run builds its own
    controller, state and plant), so the timed runs' metrics are those of runs without a
    warm-up, bitwise. A failure here is left to the timed run to report.
    """
    from dataclasses import replace

    from .jobs.worker import warm_up_once
    from .runner import simulate

    warm_up_once()
    for sc in scenarios:
        try:
            simulate(replace(sc, sim=replace(sc.sim, duration=STEPS * sc.sim.dt)))
        except Exception:  # noqa: BLE001 - a warm-up only saves time; the timed run reports what fails
            pass


__all__ = ["RUNS", "STEPS", "before_timing", "load_kernels"]
