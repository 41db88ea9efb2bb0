#pragma once
// The loop's control laws, selected by LawConfig::kind (issue 13): an enum
// and a switch, no virtual call.
//   kLinearizing    the full-state-feedback linearizing law of Ho, Tu, Lin
//                   (the default): linearizing coordinates xi(x), (33)-(36);
//                   u = (v - L_f^4 h(x)) / (L_g L_f^3 h(x)), (37), with
//                   v = -K xi, (42); a guard at the edge of the domain (24),
//                   where L_g L_f^3 h = c(br-cq) cos x1 -> 0;
//   kPolePlacement  u = -K_x x on the Jacobian linearization at the top, K_x by
//   kLqr            pole placement (state_feedback.hpp: the poles of K) or by
//                   LQR (lqr.hpp, solved on the host): LawConfig::state_gains.
// Every kind: saturation of u to +-u_max (the amplifier's +-20 V) and 0 V on
// non-finite data. With a Setpoint (flat_reference.hpp) the law tracks it:
// v = xi1_ref'''' - K (xi - xi_ref), or u = u_ref - K_x (x - x_ref).
//
// Knows no hardware. Templates on the scalar type; pure, allocation-free,
// exception-free. evaluate() costs two sin/cos and ~30 flops (kLinearizing),
// ~10 flops (the linear kinds): a few microseconds at most on a Cortex-M4F,
// callable from the 1 kHz interrupt.

#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "ballwheel/control/state_feedback.hpp"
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

/// Which law the loop runs (the parameter controller.law; stable numbers).
enum class LawKind : std::uint8_t {
  kLinearizing = 0,    ///< (37), (42): the paper's law
  kPolePlacement = 1,  ///< u = -K_x x, K_x placing the poles of K on the Jacobian at x = 0
  kLqr = 2,            ///< u = -K_x x, K_x from the Riccati equation on the same Jacobian
};
inline constexpr std::uint8_t kLawKindCount = 3;

[[nodiscard]] constexpr const char* to_string(LawKind k) {
  switch (k) {
    case LawKind::kLinearizing: return "linearizing";
    case LawKind::kPolePlacement: return "pole_placement";
    case LawKind::kLqr: return "lqr";
  }
  return "unknown";
}

/// What the law tracks at one instant (flat_reference.hpp's setpoint()): the
/// reference in the linearizing coordinates with its feedforward, and the
/// state and input the flat parametrisation gives for it.
template <typename T>
struct Setpoint {
  Xi<T> xi{};         ///< xi_ref of (33)-(36), in xi's units
  T xi1_d4{};         ///< xi1_ref'''', v's feedforward (xi4's unit per s)
  State<T> x{};       ///< x_ref [rad, rad/s, rad, rad/s]
  T u_v{};            ///< u_ref [V]: (37) on the reference
  bool valid{false};  ///< false: no upright state has this reference (x and u are 0)
};

/// Configuration of the law. All of it may be float on the board.
template <typename T>
struct LawConfig {
  Coefficients<T> coefficients;  ///< of the controller's model of the plant
  Gains<T> gains;                ///< K of (42) (kLinearizing)
  LawKind kind{LawKind::kLinearizing};
  /// K_x of u = -K_x x (kPolePlacement, kLqr) [V/rad, V s/rad, V/rad, V s/rad].
  StateGains<T> state_gains{};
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
  kLawOutsideDomain = 1U << 1,  ///< kLinearizing: |x1| >= pi/2 or cos x1 <= min_cos_theta1: output 0 V
  kLawNonFinite = 1U << 2,      ///< a non-finite input or intermediate: output 0 V
};

template <typename T>
struct LawOutput {
  T voltage_v{T(0)};              ///< what to apply, |voltage_v| <= saturation_v, always finite
  T unsaturated_v{T(0)};          ///< (37) before saturation (0 when not evaluated)
  std::uint8_t flags{kLawOk};     ///< LawFlags
};

namespace detail {

/// evaluate()'s body; kTracking is a template parameter so that regulation
/// (the paper's (42), the default) carries no test of a setpoint.
template <bool kTracking, typename T>
[[nodiscard]] constexpr LawOutput<T> evaluate_law(const LawConfig<T>& cfg, const State<T>& x,
                                                  const Setpoint<T>* setpoint) {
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
  if constexpr (kTracking) {
    if (!setpoint->valid) {
      out.flags = kLawNonFinite;
      return out;
    }
  }
  T u{};
  switch (cfg.kind) {
    case LawKind::kLinearizing: {
      // cos alone would readmit |x1| > 3 pi/2 (cos comes back up after a turn).
      if (!(cos(x[0]) > cfg.min_cos_theta1) || !(abs(x[0]) < std::numbers::pi_v<T> / T(2))) {
        out.flags = kLawOutsideDomain;
        return out;
      }
      const Xi<T> xi = linearizing_coordinates(cfg.coefficients, x);
      T v{};
      if constexpr (!kTracking) {
        v = outer_loop(cfg.gains, xi);
      } else {
        const Xi<T> e{xi[0] - setpoint->xi[0], xi[1] - setpoint->xi[1], xi[2] - setpoint->xi[2],
                      xi[3] - setpoint->xi[3]};
        v = setpoint->xi1_d4 + outer_loop(cfg.gains, e);
      }
      u = (v - lf4h(cfg.coefficients, x)) / lglf3h(cfg.coefficients, x);
      break;
    }
    case LawKind::kPolePlacement:
    case LawKind::kLqr: {
      const StateGains<T>& K = cfg.state_gains;
      if constexpr (!kTracking) {
        u = -(K[0] * x[0] + K[1] * x[1] + K[2] * x[2] + K[3] * x[3]);
      } else {
        const State<T>& r = setpoint->x;
        u = setpoint->u_v - (K[0] * (x[0] - r[0]) + K[1] * (x[1] - r[1]) + K[2] * (x[2] - r[2]) +
                             K[3] * (x[3] - r[3]));
      }
      break;
    }
    default:  // not a LawKind (a corrupted configuration): the safe output
      out.flags = kLawNonFinite;
      return out;
  }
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

}  // namespace detail

/// The selected law with saturation (and, for kLinearizing, the domain
/// guard), regulating to x = 0 (the paper's (42)). x is the controller's
/// estimate of the state [rad, rad/s, rad, rad/s]. The output is always
/// finite: outside the domain or on non-finite data it is 0 V with a flag,
/// never a NaN.
template <typename T>
[[nodiscard]] constexpr LawOutput<T> evaluate(const LawConfig<T>& cfg, const State<T>& x) {
  return detail::evaluate_law<false>(cfg, x, static_cast<const Setpoint<T>*>(nullptr));
}

/// The same law tracking a setpoint (flat_reference.hpp's setpoint()):
/// v = xi1_ref'''' - K (xi - xi_ref), or u = u_ref - K_x (x - x_ref). A null
/// setpoint is regulation, as above; a setpoint without an upright state
/// (valid false) gives 0 V with kLawNonFinite.
template <typename T>
[[nodiscard]] constexpr LawOutput<T> evaluate(const LawConfig<T>& cfg, const State<T>& x,
                                              const Setpoint<T>* setpoint) {
  return setpoint == nullptr ? detail::evaluate_law<false>(cfg, x, setpoint)
                             : detail::evaluate_law<true>(cfg, x, setpoint);
}

}  // namespace ballwheel::control
