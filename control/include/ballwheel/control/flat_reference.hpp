#pragma once
// Tracking through the linearizing output (issue 13, item 2).
//
// xi1 = h(x) = r x1 - c x3 of (33) is a flat output: with xi = (xi1, xi1',
// xi1'', xi1''') and xi1'''' = v, (35)-(37) give the whole state and input
// (the flat parametrisation, setpoint() below):
//   x1 = asin(xi3 / m),  x2 = xi4 / (m cos x1),  x3 = (r x1 - xi1) / c,
//   x4 = (r x2 - xi2) / c,  u = (xi1'''' - L_f^4 h(x)) / L_g L_f^3 h(x),
// with m = br - cq. It exists while |xi3| < m (the ball can be held on top of
// a wheel accelerating at x4' ~ -xi3 / c) and x1 stays inside (24).
//
// The reference is written in the wheel's angle: y = -xi1 / c = theta2 - (r/c)
// theta1 [rad], the wheel angle the flat output stands for (r/c = 7 (r_w +
// r_b) / (2 r_w) = 4.013 for Table 1: geometry only). With the ball at rest on
// top, y is the wheel's angle; y_ref holds theta2_start_rad until start_s
// after arming, then
//   point_to_point  moves to theta2_end_rad in duration_s along the
//                   9th-order polynomial sigma(s) = 126 s^5 - 420 s^6 + 540 s^7
//                   - 315 s^8 + 70 s^9 (sigma' = 630 s^4 (1-s)^4: the first
//                   four derivatives vanish at both ends, so the reference
//                   starts and ends at rest with xi1'''' continuous);
//   sinusoid        y = theta2_start_rad + amplitude_rad w(t) sin(2 pi f t),
//                   t from start_s, with the amplitude faded in over ramp_s by
//                   w = sigma(t / ramp_s) (then 1), so that it too starts at rest.
//
// The tracking law (linearizing_law.hpp's evaluate() with a Setpoint) is
//   v = xi1_ref'''' - K (xi - xi_ref)        for the paper's law (37), (42),
//   u = u_ref - K_x (x - x_ref)              for the linear laws,
// and check_feasibility() computes, from the reference alone, the nominal
// voltage, current and normal force along the way and says what a reference
// would exceed.
//
// Knows no hardware. Templates on the scalar type; constexpr-friendly, no
// heap, no exceptions. flat_output() + setpoint() cost one sin and cos (the
// sinusoid), an asin, a sqrt and ~80 flops: callable from the 1 kHz
// interrupt. check_feasibility() evaluates them on up to 2 x samples points:
// thread mode or start-up only (about 1 ms on a Cortex-M4F at 500 samples).

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <type_traits>

#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/model/parameters.hpp"

namespace ballwheel::control {

enum class ReferenceKind : std::uint8_t {
  kNone = 0,          ///< regulation to x = 0 (the paper)
  kPointToPoint = 1,  ///< a smooth move of the wheel from theta2_start_rad to theta2_end_rad
  kSinusoid = 2,      ///< a sinusoid of the wheel around theta2_start_rad
};
inline constexpr std::uint8_t kReferenceKindCount = 3;

[[nodiscard]] constexpr const char* to_string(ReferenceKind k) {
  switch (k) {
    case ReferenceKind::kNone: return "none";
    case ReferenceKind::kPointToPoint: return "point_to_point";
    case ReferenceKind::kSinusoid: return "sinusoid";
  }
  return "unknown";
}

/// What the wheel is asked to do. Times count from the tick that armed the
/// loop (the simulator arms at t = 0).
template <typename T>
struct ReferenceSpec {
  ReferenceKind kind = ReferenceKind::kNone;
  T start_s{T(1)};           ///< when the move or the sinusoid begins [s]
  T theta2_start_rad{T(0)};  ///< y_ref before start_s; the move's start; the sinusoid's centre [rad]
  T theta2_end_rad{T(0)};    ///< point_to_point: where the move ends [rad]
  T duration_s{T(2)};        ///< point_to_point: how long the move takes [s]
  T amplitude_rad{T(0)};     ///< sinusoid: amplitude [rad]
  T frequency_hz{T(0.5)};    ///< sinusoid: frequency [Hz]
  T ramp_s{T(2)};            ///< sinusoid: the amplitude fades in over this [s]
};

/// y and its first four time derivatives: [rad, rad/s, rad/s^2, rad/s^3, rad/s^4].
template <typename T>
using FlatOutput = std::array<T, 5>;

/// The coefficients of s^0..s^9 of sigma (row 0) and of its first four
/// derivatives (rows 1..4), exact integers computed at compile time.
inline constexpr std::array<std::array<std::int32_t, 10>, 5> kSmoothstep9Coefficients = [] {
  std::array<std::array<std::int32_t, 10>, 5> c{};
  c[0] = {0, 0, 0, 0, 0, 126, -420, 540, -315, 70};
  for (std::size_t k = 1; k < 5; ++k) {
    for (std::size_t n = 0; n + 1 < 10; ++n) c[k][n] = c[k - 1][n + 1] * static_cast<std::int32_t>(n + 1);
  }
  return c;
}();

/// The same coefficients in T (the tick multiplies by them: no int-to-float
/// conversion per term).
template <typename T>
struct Smoothstep9Table {
  static constexpr std::array<std::array<T, 10>, 5> coefficients = [] {
    std::array<std::array<T, 10>, 5> c{};
    for (std::size_t k = 0; k < 5; ++k) {
      for (std::size_t n = 0; n < 10; ++n) c[k][n] = static_cast<T>(kSmoothstep9Coefficients[k][n]);
    }
    return c;
  }();
};

/// sin and cos of 2 pi f for a fraction of a cycle f in [0, 1). double: the
/// library's. float (the board's tick): one quadrant reduction, exact in f,
/// and Taylor polynomials on [-pi/4, pi/4] to r^9 and r^10 (remainders below
/// 2e-9), about 20 flops where newlib's sinf and cosf reduce the argument twice.
template <typename T>
[[nodiscard]] constexpr std::array<T, 2> sin_cos_of_cycle(T f) {
  if constexpr (std::is_same_v<T, float>) {
    const float u = 4.0F * f;                                 // quarter turns, [0, 4)
    const auto q = static_cast<std::int32_t>(u + 0.5F);  // NOLINT(bugprone-incorrect-roundings): u >= 0
    const float r = (u - static_cast<float>(q)) * (0.5F * std::numbers::pi_v<float>);  // [-pi/4, pi/4]
    const float r2 = r * r;
    const float sr =
        r * (1.0F + r2 * (-1.0F / 6.0F + r2 * (1.0F / 120.0F + r2 * (-1.0F / 5040.0F + r2 * (1.0F / 362880.0F)))));
    const float cr =
        1.0F + r2 * (-0.5F + r2 * (1.0F / 24.0F + r2 * (-1.0F / 720.0F + r2 * (1.0F / 40320.0F + r2 * (-1.0F / 3628800.0F)))));
    switch (q & 3) {
      case 0: return {sr, cr};
      case 1: return {cr, -sr};
      case 2: return {-sr, -cr};
      default: return {-cr, sr};
    }
  } else {
    using std::cos;
    using std::sin;
    const T phase = T(2) * std::numbers::pi_v<T> * f;
    return {sin(phase), cos(phase)};
  }
}

/// sigma(s) and its first four derivatives with respect to s, for s in [0, 1]
/// (clamped outside): sigma = 126 s^5 - 420 s^6 + 540 s^7 - 315 s^8 + 70 s^9.
/// Past s = 1/2 it is evaluated through sigma(s) = 1 - sigma(1 - s) (so
/// sigma^(k)(s) = (-1)^(k+1) sigma^(k)(1 - s)), where the expanded
/// polynomial would lose its small values near s = 1 to cancellation.
template <typename T>
[[nodiscard]] constexpr std::array<T, 5> smoothstep9(T s) {
  if (!(s > T(0))) return {T(0), T(0), T(0), T(0), T(0)};
  if (!(s < T(1))) return {T(1), T(0), T(0), T(0), T(0)};
  const bool mirrored = s > T(0.5);
  const T u = mirrored ? T(1) - s : s;
  std::array<T, 5> out{};
#pragma GCC unroll 5
  for (std::size_t k = 0; k < 5; ++k) {
    T acc = T(0);
    for (std::size_t n = 10 - k; n-- > 0;) acc = acc * u + Smoothstep9Table<T>::coefficients[k][n];  // Horner
    out[k] = acc;
  }
  if (mirrored) {
    out[0] = T(1) - out[0];
    out[2] = -out[2];  // even derivatives change sign, odd ones keep it
    out[4] = -out[4];
  }
  return out;
}

/// The reference y_ref(t) and its first four derivatives at time t_s since arming.
template <typename T>
[[nodiscard]] constexpr FlatOutput<T> flat_output(const ReferenceSpec<T>& ref, T t_s) {
  FlatOutput<T> y{ref.theta2_start_rad, T(0), T(0), T(0), T(0)};
  const T tau = t_s - ref.start_s;
  switch (ref.kind) {
    case ReferenceKind::kNone: return {T(0), T(0), T(0), T(0), T(0)};
    case ReferenceKind::kPointToPoint: {
      if (!(tau > T(0))) return y;
      const T inv_d = T(1) / ref.duration_s;
      const std::array<T, 5> s = smoothstep9(tau * inv_d);
      const T delta = ref.theta2_end_rad - ref.theta2_start_rad;
      T scale = delta;
      y[0] += delta * s[0];
      for (std::size_t k = 1; k < 5; ++k) {
        scale *= inv_d;
        y[k] = scale * s[k];
      }
      return y;
    }
    case ReferenceKind::kSinusoid: {
      if (!(tau > T(0))) return y;
      using std::floor;
      const T two_pi = T(2) * std::numbers::pi_v<T>;
      const T omega = two_pi * ref.frequency_hz;
      // The phase from the fraction of a cycle, so that it stays accurate over long runs.
      const T cycles = ref.frequency_hz * tau;
      const std::array<T, 2> sc = sin_cos_of_cycle(cycles - floor(cycles));
      const T sn = sc[0];
      const T cs = sc[1];
      const T A = ref.amplitude_rad;
      // d^k/dt^k A sin(omega t): A omega^k sin(omega t + k pi / 2).
      const std::array<T, 5> g{A * sn, A * omega * cs, -A * omega * omega * sn, -A * omega * omega * omega * cs,
                               A * omega * omega * omega * omega * sn};
      // The fade-in w(t) = sigma(t / ramp_s) and its time derivatives.
      std::array<T, 5> w{T(1), T(0), T(0), T(0), T(0)};
      if (tau < ref.ramp_s) {
        const T inv_r = T(1) / ref.ramp_s;
        w = smoothstep9(tau * inv_r);
        T scale = T(1);
        for (std::size_t k = 1; k < 5; ++k) {
          scale *= inv_r;
          w[k] *= scale;
        }
      }
      // Leibniz: (w g)^(k) = sum_j C(k, j) w^(j) g^(k - j).
      constexpr std::array<std::array<T, 5>, 5> binom{{{T(1), T(0), T(0), T(0), T(0)},
                                                       {T(1), T(1), T(0), T(0), T(0)},
                                                       {T(1), T(2), T(1), T(0), T(0)},
                                                       {T(1), T(3), T(3), T(1), T(0)},
                                                       {T(1), T(4), T(6), T(4), T(1)}}};
#pragma GCC unroll 5
      for (std::size_t k = 0; k < 5; ++k) {
        T sum = T(0);
        for (std::size_t j = 0; j <= k; ++j) sum += binom[k][j] * w[j] * g[k - j];
        y[k] += sum;
      }
      return y;
    }
  }
  return y;
}

/// The flat parametrisation: xi_ref from y_ref (xi1 = -c y), then x_ref and
/// u_ref. Invalid (valid = false, x and u zero) where |xi3| >= br - cq.
template <typename T>
[[nodiscard]] constexpr Setpoint<T> setpoint(const Coefficients<T>& k, const FlatOutput<T>& y) {
  using std::asin;
  using std::sqrt;
  Setpoint<T> sp{};
  sp.xi = {-k.c * y[0], -k.c * y[1], -k.c * y[2], -k.c * y[3]};
  sp.xi1_d4 = -k.c * y[4];
  const T m = k.br_minus_cq();
  const T s1 = sp.xi[2] / m;  // sin x1 of (35)
  if (!(s1 < T(1) && s1 > T(-1))) return sp;
  const T c1 = sqrt(T(1) - s1 * s1);  // cos x1 > 0 on (24)
  const T x1 = asin(s1);
  const T x2 = sp.xi[3] / (m * c1);                      // (36)
  const T x3 = (k.r * x1 - sp.xi[0]) / k.c;              // (33)
  const T x4 = (k.r * x2 - sp.xi[1]) / k.c;              // (34)
  const T lf4 = -m * x2 * x2 * s1 + m * (k.a * x4 + k.b * s1) * c1;
  sp.x = {x1, x2, x3, x4};
  sp.u_v = (sp.xi1_d4 - lf4) / (k.c * m * c1);  // (37) with v = xi1''''
  sp.valid = true;
  return sp;
}

/// What a reference may use (check_feasibility()).
template <typename T>
struct FeasibilityLimits {
  T max_abs_voltage_v{T(16)};    ///< the nominal |u| at most this [V]
  T max_abs_current_a{T(0)};     ///< the nominal |i| at most this [A]; <= 0: no current limit modelled
  T min_normal_force_n{T(0.08)};  ///< the nominal N of (16) at least this [N]
  T max_abs_theta1_rad{T(0.72)};  ///< the nominal |theta1| at most this [rad]
};

/// Why a reference is infeasible; flags combine.
enum FeasibilityFlags : std::uint8_t {
  kFeasible = 0,
  kNoUprightState = 1U << 0,  ///< somewhere |xi3_ref| >= br - cq: no state keeps the ball on top
  kVoltageTooHigh = 1U << 1,
  kCurrentTooHigh = 1U << 2,
  kNormalForceTooLow = 1U << 3,
  kTheta1TooLarge = 1U << 4,
  kNotFinite = 1U << 5,       ///< a non-finite value along the way
};

/// The nominal extremes along a reference, and what they exceed.
template <typename T>
struct FeasibilityReport {
  std::uint8_t flags{kFeasible};  ///< FeasibilityFlags
  T peak_abs_voltage_v{T(0)};
  T peak_voltage_time_s{T(0)};
  T peak_abs_current_a{T(0)};
  T peak_current_time_s{T(0)};
  T min_normal_force_n{T(0)};
  T min_normal_force_time_s{T(0)};
  T peak_abs_theta1_rad{T(0)};
  T peak_theta1_time_s{T(0)};
  T peak_abs_theta2_dot_rad_s{T(0)};  ///< for information
  [[nodiscard]] constexpr bool feasible() const { return flags == kFeasible; }
};

/// Evaluates the flat parametrisation along the reference, from the tick that
/// arms to where it becomes stationary (point_to_point: the end of the move;
/// sinusoid: the fade-in and one period after it, periodic from then on), on
/// `samples` equally spaced points per segment, ends included, and compares
/// the nominal voltage u_ref, current i = (u - K_m x4) / R_a of (17), normal
/// force N = m_b g cos x1 - m_b (r_w + r_b) x2^2 of (16) and |x1| with the
/// limits. The model is the controller's (that of the law). Thread mode.
template <typename T>
[[nodiscard]] FeasibilityReport<T> check_feasibility(const ReferenceSpec<T>& ref, const model::PlantParameters<T>& P,
                                                     const FeasibilityLimits<T>& limits, unsigned samples = 500) {
  using std::abs;
  using std::cos;
  using std::isfinite;
  FeasibilityReport<T> rep{};
  const Coefficients<T> k = model::coefficients(P);
  const T R = P.wheel_radius_m + P.ball_radius_m;
  // At rest on top before the start: x = [0 0 y0 0], u = 0, N = m_b g.
  rep.min_normal_force_n = P.ball_mass_kg * P.gravity_m_s2;
  if (ref.kind == ReferenceKind::kNone) return rep;
  const auto visit = [&](T t) {
    const Setpoint<T> sp = setpoint(k, flat_output(ref, t));
    if (!sp.valid) {
      rep.flags |= kNoUprightState;
      return;
    }
    const T u = sp.u_v;
    const T i = (u - P.motor_constant_n_m_per_a * sp.x[3]) / P.armature_resistance_ohm;
    const T N = P.ball_mass_kg * P.gravity_m_s2 * cos(sp.x[0]) - P.ball_mass_kg * R * sp.x[1] * sp.x[1];
    if (!isfinite(u) || !isfinite(i) || !isfinite(N)) {
      rep.flags |= kNotFinite;
      return;
    }
    if (abs(u) > rep.peak_abs_voltage_v) {
      rep.peak_abs_voltage_v = abs(u);
      rep.peak_voltage_time_s = t;
    }
    if (abs(i) > rep.peak_abs_current_a) {
      rep.peak_abs_current_a = abs(i);
      rep.peak_current_time_s = t;
    }
    if (N < rep.min_normal_force_n) {
      rep.min_normal_force_n = N;
      rep.min_normal_force_time_s = t;
    }
    if (abs(sp.x[0]) > rep.peak_abs_theta1_rad) {
      rep.peak_abs_theta1_rad = abs(sp.x[0]);
      rep.peak_theta1_time_s = t;
    }
    if (abs(sp.x[3]) > rep.peak_abs_theta2_dot_rad_s) rep.peak_abs_theta2_dot_rad_s = abs(sp.x[3]);
  };
  const unsigned n = samples < 2U ? 2U : samples;
  const auto segment = [&](T from, T length) {
    for (unsigned j = 0; j < n; ++j) visit(from + length * (T(j) / T(n - 1U)));
  };
  if (ref.kind == ReferenceKind::kPointToPoint) {
    segment(ref.start_s, ref.duration_s);
  } else {
    segment(ref.start_s, ref.ramp_s);
    segment(ref.start_s + ref.ramp_s, T(1) / ref.frequency_hz);
  }
  if (rep.peak_abs_voltage_v > limits.max_abs_voltage_v) rep.flags |= kVoltageTooHigh;
  if (limits.max_abs_current_a > T(0) && rep.peak_abs_current_a > limits.max_abs_current_a) {
    rep.flags |= kCurrentTooHigh;
  }
  if (rep.min_normal_force_n < limits.min_normal_force_n) rep.flags |= kNormalForceTooLow;
  if (rep.peak_abs_theta1_rad > limits.max_abs_theta1_rad) rep.flags |= kTheta1TooLarge;
  return rep;
}

}  // namespace ballwheel::control
