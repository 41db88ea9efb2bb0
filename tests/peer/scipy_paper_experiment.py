#!/usr/bin/python3
"""The paper's experiment as a student would simulate it with SciPy.

Sampled-data loop at 1 kHz: at every sample t_k = k * period the law (37), (42)
is evaluated on the exact state (no sensor models), saturated to +-20 V, and
held while solve_ivp integrates (19) to the next sample. A tap adds a jump to
the ball's angular velocity at its time, with ballwheel-sim's rule
(docs/simulator.md): the interval that holds the tap is integrated to the tap,
the state jumps, and the integration goes on to the next sample; a tap within
1 ns of a sample is applied right after that sample (so the law sees it at the
next one). Fig. 6 taps at 7.6 s; the scenario host_sim/scenarios/paper_experiment.toml
uses 0.3 rad/s, the defaults here.

It shares no code with the C++ simulator: the model is (19) with the paper's
coefficients a..r, not the simulator's Euler-Lagrange form (14)-(15)+(17).

Writes CSV (t_s, theta1_rad, theta1dot_rad_s, theta2_rad, theta2dot_rad_s, u_V),
one row per sample (the state at the sample, the voltage held from it), and
prints the wall time of the simulation loop alone on stderr
("scipy_wall_s=..."). Used by tests/peer/compare_with_scipy.py; runs with
Debian's python3-scipy (/usr/bin/python3).
"""
import argparse
import math
import sys
import time

from scipy.integrate import solve_ivp

# Table 1 and g (docs/model-and-controller.md).
I_W, R_W, M_B, R_B, R_A, K_M, G = 1.71e-3, 0.075, 0.042, 0.011, 0.6558, 0.0662, 9.81
D = 7 * I_W + 2 * R_W**2 * M_B
R = R_B + R_W
A = -2 * R_W * K_M**2 / (R_A * D * R)
B = G * (5 * I_W + 2 * R_W**2 * M_B) / (D * R)
C = 2 * R_W * K_M / (R_A * D * R)
P = -7 * K_M**2 / (R_A * D)
Q = 2 * G * R_W * M_B / D
RR = 7 * K_M / (R_A * D)
BQ = B * RR - C * Q
K = (2019.25, 808.5, 215.25, 6.0)  # the paper's gains
SNAP_S = 1e-9  # a tap this close to a sample is applied right after it


def law(x, u_max):
    x1, x2, x3, x4 = x
    xi = (RR * x1 - C * x3, RR * x2 - C * x4, BQ * math.sin(x1), BQ * x2 * math.cos(x1))
    v = -sum(k * z for k, z in zip(K, xi))
    lf4h = -BQ * x2 * x2 * math.sin(x1) + BQ * (A * x4 + B * math.sin(x1)) * math.cos(x1)
    u = (v - lf4h) / (C * BQ * math.cos(x1))
    return max(-u_max, min(u_max, u))


def rhs(_t, x, u):
    s1 = math.sin(x[0])
    return [x[1], A * x[3] + B * s1 + C * u, x[3], P * x[3] + Q * s1 + RR * u]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--theta1", type=float, default=-0.08, help="theta1(0) [rad]")
    ap.add_argument("--theta2", type=float, default=0.08, help="theta2(0) [rad]")
    ap.add_argument("--duration", type=float, default=10.0, help="[s]")
    ap.add_argument("--tap-time", type=float, default=7.6, help="[s]")
    ap.add_argument("--tap-rad-s", type=float, default=0.3, help="jump of theta1_dot [rad/s]; 0: no tap")
    ap.add_argument("--period", type=float, default=1e-3, help="[s]")
    ap.add_argument("--u-max", type=float, default=20.0, help="[V]")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--method", default="DOP853")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()

    def integrate(t0, t1, x, u):
        sol = solve_ivp(rhs, (t0, t1), x, method=a.method, args=(u,), rtol=a.rtol, atol=a.atol)
        if not sol.success:
            sys.exit(f"solve_ivp failed on [{t0}, {t1}]: {sol.message}")
        return list(sol.y[:, -1])

    n = int(round(a.duration / a.period))
    tap_pending = a.tap_rad_s != 0.0 and a.tap_time >= 0.0
    x = [a.theta1, 0.0, a.theta2, 0.0]
    rows = []
    start = time.perf_counter()
    for k in range(n + 1):
        t_k = k * a.period
        u = law(x, a.u_max)
        rows.append((t_k, *x, u))
        if k == n:
            break
        t_next = (k + 1) * a.period
        if tap_pending and a.tap_time < t_next - SNAP_S:
            t_tap = max(a.tap_time, t_k)
            if t_tap > t_k + SNAP_S:
                x = integrate(t_k, t_tap, x, u)
            else:
                t_tap = t_k
            x[1] += a.tap_rad_s
            tap_pending = False
            x = integrate(t_tap, t_next, x, u)
        else:
            x = integrate(t_k, t_next, x, u)
    wall = time.perf_counter() - start
    with open(a.out, "w", encoding="ascii") as f:
        f.write("t_s,theta1_rad,theta1dot_rad_s,theta2_rad,theta2dot_rad_s,u_V\n")
        for r in rows:
            f.write(",".join(f"{v:.17g}" for v in r) + "\n")
    print(f"scipy_wall_s={wall:.6f} samples={n}", file=sys.stderr)


if __name__ == "__main__":
    main()
