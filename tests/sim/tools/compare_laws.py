#!/usr/bin/env python3
"""The comparison of docs/controllers.md: the three laws of controller.law at
the same poles and the same +-20 V, measured with ballwheel-sim.

    cmake --build --preset release --target controllers-comparison
    # or directly:
    python3 tests/sim/tools/compare_laws.py --sim build/release/host_sim/ballwheel-sim \
        --mismatch build/release/tests/sim/ballwheel_mismatch_tolerance \
        --scenarios host_sim/scenarios --out build/release/controllers

For each law (linearizing, pole_placement, lqr) and each mode (ideal: the law
in double on the exact state, the paper's Simulink; firmware: the real 1 kHz
loop with the rig's sensors and every supervisor check):
  1. the region of attraction over (theta1(0), theta1_dot(0)), theta2(0) =
     theta2_dot(0) = 0, 10 s runs (`ballwheel-sim sweep`): its area is the
     number of settled grid points times the cell's area;
  2. the largest recoverable theta1(0) from rest, on a 0.001 rad line;
  3. settling time, peak voltage (asked of the amplifier and delivered by it)
     and current from the paper's initial state (without its tap);
  4. firmware mode only: the model mismatch each law tolerates (the tool behind
     docs/safety.md's table: the pass test's bisected bounds and the sampled
     loop's linear stability bounds);
  5. firmware mode only: the wheel's tracking error over a range of moves
     (tracking_move.toml with other ends and durations), each checked for
     feasibility first (a refused move is listed with the reason).
With --current-limit A (and a simulator that has actuator.current_limit_a),
every run also has the amplifier's current limit. --parts picks some of
region, rest, paper, mismatch, tracking (default: all).

Writes OUT/report.md (the tables of docs/controllers.md), OUT/roa.png (the six
regions side by side), OUT/from_rest.png (what each law does from rest), and
the sweep directories they come from. Standard library only; the figures need
gnuplot. Replaces OUT only if it is a previous result of this script.
"""
import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

LAWS = ["linearizing", "pole_placement", "lqr"]
LAW_TITLES = {"linearizing": "(a) linearizing (37), (42)", "pole_placement": "(b) pole placement",
              "lqr": "(c) LQR"}
MODES = ["ideal", "firmware"]
SETTLED = {"settled", "settled_after_saturating"}
MARKER = "compare_laws.json"
# The real loop refuses to arm outside 0.15 rad / 0.5 rad/s; the comparison opens
# the window (a research setting, docs/safety.md) so that every start is tried.
FIRMWARE_WINDOW = ["controller.arm_max_abs_theta1_rad=1.5", "controller.arm_max_abs_theta1_dot_rad_s=20"]
NO_TAP = ["disturbance.tap_time_s=[]", "disturbance.tap_theta1_dot_rad_s=[]"]


def sets(args):
    out = []
    for s in args:
        out += ["--set", s]
    return out


def run(cmd, what):
    start = time.monotonic()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        sys.exit(f"compare_laws: {what} failed (exit {p.returncode}): {p.stderr.strip()}")
    return p.stdout, time.monotonic() - start


def read_sweep(path):
    with open(os.path.join(path, "sweep.csv"), newline="") as f:
        return list(csv.DictReader(f))


def axis_step(lo, hi, n):
    return (hi - lo) / (n - 1) if n > 1 else 0.0


def base_sets(law, mode, extra):
    s = [f"run.mode={mode}", f"controller.law={law}", "run.duration_s=10"] + extra
    if mode == "firmware":
        s += FIRMWARE_WINDOW
    return s


def region(a, law, mode, extra, out):
    d = os.path.join(out, f"roa-{mode}-{law}")
    x = f"theta1:{-a.theta1_max}:{a.theta1_max}:{a.nx}"
    y = f"theta1dot:{-a.rate_max}:{a.rate_max}:{a.ny}"
    _, wall = run([a.sim, "sweep", *sets(base_sets(law, mode, extra)), "--x", x, "--y", y, "--threads",
                   str(a.threads), "--quiet", "--out", d], f"sweep {mode} {law}")
    rows = read_sweep(d)
    settled = [r for r in rows if r["outcome"] in SETTLED]
    cell = axis_step(-a.theta1_max, a.theta1_max, a.nx) * axis_step(-a.rate_max, a.rate_max, a.ny)
    counts = {}
    for r in rows:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    # The largest |theta1(0)| from which the law recovers at some rate in the grid.
    widest = max((abs(float(r["theta1_rad"])) for r in settled), default=0.0)
    return {"dir": d, "points": len(rows), "settled": len(settled), "area": len(settled) * cell,
            "counts": counts, "widest_theta1": widest, "wall_s": wall}


def from_rest(a, law, mode, extra, out):
    d = os.path.join(out, f"rest-{mode}-{law}")
    # From 0.001 rad: at the exact top at rest the ball never moves, its (noise-free) sensor code
    # never changes, and the loop's frozen-sensor check (b) rightly faults after 0.5 s.
    n = int(round(a.theta1_max / 0.001))
    _, wall = run([a.sim, "sweep", *sets(base_sets(law, mode, extra)), "--x", f"theta1:0.001:{a.theta1_max}:{n}",
                   "--y", "theta1dot:0:0:1", "--threads", str(a.threads), "--quiet", "--out", d],
                  f"from-rest sweep {mode} {law}")
    rows = read_sweep(d)
    largest = 0.0
    for r in rows:  # contiguous from 0.001 rad: the first failure ends it
        if r["outcome"] not in SETTLED:
            break
        largest = float(r["theta1_rad"])
    first_sat = next((float(r["theta1_rad"]) for r in rows if r["outcome"] == "settled_after_saturating"), None)
    first_fail = next((r for r in rows if r["outcome"] not in SETTLED), None)
    return {"dir": d, "largest": largest, "first_saturating": first_sat,
            "first_failure": None if first_fail is None else
            {"theta1": float(first_fail["theta1_rad"]), "outcome": first_fail["outcome"],
             "fault": first_fail["fault"]},
            "wall_s": wall}


def paper_start(a, law, mode, extra, out):
    d = os.path.join(out, f"paper-{mode}-{law}")
    _, wall = run([a.sim, "run", os.path.join(a.scenarios, "paper_experiment.toml"),
                   *sets([f"run.mode={mode}", f"controller.law={law}"] + NO_TAP + extra), "--no-plots", "--quiet",
                   "--out", d], f"paper experiment {mode} {law}")
    with open(os.path.join(d, "summary.json")) as f:
        s = json.load(f)
    st = s["settling"]["initial"]
    return {"settled": st["settled"], "settling_time_s": st["settling_time_s"], "peak_abs_u_v": s["peak_abs_u_v"],
            "peak_abs_u_delivered_v": s["peak_abs_u_delivered_v"],
            "peak_abs_current_a": s["peak_abs_current_a"], "peak_demanded_a": s["current"]["peak_demanded_a"],
            "min_normal_force_n": s["min_normal_force_n"],
            "peak_abs_theta2_rad": None, "fault": s["fault"], "wall_s": wall}


# The moves of the tracking table: (end angle [rad], duration [s]) from theta2 = 0, each
# tracking_move.toml's point-to-point polynomial; the slow default is (pi, 3).
MOVES = [(3.14159265, 3.0), (3.14159265, 2.0), (3.14159265, 1.5), (3.14159265, 1.0), (6.2831853, 3.0),
         (6.2831853, 2.0), (1.5707963, 1.0), (1.5707963, 0.7), (3.14159265, 0.5)]


def tracking(a, law, extra, out):
    rows = []
    start = time.monotonic()
    for end, duration in MOVES:
        d = os.path.join(out, f"track-{law}-{end:.3f}-{duration:g}")
        cmd = [a.sim, "run", os.path.join(a.scenarios, "tracking_move.toml"),
               *sets([f"controller.law={law}", f"reference.theta2_end_rad={end}", f"reference.duration_s={duration}",
                      f"run.duration_s={duration + 3.0:g}"] + extra), "--no-plots", "--quiet", "--out", d]
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        row = {"end_rad": end, "duration_s": duration}
        if p.returncode == 2 and "infeasible" in p.stderr:
            row["refused"] = p.stderr.strip().split("the reference is infeasible: ", 1)[-1]
        elif p.returncode != 0:
            sys.exit(f"compare_laws: tracking {law} {end} {duration} failed (exit {p.returncode}): {p.stderr.strip()}")
        else:
            with open(os.path.join(d, "summary.json")) as f:
                s = json.load(f)
            t = s["tracking"]
            row.update({"max_abs_err_rad": t["max_abs_err_theta2_rad"], "rms_err_rad": t["rms_err_theta2_rad"],
                        "final_abs_err_rad": t["final_abs_err_theta2_rad"], "peak_abs_ref_u_v": t["peak_abs_ref_u_v"],
                        "peak_abs_u_v": s["peak_abs_u_v"], "peak_abs_current_a": s["peak_abs_current_a"],
                        "fault": s["fault"]["reason"] if s["fault"] else "none"})
        rows.append(row)
    return {"rows": rows, "wall_s": time.monotonic() - start}


def mismatch(a, law, extra):
    out, wall = run([a.mismatch, a.scenarios, *sets([f"controller.law={law}"] + extra)], f"mismatch {law}")
    table = [line for line in out.splitlines() if line.startswith("|")]
    # Cells: below (bisected, all balance to, all fail from, linear bound), above (the same four), why.
    rows = {}
    for line in table[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return {"rows": rows, "wall_s": wall}


def mismatch_table(L, results, title, cols):
    L.append(title)
    L.append("| parameter | " + " | ".join(f"{law}: below | {law}: above" for law in LAWS) + " |")
    L.append("|---|" + "---|---|" * len(LAWS))
    names = list(results["mismatch"][LAWS[0]]["rows"].keys())
    for name in names:
        cells = []
        for law in LAWS:
            row = results["mismatch"][law]["rows"].get(name, ["?"] * 9)
            cells += [row[cols[0]], row[cols[1]]]
        L.append(f"| {name} | " + " | ".join(cells) + " |")


def fmt(v, digits=3):
    return "-" if v is None else f"{v:.{digits}g}"


def roa_plot(out, results, a):
    gp = ["set terminal pngcairo size 1500,900 enhanced font 'Sans,10'", "set output 'roa.png'",
          "set datafile separator ','", "set datafile columnheaders", "set cbrange [-0.5:5.5]",
          "set palette maxcolors 6",
          "set palette defined (0 '#2ca02c', 1 '#a6d854', 2 '#d62728', 3 '#ff7f0e', 4 '#8c8c8c', 5 '#9467bd')",
          "unset colorbox", f"set xrange [{-a.theta1_max}:{a.theta1_max}]", f"set yrange [{-a.rate_max}:{a.rate_max}]",
          "set xlabel 'theta_1(0) (rad)'", "set ylabel 'dtheta_1/dt(0) (rad/s)'",
          "set multiplot layout 2,3 title 'Region of attraction at the same poles and +-20 V (green: settled; "
          "light green: after saturating; red: ball left; orange: loop fault; grey: not settled in 10 s)'"]
    for mode in MODES:
        for law in LAWS:
            r = results["region"][mode][law]
            rel = os.path.relpath(os.path.join(r["dir"], "sweep.csv"), out)
            title = f"{LAW_TITLES[law]}, {mode}: {r['area']:.2f} rad^2/s"
            gp += [f"set title '{title}' noenhanced",
                   "set arrow 1 from -0.7505, graph 0 to -0.7505, graph 1 nohead dt 2 lc rgb 'black'",
                   "set arrow 2 from 0.7505, graph 0 to 0.7505, graph 1 nohead dt 2 lc rgb 'black'",
                   f"plot '{rel}' using 4:5:7 with image notitle"]
    gp.append("unset multiplot")
    return "\n".join(gp) + "\n"


def rest_plot(out, results):
    gp = ["set terminal pngcairo size 1100,600 enhanced font 'Sans,11'", "set output 'from_rest.png'",
          "set datafile separator ','", "set datafile columnheaders", "set key top left",
          "set xlabel 'theta_1(0) (rad), from rest'", "set ylabel 'peak |u| the law asks for (V)'",
          "set logscale y", "set grid",
          "set arrow from graph 0, first 20 to graph 1, first 20 nohead dt 3 lc rgb 'red'",
          "set title 'From rest, ideal mode: the voltage each law asks for (20 V: the rails); the marks end where "
          "the law no longer recovers' noenhanced"]
    plots = []
    colors = {"linearizing": "#1f5fbf", "pole_placement": "#e08000", "lqr": "#2ca02c"}
    for law in LAWS:
        r = results["rest"]["ideal"][law]
        rel = os.path.relpath(os.path.join(r["dir"], "sweep.csv"), out)
        plots.append(f"'{rel}' using 4:(($7 <= 1) ? $11 : NaN) with lines lw 2 lc rgb '{colors[law]}' "
                     f"title '{LAW_TITLES[law]}' noenhanced")
    gp.append("plot " + ", ".join(plots))
    return "\n".join(gp) + "\n"


def report(results, a, wall_s):
    L = []
    L.append("# Comparison of the laws (written by tests/sim/tools/compare_laws.py)\n")
    L.append(f"Parts {','.join(a.parts)}; grid {a.nx} x {a.ny} over theta1(0) in [-{a.theta1_max}, {a.theta1_max}] rad, "
             f"theta1_dot(0) in [-{a.rate_max}, {a.rate_max}] rad/s, theta2(0) = theta2_dot(0) = 0, 10 s runs, +-20 V"
             + (f", current limit {a.current_limit} A" if a.current_limit else "") +
             f"; {a.threads} threads; {wall_s:.0f} s in all.\n")
    if "region" in a.parts:
        region_report(L, results)
    if "rest" in a.parts:
        rest_report(L, results)
    if "paper" in a.parts:
        paper_report(L, results)
    if "mismatch" in a.parts:
        mismatch_table(L, results, "\n## Model mismatch tolerated (firmware mode; the pass test, docs/safety.md: |theta1| < "
                       "2e-3 rad over the last second of the 10 s run; bisected bounds)\n", (0, 4))
        mismatch_table(L, results, "\n## Linear stability bounds (the sampled loop at the top with its velocity filter: "
                       "where an eigenvalue reaches the unit circle)\n", (3, 7))
        L.append("\nFull mismatch tables (below: bisected, all balance to, all fail from, linear; above: the same; why):\n")
        for law in LAWS:
            L.append(f"- {law}:")
            for name, row in results["mismatch"][law]["rows"].items():
                L.append(f"  - {name}: " + " | ".join(row))
    if "tracking" in a.parts:
        tracking_report(L, results)
    L.append("\n## Wall time per step (s)\n")
    for key in ["region", "rest", "paper"]:
        if key not in a.parts:
            continue
        for mode in MODES:
            L.append(f"- {key} {mode}: " + ", ".join(f"{law} {results[key][mode][law]['wall_s']:.1f}" for law in LAWS))
    for key in ["mismatch", "tracking"]:
        if key in a.parts:
            L.append(f"- {key}: " + ", ".join(f"{law} {results[key][law]['wall_s']:.1f}" for law in LAWS))
    return "\n".join(L) + "\n"


def tracking_report(L, results):
    L.append("\n## Tracking a wheel move (firmware mode, tracking_move.toml: from theta2 = 0 at 1 s, 5e-4 rad of "
             "sensor noise; the error is true theta2 - x3_ref from the move's start)\n")
    L.append("| move | " + " | ".join(f"{law}: max abs(err)" for law in LAWS) + " | nominal peak abs(u_ref) | "
             "peak abs(i) (lqr) |")
    L.append("|---|" + "---|" * len(LAWS) + "---|---|")
    for k, (end, duration) in enumerate(MOVES):
        cells = []
        note = "-"
        current = "-"
        for law in LAWS:
            r = results["tracking"][law]["rows"][k]
            if "refused" in r:
                cells.append("refused")
                note = "refused: " + r["refused"]
            else:
                cells.append(f"{r['max_abs_err_rad']:.4f} rad" + (f" ({r['fault']})" if r["fault"] != "none" else ""))
                note = f"{r['peak_abs_ref_u_v']:.2f} V"
                current = f"{r['peak_abs_current_a']:.2f} A"
        L.append(f"| {end:.4g} rad in {duration:g} s | " + " | ".join(cells) + f" | {note} | {current} |")


def region_report(L, results):
    L.append("## Region of attraction (area of the settled grid points, rad^2/s)\n")
    L.append("| law | ideal: area | ideal: widest theta1(0) | firmware: area | firmware: widest theta1(0) |")
    L.append("|---|---|---|---|---|")
    for law in LAWS:
        i = results["region"]["ideal"][law]
        f = results["region"]["firmware"][law]
        L.append(f"| {law} | {i['area']:.3f} ({i['settled']} of {i['points']}) | {i['widest_theta1']:.3f} rad | "
                 f"{f['area']:.3f} ({f['settled']} of {f['points']}) | {f['widest_theta1']:.3f} rad |")
    L.append("\nOutcomes (counts):\n")
    L.append("| law | mode | " + " | ".join(["settled", "settled_after_saturating", "ball_left", "fault",
                                              "not_settled", "not_armed"]) + " |")
    L.append("|---|---|" + "---|" * 6)
    for mode in MODES:
        for law in LAWS:
            c = results["region"][mode][law]["counts"]
            L.append(f"| {law} | {mode} | " + " | ".join(str(c.get(k, 0)) for k in
                     ["settled", "settled_after_saturating", "ball_left", "fault", "not_settled", "not_armed"]) + " |")


def rest_report(L, results):
    L.append("\n## From rest (theta1_dot(0) = theta2(0) = theta2_dot(0) = 0), 0.001 rad steps from 0.001 rad\n")
    L.append("| law | mode | largest recoverable theta1(0) | saturates from | first failure |")
    L.append("|---|---|---|---|---|")
    for mode in MODES:
        for law in LAWS:
            r = results["rest"][mode][law]
            ff = r["first_failure"]
            fail = "-" if ff is None else f"{ff['theta1']:.3f} rad: {ff['outcome']}" + (
                f" ({ff['fault']})" if ff["fault"] != "none" else "")
            L.append(f"| {law} | {mode} | {r['largest']:.3f} rad | {fmt(r['first_saturating'], 4)} rad | {fail} |")


def paper_report(L, results):
    L.append("\n## From the paper's initial state (theta1(0) = -0.08 rad, theta2(0) = 0.08 rad, no tap)\n")
    L.append("Peak abs(u) asked: the voltage the loop asked of the amplifier (u_V); delivered: what the amplifier put "
             "across the armature (u_delivered_V: less where its current limit acts); peak abs(i): the current that "
             "flowed (i_A), demanded: what the asked voltage would have driven without the limit.\n")
    L.append("| law | mode | settling time | peak abs(u) asked | peak abs(u) delivered | peak abs(i) | "
             "peak abs(i) demanded | min N |")
    L.append("|---|---|---|---|---|---|---|---|")
    for mode in MODES:
        for law in LAWS:
            p = results["paper"][mode][law]
            L.append(f"| {law} | {mode} | {fmt(p['settling_time_s'], 4)} s | {p['peak_abs_u_v']:.3f} V | "
                     f"{p['peak_abs_u_delivered_v']:.3f} V | {p['peak_abs_current_a']:.3f} A | "
                     f"{p['peak_demanded_a']:.3f} A | {p['min_normal_force_n']:.4f} N |")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sim", required=True, help="the ballwheel-sim executable")
    p.add_argument("--mismatch", required=True, help="the ballwheel_mismatch_tolerance executable")
    p.add_argument("--scenarios", required=True, help="host_sim/scenarios")
    p.add_argument("--out", required=True, help="result directory")
    p.add_argument("--nx", type=int, default=97, help="grid points along theta1(0) (default 97: 0.025 rad)")
    p.add_argument("--ny", type=int, default=81, help="grid points along theta1_dot(0) (default 81: 0.1 rad/s)")
    p.add_argument("--theta1-max", type=float, default=1.2)
    p.add_argument("--rate-max", type=float, default=4.0)
    p.add_argument("--threads", type=int, default=0, help="worker threads per sweep (0: one per core)")
    p.add_argument("--current-limit", type=float, default=0.0,
                   help="the amplifier's current limit in A (actuator.current_limit_a); 0: none")
    p.add_argument("--skip-mismatch", action="store_true", help="leave out the mismatch tables (the slow part)")
    p.add_argument("--parts", default="region,rest,paper,mismatch,tracking",
                   help="comma-separated parts to measure: region, rest, paper, mismatch, tracking (default: all)")
    a = p.parse_args()
    a.parts = [x for x in a.parts.split(",") if x]
    if a.skip_mismatch:
        a.parts = [x for x in a.parts if x != "mismatch"]
    unknown = [x for x in a.parts if x not in ("region", "rest", "paper", "mismatch", "tracking")]
    if unknown:
        sys.exit(f"compare_laws: unknown --parts {','.join(unknown)} (region, rest, paper, mismatch, tracking)")

    out = os.path.realpath(a.out)
    if os.path.exists(out):
        if not os.path.isfile(os.path.join(out, MARKER)):
            sys.exit(f"compare_laws: {out} exists and is not a previous result of this script: not replaced")
    extra = []
    if a.current_limit > 0:
        keys, _ = run([a.sim, "keys"], "keys")
        if "`actuator.current_limit_a`" not in keys:
            sys.exit("compare_laws: this ballwheel-sim has no actuator.current_limit_a (issue 12): no --current-limit")
        extra.append(f"actuator.current_limit_a={a.current_limit}")

    start = time.monotonic()
    tmp = tempfile.mkdtemp(prefix=".compare_laws.", dir=os.path.dirname(out) or ".")
    try:
        results = {"region": {}, "rest": {}, "paper": {}, "mismatch": {}, "tracking": {}}
        for mode in MODES:
            if "region" in a.parts:
                results["region"][mode] = {law: region(a, law, mode, extra, tmp) for law in LAWS}
            if "rest" in a.parts:
                results["rest"][mode] = {law: from_rest(a, law, mode, extra, tmp) for law in LAWS}
            if "paper" in a.parts:
                results["paper"][mode] = {law: paper_start(a, law, mode, extra, tmp) for law in LAWS}
        if "mismatch" in a.parts:
            results["mismatch"] = {law: mismatch(a, law, extra) for law in LAWS}
        if "tracking" in a.parts:
            results["tracking"] = {law: tracking(a, law, extra, tmp) for law in LAWS}
        wall = time.monotonic() - start
        with open(os.path.join(tmp, "report.md"), "w") as f:
            f.write(report(results, a, wall))
        scripts = []
        if "region" in a.parts:
            scripts.append(("roa.gp", roa_plot(tmp, results, a)))
        if "rest" in a.parts:
            scripts.append(("from_rest.gp", rest_plot(tmp, results)))
        for name, text in scripts:
            with open(os.path.join(tmp, name), "w") as f:
                f.write(text)
        gnuplot = shutil.which("gnuplot")
        if gnuplot:
            for gp, _ in scripts:
                subprocess.run([gnuplot, gp], cwd=tmp, check=False)
        else:
            print("compare_laws: gnuplot not found: no PNG (the .gp scripts are written)", file=sys.stderr)
        # Paths in the results point into tmp; store them relative to the result.
        def rel(o):
            if isinstance(o, dict):
                return {k: (os.path.relpath(v, tmp) if k == "dir" else rel(v)) for k, v in o.items()}
            return o
        with open(os.path.join(tmp, MARKER), "w") as f:
            json.dump({"args": vars(a), "wall_s": wall, "results": rel(results)}, f, indent=2)
        if os.path.exists(out):
            shutil.rmtree(out)
        os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    print(f"compare_laws: {wall:.0f} s; {out}/report.md" + (", roa.png" if "region" in a.parts else "") +
          (", from_rest.png" if "rest" in a.parts else ""))


if __name__ == "__main__":
    main()
