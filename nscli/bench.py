"""``nscli bench``: the cost of a control step against the floor no controller avoids.

The *floor* loop does what every torque controller on this simulator must: read the
joint state from PyBullet, one Pinocchio ``computeAllTerms``, a gravity-compensated PD
on the initial posture, set the torques and step the simulation. The *full* loop is
``nscli``'s own (:func:`nscli.runner.simulate`), timed per phase (the level energies,
computed for all steps after the loop, are added to ``recording`` per step). Both run in one
process on the same robot, interleaved (floor, full, floor, full, ...), so that load
from elsewhere on the machine hits both alike; medians are over all steps of all rounds.
"""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from . import kernels
from .plant import Plant
from .runner import PHASES, simulate
from .scenario import Scenario


class BenchResult(NamedTuple):
    scenario: str
    robot: str
    dof: int
    levels: int
    steps: int
    floor_us: float  # median [us/step]
    floor_p90_us: float
    full_us: float
    full_p90_us: float
    phases_us: dict[str, float]  # median per phase [us]
    reference_us: float = float("nan")  # median of the same step with NSCLI_KERNELS=numpy (--reference)
    floor_p99_us: float = float("nan")
    full_p99_us: float = float("nan")

    @property
    def ratio(self) -> float:
        return self.full_us / self.floor_us

    @property
    def realtime_factor(self) -> float:
        return 1e6 * 1e-3 / self.full_us if self.full_us > 0 else float("nan")

    def as_dict(self, dt: float) -> dict[str, Any]:
        return {
            "scenario": self.scenario, "robot": self.robot, "dof": self.dof, "levels": self.levels,
            "steps": self.steps, "floor_us": self.floor_us, "floor_p90_us": self.floor_p90_us,
            "full_us": self.full_us, "full_p90_us": self.full_p90_us, "floor_p99_us": self.floor_p99_us,
            "full_p99_us": self.full_p99_us, "ratio": self.ratio,
            "realtime_factor": (dt * 1e6) / self.full_us, "floor_realtime_factor": (dt * 1e6) / self.floor_us,
            "phases_us": self.phases_us,
            **({} if np.isnan(self.reference_us) else
               {"reference_us": self.reference_us, "speedup": self.reference_us / self.full_us}),
        }


def floor_loop(sc: Scenario, steps: int) -> np.ndarray:
    """Per-step wall time [ns] of the floor loop on the scenario's robot."""
    model = sc.robot.model.copy()
    model.gravity.linear = np.array(sc.sim.gravity, dtype=float)
    data = model.createData()
    q0 = sc.q0
    kp, kd = 50.0, 5.0
    out = np.empty(steps, dtype=np.int64)
    perf = time.perf_counter_ns
    with Plant(sc.robot, sc.sim.dt, sc.sim.gravity, q0) as plant:
        for k in range(steps):
            t0 = perf()
            q, v = plant.read()
            qp = sc.robot.to_pin(q)
            pin.computeAllTerms(model, data, qp, v)
            tau = pin.computeGeneralizedGravity(model, data, qp) + kp * (q0 - q) - kd * v
            plant.step(tau)
            out[k] = perf() - t0
    return out


def bench(sc: Scenario, rounds: int = 3, reference: Scenario | None = None) -> BenchResult:
    """Interleave ``rounds`` floor and full runs of ``sc``; medians over all their steps.

    ``reference``: the same scenario loaded under ``kernels.using("numpy")``; each round
    then also runs it (the numpy reference step), for the speed-up measured side by side.
    """
    floor, full, phases, ref = [], [], [], []
    steps = sc.sim.steps
    for _ in range(rounds):
        floor.append(floor_loop(sc, steps))
        if reference is not None:
            with kernels.using("numpy"):
                rr = simulate(reference)
            ph = rr.series.phase_ns.astype(float)
            ref.append(ph.sum(axis=1) + rr.post_ns / max(len(ph), 1))
        res = simulate(sc)
        ph = res.series.phase_ns.astype(float)
        post = res.post_ns / max(len(ph), 1)  # energies computed after the loop, per step
        ph[:, PHASES.index("recording")] += post
        full.append(ph.sum(axis=1))
        phases.append(ph)
    f = np.concatenate(floor) / 1e3
    u = np.concatenate(full) / 1e3
    P = np.concatenate(phases) / 1e3
    return BenchResult(
        sc.name, sc.robot.name, sc.robot.nv, len(sc.tasks), len(u),
        float(np.median(f)), float(np.percentile(f, 90)), float(np.median(u)), float(np.percentile(u, 90)),
        {p: float(np.median(P[:, i])) for i, p in enumerate(PHASES)},
        float(np.median(np.concatenate(ref))) / 1e3 if ref else float("nan"),
        float(np.percentile(f, 99)), float(np.percentile(u, 99)),
    )


def bench_methods(variants: list[Scenario], rounds: int = 3) -> list[BenchResult]:
    """One scenario under several methods (``variants``: the same scenario, each loaded with
    its ``projector.method``), all in the same interleaved rounds: floor, method 1, method 2,
    ... per round, so that their ratios are measured side by side."""
    base = variants[0]
    steps = base.sim.steps
    floor: list[np.ndarray] = []
    full: list[list[np.ndarray]] = [[] for _ in variants]
    phases: list[list[np.ndarray]] = [[] for _ in variants]
    for _ in range(rounds):
        floor.append(floor_loop(base, steps))
        for j, sc in enumerate(variants):
            res = simulate(sc)
            ph = res.series.phase_ns.astype(float)
            ph[:, PHASES.index("recording")] += res.post_ns / max(len(ph), 1)
            full[j].append(ph.sum(axis=1))
            phases[j].append(ph)
    f = np.concatenate(floor) / 1e3
    out = []
    for j, sc in enumerate(variants):
        u = np.concatenate(full[j]) / 1e3
        P = np.concatenate(phases[j]) / 1e3
        out.append(BenchResult(
            f"{sc.name}/{sc.method}", sc.robot.name, sc.robot.nv, len(sc.tasks), len(u),
            float(np.median(f)), float(np.percentile(f, 90)), float(np.median(u)), float(np.percentile(u, 90)),
            {p: float(np.median(P[:, i])) for i, p in enumerate(PHASES)},
            floor_p99_us=float(np.percentile(f, 99)), full_p99_us=float(np.percentile(u, 99))))
    return out


SCALING_ROBOTS = ("planar3", "panda", "baxter")


def scaling_scenario(robot: str, levels: int, duration: float) -> Scenario:
    """A synthetic stack on ``robot``: a TCP position task, then 1-D joint tasks, then a
    posture, ``levels`` levels in all (the cost of the hierarchy vs its depth and the DOF)."""
    from .robot import RobotModel, available_robots, load_robot_spec
    from .scenario import load_dict

    rm = RobotModel(load_robot_spec(available_robots()[robot]))
    frame = next(a for a in rm.spec.frames if "tcp" in a)
    q0 = rm.default_posture()
    tasks: list[dict] = []
    if levels >= 1:
        tasks.append({"name": "tcp", "kind": "cartesian_position", "frame": frame, "stiffness": 200, "damping": 20,
                      "target": [0.0, 0.0, 0.0]})
    for k in range(max(0, levels - 2)):
        j = rm.joint_names[k % rm.nv]
        tasks.append({"name": f"joint{k}", "kind": "joint", "joints": [j], "stiffness": 20, "damping": 2,
                      "target": [float(q0[k % rm.nv])]})
    if levels >= 2:
        tasks.append({"name": "posture", "kind": "joint", "stiffness": 5, "damping": 1, "target": q0.tolist()})
    raw: dict[str, Any] = {"schema": 1, "name": f"{robot}_L{levels}", "robot": {"name": robot}, "sim": {"duration": duration},
           "tasks": tasks}
    # hold the TCP where it starts
    m = rm.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, rm.to_pin(q0))
    raw["tasks"][0]["target"] = d.oMf[rm.frame_id(frame)].translation.tolist()
    return load_dict(raw, f"<scaling {robot} {levels}>")


def scaling(duration: float = 0.5, rounds: int = 1, max_levels: int = 5, reference: bool = False) -> list[BenchResult]:
    """us/step for 1..max_levels levels on planar3 (3 DOF), panda (7) and baxter (14)."""
    out = []
    for rb in SCALING_ROBOTS:
        for L in range(1, max_levels + 1):
            ref = None
            if reference:
                with kernels.using("numpy"):
                    ref = scaling_scenario(rb, L, duration)
            out.append(bench(scaling_scenario(rb, L, duration), rounds, ref))
    return out
