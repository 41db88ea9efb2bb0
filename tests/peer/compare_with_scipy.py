#!/usr/bin/python3
"""Peer comparison: ballwheel-sim and an independent SciPy model on the same work.

The work: the paper's experiment (theta1(0) = -0.08 rad, theta2(0) = 0.08 rad, at
rest, the paper's poles), sampled at 1 kHz with exact states and no sensor models:
at every 1 ms sample the law (37), (42) in double on the exact state, saturated to
+-20 V, held to the next sample; a tap of 0.3 rad/s on theta1_dot at 7.6 s.
  - ballwheel-sim: `run host_sim/scenarios/paper_experiment.toml --set run.mode=sampled`
    (ARKODE ERKStep DP5, one reset per tick, the plant in the form (14)-(15)+(17));
  - tests/peer/scipy_paper_experiment.py: solve_ivp per period (DOP853), the plant in
    the paper's form (19) with a..r. No shared code.
Both at rtol 1e-8, atol 1e-10, run one after the other in this process, each timed
(wall time of the simulation loop alone, as each reports it, and of the whole process).

Printed: the largest difference of each column over all samples, and the speed
ratio. With --check the exit status is 1 if a state differs by more than its
tolerance (below), 77 if SciPy is missing (ctest: skipped).

Tolerance: each integrator keeps its local error per step below about
rtol |x| + atol. The closed loop is exponentially stable with its slowest poles at
-1 +- 14j (time constant tau = 1 s), so local errors do not pile up beyond about
tau / h = 1000 steps' worth: per state, tol = 1000 (rtol max|x| + atol). Anything
above it is a difference in the model, the law, the hold or the tap, not in the
integrators. (Measured: about 1e-14, docs/performance.md.)

Usage:
  /usr/bin/python3 tests/peer/compare_with_scipy.py --sim build/release/host_sim/ballwheel-sim
  cmake --build --preset release --target peer-comparison      # the same, 10 s
"""
import argparse
import csv
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
STATES = ["theta1_rad", "theta1dot_rad_s", "theta2_rad", "theta2dot_rad_s"]
TAU_OVER_H = 1000.0  # slowest closed-loop time constant (1 s) over the sample period (1 ms)


def read(path):
    with open(path, newline="", encoding="ascii") as f:
        return list(csv.DictReader(f))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", required=True, help="the ballwheel-sim executable")
    ap.add_argument("--scenario", default=os.path.join(ROOT, "host_sim", "scenarios", "paper_experiment.toml"))
    ap.add_argument("--duration", type=float, default=10.0, help="[s]")
    ap.add_argument("--tap-time", type=float, default=7.6, help="[s]")
    ap.add_argument("--tap-rad-s", type=float, default=0.3, help="jump of theta1_dot [rad/s]")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--work-dir", help="where both trajectories go (default: a temporary directory)")
    ap.add_argument("--check", action="store_true", help="exit 1 if a state differs beyond its tolerance")
    a = ap.parse_args()

    try:
        import scipy  # noqa: F401  (the peer needs it; checked before anything runs)
    except ImportError:
        print("compare_with_scipy: SciPy is not installed for " + sys.executable +
              " (Debian: apt-get install python3-scipy)", file=sys.stderr)
        return 77

    work = a.work_dir or tempfile.mkdtemp(prefix="ballwheel_peer_")
    os.makedirs(work, exist_ok=True)
    sim_dir = os.path.join(work, "ballwheel-sim")
    scipy_csv = os.path.join(work, "scipy.csv")

    sim_cmd = [a.sim, "run", a.scenario, "--set", "run.mode=sampled",
               "--set", f"run.duration_s={a.duration!r}",
               "--set", f"disturbance.tap_time_s=[{a.tap_time!r}]",
               "--set", f"disturbance.tap_theta1_dot_rad_s=[{a.tap_rad_s!r}]",
               "--set", f"integrator.relative_tolerance={a.rtol!r}",
               "--set", f"integrator.absolute_tolerance={a.atol!r}",
               "--no-plots", "--out", sim_dir]
    start = time.perf_counter()
    sim = subprocess.run(sim_cmd, capture_output=True, text=True, check=False)
    sim_process_s = time.perf_counter() - start
    if sim.returncode != 0:
        print("compare_with_scipy: ballwheel-sim failed:\n" + sim.stderr, file=sys.stderr)
        return 1
    m = re.search(r"simulated in ([0-9.eE+-]+) ms", sim.stdout)
    sim_loop_s = float(m.group(1)) / 1000.0 if m else float("nan")

    py_cmd = [sys.executable, os.path.join(HERE, "scipy_paper_experiment.py"),
              "--duration", repr(a.duration), "--tap-time", repr(a.tap_time), "--tap-rad-s", repr(a.tap_rad_s),
              "--rtol", repr(a.rtol), "--atol", repr(a.atol), "--out", scipy_csv]
    start = time.perf_counter()
    py = subprocess.run(py_cmd, capture_output=True, text=True, check=False)
    py_process_s = time.perf_counter() - start
    if py.returncode != 0:
        print("compare_with_scipy: the SciPy script failed:\n" + py.stderr, file=sys.stderr)
        return 1
    m = re.search(r"scipy_wall_s=([0-9.eE+-]+)", py.stderr)
    py_loop_s = float(m.group(1)) if m else float("nan")

    ours = read(os.path.join(sim_dir, "trajectory.csv"))
    peer = read(scipy_csv)
    if len(ours) != len(peer):
        print(f"compare_with_scipy: {len(ours)} rows from ballwheel-sim, {len(peer)} from SciPy", file=sys.stderr)
        return 1
    worst = {}
    for i, (r, p) in enumerate(zip(ours, peer)):
        if abs(float(r["t_s"]) - float(p["t_s"])) > 1e-12:
            print(f"compare_with_scipy: row {i}: t = {r['t_s']} s vs {p['t_s']} s", file=sys.stderr)
            return 1
        for c in STATES + ["u_V"]:
            d = abs(float(r[c]) - float(p[c]))
            if c not in worst or d > worst[c][0]:
                worst[c] = (d, float(r["t_s"]))
    largest = {c: max(abs(float(r[c])) for r in peer) for c in STATES}

    print(f"peer comparison: the paper's experiment, sampled law at 1 kHz, {a.duration:g} s "
          f"({len(ours)} samples), tap {a.tap_rad_s:g} rad/s at {a.tap_time:g} s, rtol {a.rtol:g}, atol {a.atol:g}")
    print(f"  {'column':18s} {'largest difference':>20s} {'at t (s)':>10s} {'tolerance':>12s}")
    failed = []
    for c in STATES + ["u_V"]:
        d, t = worst[c]
        if c in largest:
            tol = TAU_OVER_H * (a.rtol * largest[c] + a.atol)
            verdict = "" if d <= tol else "  EXCEEDED"
            if d > tol:
                failed.append(c)
            print(f"  {c:18s} {d:20.3e} {t:10.3f} {tol:12.3e}{verdict}")
        else:
            print(f"  {c:18s} {d:20.3e} {t:10.3f} {'(reported)':>12s}")
    print(f"  simulation loop:  ballwheel-sim {sim_loop_s * 1e3:9.2f} ms, SciPy {py_loop_s * 1e3:9.1f} ms: "
          f"ballwheel-sim is {py_loop_s / sim_loop_s:7.1f}x faster")
    print(f"  whole process:    ballwheel-sim {sim_process_s * 1e3:9.2f} ms, SciPy {py_process_s * 1e3:9.1f} ms: "
          f"ballwheel-sim is {py_process_s / sim_process_s:7.1f}x faster (start-up, CSV writing included)")
    print(f"  trajectories: {os.path.join(sim_dir, 'trajectory.csv')}, {scipy_csv}")
    if a.check and failed:
        print("compare_with_scipy: beyond tolerance: " + ", ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
