#pragma once
// Physical parameters of the ball and wheel (Ho, Tu, Lin, Table 1) and the
// coefficients a, b, c, p, q, r of the state-space form (19) computed from them.
//
// Everything here is constexpr, allocation-free and exception-free: callable at
// compile time, at start-up on the board, or from the 1 kHz interrupt.

namespace ballwheel::model {

/// Standard gravity used throughout (the paper does not state its value).
inline constexpr double kStandardGravity_m_s2 = 9.81;

/// Plant parameters in SI units. Defaults are Table 1 of the paper.
template <typename T>
struct PlantParameters {
  T wheel_inertia_kg_m2{static_cast<T>(1.71e-3)};       ///< I_w
  T wheel_radius_m{static_cast<T>(0.075)};              ///< r_w
  T ball_mass_kg{static_cast<T>(0.042)};                ///< m_b
  T ball_radius_m{static_cast<T>(0.011)};               ///< r_b
  T armature_resistance_ohm{static_cast<T>(0.6558)};    ///< R_a
  T motor_constant_n_m_per_a{static_cast<T>(0.0662)};   ///< K_m (also V s/rad)
  T gravity_m_s2{static_cast<T>(kStandardGravity_m_s2)};  ///< g

  /// The same parameters in another scalar type (double -> float for the board,
  /// or into an automatic-differentiation type in the tests).
  template <typename U>
  [[nodiscard]] constexpr PlantParameters<U> cast() const {
    return {U(wheel_inertia_kg_m2), U(wheel_radius_m),         U(ball_mass_kg),
            U(ball_radius_m),       U(armature_resistance_ohm), U(motor_constant_n_m_per_a),
            U(gravity_m_s2)};
  }
};

/// Table 1 of the paper.
template <typename T>
[[nodiscard]] constexpr PlantParameters<T> table1() {
  return PlantParameters<T>{};
}

/// Coefficients of (19): x2' = a x4 + b sin x1 + c u,  x4' = p x4 + q sin x1 + r u.
/// Units: a, p [1/s]; b, q [1/s^2]; c, r [rad/(V s^2)].
template <typename T>
struct Coefficients {
  T a, b, c, p, q, r;

  template <typename U>
  [[nodiscard]] constexpr Coefficients<U> cast() const {
    return {U(a), U(b), U(c), U(p), U(q), U(r)};
  }
  /// br - cq, the factor that appears in (35), (36) and L_g L_f^3 h.
  [[nodiscard]] constexpr T br_minus_cq() const { return b * r - c * q; }
};

/// The coefficients of (19) from the physical parameters, as the paper defines
/// them below (19). Never typed in: change a parameter, and they follow.
template <typename T>
[[nodiscard]] constexpr Coefficients<T> coefficients(const PlantParameters<T>& P) {
  const T Iw = P.wheel_inertia_kg_m2;
  const T rw = P.wheel_radius_m;
  const T mb = P.ball_mass_kg;
  const T rb = P.ball_radius_m;
  const T Ra = P.armature_resistance_ohm;
  const T Km = P.motor_constant_n_m_per_a;
  const T g = P.gravity_m_s2;
  const T D = T(7) * Iw + T(2) * rw * rw * mb;  // 7 I_w + 2 r_w^2 m_b
  const T R = rb + rw;                          // r_b + r_w
  Coefficients<T> k{};
  k.a = -T(2) * rw * Km * Km / (Ra * D * R);
  k.b = g * (T(5) * Iw + T(2) * rw * rw * mb) / (D * R);
  k.c = T(2) * rw * Km / (Ra * D * R);
  k.p = -T(7) * Km * Km / (Ra * D);
  k.q = T(2) * g * rw * mb / D;
  k.r = T(7) * Km / (Ra * D);
  return k;
}

}  // namespace ballwheel::model
