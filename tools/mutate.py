#!/usr/bin/env python3
"""Mutation testing of nscli's physics, metrics, schedule and exit codes.

Each mutant is one small text change to one source file (a sign, a factor, a dropped
term, a swapped branch: the mistakes a reviewer would try). For each, in a private copy
of the source tree, the change is applied, a focused test selection is run
(``pytest -x``: the first failing test kills the mutant) and the change is reverted. A
mutant that no selected test notices *survives*: a wrong result the suite would pass. A
run that fails without a failing test (a collection error, a crash) is an *error*,
counted neither way; a run past ``--timeout`` counts as killed.

    python tools/mutate.py                 # all mutants against the working tree
    python tools/mutate.py --rev main      # ... against a committed revision (git archive)
    python tools/mutate.py --only M3,K1    # some of them
    python tools/mutate.py --list          # what the mutants are

The copy lives in a temporary folder (numba compiles its kernels there once, and again
for every mutant of a kernel file). Selections are named per mutant; test files that
do not exist in the tree are left out, so an older revision runs the same command with
the tests it had. The result is a Markdown table on stdout (``--json FILE`` for the
record). It takes tens of minutes on two cores; it is not part of CI. docs/mutation.md
holds the last result.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# --------------------------------------------------------------------------- selections
#: focused test selections (pytest arguments); missing files are dropped
SELECTIONS: dict[str, list[str]] = {
    "tau_mu": ["tests/test_tau_mu.py", "tests/test_paper_claims.py::test_sim1_tau_mu_is_power_conserving_but_not_small",
               "tests/test_paper_claims.py::test_sim1_all_levels_converge_within_half_a_second",
               "tests/test_paper_claims.py::test_sim2_energies"],
    "tau_mu_ref": ["tests/test_tau_mu.py", "tests/test_kernel_compensation.py", "tests/test_compensation_batch.py"],
    "energy": ["tests/test_tau_mu.py", "tests/test_compensation_batch.py", "tests/test_paper_claims.py::test_sim2_energies"],
    "metrics": ["tests/test_metrics.py", "tests/test_paper_claims.py", "tests/test_schedule.py"],
    "schedule": ["tests/test_schedule_events.py", "tests/test_schedule.py"],
    "check": ["tests/test_exit_codes.py", "tests/test_check.py"],
    "sweep": ["tests/test_exit_codes.py", "tests/test_sweep.py"],
    "determinism": ["tests/test_determinism.py", "tests/test_cli.py::test_deterministic_bitwise"],
    "peers": ["tests/test_peer_methods.py"],
    "trajectory": ["tests/test_trajectory.py"],
    "tau_mu_rate": ["tests/test_tau_mu_rate.py", "tests/test_tau_mu.py", "tests/test_kernel_cartesian.py"],
    "blend": ["tests/test_smooth_distance.py", "tests/test_kernel_distance.py"],
    "contacts": ["tests/test_physical.py", "tests/test_metrics.py"],
    "convex": ["tests/test_convex_bodies.py", "tests/test_geometry.py", "tests/test_recording_bodies.py"],
    "mcap": ["tests/test_mcap_bodies_contact.py", "tests/test_convex_bodies.py::test_mcap_draws_a_scaled_convex_body_scaled"],
}


@dataclass(frozen=True)
class Mutant:
    name: str
    file: str
    old: str
    new: str
    selection: str
    what: str


KC = "nscli/kernels/compensation.py"
C = "nscli/compensation.py"
R = "nscli/runner.py"
MT = "nscli/metrics.py"
S = "nscli/schedule.py"
RD = "nscli/recording/data.py"
FG = "nscli/recording/foxglove.py"
ML = "nscli/recording/mcap_log.py"

MUTANTS: list[Mutant] = [
    # tau_mu, 2013 eq. (22): the table and the kernel's terms
    Mutant("R1", R, "tmu = ctl.tau_mu(state, evals)", "tmu = 0.5 * ctl.tau_mu(state, evals)", "tau_mu",
           "tau_mu x 0.5 (both kernel modes)"),
    Mutant("R2", R, "tmu = ctl.tau_mu(state, evals)", "tmu = -ctl.tau_mu(state, evals)", "tau_mu",
           "tau_mu negated"),
    Mutant("K1", KC, "scale = speed / (2.0 * h)", "scale = speed / h", "tau_mu",
           "kernel: derivative of the 2013 coordinates doubled"),
    Mutant("K2", KC, "y[i] = t - dt", "y[i] = t + dt", "tau_mu",
           "kernel: sign of dJbar_i X_r v_r"),
    Mutant("K3", KC, "u[i] = t + cwr[i]", "u[i] = t", "tau_mu",
           "kernel: M^-1 C X_r v_r term dropped"),
    Mutant("K4", KC, "        tau[i] += last[i]\n", "        tau[i] += 0.0 * last[i]\n", "tau_mu",
           "kernel: the last level's row of eq. (22) dropped"),
    Mutant("K5", KC, "s[j, i] += cw[i]", "s[j, i] -= cw[i]", "tau_mu",
           "kernel: sign of M^-1 C X_j v_j"),
    Mutant("K6", KC, "                if j != lev:\n", "                if True:\n", "tau_mu",
           "kernel: diagonal block mu_ii included"),
    Mutant("K7", KC, "dt += (X[1, i, p] - X[2, i, p]) * scale * vel[p]",
           "dt += (X[1, i, p] - X[2, i, p]) * scale * vel[p] * 0.0", "tau_mu",
           "kernel: dX_j term dropped"),
    Mutant("C1", C, "blk = Jb_i @ (Minv_C @ Xj + dXj)", "blk = Jb_i @ (Minv_C @ Xj - dXj)", "tau_mu_ref",
           "reference: sign of dX_j"),
    Mutant("C2", C, "            if j == i:\n                continue\n", "", "tau_mu_ref",
           "reference: diagonal block mu_ii included"),
    Mutant("C3", C, "blk = Jb_i @ Minv_C @ Xj - dJb @ Xj", "blk = Jb_i @ Minv_C @ Xj", "tau_mu_ref",
           "reference: dJbar_i X_r dropped"),
    Mutant("C4", C, "out[:, r - 1] = total - acc", "out[:, r - 1] = total", "energy",
           "level energies: the lowest level gets the total kinetic energy"),
    Mutant("C5", C, "Z = J @ Minv @ Na  # eq. (13)", "Z = J @ Minv  # eq. (13)", "energy",
           "level energies: Z_i without the null space projector"),
    # metrics
    Mutant("M1", MT, "return 0.0 if above.size == 0 else float(t[above[-1] + 1])",
           "return float(t[np.nonzero(err < tol)[0][0]])", "metrics",
           "settling_time = first time below tolerance, not below for good"),
    Mutant("M2", MT, "if last is not None and s != last:", "if last is not None and s != last and s == 1:", "metrics",
           "activation_switches counts only 0 -> 1"),
    Mutant("M3", MT, "+ (1 if N and engaged[0] else 0))", "+ 0)", "metrics",
           "contact_episodes misses an episode already open at t = 0"),
    Mutant("M4", MT, "_f(np.min(npj[ok] / nr[ok]))", "_f(np.mean(npj[ok] / nr[ok]))", "metrics",
           "feasibility_ratio_min is a mean"),
    Mutant("M5", MT, "_max(np.abs(np.diff(lower, axis=0)))", "_max(np.abs(np.diff(raw_lower, axis=0)))", "metrics",
           "projected_torque_rate_max of the unprojected torques"),
    Mutant("M6", MT, 'int(np.sum(s.saturated))', 'int(np.any(s.saturated))', "metrics",
           "torque_saturation_steps counts 0/1"),
    Mutant("M7", MT, "S = s.kinetic[:, i] + s.potential[:, i]", "S = s.potential[:, i]", "metrics",
           "energy_final without the kinetic part"),
    Mutant("M8", MT, "int(np.sum(jump / dt > sc.metrics.torque_rate_limit))",
           "int(np.sum(jump > sc.metrics.torque_rate_limit))", "metrics",
           "torque_rate_violations compare the step, not the rate"),
    Mutant("M9", MT, "in_jump = (tj >= w0) & (tj <= w1 + 0.5 * dt)", "in_jump = (tj > w0) & (tj <= w1 + 0.5 * dt)",
           "metrics", "event torque_jump_max misses the step at the event's start"),
    Mutant("M10", MT, "settle = 0.0 if above.size == 0 else float(ta[above[-1] + 1] - w1)",
           "settle = 0.0 if above.size == 0 else float(ta[above[-1] + 1] - w0)", "metrics",
           "event settling_time_after counted from the window's start"),
    Mutant("M11", MT, "after = (t > w1) & (t < nxt)", "after = (t > w0) & (t < nxt)", "metrics",
           "event leak 'after' includes the window"),
    Mutant("M12", MT, 'L["time_full"] = float(np.sum(a >= FULL) * dt)', 'L["time_full"] = float(np.sum(a > 0.0) * dt)',
           "metrics", "time_full = time active"),
    Mutant("M13", MT, "_f(np.sqrt(np.mean(e * e)))", "_f(np.mean(np.abs(e)))", "metrics",
           "error_rms is a mean absolute error"),
    Mutant("M14", MT, 'L["priority_leak_max_full"] = _max(s.leak_acc[full, i])',
           'L["priority_leak_max_full"] = _max(s.leak_acc[trans, i])', "metrics",
           "leak while fully active taken over the transition steps"),
    Mutant("M15", MT, 'torque_max"] = _max(np.abs(s.tau))',
           'torque_max"] = _max(s.tau)', "metrics", "torque_max without abs"),
    # schedule
    Mutant("S1", S, "            s, _ = self.progress(e, t)\n            task.K",
           "            s = 1.0 if t >= self.start[e.index] else 0.0\n            task.K", "schedule",
           "set jumps instead of blending"),
    Mutant("S2", S, "        # move: X at its old level with 1 - s and at its new level with s\n",
           "        return [(y, 1.0) for y in new]\n", "schedule", "move jumps"),
    Mutant("S3", S, "        if e.kind == \"swap\":  # (..., B[s], A[1-s], ..., A[s], B[1-s], ...)\n",
           "        if e.kind == \"swap\":\n            return [(y, 1.0) for y in new]\n        if False:\n", "schedule",
           "swap jumps"),
    Mutant("S4", S, "return [(i, 1.0 - s if i == e.tasks[0] else 1.0) for i in old]",
           "return [(i, 1.0 if i == e.tasks[0] else 1.0) for i in old]", "schedule",
           "deactivate jumps at the end of its window"),
    Mutant("S5", S, "return [(i, s if i == e.tasks[0] else 1.0) for i in new]",
           "return [(i, 1.0 if i == e.tasks[0] else 1.0) for i in new]", "schedule",
           "activate jumps at the start of its window"),
    Mutant("S6", S, "return x > value if op == \"above\" else x < value",
           "return x < value if op == \"above\" else x > value", "schedule",
           "trigger above/below swapped"),
    Mutant("S7", S, '(1.0 - s) * vo + s * vn + ds * (xn - xo)', '(1.0 - s) * vo + s * vn', "schedule",
           "set: s' (x_new - x_old) dropped from x_d'"),
    Mutant("S8", S, 'x = float(gate[i] if quantity == "activation" else z[i])',
           'x = float(z[i] if quantity == "activation" else gate[i])', "schedule",
           "trigger reads z for activation and vice versa"),
    # exit codes
    Mutant("X1", "nscli/check/report.py", "        if self.baseline_problems:\n            return 1\n"
           "        if any(r.status == \"regressed\" for r in self.runs):\n            return EXIT_REGRESSION\n",
           "        if any(r.status == \"regressed\" for r in self.runs):\n            return EXIT_REGRESSION\n"
           "        if self.baseline_problems:\n            return 1\n", "check",
           "check returns 4 before 1"),
    Mutant("X2", "nscli/check/compare.py", 'or any(e.status == "broken" for e in exps):',
           'or (not update and any(e.status == "broken" for e in exps)):', "check",
           "check --update ignores broken expectations"),
    Mutant("X3", "nscli/check/report.py", "        if self.failed:\n            return EXIT_FAILED_RUN\n", "", "check",
           "check: a run that could not run is not 5"),
    Mutant("Q1", "nscli/projectors/qp.py", "du = R[0] * (res[0] / (s2 + rho))", "du = R[0] * (res[0] / s2)", "peers",
           "hqp closed form: one row as the rho -> 0 limit (not the level QP's regularized optimum)"),
    Mutant("Q2", "nscli/projectors/qp.py", "du = Vt.T @ ((U.T @ res) * (S / (S * S + rho)))",
           "du = Vt.T @ ((U.T @ res) / S)", "peers",
           "hqp closed form: several rows as the rho -> 0 limit"),
    Mutant("Q3", "nscli/metrics.py", 'split = res.info.get("splits_torque", True)', "split = True", "peers",
           "the torque split's metrics reported (as 0) for a method that does not split"),
    Mutant("J1", "nscli/trajectory.py", "w += cd[j] * (P @ omega[j])", "w += cd[j] * omega[j]", "trajectory",
           "SO(3) spline: angular velocity without the rotation of the segments before"),
    Mutant("W1", "nscli/cli/sweep.py", "raise SystemExit(EXIT_DIVERGED)", "raise SystemExit(0)", "sweep",
           "sweep exits 0 when a run diverged"),
    # tau_mu's first-order outer configurations (M +- s M', J +- s J'; commit 8bd456f)
    Mutant("F1", KC, "d = s * (C[i, j] + C[j, i])", "d = s * 2.0 * C[i, j]", "tau_mu_rate",
           "first-order kernel: M' = 2C (C's skew part taken for symmetric)"),
    Mutant("F2", KC, "s = h / speed if speed > 0.0 else 0.0", "s = h if speed > 0.0 else 0.0", "tau_mu_rate",
           "first-order kernel: s = h, not h over the speed (M', J' steps scaled by the speed)"),
    Mutant("F3", R, "Md = state.C + state.C.T", "Md = state.C", "tau_mu_rate",
           "numpy first-order path: M' = C (C^T dropped)"),
    Mutant("F4", "nscli/kernels/rotation.py",
           "out[i, j] = X[i, 0] * R[0, j] + X[i, 1] * R[1, j] + X[i, 2] * R[2, j]",
           "out[i, j] = R[i, 0] * X[0, j] + R[i, 1] * X[1, j] + R[i, 2] * X[2, j]", "tau_mu_rate",
           "cartesian_jacobian_rate: the frame turned by the world angular velocity on the body side, R exp3(s w)"),
    Mutant("F5", "nscli/kernels/rotation.py", "J6s[i, c] = J6[i, c] + sign * s * J6d[i, c]", "J6s[i, c] = J6[i, c]",
           "tau_mu_rate", "cartesian_jacobian_rate: orientation rows without the J_omega' term"),
    Mutant("F6", "nscli/state.py", "Jd = pin.getFrameJacobianTimeVariation(self.model, self._data_rate, fid, LWA)",
           "Jd = pin.getFrameJacobianTimeVariation(self.model, self._data_rate, fid, pin.WORLD)", "tau_mu_rate",
           "frame_jacobian_rate in the WORLD frame, not LOCAL_WORLD_ALIGNED as the Jacobian"),
    # smooth witnesses (geometry.blend and kernels.distance._blend)
    Mutant("B1", "nscli/geometry.py", "ni = (xa - xb) / gi", "ni = (xb - xa) / gi", "blend",
           "blend: the features' normals from a to b (and their surface points on the wrong side)"),
    Mutant("B2", "nscli/kernels/distance.py", "return hh, 0.25 * delta * hh * hh, pa, pb, n",
           "return hh, 0.5 * delta * hh * hh, pa, pb, n", "blend",
           "kernel blend: shift delta/2 h^2 (not the integral of the blended gradient)"),
    # contacts of physical obstacles
    Mutant("P1", "nscli/plant.py", "f += c[9]", "f = max(f, c[9])", "contacts",
           "contact force: the largest contact point's normal force, not their sum"),
    Mutant("P2", "nscli/plant.py", "if -c[8] > d:\n                    d = -c[8]",
           "if c[8] > d:\n                    d = c[8]", "contacts",
           "contact depth: sign of PyBullet's contactDistance (penetration read as separation)"),
    # convex bodies and coal distances
    Mutant("V1", "nscli/bodies.py", "half=(float(gm.radius), float(gm.radius), float(gm.halfLength))",
           "half=(float(gm.radius), float(gm.radius), 2.0 * float(gm.halfLength))", "convex",
           "convex_bodies: a URDF cylinder's half length taken for its length"),
    Mutant("V2", "nscli/geometry.py", "n = -np.array(res.normal, dtype=float)", "n = np.array(res.normal, dtype=float)",
           "convex", "coal_distance: coal's normal (a to b) taken as b to a"),
    Mutant("V3", "nscli/geometry.py", "coal.Transform3s(Ra @ Rsa, Ra @ tsa + ta)", "coal.Transform3s(Ra @ Rsa, tsa + ta)",
           "convex", "coal_distance: a's shape offset (a capsule's centre) not turned by its pose"),
    # the SO(3) spline
    Mutant("J2", "nscli/trajectory.py", "pin.log3(Rs[j - 1].T @ Rs[j])", "pin.log3(Rs[j] @ Rs[j - 1].T)",
           "trajectory", "SO(3) spline: the steps' rotations in the world frame, composed on the body side"),
    # determinism
    Mutant("D1", R, "tau = sum_levels(out.tau, state.g, gcomp)",
           "tau = sum_levels(out.tau, state.g, gcomp) * (1.0 + 1e-7 * (hash('nscli') % 1000) / 1000.0)",
           "determinism", "torque scaled by 1 + 1e-7 x (a per-process hash)"),
    # MCAP: the constraint's bodies, the contact channel
    Mutant("MC1", RD, "return V @ R.T + p, np.asarray(T, dtype=np.int64)", "return V @ R + p, np.asarray(T, dtype=np.int64)",
           "mcap", "hull vertices rotated by R^T instead of R"),
    Mutant("MC2", RD, 'V, T = load_mesh_hull(shape.mesh, getattr(shape, "scale", (1.0, 1.0, 1.0)))',
           "V, T = load_mesh_hull(shape.mesh)", "mcap", "the URDF mesh scale dropped from the hull"),
    Mutant("MC3", RD, "return body_placements(sc.robot, constraint_bodies(sc))", "return body_placements(sc.robot)",
           "mcap", "the robot's own bodies drawn instead of the constraint's"),
    Mutant("MC4", FG, "r, h = float(shape.half[0]), 2.0 * float(shape.half[2])",
           "r, h = float(shape.half[0]), float(shape.half[2])", "mcap", "cylinder drawn half as long"),
    Mutant("MC5", FG, "pin.framesForwardKinematics(m, data, robot.to_pin(q[k]))",
           "pin.framesForwardKinematics(m, data, q[k])", "mcap", "/tf without Pinocchio's configuration (continuous joints)"),
    Mutant("MC6", ML, 'name: {"force": _Col(f), "penetration": _Col(depth.get(name, np.full(N, np.nan)))}',
           'name: {"force": _Col(depth.get(name, np.full(N, np.nan))), "penetration": _Col(f)}', "mcap",
           "/contact: force and penetration swapped"),
    Mutant("MC7", RD, 'contact_penetration=_contact_columns(df, sc, "contact_penetration"),',
           'contact_penetration=_contact_columns(df, sc, "contact_force"),', "mcap",
           "run folder: penetration read from the force column"),
    Mutant("MC8", FG, '        e["metadata"] = [{"key": "physical", "value": "true" if phys else "false"}]\n', "",
           "mcap", "physical obstacles not marked in the scene"),
]


def copy_tree(dest: Path, rev: str | None) -> None:
    if rev:
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=arch, check=True)
    else:
        files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-co", "--exclude-standard"],
                               check=True, capture_output=True, text=True).stdout.split()
        for f in files:
            src = ROOT / f
            if src.is_file():
                (dest / f).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dest / f)


def describe(rev: str | None) -> str:
    """The commit tested: ``rev`` or HEAD, short hash, "+ changes" for a working tree that differs from HEAD."""
    git = ["git", "-C", str(ROOT)]
    head = subprocess.run([*git, "rev-parse", "--short", rev or "HEAD"], capture_output=True, text=True).stdout.strip()
    if rev:
        return head
    dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                           text=True).stdout.strip()
    return head + (" + changes" if dirty else "")


def run_tests(tree: Path, selection: list[str], timeout: float) -> tuple[str, float, str]:
    args = [a for a in selection if (tree / a.split("::")[0]).exists()]
    if not args:
        return "no-tests", 0.0, ""
    env = dict(os.environ, PYTHONPATH=str(tree), NSCLI_NO_PROGRESS="1", PYTHONDONTWRITEBYTECODE="1")
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *args],
                           cwd=tree, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "killed (timeout)", time.perf_counter() - t0, ""
    wall = time.perf_counter() - t0
    last = [ln for ln in p.stdout.splitlines() if ln.strip()]
    # the first test that failed, or whose fixture did (pytest's ERROR lines; exit code 1 either way)
    failed = next((ln.split()[1] for ln in last if ln.startswith(("FAILED ", "ERROR "))), "")
    if p.returncode == 0:
        return "survived", wall, ""
    if p.returncode == 1 and failed:  # a test failed: the mutant is caught
        return "killed", wall, failed
    # no test ran to a failure: a collection error (exit 2), a crash (a mutant that breaks the
    # import, a segmentation fault) says nothing about the tests' power
    return f"error (pytest exit {p.returncode})", wall, last[-1] if last else ""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rev", help="a git revision to test instead of the working tree")
    ap.add_argument("--only", help="comma-separated mutant names")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--json", type=Path, help="write the results as JSON here")
    ap.add_argument("--timeout", type=float, default=600.0, help="per mutant [s]")
    ap.add_argument("--skip-unmutated", action="store_true",
                    help="do not first run the selections on the unmutated tree (they must pass)")
    a = ap.parse_args()
    todo = MUTANTS if not a.only else [m for m in MUTANTS if m.name in a.only.split(",")]
    if a.list:
        for m in todo:
            print(f"{m.name:4} {m.file:32} [{m.selection}] {m.what}")
        return 0
    results = []
    # a SIGTERM ends like Ctrl-C: the running pytest is killed (subprocess.run) and the copy removed
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    with tempfile.TemporaryDirectory(prefix="nscli-mutate-") as tmp:
        tree = Path(tmp)
        copy_tree(tree, a.rev)
        # the unmutated tree must pass every selection used (else a "kill" means nothing)
        used = sorted({m.selection for m in todo}) if not a.skip_unmutated else []
        for sel in used:
            st, wall, failed = run_tests(tree, SELECTIONS[sel], a.timeout)
            print(f"# unmutated [{sel}]: {st} in {wall:.0f} s {failed}", file=sys.stderr, flush=True)
            if st not in ("survived", "no-tests"):
                print(f"the unmutated tree fails selection {sel}: {failed}", file=sys.stderr)
                return 2
        for m in todo:
            path = tree / m.file
            src = path.read_text()
            n = src.count(m.old)
            if n != 1:
                results.append({**m.__dict__, "status": f"not applicable ({n} matches)", "wall_s": 0.0, "by": ""})
                continue
            path.write_text(src.replace(m.old, m.new))
            try:
                st, wall, failed = run_tests(tree, SELECTIONS[m.selection], a.timeout)
            finally:
                path.write_text(src)
            results.append({**m.__dict__, "status": st, "wall_s": round(wall, 1), "by": failed})
            print(f"# {m.name}: {st} ({wall:.0f} s) {failed}", file=sys.stderr, flush=True)
    killed = sum(r["status"].startswith("killed") for r in results)
    survived = [r for r in results if r["status"] == "survived"]
    other = len(results) - killed - len(survived)
    counted = killed + len(survived)
    label = describe(a.rev)
    print(f"revision: {a.rev or 'working tree'}" + (f" ({label})" if label != a.rev else "")
          + f", {time.strftime('%Y-%m-%d')}; "
          f"{len(results)} mutants, {killed} killed, {len(survived)} survived"
          + (f", {other} not counted (error or not applicable)" if other else "")
          + (f", score {killed / counted:.0%}" if counted else ""))
    print()
    print("| mutant | file | change | selection | status | first failing test |")
    print("|---|---|---|---|---|---|")
    for r in results:
        what = r["what"].replace("|", "\\|")  # a cell of its own
        print(f"| {r['name']} | {r['file']} | {what} | {r['selection']} | {r['status']} | {r['by']} |")
    if a.json:
        a.json.write_text(json.dumps({"rev": a.rev, "results": results}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
