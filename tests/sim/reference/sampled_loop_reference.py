#!/usr/bin/python3
"""Independent reference for tests/sim: the paper's law sampled at 1 kHz, in SciPy.

Not part of ctest (it takes a minute). It re-implements, from the paper and from
the documented behaviour of the loop (docs/simulator.md), what the simulator's
firmware mode does with sensors.quantize = false:
  - at every tick t_k = k * 1 ms the exact angles theta1, theta2 are sampled;
  - velocities: backward difference / 1 ms through a 2nd-order Butterworth
    low-pass at 50 Hz (bilinear, pre-warped: scipy.signal.butter with fs), the
    first tick giving 0 rad/s;
  - the law (37), (42) in double with the paper's K, saturated at +-20 V, held
    until the next tick (zero-order hold);
  - the plant (14), (15), (17) with Table 1 and g = 9.81, DOP853 at rtol 1e-12;
  - the ball leaves the wheel when N (16) falls through zero.
It shares no code with the C++ simulator. Printed numbers are pasted into the
tests with this script named as their provenance.

Usage: /usr/bin/python3 tests/sim/reference/sampled_loop_reference.py
"""
import numpy as np
from scipy.integrate import solve_ivp
from scipy.signal import butter

Iw, rw, mb, rb, Ra, Km, g = 1.71e-3, 0.075, 0.042, 0.011, 0.6558, 0.0662, 9.81
R = rw + rb
D = 7 * Iw + 2 * rw * rw * mb
a = -2 * rw * Km**2 / (Ra * D * R)
b = g * (5 * Iw + 2 * rw * rw * mb) / (D * R)
c = 2 * rw * Km / (Ra * D * R)
p = -7 * Km**2 / (Ra * D)
q = 2 * g * rw * mb / D
r = 7 * Km / (Ra * D)
m = b * r - c * q
K = [2019.25, 808.5, 215.25, 6.0]
T = 1e-3
bz, az = butter(2, 50.0, fs=1000.0)


def law(x1, x2, x3, x4):
    xi = [r * x1 - c * x3, r * x2 - c * x4, m * np.sin(x1), m * x2 * np.cos(x1)]
    v = -sum(k * z for k, z in zip(K, xi))
    lf4 = -m * x2 * x2 * np.sin(x1) + m * (a * x4 + b * np.sin(x1)) * np.cos(x1)
    u = (v - lf4) / (c * m * np.cos(x1))
    return max(-20.0, min(20.0, u))


def plant(t, x, u):
    tau = Km / Ra * u - Km**2 / Ra * x[3]
    m11, m12, f1 = 7 * R, -2 * rw, 5 * g * np.sin(x[0])
    m21, m22 = -0.4 * mb * rw * R, Iw + 0.4 * rw * rw * mb
    det = m11 * m22 - m12 * m21
    return [x[1], (f1 * m22 - m12 * tau) / det, x[3], (m11 * tau - m21 * f1) / det]


def normal_force(t, x, u):
    return mb * g * np.cos(x[0]) - mb * R * x[1] ** 2


normal_force.terminal = True
normal_force.direction = -1


class Filter:
    """Transposed direct form II, as y = lfilter(bz, az, x)."""

    def __init__(self):
        self.s1 = self.s2 = 0.0

    def step(self, x):
        y = bz[0] * x + self.s1
        self.s1 = bz[1] * x - az[1] * y + self.s2
        self.s2 = bz[2] * x - az[2] * y
        return y


def run(x0, duration_s):
    x = np.array(x0, dtype=float)
    f1, f2 = Filter(), Filter()
    last1, last2 = x[0], x[2]
    rows = []
    for k in range(int(round(duration_s / T)) + 1):
        t = k * T
        th1, th2 = x[0], x[2]
        w1 = f1.step((th1 - last1) / T)
        w2 = f2.step((th2 - last2) / T)
        last1, last2 = th1, th2
        u = law(th1, w1, th2, w2)
        rows.append((t, *x, u))
        if k == round(duration_s / T):
            break
        s = solve_ivp(plant, [t, (k + 1) * T], x, args=(u,), method="DOP853",
                      rtol=1e-12, atol=1e-14, events=normal_force)
        if s.status == 1:
            return rows, s.t_events[0][0]
        x = s.y[:, -1]
    return rows, None


if __name__ == "__main__":
    rows, sep = run([-0.08, 0.0, 0.08, 0.0], 5.0)
    print("paper experiment, sampled exact law, no quantization:")
    for t_probe in (0.1, 0.5, 1.0, 2.0, 5.0):
        row = rows[int(round(t_probe / T))]
        print(f"  t = {row[0]:.3f} s: theta1 = {row[1]:.12e} rad, theta2 = {row[3]:.12e} rad, u = {row[5]:.9e} V")
    print("  peak |u| =", max(abs(r_[5]) for r_ in rows), "V")
    rows, sep = run([0.8, 0.0, 0.0, 0.0], 0.5)
    print("theta1(0) = 0.8 rad, sampled exact law, no N check: separation at", sep, "s")
