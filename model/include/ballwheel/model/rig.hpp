#pragma once
// What the paper's reduced model (14)-(17) leaves out and a rig has:
//  - armature inductance L_a: the current becomes a state, L_a di/dt = u - R_a i - K_m theta2_dot,
//    and the motor's torque is K_m i (the paper neglects L_a: "the electrical time constant ...
//    is usually much smaller than the mechanical time constant", (17));
//  - friction on the wheel (bearings, brushes): a Coulomb torque T_c and a viscous one b theta2_dot
//    (the paper: "the value of the viscous friction coefficient is negligible");
//  - the ball's rolling resistance: a moment delta N against the ball's spin relative to the wheel.
//
// Dry friction's sign(v) is smoothed to tanh(v / v_s): a Lipschitz right-hand side that an explicit
// integrator steps through without events; below |v| ~ v_s it creeps instead of sticking (a torque
// tau < T_c on a resting wheel drives it at v_s atanh(tau / T_c)).
//
// Every effect is off at its default (zero); with all of them off plant.hpp alone is the plant.
// Templates on the scalar type, pure, allocation-free and exception-free (one tanh each), like
// plant.hpp.

#include <array>
#include <cmath>

#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"

namespace ballwheel::model {

/// The rig's effects beyond Table 1, SI units; all off (zero) by default.
template <typename T>
struct RigParameters {
  T armature_inductance_h{0};          ///< L_a [H]; 0: the reduced motor model (17)
  T wheel_coulomb_friction_n_m{0};     ///< T_c [N m], dry friction torque on the wheel
  T wheel_viscous_friction_n_m_s{0};   ///< b [N m s/rad], viscous friction torque b theta2_dot
  T ball_rolling_resistance_m{0};      ///< delta [m]: rolling-resistance moment delta N on the ball
  T friction_smoothing_rad_s{T(0.01)}; ///< v_s [rad/s] of tanh(v / v_s), for T_c and delta

  [[nodiscard]] constexpr bool has_inductance() const { return armature_inductance_h > T(0); }
  [[nodiscard]] constexpr bool has_wheel_friction() const {
    return wheel_coulomb_friction_n_m > T(0) || wheel_viscous_friction_n_m_s > T(0);
  }
  [[nodiscard]] constexpr bool has_rolling_resistance() const { return ball_rolling_resistance_m > T(0); }
  [[nodiscard]] constexpr bool any() const {
    return has_inductance() || has_wheel_friction() || has_rolling_resistance();
  }
};

/// sign(v) smoothed: tanh(v / v_s), within 1e-3 of sign(v) for |v| > 3.8 v_s.
template <typename T>
[[nodiscard]] T smooth_sign(const T& v, const T& v_s) {
  using std::tanh;
  return tanh(v / v_s);
}

/// Friction torque on the wheel [N m], opposing theta2_dot:
/// T_c tanh(theta2_dot / v_s) + b theta2_dot. Its power T_f theta2_dot is >= 0 (dissipated).
template <typename T>
[[nodiscard]] T wheel_friction_torque_n_m(const RigParameters<T>& R, const T& theta2_dot_rad_s) {
  return R.wheel_coulomb_friction_n_m * smooth_sign(theta2_dot_rad_s, R.friction_smoothing_rad_s) +
         R.wheel_viscous_friction_n_m_s * theta2_dot_rad_s;
}

/// The ball's spin relative to the wheel [rad/s], rolling without slipping:
/// (r_w + r_b)(theta1_dot - theta2_dot) / r_b. (From (7), with the ball's
/// angular velocity ((r_w + r_b) theta1_dot - r_w theta2_dot) / r_b counterclockwise.)
template <typename T>
[[nodiscard]] constexpr T ball_relative_spin_rad_s(const PlantParameters<T>& P, const T& theta1_dot_rad_s,
                                                   const T& theta2_dot_rad_s) {
  return (P.wheel_radius_m + P.ball_radius_m) * (theta1_dot_rad_s - theta2_dot_rad_s) / P.ball_radius_m;
}

/// Generalized forces of (1) beyond the motor's torque [N m]: Q = [Q1 (theta1), Q2 (theta2)].
template <typename T>
struct GeneralizedForces {
  T theta1_n_m{0};
  T theta2_n_m{0};
};

/// Rolling resistance: the moment M = delta N tanh(spin / v_s) acts on the ball against its
/// relative spin and, reacting, on the wheel. Virtual work M (d spin) gives
/// Q1 = -M (r_w + r_b) / r_b and Q2 = +M (r_w + r_b) / r_b; its power -(Q1 theta1_dot + Q2
/// theta2_dot) = M spin >= 0. N is (16), taken as 0 where negative (the ball has left).
template <typename T>
[[nodiscard]] GeneralizedForces<T> rolling_resistance_forces(const PlantParameters<T>& P, const RigParameters<T>& R,
                                                             const T& normal_force_n, const T& theta1_dot_rad_s,
                                                             const T& theta2_dot_rad_s) {
  const T k = (P.wheel_radius_m + P.ball_radius_m) / P.ball_radius_m;
  const T n = normal_force_n > T(0) ? normal_force_n : T(0);
  const T spin = k * (theta1_dot_rad_s - theta2_dot_rad_s);
  const T m = R.ball_rolling_resistance_m * n * smooth_sign(spin, R.friction_smoothing_rad_s);
  return {-m * k, m * k};
}

/// Accelerations [theta1_ddot, theta2_ddot] from (1) with the torque tau on the wheel and the
/// generalized forces Q: (14) becomes 7 (r_b + r_w) th1'' - 2 r_w th2'' - 5 g sin th1 =
/// 5 Q1 / (m_b (r_w + r_b)) ((14) is the theta1 equation of (1) times 5 / (m_b (r_w + r_b))), and
/// (15) has tau + Q2 on its right. With Q = 0 this is euler_lagrange_accelerations(P, th1, tau).
template <typename T>
[[nodiscard]] constexpr std::array<T, 2> euler_lagrange_accelerations(const PlantParameters<T>& P,
                                                                      const T& theta1_rad, const T& tau_n_m,
                                                                      const GeneralizedForces<T>& Q) {
  using std::sin;
  const T rw = P.wheel_radius_m;
  const T rb = P.ball_radius_m;
  const T mb = P.ball_mass_kg;
  const T m11 = T(7) * (rb + rw);
  const T m12 = -T(2) * rw;
  const T f1 = T(5) * P.gravity_m_s2 * sin(theta1_rad) + T(5) * Q.theta1_n_m / (mb * (rw + rb));
  const T m21 = -T(2) / T(5) * mb * rw * (rw + rb);
  const T m22 = P.wheel_inertia_kg_m2 + T(2) / T(5) * rw * rw * mb;
  const T f2 = tau_n_m + Q.theta2_n_m;
  const T det = m11 * m22 - m12 * m21;
  return {(f1 * m22 - m12 * f2) / det, (m11 * f2 - m21 * f1) / det};
}

/// The wheel alone (the ball removed): I_w theta2_ddot = tau [rad/s^2].
template <typename T>
[[nodiscard]] constexpr T wheel_alone_acceleration(const PlantParameters<T>& P, const T& tau_n_m) {
  return tau_n_m / P.wheel_inertia_kg_m2;
}

/// The armature's current rate [A/s] for a terminal voltage u [V]:
/// L_a di/dt = u - R_a i - K_m theta2_dot. Needs L_a > 0.
template <typename T>
[[nodiscard]] constexpr T armature_current_rate_a_s(const PlantParameters<T>& P, const T& inductance_h,
                                                    const T& terminal_v, const T& current_a,
                                                    const T& theta2_dot_rad_s) {
  return (terminal_v - P.armature_resistance_ohm * current_a - P.motor_constant_n_m_per_a * theta2_dot_rad_s) /
         inductance_h;
}

/// The motor's torque [N m] from its current: K_m i ((17) is this with i = (u - K_m theta2_dot) / R_a).
template <typename T>
[[nodiscard]] constexpr T motor_torque_from_current_n_m(const PlantParameters<T>& P, const T& current_a) {
  return P.motor_constant_n_m_per_a * current_a;
}

}  // namespace ballwheel::model
