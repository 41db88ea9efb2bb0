#!/usr/bin/python3
"""What each of the rig's effects (issue 12) does to the paper's results: the tables of
docs/sim-vs-hardware.md, "The rig's effects, measured", from ballwheel-sim itself.

  /usr/bin/python3 tests/sim/tools/rig_effects.py --sim build/release/host_sim/ballwheel-sim \
      [--work /tmp/rig_effects] [--only paper,fig10,roa]

It runs
  paper  the paper's experiment (host_sim/scenarios/paper_experiment.toml, firmware mode,
         10 s, the tap at 7.6 s) with each effect on alone, and a few together;
  fig10  theta1(0) = 0.8 rad from rest (fig10_ball_leaves.toml), ideal and firmware mode;
  roa    `ballwheel-sim sweep --x theta1:0.005:0.85:170 --y theta1dot:0:0:1` (from rest, steps
         of 0.005 rad, 10 s runs, recovered = back within 0.03 rad) in sampled mode and firmware
         mode (arming window widened to 1 rad), with and without the 2.75 A limit and each effect;
and prints the markdown tables. Not part of ctest (a few minutes on two cores).
"""
import argparse
import csv
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SCENARIOS = os.path.normpath(os.path.join(HERE, "..", "..", "..", "host_sim", "scenarios"))
R_BALL_PATH_M = 0.075 + 0.011  # the ball centre's radius r_w + r_b: theta1 in rad -> metres

LIMIT = ["actuator.current_limit_a=2.75"]
L05 = ["plant.armature_inductance_h=5e-4"]
ALL = LIMIT + L05 + [
    "plant.wheel_coulomb_friction_n_m=0.002", "plant.wheel_viscous_friction_n_m_s=1e-5",
    "plant.ball_rolling_resistance_m=2e-5", "sensors.ball_filter_cutoff_hz=100",
    "sensors.ball_noise_std_rad=5e-4",
]

EFFECTS = [
    ("the paper's model (defaults)", []),
    ("current limit 2.75 A (paper_rig.toml)", LIMIT),
    ("armature inductance 0.5 mH", L05),
    ("0.5 mH and 2.75 A", L05 + LIMIT),
    ("wheel Coulomb friction 1 mN m", ["plant.wheel_coulomb_friction_n_m=0.001"]),
    ("wheel Coulomb friction 5 mN m", ["plant.wheel_coulomb_friction_n_m=0.005"]),
    ("wheel viscous friction 1e-4 N m s", ["plant.wheel_viscous_friction_n_m_s=1e-4"]),
    ("ball rolling resistance 1e-5 m", ["plant.ball_rolling_resistance_m=1e-5"]),
    ("ball rolling resistance 1e-4 m", ["plant.ball_rolling_resistance_m=1e-4"]),
    ("anti-aliasing filter 100 Hz", ["sensors.ball_filter_cutoff_hz=100"]),
    ("anti-aliasing filter 30 Hz", ["sensors.ball_filter_cutoff_hz=30"]),
    ("sensor noise 5e-4 rad", ["sensors.ball_noise_std_rad=5e-4"]),
    ("slip-ring glitches 1/s, no filter", ["sensors.ball_glitch_rate_hz=1"]),
    ("slip-ring glitches 1/s, 100 Hz filter", ["sensors.ball_glitch_rate_hz=1", "sensors.ball_filter_cutoff_hz=100"]),
    ("sensor gain +5 % (a1 = 1.05)", ["sensors.ball_polynomial=[0, 1.05]"]),
    ("sensor cubic a3 = -0.2 (-0.5 % at 0.15 rad)", ["sensors.ball_polynomial=[0, 1, 0, -0.2]"]),
    ("all of: 2.75 A, 0.5 mH, 2 mN m, 1e-5 N m s, 2e-5 m, 100 Hz, 5e-4 rad", ALL),
]


def run(sim, args, quiet=True):
    cmd = [sim] + args
    p = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if p.returncode != 0:
        sys.exit(f"rig_effects: {' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()}")
    return p.stdout


def sets(items):
    out = []
    for s in items:
        out += ["--set", s]
    return out


def simulate(sim, work, name, scenario, extra):
    d = os.path.join(work, name)
    run(sim, ["run", os.path.join(SCENARIOS, scenario)] + sets(extra) + ["--no-plots", "--quiet", "--out", d])
    with open(os.path.join(d, "summary.json"), encoding="utf-8") as f:
        summary = json.load(f)
    with open(os.path.join(d, "trajectory.csv"), encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return summary, rows


def slug(label):
    return "".join(c if c.isalnum() else "_" for c in label)[:60]


def fmt(v, digits=3):
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    return f"{v:.{digits}g}"


def paper_table(sim, work):
    print("### The paper's experiment (firmware mode, 14 s, the tap at 7.6 s; Figs. 6-9)\n")
    print("| effect | settles by [s] | residual abs(theta1) before the tap [mrad] | back in the band after the tap [s] | "
          "peak abs(u) asked / delivered [V] | min N [N] | current demanded / delivered, peak [A] | "
          "current-limited [ms] | friction work [J] | max difference from the paper's model before the tap: "
          "theta1 [mrad] (ball [mm]), theta2 [rad], u asked [V] | fault |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    base_rows = None
    for label, extra in EFFECTS:
        sm, rows = simulate(sim, work, "paper_" + slug(label), "paper_experiment.toml", ["run.duration_s=14"] + extra)
        if base_rows is None:
            base_rows = rows
        pairs = [(a, b) for a, b in zip(base_rows, rows) if float(a["t_s"]) < 7.6]

        def dmax(col):
            return max(abs(float(a[col]) - float(b[col])) for a, b in pairs)

        st = sm["settling"]["initial"]
        taps = sm["settling"]["after_taps"]
        after = taps[0]["settling_time_s"] if taps and taps[0]["settled"] else None
        cur = sm["current"]
        fault = sm["fault"]["reason"] + f" at {sm['fault']['time_s']:.3f} s" if sm["fault"] else "none"
        d1 = dmax("theta1_rad")
        print(f"| {label} | {fmt(st['settling_time_s'] if st['settled'] else 'not settled')} | "
              f"{fmt(1e3 * st['residual_abs_theta1_rad'])} | {fmt(after if after is not None else 'not settled')} | "
              f"{fmt(sm['peak_abs_u_v'])} / {fmt(sm['peak_abs_u_delivered_v'])} | {fmt(sm['min_normal_force_n'], 4)} | "
              f"{fmt(cur['peak_demanded_a'])} / {fmt(cur['peak_delivered_a'])} | {fmt(1e3 * cur['time_limited_s'])} | "
              f"{fmt(sm['friction_work_j']['total'])} | {fmt(1e3 * d1)} ({fmt(1e3 * d1 * R_BALL_PATH_M, 2)}), "
              f"{fmt(dmax('theta2_rad'))}, {fmt(dmax('u_V'))} | {fault} |")
    print()


def fig10_table(sim, work):
    print("### Fig. 10: theta1(0) = 0.8 rad from rest (arming window widened)\n")
    print("| effect | mode | the ball leaves at [s] | loop fault | peak current demanded / delivered [A] | "
          "current-limited [ms] | min N before [N] |")
    print("|---|---|---|---|---|---|---|")
    chosen = [EFFECTS[0], EFFECTS[1], EFFECTS[2], EFFECTS[3], EFFECTS[5], EFFECTS[8], EFFECTS[9], EFFECTS[-1]]
    for mode in ("ideal", "firmware"):
        for label, extra in chosen:
            if mode == "ideal" and any(e.startswith("sensors.") for e in extra):
                continue  # ideal mode has no sensors
            sm, _ = simulate(sim, work, f"fig10_{mode}_{slug(label)}", "fig10_ball_leaves.toml",
                             ["run.mode=" + mode] + extra)
            sep = sm["separation"]["time_s"] if sm["separation"] else None
            fault = sm["fault"]["reason"] + f" at {sm['fault']['time_s']:.3f} s" if sm["fault"] else "none"
            cur = sm["current"]
            print(f"| {label} | {mode} | {fmt(sep, 4) if sep is not None else 'stays on'} | {fault} | "
                  f"{fmt(cur['peak_demanded_a'])} / {fmt(cur['peak_delivered_a'])} | {fmt(1e3 * cur['time_limited_s'])} | "
                  f"{fmt(sm['min_normal_force_n'], 3)} |")
    print()


ROA_EFFECTS = [
    EFFECTS[0], EFFECTS[1],
    ("current limit 4 A", ["actuator.current_limit_a=4"]),
    ("current limit 6.3 A", ["actuator.current_limit_a=6.3"]),
    EFFECTS[2], EFFECTS[3], EFFECTS[5],
    ("2.75 A and viscous friction 1e-3 N m s", LIMIT + ["plant.wheel_viscous_friction_n_m_s=1e-3"]),
    EFFECTS[8], EFFECTS[9], EFFECTS[11], EFFECTS[-1],
]


def roa_table(sim, work):
    print("### Region of attraction from rest: theta1(0) in 0.005..0.85 rad, steps of 0.005 rad, 10 s runs\n")
    print("Recovered: back within 0.03 rad (settling.min_band_rad=0.03, wider than every limit cycle of the "
          "table above but the 1e-4 m rolling resistance's) for the last second, without a fault.\n")
    print("| effect | mode | recovers up to [rad] | first that saturates [rad] | first that does not recover [rad]: outcome |")
    print("|---|---|---|---|---|")
    for mode in ("sampled", "firmware"):
        for label, extra in ROA_EFFECTS:
            if mode == "sampled" and any(e.startswith("sensors.") for e in extra):
                continue
            d = os.path.join(work, f"roa_{mode}_{slug(label)}")
            base = ["run.mode=" + mode, "run.duration_s=10", "controller.arm_max_abs_theta1_rad=1.0",
                    "settling.min_band_rad=0.03"]
            run(sim, ["sweep"] + sets(base + extra) +
                ["--x", "theta1:0.005:0.85:170", "--y", "theta1dot:0:0:1", "--no-plots", "--quiet", "--out", d])
            with open(os.path.join(d, "sweep.csv"), encoding="utf-8") as f:
                pts = sorted(csv.DictReader(f), key=lambda p: float(p["theta1_rad"]))
            settled_to = None
            first_sat = None
            first_bad = None
            for p in pts:
                th = float(p["theta1_rad"])
                ok = p["outcome"] in ("settled", "settled_after_saturating")
                if first_sat is None and p["outcome"] == "settled_after_saturating":
                    first_sat = th
                if ok and first_bad is None:
                    settled_to = th
                if not ok and first_bad is None:
                    what = p["outcome"] + (" (" + p["fault"] + ")" if p["fault"] != "none" else "")
                    first_bad = f"{th:.3f}: {what}"
            print(f"| {label} | {mode} | {fmt(settled_to, 3)} | {fmt(first_sat, 3)} | {first_bad or 'none'} |")
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim", required=True, help="the ballwheel-sim executable")
    ap.add_argument("--work", default="/tmp/rig_effects", help="scratch directory for the runs")
    ap.add_argument("--only", default="paper,fig10,roa", help="comma-separated: paper, fig10, roa")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    parts = a.only.split(",")
    if "paper" in parts:
        paper_table(a.sim, a.work)
    if "fig10" in parts:
        fig10_table(a.sim, a.work)
    if "roa" in parts:
        roa_table(a.sim, a.work)


if __name__ == "__main__":
    main()
