#!/usr/bin/env python3
"""Where the slowest 1 % of control steps lose their time (issue 17, "tail latency").

Runs a scenario twice in one process (the first warms the kernels and the plant), then
for the steps whose controller time (``step_time_us``) is at or above its 99th
percentile reports which phase of the step (``phase_ns``: read, state, tasks, distances,
projection, compensation, recording, plant) exceeded its median the most, and by how
much; and the same p99 with Python's garbage collector enabled, disabled and frozen,
interleaved. A cause inside the step (a kernel, the collector, a first call) shows as
one phase taking the excess or as a difference between the collector modes; an
interruption of the process from outside lands in phases in proportion to their length.

    python tools/tail_latency.py scenarios/panda_table.yaml [--duration 5] [--rounds 3]
"""

from __future__ import annotations

import argparse
import gc

import numpy as np

PHASES = ["read", "state", "tasks", "distances", "projection", "compensation", "recording", "plant"]


def main() -> int:
    from nscli.runner import simulate
    from nscli.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    sc = load_scenario(a.scenario, {"sim.duration": a.duration})
    simulate(sc)  # warm-up
    p99 = {"enabled": [], "disabled": [], "frozen": []}
    for rnd in range(a.rounds):
        for mode in p99:
            gc.collect()
            if mode == "disabled":
                gc.disable()
            elif mode == "frozen":
                gc.freeze()
            try:
                r = simulate(sc)
            finally:
                gc.enable()
                gc.unfreeze()
            s = r.series.step_ns[10:] / 1e3  # the first steps pay first calls: left out
            p99[mode].append((float(np.median(s)), float(np.percentile(s, 99))))
            if mode == "enabled" and rnd == 0:
                ph = np.asarray(r.series.phase_ns)[10:] / 1e3
                med = np.median(ph, axis=0)
                slow = s >= np.percentile(s, 99)
                exc = ph[slow] - med
                who, count = np.unique(np.array(PHASES)[np.argmax(exc, axis=1)], return_counts=True)
                print(f"{sc.name}: controller step median {np.median(s):.1f} us, p99 {np.percentile(s, 99):.1f} us")
                print("  phase median / p99 [us]: " + ", ".join(
                    f"{n} {med[i]:.1f}/{np.percentile(ph[:, i], 99):.1f}" for i, n in enumerate(PHASES) if med[i] > 0.5))
                print(f"  the {int(slow.sum())} slowest steps: the phase with the largest excess "
                      + ", ".join(f"{w} {c}" for w, c in zip(who, count))
                      + f"; that excess median {np.median(exc.max(axis=1)):.1f} us")
    for mode, v in p99.items():
        v = np.array(v)
        print(f"  garbage collector {mode:8s}: median {np.median(v[:, 0]):.1f} us, p99 {np.median(v[:, 1]):.1f} us "
              f"(medians of {len(v)} rounds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
