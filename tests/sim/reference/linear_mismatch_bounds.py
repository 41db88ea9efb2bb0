#!/usr/bin/python3
"""Independent reference for tests/sim/mismatch_test.cpp: where the sampled loop,
linearized at the top, goes unstable when the plant's I_w, R_a or K_m differ from
the controller's Table 1. In NumPy/SciPy; it shares no code with the C++
(control/sampled_loop.hpp, host_sim's linear_mismatch_bound()).

The loop, from the paper and docs/velocity-estimation.md: every T = 1 ms the
angles are sampled; each rate is the backward difference / T through a 2nd-order
Butterworth low-pass at 50 Hz (scipy.signal.butter with fs, transposed direct
form II); u = -K_x x with K_x the Jacobian linearization of (37), (42) at the
top (Ackermann for the poles -1 +- 14j, -2 +- 2.5j on the controller's model);
u held over the period (zero-order hold, scipy.linalg.expm) on the plant's
Jacobian linearization (19) with its own parameters. Stable while every
eigenvalue of the one-period matrix is inside the unit circle. For comparison
also the loop without the filter (an exact difference), with one more period
of delay, and the continuous loop A - B K_x.

Not part of ctest (SciPy). Printed numbers are pasted into the test with this
script named as their provenance.

Usage: /usr/bin/python3 tests/sim/reference/linear_mismatch_bounds.py
"""
import numpy as np
from scipy.linalg import expm
from scipy.signal import butter

TABLE1 = dict(Iw=1.71e-3, rw=0.075, mb=0.042, rb=0.011, Ra=0.6558, Km=0.0662, g=9.81)
T = 1e-3


def coefficients(Iw, rw, mb, rb, Ra, Km, g):
    R = rw + rb
    D = 7 * Iw + 2 * rw * rw * mb
    a = -2 * rw * Km**2 / (Ra * D * R)
    b = g * (5 * Iw + 2 * rw * rw * mb) / (D * R)
    c = 2 * rw * Km / (Ra * D * R)
    p = -7 * Km**2 / (Ra * D)
    q = 2 * g * rw * mb / D
    r = 7 * Km / (Ra * D)
    A = np.array([[0, 1, 0, 0], [b, 0, 0, a], [0, 0, 0, 1], [q, 0, 0, p]], float)
    B = np.array([0, c, 0, r], float)
    return A, B


A0, B0 = coefficients(**TABLE1)
phi = np.real(np.poly([-1 + 14j, -1 - 14j, -2 + 2.5j, -2 - 2.5j]))
C = np.column_stack([B0, A0 @ B0, A0 @ A0 @ B0, A0 @ A0 @ A0 @ B0])
KX = np.array([0, 0, 0, 1]) @ np.linalg.solve(C, sum(phi[i] * np.linalg.matrix_power(A0, 4 - i) for i in range(5)))
BZ, AZ = butter(2, 50.0, fs=1000.0)


def sampled_radius(A, B, filtered=True, delay=0):
    M = np.zeros((5, 5))
    M[:4, :4] = A * T
    M[:4, 4] = B * T
    E = expm(M)
    Phi, G = E[:4, :4], E[:4, 4]
    n = 10 + delay  # x, the two previous samples, two filter states each, [the held u]

    def step(z):
        x = z[:4]
        nz = np.zeros(n)
        rates = []
        for ch, idx in enumerate([0, 2]):
            d = (x[idx] - z[4 + ch]) / T
            if filtered:
                y = BZ[0] * d + z[6 + 2 * ch]
                nz[6 + 2 * ch] = BZ[1] * d - AZ[1] * y + z[7 + 2 * ch]
                nz[7 + 2 * ch] = BZ[2] * d - AZ[2] * y
            else:
                y = d
            rates.append(y)
            nz[4 + ch] = x[idx]
        u = -(KX[0] * x[0] + KX[1] * rates[0] + KX[2] * x[2] + KX[3] * rates[1])
        if delay:
            nz[:4] = Phi @ x + G * z[10]
            nz[10] = u
        else:
            nz[:4] = Phi @ x + G * u
        return nz

    M = np.column_stack([step(np.eye(n)[i]) for i in range(n)])
    return max(abs(np.linalg.eigvals(M)))


def unstable(variant, A, B):
    if variant == "continuous":
        return max(np.real(np.linalg.eigvals(A - np.outer(B, KX)))) >= 0.0
    return sampled_radius(A, B, **variant) >= 1.0


def bound(variant, key, sign):
    ok = 0.0
    for i in range(1, 2000):
        f = sign * 0.005 * i
        if f < -0.99 or f > 10:
            return None
        if unstable(variant, *coefficients(**dict(TABLE1, **{key: TABLE1[key] * (1 + f)}))):
            bad = f
            while abs(bad - ok) > 1e-5:
                mid = 0.5 * (ok + bad)
                if unstable(variant, *coefficients(**dict(TABLE1, **{key: TABLE1[key] * (1 + mid)}))):
                    bad = mid
                else:
                    ok = mid
            return 0.5 * (ok + bad)
        ok = f
    return None


print("K_x", KX)
print(f"nominal spectral radius {sampled_radius(A0, B0):.9f} (1 - radius = {1 - sampled_radius(A0, B0):.6e})")
for name, variant in [("sampled loop with the 50 Hz filter", {}), ("without the filter", {"filtered": False}),
                      ("with the filter and one more period of delay", {"delay": 1}), ("continuous", "continuous")]:
    print(f"{name}: I_w {100 * bound(variant, 'Iw', 1):+.2f} %, R_a {100 * bound(variant, 'Ra', 1):+.2f} %, "
          f"K_m {100 * bound(variant, 'Km', -1):+.2f} %")
