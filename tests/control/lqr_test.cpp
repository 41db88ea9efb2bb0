// The LQR law's gains (control/lqr.hpp: the Hamiltonian's stable invariant
// subspace, Eigen) against independent solutions and identities:
//  - the Riccati residual A^T P + P A - P B R^-1 B^T P + Q is at rounding
//    level, P is symmetric positive definite, and A - B K_x is stable;
//  - P equals the Newton-Kleinman iteration's (a different algorithm: a
//    Lyapunov equation per step, solved here through the Kronecker product,
//    from the stabilizing pole-placement gain);
//  - K3 = -sqrt(q3 / R) in closed form: the wheel angle x3 has a zero column
//    in A, so the (3,3) entry of the Riccati equation is q3 - (B^T P)_3^2 / R = 0;
//  - Kalman's return-difference identity |1 + K_x (jwI - A)^-1 B|^2 =
//    1 + |Q^1/2 (jwI - A)^-1 B|^2 / R, which holds for the optimal gain only;
//  - the board's default controller.lqr.k_* are the solver's for the default
//    weights, and the board's Routh-Hurwitz check accepts them;
//  - bad weights and an undetectable Q are refused with their reason.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <complex>

#include "ballwheel/control/linear_design.hpp"
#include "ballwheel/control/lqr.hpp"
#include "ballwheel/control/state_feedback.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel_test/random.hpp"
#include "ballwheel_test/report.hpp"

namespace {

namespace control = ballwheel::control;
namespace model = ballwheel::model;
namespace fw = ballwheel::firmware;
namespace bt = ballwheel::test;
using control::Matrix4d;

Matrix4d diag(const control::LqrWeights& w) { return Eigen::Vector4d(w.q[0], w.q[1], w.q[2], w.q[3]).asDiagonal(); }

/// X with A^T X + X A = -C, by the Kronecker form (I (x) A^T + A^T (x) I) vec X = -vec C.
Matrix4d lyapunov(const Matrix4d& A, const Matrix4d& C) {
  using M16 = Eigen::Matrix<double, 16, 16>;
  M16 L = M16::Zero();
  const Matrix4d At = A.transpose();
  for (int i = 0; i < 4; ++i) {
    L.block<4, 4>(4 * i, 4 * i) += At;  // I (x) A^T
    for (int j = 0; j < 4; ++j) L.block<4, 4>(4 * i, 4 * j) += At(i, j) * Matrix4d::Identity();  // A^T (x) I
  }
  const Eigen::Matrix<double, 16, 1> c = Eigen::Map<const Eigen::Matrix<double, 16, 1>>(C.data());
  const Eigen::Matrix<double, 16, 1> x = L.fullPivLu().solve(-c);
  return Eigen::Map<const Matrix4d>(x.data());
}

/// Newton-Kleinman: from a stabilizing K, P_k solves (A - B K)^T P + P (A - B K) = -(Q + K^T R K),
/// then K = R^-1 B^T P_k; converges quadratically to the stabilizing solution.
Matrix4d kleinman(const control::LinearModel& m, const control::LqrWeights& w, Eigen::Matrix<double, 1, 4> K) {
  Matrix4d P = Matrix4d::Zero();
  for (int it = 0; it < 60; ++it) {
    const Matrix4d Acl = m.A - m.B * K;
    const Matrix4d next = lyapunov(Acl, diag(w) + K.transpose() * w.r * K);
    K = m.B.transpose() * next / w.r;
    const double change = (next - P).norm();
    P = next;
    if (change <= 1e-15 * P.norm()) break;
  }
  return 0.5 * (P + P.transpose());
}

control::LqrWeights random_weights(bt::Sampler& s) {
  control::LqrWeights w;
  w.q = {std::exp(s.uniform(-3, 5)), s.uniform(0, 1) < 0.3 ? 0.0 : std::exp(s.uniform(-5, 2)),
         std::exp(s.uniform(-3, 4)), s.uniform(0, 1) < 0.3 ? 0.0 : std::exp(s.uniform(-5, 2))};
  w.r = std::exp(s.uniform(-6, 3));
  return w;
}

// Residual relative to the size of its terms (|Q| + 2 |A| |P| + |P B|^2 / R);
// the eigenvector method loses a few digits to the conditioning of U (measured
// worst recorded): 1e-9.
TEST(Lqr, SolvesTheRiccatiEquationWithAStabilizingGain) {
  bt::Sampler s(140);
  double worst_res = 0.0;
  double worst_p = 0.0;
  for (int i = 0; i < 120; ++i) {
    const model::Coefficients<double> k = model::coefficients(i < 60 ? model::table1<double>() : s.parameters(2.0));
    const control::LinearModel m = control::jacobian_linearization(k);
    const control::LqrWeights w = i == 0 ? control::LqrWeights{} : random_weights(s);
    const control::LqrDesign d = control::lqr(m, w);
    ASSERT_TRUE(d.ok()) << "set " << i << ": " << control::to_string(d.error);
    const double scale = diag(w).norm() + 2.0 * m.A.norm() * d.P.norm() + (d.P * m.B).squaredNorm() / w.r;
    const double res = control::riccati_residual(m, d.P, w).norm() / scale;
    EXPECT_LT(res, 1e-9) << "set " << i;
    worst_res = std::max(worst_res, res);
    // P symmetric positive definite (Q weighs theta1 and theta2: every mode observable).
    EXPECT_LT((d.P - d.P.transpose()).norm(), 1e-12 * d.P.norm());
    const Eigen::SelfAdjointEigenSolver<Matrix4d> pe(d.P);
    EXPECT_GT(pe.eigenvalues().minCoeff(), 0.0) << "set " << i;
    // The closed loop A - B K_x is stable, by an eigen-solver of its own.
    const Eigen::Matrix<double, 1, 4> K(d.K[0], d.K[1], d.K[2], d.K[3]);
    const Eigen::EigenSolver<Matrix4d> cl(m.A - m.B * K, false);
    for (int j = 0; j < 4; ++j) EXPECT_LT(cl.eigenvalues()[j].real(), 0.0) << "set " << i;
    // Newton-Kleinman from the pole-placement gain of the paper's poles.
    const control::StateGains<double> k0 =
        control::linearized_state_gains(k, control::Gains<double>{2019.25, 808.5, 215.25, 6});
    const Matrix4d Pk = kleinman(m, w, Eigen::Matrix<double, 1, 4>(k0[0], k0[1], k0[2], k0[3]));
    const double dp = (Pk - d.P).norm() / Pk.norm();
    EXPECT_LT(dp, 1e-8) << "set " << i;
    worst_p = std::max(worst_p, dp);
  }
  RecordProperty("worst_relative_residual", bt::sci(worst_res));
  RecordProperty("worst_relative_difference_to_kleinman", bt::sci(worst_p));
}

TEST(Lqr, WheelAngleGainHasItsClosedForm) {
  bt::Sampler s(141);
  for (int i = 0; i < 100; ++i) {
    const model::Coefficients<double> k = model::coefficients(i < 50 ? model::table1<double>() : s.parameters(2.0));
    const control::LqrWeights w = i == 0 ? control::LqrWeights{} : random_weights(s);
    const control::LqrDesign d = control::lqr(control::jacobian_linearization(k), w);
    ASSERT_TRUE(d.ok());
    // The sign: K3 < 0 (the wheel's angle is fed back with u = -K_x x, and c, r > 0).
    const double want = -std::sqrt(w.q[2] / w.r);
    EXPECT_NEAR(d.K[2], want, 1e-9 * std::abs(want)) << "set " << i;
  }
}

TEST(Lqr, SatisfiesKalmansReturnDifferenceIdentity) {
  bt::Sampler s(142);
  for (int i = 0; i < 40; ++i) {
    const model::Coefficients<double> k = model::coefficients(model::table1<double>());
    const control::LinearModel m = control::jacobian_linearization(k);
    const control::LqrWeights w = i == 0 ? control::LqrWeights{} : random_weights(s);
    const control::LqrDesign d = control::lqr(m, w);
    ASSERT_TRUE(d.ok());
    const Eigen::Matrix<std::complex<double>, 1, 4> K(d.K[0], d.K[1], d.K[2], d.K[3]);
    for (const double omega : {0.3, 1.0, 3.0, 9.0, 30.0, 100.0}) {  // not 0: A is singular (x3's integrator)
      const Eigen::Matrix4cd M = std::complex<double>(0, omega) * Eigen::Matrix4cd::Identity() - m.A.cast<std::complex<double>>();
      const Eigen::Vector4cd G = M.fullPivLu().solve(m.B.cast<std::complex<double>>());
      const double lhs = std::norm(1.0 + (K * G)(0));
      double rhs = 1.0;
      for (int j = 0; j < 4; ++j) rhs += w.q[static_cast<std::size_t>(j)] * std::norm(G(j)) / w.r;
      EXPECT_NEAR(lhs, rhs, 1e-8 * rhs) << "set " << i << " omega " << omega;
    }
  }
}

// The board's defaults (firmware/parameters.hpp) are the solver's solution
// for the default weights on Table 1: the digits there are checked here.
TEST(Lqr, BoardDefaultGainsAreTheSolversForTheDefaultWeights) {
  const model::Coefficients<double> k = model::coefficients(model::table1<double>());
  const control::LqrDesign d = control::lqr(control::jacobian_linearization(k), control::LqrWeights{});
  ASSERT_TRUE(d.ok());
  const fw::LoopSettings<double> defaults{};
  for (std::size_t j = 0; j < 4; ++j) {
    EXPECT_NEAR(defaults.lqr_gains[j], d.K[j], 1e-12 * std::abs(d.K[j])) << j;
    EXPECT_EQ(static_cast<float>(defaults.lqr_gains[j]), static_cast<float>(d.K[j])) << j;
  }
  // The closed-loop poles the header states: -5.65 +- 4.90j, -9.08 +- 0.69j.
  int found = 0;
  for (const auto& p : d.closed_loop_poles) {
    if (std::abs(std::abs(p.imag()) - 4.90) < 0.005) {
      EXPECT_NEAR(p.real(), -5.65, 0.005);
      ++found;
    } else {
      EXPECT_NEAR(p.real(), -9.08, 0.005);
      EXPECT_NEAR(std::abs(p.imag()), 0.69, 0.005);
    }
  }
  EXPECT_EQ(found, 2);
  // The board's check (Routh-Hurwitz on det(sI - (A - B K_x)), in float) accepts them and refuses -K_x.
  const fw::LoopSettings<float> f{};
  const model::Coefficients<float> kf = model::coefficients(f.model);
  EXPECT_TRUE(fw::gains_stable(control::state_feedback_polynomial(kf, f.lqr_gains)));
  const control::StateGains<float> neg{-f.lqr_gains[0], -f.lqr_gains[1], -f.lqr_gains[2], -f.lqr_gains[3]};
  EXPECT_FALSE(fw::gains_stable(control::state_feedback_polynomial(kf, neg)));
}

TEST(Lqr, RefusesBadWeightsAndAnUndetectableCost) {
  const control::LinearModel m = control::jacobian_linearization(model::coefficients(model::table1<double>()));
  control::LqrWeights w;
  w.r = 0.0;
  EXPECT_EQ(control::lqr(m, w).error, control::LqrError::kBadWeights);
  w = {};
  w.q[1] = -1.0;
  EXPECT_EQ(control::lqr(m, w).error, control::LqrError::kBadWeights);
  w = {};
  w.q[0] = std::nan("");
  EXPECT_EQ(control::lqr(m, w).error, control::LqrError::kBadWeights);
  // No weight on the wheel's angle: its integrator mode (eigenvalue 0 of A) is
  // not seen by the cost, and H has a pair of eigenvalues at 0.
  w = {};
  w.q = {1.0, 1.0, 0.0, 1.0};
  EXPECT_EQ(control::lqr(m, w).error, control::LqrError::kImaginaryAxis);
  EXPECT_FALSE(control::lqr(m, w).ok());
}

}  // namespace
