#pragma once
// The full-state-feedback linearizing law of Ho, Tu, Lin:
//   linearizing coordinates xi(x), (33)-(36);
//   u = (v - L_f^4 h(x)) / (L_g L_f^3 h(x)), (37), with v = -K xi, (42);
//   saturation of u to +-u_max (the amplifier's +-20 V);
//   a guard at the edge of the domain (24), where L_g L_f^3 h = c(br-cq) cos x1 -> 0.
//
// Knows no hardware. Templates on the scalar type; pure, allocation-free,
// exception-free. evaluate() costs two sin/cos and ~30 flops: a few
// microseconds at most on a Cortex-M4F, callable from the 1 kHz interrupt.

#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"

namespace ballwheel::control {

using model::Coefficients;
using model::State;

/// Linearizing coordinates xi = [h, L_f h, L_f^2 h, L_f^3 h] of (33)-(36).
template <typename T>
using Xi = std::array<T, 4>;

/// Gains [K1 K2 K3 K4] of (42), in the units that make v = -K xi a rate of xi4.
template <typename T>
using Gains = std::array<T, 4>;

template <typename T, typename C>
[[nodiscard]] constexpr Xi<T> linearizing_coordinates(const Coefficients<C>& k, const State<T>& x) {
  using std::cos;
  using std::sin;
  const C m = k.br_minus_cq();
  return {k.r * x[0] - k.c * x[2],          // (33) xi1 = r x1 - c x3
          k.r * x[1] - k.c * x[3],          // (34) xi2 = r x2 - c x4
          m * sin(x[0]),                    // (35) xi3 = (br - cq) sin x1
          m * x[1] * cos(x[0])};            // (36) xi4 = (br - cq) x2 cos x1
}

/// L_f^4 h(x) = -(br-cq) x2^2 sin x1 + (br-cq)(a x4 + b sin x1) cos x1.
template <typename T, typename C>
[[nodiscard]] constexpr T lf4h(const Coefficients<C>& k, const State<T>& x) {
  using std::cos;
  using std::sin;
  const C m = k.br_minus_cq();
  const T s1 = sin(x[0]);
  return -m * x[1] * x[1] * s1 + m * (k.a * x[3] + k.b * s1) * cos(x[0]);
}

/// L_g L_f^3 h(x) = c (br - cq) cos x1.
template <typename T, typename C>
[[nodiscard]] constexpr T lglf3h(const Coefficients<C>& k, const State<T>& x) {
  using std::cos;
  return k.c * k.br_minus_cq() * cos(x[0]);
}

/// v = -K xi, (42).
template <typename T>
[[nodiscard]] constexpr T outer_loop(const Gains<T>& K, const Xi<T>& xi) {
  return -(K[0] * xi[0] + K[1] * xi[1] + K[2] * xi[2] + K[3] * xi[3]);
}

/// Configuration of the law. All of it may be float on the board.
template <typename T>
struct LawConfig {
  Coefficients<T> coefficients;  ///< of the controller's model of the plant
  Gains<T> gains;                ///< K of (42)
  T saturation_v{T(20)};         ///< |u| <= saturation_v (the paper's amplifier: 20 V)
  /// Domain guard: the law is evaluated only while |x1| < pi/2 and
  /// cos(x1) > min_cos_theta1, i.e. |x1| < acos(min_cos_theta1). Default
  /// cos(1.5 rad) = 0.0707: the division by L_g L_f^3 h is then at most ~14x its value at the top.
  T min_cos_theta1{T(0.0707372)};
};

/// Why the law's output is what it is; flags may combine.
enum LawFlags : std::uint8_t {
  kLawOk = 0,
  kLawSaturated = 1U << 0,      ///< |unsaturated| > saturation_v; output clipped
  kLawOutsideDomain = 1U << 1,  ///< |x1| >= pi/2 or cos x1 <= min_cos_theta1: output 0 V
  kLawNonFinite = 1U << 2,      ///< a non-finite input or intermediate: output 0 V
};

template <typename T>
struct LawOutput {
  T voltage_v{T(0)};              ///< what to apply, |voltage_v| <= saturation_v, always finite
  T unsaturated_v{T(0)};          ///< (37) before saturation (0 when not evaluated)
  std::uint8_t flags{kLawOk};     ///< LawFlags
};

/// The law (37) with (42), saturation and the domain guard. x is the controller's
/// estimate of the state [rad, rad/s, rad, rad/s]. The output is always finite:
/// outside the domain or on non-finite data it is 0 V with a flag, never a NaN.
template <typename T>
[[nodiscard]] constexpr LawOutput<T> evaluate(const LawConfig<T>& cfg, const State<T>& x) {
  using std::abs;
  using std::cos;
  using std::isfinite;
  LawOutput<T> out{};
  for (const T& xi : x) {
    if (!isfinite(xi)) {
      out.flags = kLawNonFinite;
      return out;
    }
  }
  // cos alone would readmit |x1| > 3 pi/2 (cos comes back up after a turn).
  if (!(cos(x[0]) > cfg.min_cos_theta1) || !(abs(x[0]) < std::numbers::pi_v<T> / T(2))) {
    out.flags = kLawOutsideDomain;
    return out;
  }
  const Xi<T> xi = linearizing_coordinates(cfg.coefficients, x);
  const T v = outer_loop(cfg.gains, xi);
  const T u = (v - lf4h(cfg.coefficients, x)) / lglf3h(cfg.coefficients, x);
  if (!isfinite(u)) {
    out.flags = kLawNonFinite;
    return out;
  }
  out.unsaturated_v = u;
  if (u > cfg.saturation_v) {
    out.voltage_v = cfg.saturation_v;
    out.flags = kLawSaturated;
  } else if (u < -cfg.saturation_v) {
    out.voltage_v = -cfg.saturation_v;
    out.flags = kLawSaturated;
  } else {
    out.voltage_v = u;
  }
  return out;
}

}  // namespace ballwheel::control
