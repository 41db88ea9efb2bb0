#pragma once
// The ball-and-wheel plant in its two forms:
//  - the state-space form (19), x' = f(x) + g(x) u, used by the controller;
//  - the Euler-Lagrange form (14)-(15) with the reduced motor model (17),
//    used to cross-check (19) and by the simulator when plant parameters
//    differ from the controller's.
// and the normal force (16) that keeps the ball on the wheel.
//
// State (18): x = [theta1, theta1_dot, theta2, theta2_dot] in [rad, rad/s, rad, rad/s].
// theta1: ball position angle from the vertical; theta2: wheel angle; counter-
// clockwise positive (Fig. 4). u: motor voltage [V].
//
// All functions are templates on the scalar type, pure, allocation-free and
// exception-free (a few dozen flops each): safe in the 1 kHz interrupt.

#include <array>
#include <cmath>

#include "ballwheel/model/parameters.hpp"

namespace ballwheel::model {

template <typename T>
using State = std::array<T, 4>;

/// Indices into State, named as in (18).
enum StateIndex : unsigned { kTheta1 = 0, kTheta1Dot = 1, kTheta2 = 2, kTheta2Dot = 3 };

/// Drift vector field f(x) of (19).
template <typename T, typename C>
[[nodiscard]] constexpr State<T> drift(const Coefficients<C>& k, const State<T>& x) {
  using std::sin;
  const T s1 = sin(x[kTheta1]);
  return {x[kTheta1Dot], k.a * x[kTheta2Dot] + k.b * s1, x[kTheta2Dot],
          k.p * x[kTheta2Dot] + k.q * s1};
}

/// Input vector field g(x) of (19) (constant).
template <typename T, typename C>
[[nodiscard]] constexpr State<T> input_field(const Coefficients<C>& k, const State<T>& /*x*/) {
  return {T(0), T(k.c), T(0), T(k.r)};
}

/// x' = f(x) + g(x) u of (19); u in volts.
template <typename T, typename C>
[[nodiscard]] constexpr State<T> state_derivative(const Coefficients<C>& k, const State<T>& x,
                                                  const T& u_v) {
  State<T> dx = drift(k, x);
  dx[kTheta1Dot] += k.c * u_v;
  dx[kTheta2Dot] += k.r * u_v;
  return dx;
}

/// Motor torque on the wheel [N m] from the reduced DC-motor model (17).
template <typename T>
[[nodiscard]] constexpr T motor_torque_n_m(const PlantParameters<T>& P, const T& u_v,
                                           const T& theta2_dot_rad_s) {
  const T Km = P.motor_constant_n_m_per_a;
  const T Ra = P.armature_resistance_ohm;
  return Km / Ra * u_v - Km * Km / Ra * theta2_dot_rad_s;
}

/// Accelerations [theta1_ddot, theta2_ddot] in rad/s^2 from the Euler-Lagrange
/// equations (14) and (15), solved as a 2x2 linear system for the torque tau [N m].
template <typename T>
[[nodiscard]] constexpr std::array<T, 2> euler_lagrange_accelerations(const PlantParameters<T>& P,
                                                                      const T& theta1_rad,
                                                                      const T& tau_n_m) {
  using std::sin;
  const T rw = P.wheel_radius_m;
  const T rb = P.ball_radius_m;
  const T mb = P.ball_mass_kg;
  // (14): m11 th1'' + m12 th2'' = 5 g sin th1
  const T m11 = T(7) * (rb + rw);
  const T m12 = -T(2) * rw;
  const T f1 = T(5) * P.gravity_m_s2 * sin(theta1_rad);
  // (15): m21 th1'' + m22 th2'' = tau
  const T m21 = -T(2) / T(5) * mb * rw * (rw + rb);
  const T m22 = P.wheel_inertia_kg_m2 + T(2) / T(5) * rw * rw * mb;
  const T det = m11 * m22 - m12 * m21;  // > 0 for positive parameters
  return {(f1 * m22 - m12 * tau_n_m) / det, (m11 * tau_n_m - m21 * f1) / det};
}

/// x' from (14), (15) and (17): the physical form of the same plant.
template <typename T>
[[nodiscard]] constexpr State<T> euler_lagrange_derivative(const PlantParameters<T>& P,
                                                           const State<T>& x, const T& u_v) {
  const T tau = motor_torque_n_m(P, u_v, x[kTheta2Dot]);
  const auto acc = euler_lagrange_accelerations(P, x[kTheta1], tau);
  return {x[kTheta1Dot], acc[0], x[kTheta2Dot], acc[1]};
}

/// Normal force of the wheel on the ball [N], (16):
/// N = m_b g cos th1 - m_b (r_w + r_b) th1_dot^2. The ball stays on while N > 0.
template <typename T>
[[nodiscard]] constexpr T normal_force_n(const PlantParameters<T>& P, const T& theta1_rad,
                                         const T& theta1_dot_rad_s) {
  using std::cos;
  const T mb = P.ball_mass_kg;
  return mb * P.gravity_m_s2 * cos(theta1_rad) -
         mb * (P.wheel_radius_m + P.ball_radius_m) * theta1_dot_rad_s * theta1_dot_rad_s;
}

}  // namespace ballwheel::model
