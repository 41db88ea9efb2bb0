#pragma once
// Linear state feedback u = -K_x x on the Jacobian linearization of (19) at
// the upright equilibrium x = 0 (issue 13, laws (b) and (c)):
//
//   x' = A x + B u,  A = [0 1 0 0; b 0 0 a; 0 0 0 1; q 0 0 p],  B = [0 c 0 r]^T
//
//   linearized_state_gains()  K_x of the paper's law (37), (42) linearized at
//       x = 0: u = -K_x x is the law's first-order term, and A - B K_x has the
//       poles that K of (42) gives the chain of integrators (38)-(41). It is
//       Ackermann's gain for (A, B) and those poles (control/linear_design.hpp
//       computes that one with Eigen; the tests compare the two), written in
//       closed form so that the board can derive it from K1..K4 and its model;
//   state_feedback_polynomial()  the coefficients of det(sI - (A - B K_x)),
//       for the board's check that a K_x it is given (LQR's) stabilizes its
//       model: the polynomial is monic of degree 4, so Routh-Hurwitz on it is
//       the same test as on s^4 + K4 s^3 + K3 s^2 + K2 s + K1 of (42).
//
// Units of K_x: [V/rad, V s/rad, V/rad, V s/rad] for [theta1, theta1_dot,
// theta2, theta2_dot].
//
// Knows no hardware. Templates on the scalar type; constexpr, no heap, no
// exceptions. Both functions are start-up or thread-mode work (a few dozen
// and about 300 flops); the law itself (linearizing_law.hpp's evaluate())
// costs four multiplications for these kinds.

#include <array>

#include "ballwheel/model/parameters.hpp"

namespace ballwheel::control {

/// K_x of u = -K_x x: [V/rad, V s/rad, V/rad, V s/rad].
template <typename T>
using StateGains = std::array<T, 4>;

/// The paper's law (37), (42) with gains K (of the chain of integrators),
/// linearized at x = 0. At x = 0: xi = [r x1 - c x3, r x2 - c x4, m x1, m x2]
/// (m = br - cq), L_f^4 h = m (a x4 + b x1), L_g L_f^3 h = c m, so
///   u = (-K xi - L_f^4 h) / (c m)
///     = -[(K1 r + K3 m + m b) / (c m), (K2 r + K4 m) / (c m), -K1 / m, -(K2 / m - a / c)] x.
/// For the paper's K and Table 1: [22.81, 1.1253, -0.4364, -0.2409].
template <typename T, typename G>
[[nodiscard]] constexpr StateGains<T> linearized_state_gains(const model::Coefficients<T>& k,
                                                             const std::array<G, 4>& K) {
  const T m = k.br_minus_cq();
  const T cm = k.c * m;
  return {(T(K[0]) * k.r + T(K[2]) * m + m * k.b) / cm, (T(K[1]) * k.r + T(K[3]) * m) / cm, -T(K[0]) / m,
          -(T(K[1]) / m - k.a / k.c)};
}

/// det(sI - (A - B K_x)) = s^4 + c[3] s^3 + c[2] s^2 + c[1] s + c[0], by the
/// Faddeev-LeVerrier recursion (M_1 = I, c_{n-k} = -tr(A_cl M_k) / k,
/// M_{k+1} = A_cl M_k + c_{n-k} I). Returned as [c0 c1 c2 c3], the order of K
/// in (42), so that firmware's gains_stable() (Routh-Hurwitz) applies to it.
template <typename T>
[[nodiscard]] constexpr std::array<T, 4> state_feedback_polynomial(const model::Coefficients<T>& k,
                                                                   const StateGains<T>& K) {
  using M4 = std::array<std::array<T, 4>, 4>;
  const std::array<T, 4> B{T(0), k.c, T(0), k.r};
  M4 A{{{T(0), T(1), T(0), T(0)}, {k.b, T(0), T(0), k.a}, {T(0), T(0), T(0), T(1)}, {k.q, T(0), T(0), k.p}}};
  for (std::size_t i = 0; i < 4; ++i) {
    for (std::size_t j = 0; j < 4; ++j) A[i][j] -= B[i] * K[j];
  }
  M4 Mk{};  // M_1 = I
  for (std::size_t i = 0; i < 4; ++i) Mk[i][i] = T(1);
  std::array<T, 4> c{};
  for (std::size_t step = 1; step <= 4; ++step) {
    M4 AM{};
    for (std::size_t i = 0; i < 4; ++i) {
      for (std::size_t j = 0; j < 4; ++j) {
        T sum = T(0);
        for (std::size_t l = 0; l < 4; ++l) sum += A[i][l] * Mk[l][j];
        AM[i][j] = sum;
      }
    }
    T trace = T(0);
    for (std::size_t i = 0; i < 4; ++i) trace += AM[i][i];
    const T ck = -trace / T(step);
    c[4 - step] = ck;  // the coefficient of s^(4 - step)
    Mk = AM;
    for (std::size_t i = 0; i < 4; ++i) Mk[i][i] += ck;
  }
  return c;
}

}  // namespace ballwheel::control
