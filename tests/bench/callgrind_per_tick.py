#!/usr/bin/python3
"""Instructions per tick under valgrind's callgrind, per workload and per library.

For each workload of ballwheel-callgrind-driver (tick, firmware, sampled) it runs
  valgrind --tool=callgrind ballwheel-callgrind-driver WORKLOAD N
for N = N1 and N = N2, and reports (I(N2) - I(N1)) / (N2 - N1): the instructions
one more tick costs, with start-up, set-up and the recorded run of the tick
workload cancelled. The same difference is split by the object the instructions
were executed in (the driver's own code, libsundials_arkode, libm, libc, ...), from
the self cost of every function in the callgrind output.

Instruction counts are exact and repeatable (the same binary gives the same
numbers on a loaded machine); they are not a measure of time (no cache, branch or
pipeline effects). Not part of ctest.

  cmake --build build/<preset> --target callgrind        # all three workloads
  /usr/bin/python3 tests/bench/callgrind_per_tick.py --driver build/<preset>/tests/bench/ballwheel-callgrind-driver
"""
import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile


def run_callgrind(driver, workload, n, out_file):
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}", driver, workload, str(n)]
    p = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if p.returncode != 0:
        sys.exit(f"callgrind_per_tick: {' '.join(cmd)} failed:\n{p.stderr}")


def self_cost_by_object(path):
    """Self instruction counts per object file, from a callgrind output file.

    Cost lines belong to the current fn= (in the current ob=), except the one
    line after each calls=, which is the inclusive cost of that call."""
    names = {}
    costs = collections.Counter()
    total = None
    ob = "?"
    skip_next_cost = False
    name_re = re.compile(r"^\((\d+)\)(?:\s+(.*))?$")

    def resolve(value):
        m = name_re.match(value.strip())
        if not m:
            return value.strip()
        key, name = m.group(1), m.group(2)
        if name:
            names[key] = name
        return names.get(key, "?")

    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            line = line.rstrip("\n")
            if not line:
                continue
            c = line[0]
            if c.isdigit() or c in "+-*":
                if skip_next_cost:
                    skip_next_cost = False
                    continue
                parts = line.split()
                if len(parts) >= 2:
                    costs[ob] += int(parts[1])
                continue
            if line.startswith("ob="):
                ob = resolve(line[3:])
            elif line.startswith("cob="):
                resolve(line[4:])  # defines a name; the call's cost is skipped
            elif line.startswith("calls="):
                skip_next_cost = True
            elif line.startswith("totals:") or line.startswith("summary:"):
                total = int(line.split()[1])
    return total, costs


def short(obj):
    base = os.path.basename(obj)
    for key in ("libsundials_arkode", "libsundials_nvecserial", "libm.so", "libc.so", "libstdc++", "ld-linux"):
        if key in base:
            return key.rstrip(".so")
    if "ballwheel-callgrind-driver" in base:
        return "project code (driver)"
    return base


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--driver", required=True, help="the ballwheel-callgrind-driver executable")
    ap.add_argument("--workloads", default="tick,firmware,sampled")
    ap.add_argument("--n1", type=int, default=1000)
    ap.add_argument("--n2", type=int, default=5000)
    a = ap.parse_args()
    if shutil.which("valgrind") is None:
        sys.exit("callgrind_per_tick: valgrind is not on PATH (Debian: apt-get install valgrind)")
    tmp = tempfile.mkdtemp(prefix="ballwheel_callgrind_")
    for w in a.workloads.split(","):
        f1 = os.path.join(tmp, f"{w}.{a.n1}.out")
        f2 = os.path.join(tmp, f"{w}.{a.n2}.out")
        run_callgrind(a.driver, w, a.n1, f1)
        run_callgrind(a.driver, w, a.n2, f2)
        t1, c1 = self_cost_by_object(f1)
        t2, c2 = self_cost_by_object(f2)
        dn = a.n2 - a.n1
        per_tick = (t2 - t1) / dn
        print(f"{w}: {per_tick:,.0f} instructions per tick (N = {a.n1} and {a.n2} ticks; totals {t1:,} and {t2:,})")
        by = collections.Counter()
        for obj in set(c1) | set(c2):
            by[short(obj)] += (c2[obj] - c1[obj]) / dn
        for name, v in by.most_common():
            if abs(v) >= 0.5:
                print(f"    {name:28s} {v:10,.0f}  {100.0 * v / per_tick:5.1f} %")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
