#pragma once
// Host-side linear design tools (Eigen, fixed-size: no heap either):
//  - the Jacobian linearization (A, B) of (19) at the upright equilibrium x = 0;
//  - Ackermann's formula, so that a plain linear state-feedback design
//    u = -K_lin x can be compared with the linearizing law;
//  - the closed-loop matrix of the chain of integrators and its eigenvalues.
// Not compiled into the board image.

#include <Eigen/Dense>
#include <complex>

#include "ballwheel/control/pole_placement.hpp"
#include "ballwheel/model/parameters.hpp"

namespace ballwheel::control {

using Matrix4d = Eigen::Matrix<double, 4, 4>;
using Vector4d = Eigen::Matrix<double, 4, 1>;

struct LinearModel {
  Matrix4d A;
  Vector4d B;
};

/// d(f + g u)/dx and g at x = 0, u = 0 (sin x1 ~ x1).
[[nodiscard]] inline LinearModel jacobian_linearization(const model::Coefficients<double>& k) {
  LinearModel m;
  m.A << 0, 1, 0, 0,  //
      k.b, 0, 0, k.a,  //
      0, 0, 0, 1,      //
      k.q, 0, 0, k.p;
  m.B << 0, k.c, 0, k.r;
  return m;
}

/// Companion matrix of the closed chain of integrators, A_c - B_c K.
[[nodiscard]] inline Matrix4d chain_closed_loop(const Gains<double>& K) {
  Matrix4d M = Matrix4d::Zero();
  M(0, 1) = M(1, 2) = M(2, 3) = 1.0;
  for (int j = 0; j < 4; ++j) M(3, j) = -K[static_cast<std::size_t>(j)];
  return M;
}

struct AckermannDesign {
  Eigen::Matrix<double, 1, 4> K = Eigen::Matrix<double, 1, 4>::Zero();
  PoleError error{PoleError::kNone};
  bool controllable{true};
  [[nodiscard]] bool ok() const { return error == PoleError::kNone && controllable; }
};

/// Ackermann's formula: K = [0 0 0 1] C^-1 phi(A), with C = [B AB A^2B A^3B] and
/// phi the desired characteristic polynomial. Rejects inadmissible poles and an
/// uncontrollable pair (C numerically singular).
[[nodiscard]] inline AckermannDesign ackermann(const LinearModel& m, const Poles<double>& poles) {
  AckermannDesign d;
  const GainDesign<double> phi = place_chain_of_integrators(poles);  // phi's coefficients
  d.error = phi.error;
  if (!phi.ok()) return d;
  Matrix4d C;
  C.col(0) = m.B;
  for (int i = 1; i < 4; ++i) C.col(i) = m.A * C.col(i - 1);
  const Eigen::FullPivLU<Matrix4d> lu(C);
  if (lu.rank() < 4) {
    d.controllable = false;
    return d;
  }
  const Matrix4d A2 = m.A * m.A;
  const Matrix4d A3 = A2 * m.A;
  const Matrix4d phiA = A3 * m.A + phi.gains[3] * A3 + phi.gains[2] * A2 + phi.gains[1] * m.A +
                        phi.gains[0] * Matrix4d::Identity();
  const Eigen::Matrix<double, 1, 4> en(0, 0, 0, 1);
  d.K = en * lu.solve(phiA);  // row vector: e_n^T C^-1 phi(A)
  return d;
}

}  // namespace ballwheel::control
