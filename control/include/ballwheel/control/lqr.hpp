#pragma once
// LQR on the Jacobian linearization at the top (issue 13, law (c)), on the
// host: minimise J = integral of x^T Q x + R u^2 dt for x' = A x + B u
// (linear_design.hpp's jacobian_linearization()). The gain is
//   K_x = R^-1 B^T P,   P >= 0 the stabilizing solution of the continuous
//   algebraic Riccati equation  A^T P + P A - P B R^-1 B^T P + Q = 0.
//
// Solved from the Hamiltonian H = [A, -B R^-1 B^T; -Q, -A^T]: its eigenvalues
// come in pairs +-lambda; the eigenvectors [U; V] of the four with Re < 0 span
// the stable invariant subspace, and P = V U^-1 (Eigen's ComplexEigenSolver;
// the imaginary part, zero in exact arithmetic, is dropped and P symmetrised).
// That needs no eigenvalue of H on the imaginary axis: (A, B) stabilizable,
// which (19) is, and (A, Q^1/2) detectable. tests/control checks P against an
// independent Newton-Kleinman iteration, the residual of the equation, the
// closed-form K3 = -sqrt(q3 / R) (x3 has a zero column in A), Kalman's
// return-difference identity and the closed loop's eigenvalues.
//
// Host only (Eigen, fixed-size: no heap either). The board gets K_x through
// the parameter table (controller.lqr.k_*).

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <array>
#include <cmath>
#include <complex>

#include "ballwheel/control/linear_design.hpp"
#include "ballwheel/control/state_feedback.hpp"

namespace ballwheel::control {

/// The weights: Q = diag(q) [1/rad^2, s^2/rad^2, 1/rad^2, s^2/rad^2], R [1/V^2].
struct LqrWeights {
  std::array<double, 4> q{1.0, 0.0, 1.0, 0.0};
  double r = 1.0;
};

enum class LqrError {
  kNone,
  kBadWeights,          ///< a q_i < 0, R <= 0, or a non-finite weight
  kImaginaryAxis,       ///< H has eigenvalues on the imaginary axis: (A, Q^1/2) not detectable
  kSingularSubspace,    ///< U of the stable subspace is singular (numerically)
  kNotStabilizing,      ///< A - B K_x is not stable (should not happen when the above pass)
};

[[nodiscard]] constexpr const char* to_string(LqrError e) {
  switch (e) {
    case LqrError::kNone: return "ok";
    case LqrError::kBadWeights: return "the weights must be finite, q_i >= 0 and R > 0";
    case LqrError::kImaginaryAxis:
      return "the Hamiltonian has eigenvalues on the imaginary axis: Q must weigh a mode that shows every "
             "unstable or marginal mode of the model (e.g. q_theta2 > 0 for the wheel's angle)";
    case LqrError::kSingularSubspace: return "the stable invariant subspace is singular";
    case LqrError::kNotStabilizing: return "the gain does not stabilize the model";
  }
  return "unknown";
}

struct LqrDesign {
  StateGains<double> K{};          ///< K_x of u = -K_x x [V/rad, V s/rad, V/rad, V s/rad]
  Matrix4d P = Matrix4d::Zero();   ///< the stabilizing Riccati solution
  std::array<std::complex<double>, 4> closed_loop_poles{};  ///< eigenvalues of A - B K_x [1/s]
  LqrError error{LqrError::kNone};
  [[nodiscard]] bool ok() const { return error == LqrError::kNone; }
};

/// The residual A^T P + P A - P B R^-1 B^T P + Q of the Riccati equation.
[[nodiscard]] inline Matrix4d riccati_residual(const LinearModel& m, const Matrix4d& P, const LqrWeights& w) {
  const Matrix4d Q = Eigen::Vector4d(w.q[0], w.q[1], w.q[2], w.q[3]).asDiagonal();
  return m.A.transpose() * P + P * m.A - P * m.B * m.B.transpose() * P / w.r + Q;
}

[[nodiscard]] inline LqrDesign lqr(const LinearModel& m, const LqrWeights& w) {
  LqrDesign d;
  for (const double qi : w.q) {
    if (!std::isfinite(qi) || qi < 0.0) d.error = LqrError::kBadWeights;
  }
  if (!std::isfinite(w.r) || !(w.r > 0.0)) d.error = LqrError::kBadWeights;
  if (!d.ok()) return d;
  using Matrix8d = Eigen::Matrix<double, 8, 8>;
  Matrix8d H;
  const Matrix4d Q = Eigen::Vector4d(w.q[0], w.q[1], w.q[2], w.q[3]).asDiagonal();
  H.topLeftCorner<4, 4>() = m.A;
  H.topRightCorner<4, 4>() = -m.B * m.B.transpose() / w.r;
  H.bottomLeftCorner<4, 4>() = -Q;
  H.bottomRightCorner<4, 4>() = -m.A.transpose();
  const Eigen::ComplexEigenSolver<Matrix8d> eig(H, true);
  if (eig.info() != Eigen::Success) {
    d.error = LqrError::kSingularSubspace;
    return d;
  }
  // The four eigenvalues with Re < 0; none may sit on the axis.
  const double scale = H.cwiseAbs().maxCoeff();
  Eigen::Matrix<std::complex<double>, 8, 4> stable;
  int n = 0;
  for (int i = 0; i < 8; ++i) {
    const double re = eig.eigenvalues()[i].real();
    if (std::fabs(re) <= 1e-9 * scale) {
      d.error = LqrError::kImaginaryAxis;
      return d;
    }
    if (re < 0.0 && n < 4) stable.col(n++) = eig.eigenvectors().col(i);
  }
  if (n != 4) {
    d.error = LqrError::kImaginaryAxis;
    return d;
  }
  const Eigen::Matrix4cd U = stable.topRows<4>();
  const Eigen::Matrix4cd V = stable.bottomRows<4>();
  const Eigen::FullPivLU<Eigen::Matrix4cd> lu(U);
  if (lu.rank() < 4) {
    d.error = LqrError::kSingularSubspace;
    return d;
  }
  const Eigen::Matrix4cd Pc = V * lu.inverse();  // P = V U^-1
  const Matrix4d Pr = Pc.real();
  d.P = 0.5 * (Pr + Pr.transpose());
  const Eigen::Matrix<double, 1, 4> K = m.B.transpose() * d.P / w.r;
  for (int i = 0; i < 4; ++i) d.K[static_cast<std::size_t>(i)] = K(0, i);
  const Matrix4d Acl = m.A - m.B * K;
  const Eigen::EigenSolver<Matrix4d> cl(Acl, false);
  for (int i = 0; i < 4; ++i) {
    d.closed_loop_poles[static_cast<std::size_t>(i)] = cl.eigenvalues()[i];
    if (!(cl.eigenvalues()[i].real() < 0.0)) d.error = LqrError::kNotStabilizing;
  }
  return d;
}

}  // namespace ballwheel::control
