// The selectable laws (issue 13) against independent expectations:
//  - linearized_state_gains() (law (b)'s K_x, closed form) is Ackermann's gain
//    for the Jacobian (A, B) and the poles of K (Eigen), for the paper's and
//    random poles and plant parameters;
//  - state_feedback_polynomial() (the board's stability check) is the
//    characteristic polynomial of A - B K_x that Eigen's eigenvalues give;
//  - (b) and (a) agree near the top, where their linearizations are equal:
//    the law (37) is odd in x, so their difference falls as |x|^3, and inside
//    |x_i| <= 1e-3 it is below 2e-5 of |u|;
//  - every kind keeps the saturation and the safe 0 V on non-finite input;
//    only (a) has the domain guard;
//  - a setpoint tracks: a zero reference is regulation, and on a nonzero one
//    each kind answers the error x - x_ref as it answers x in regulation.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <array>
#include <cmath>
#include <complex>
#include <limits>

#include "ballwheel/control/flat_reference.hpp"
#include "ballwheel/control/linear_design.hpp"
#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/control/pole_placement.hpp"
#include "ballwheel/control/state_feedback.hpp"
#include "ballwheel/model/parameters.hpp"
#include "ballwheel_test/random.hpp"
#include "ballwheel_test/report.hpp"

namespace {

namespace control = ballwheel::control;
namespace model = ballwheel::model;
namespace bt = ballwheel::test;
using cd = std::complex<double>;
using control::LawKind;

control::Poles<double> paper_poles() { return {cd(-1, 14), cd(-1, -14), cd(-2, 2.5), cd(-2, -2.5)}; }

control::Poles<double> random_poles(bt::Sampler& s) {
  for (;;) {
    const cd a(s.uniform(-15.0, -0.5), s.uniform(0.5, 15.0));
    const cd b(s.uniform(-15.0, -0.5), s.uniform(0.5, 15.0));
    if (std::abs(a - b) > 1.0) return {a, std::conj(a), b, std::conj(b)};
  }
}

control::LawConfig<double> law(LawKind kind, const model::Coefficients<double>& k,
                               const control::Gains<double>& K) {
  control::LawConfig<double> cfg{};
  cfg.coefficients = k;
  cfg.gains = K;
  cfg.kind = kind;
  cfg.state_gains = control::linearized_state_gains(k, K);
  cfg.saturation_v = 1e300;
  return cfg;
}

// The closed form against Ackermann (control/linear_design.hpp, Eigen). The
// controllability matrix of Table 1 has cond ~1e7, so Ackermann's K carries
// ~1e-9 of relative error: tolerance 1e-7 of |K_x|.
TEST(LinearStateFeedback, ClosedFormGainIsAckermannsForThePolesOfK) {
  bt::Sampler s(130);
  double worst = 0.0;
  for (int i = 0; i < 200; ++i) {
    const model::Coefficients<double> k =
        model::coefficients(i < 100 ? model::table1<double>() : s.parameters(2.0));
    const control::Poles<double> p = i == 0 ? paper_poles() : random_poles(s);
    const control::Gains<double> K = control::place_chain_of_integrators(p).gains;
    const control::StateGains<double> Kx = control::linearized_state_gains(k, K);
    const control::AckermannDesign ack = control::ackermann(control::jacobian_linearization(k), p);
    ASSERT_TRUE(ack.ok());
    for (std::size_t j = 0; j < 4; ++j) {
      const double want = ack.K(static_cast<Eigen::Index>(j));
      EXPECT_NEAR(Kx[j], want, 1e-7 * ack.K.norm()) << "set " << i << " entry " << j;
      worst = std::max(worst, std::abs(Kx[j] - want) / ack.K.norm());
    }
  }
  RecordProperty("worst_relative_error", bt::sci(worst));
}

// docs/model-and-controller.md: du/dx(0) = [-22.81, -1.1253, 0.4364, 0.2409].
TEST(LinearStateFeedback, PapersGainsGiveTheDocumentedLinearization) {
  const control::StateGains<double> Kx = control::linearized_state_gains(
      model::coefficients(model::table1<double>()), control::Gains<double>{2019.25, 808.5, 215.25, 6});
  EXPECT_NEAR(Kx[0], 22.81, 0.005);
  EXPECT_NEAR(Kx[1], 1.1253, 0.00005);
  EXPECT_NEAR(Kx[2], -0.4364, 0.00005);
  EXPECT_NEAR(Kx[3], -0.2409, 0.00005);
}

// The characteristic polynomial from Faddeev-LeVerrier against det(sI - A_cl)
// by Eigen's LU at complex points (relative 1e-11 of |sI - A_cl|^4 and the terms) and
// against the polynomial Eigen's eigenvalues expand to (relative 1e-7: the
// eigenvalues of random, non-normal closed loops carry ~1e-9 of their
// conditioning); for law (b)'s K_x it is the polynomial of (42),
// s^4 + K4 s^3 + K3 s^2 + K2 s + K1.
TEST(LinearStateFeedback, CharacteristicPolynomialIsTheClosedLoops) {
  bt::Sampler s(131);
  double worst = 0.0;
  for (int i = 0; i < 200; ++i) {
    const model::Coefficients<double> k = model::coefficients(i < 100 ? model::table1<double>() : s.parameters(2.0));
    control::StateGains<double> Kx{s.uniform(-100, 100), s.uniform(-10, 10), s.uniform(-10, 10), s.uniform(-5, 5)};
    if (i == 0) Kx = control::linearized_state_gains(k, control::Gains<double>{2019.25, 808.5, 215.25, 6});
    const std::array<double, 4> c = control::state_feedback_polynomial(k, Kx);
    const control::LinearModel m = control::jacobian_linearization(k);
    const Eigen::Matrix<double, 1, 4> row(Kx[0], Kx[1], Kx[2], Kx[3]);
    const Eigen::EigenSolver<control::Matrix4d> es(m.A - m.B * row, false);
    std::array<cd, 5> poly{cd(1), cd(0), cd(0), cd(0), cd(0)};  // coefficients of s^0..s^4, built from the roots
    for (int r = 0; r < 4; ++r) {
      const cd z = es.eigenvalues()[r];
      for (std::size_t n = static_cast<std::size_t>(r) + 1; n > 0; --n) poly[n] = poly[n - 1] - z * poly[n];
      poly[0] = -z * poly[0];
    }
    for (std::size_t n = 0; n < 4; ++n) {
      const double scale = std::max(1.0, std::abs(poly[n]));
      EXPECT_NEAR(c[n], poly[n].real(), 1e-7 * scale) << "set " << i << " s^" << n;
    }
    for (const cd z : {cd(0.5, 0.0), cd(-3.0, 2.0), cd(1.0, 10.0), cd(-20.0, -7.0)}) {
      const Eigen::Matrix4cd M = z * Eigen::Matrix4cd::Identity() - (m.A - m.B * row).cast<cd>();
      const cd det = M.fullPivLu().determinant();
      const cd value = (((z + c[3]) * z + c[2]) * z + c[1]) * z + c[0];
      double size = std::pow(M.norm(), 4);  // LU's determinant: ~eps |M|^4
      for (std::size_t n = 0; n < 4; ++n) size += std::abs(c[n]) * std::pow(std::abs(z), static_cast<double>(n));
      EXPECT_LT(std::abs(value - det), 1e-11 * size) << "set " << i << " at " << z;
      worst = std::max(worst, std::abs(value - det) / size);
    }
    if (i == 0) {
      EXPECT_NEAR(c[0], 2019.25, 1e-9);
      EXPECT_NEAR(c[1], 808.5, 1e-9);
      EXPECT_NEAR(c[2], 215.25, 1e-9);
      EXPECT_NEAR(c[3], 6.0, 1e-12);
    }
  }
  RecordProperty("worst_relative_error", bt::sci(worst));
}

// (a) and (b) near the top. Their linearizations at x = 0 are equal (the test
// above), and (37) is odd in x (xi and L_f^4 h are odd, L_g L_f^3 h even), so
// u_a - u_b = O(|x|^3): shrinking the state 10x shrinks the difference about
// 1000x. Stated tolerance: inside |x_i| <= 1e-3 (rad, rad/s) the two differ by
// at most 2e-5 of |u_b| (measured worst recorded).
TEST(LawSelection, PolePlacementAgreesWithTheLinearizingLawNearTheTop) {
  const model::Coefficients<double> k = model::coefficients(model::table1<double>());
  const control::Gains<double> K{2019.25, 808.5, 215.25, 6};
  const control::LawConfig<double> a = law(LawKind::kLinearizing, k, K);
  const control::LawConfig<double> b = law(LawKind::kPolePlacement, k, K);
  bt::Sampler s(132);
  double worst_rel = 0.0;
  double worst_ratio = 0.0;
  for (int i = 0; i < 2000; ++i) {
    const model::State<double> d{s.uniform(-1, 1), s.uniform(-1, 1), s.uniform(-1, 1), s.uniform(-1, 1)};
    const auto at = [&](double eps) {
      const model::State<double> x{eps * d[0], eps * d[1], eps * d[2], eps * d[3]};
      const control::LawOutput<double> ua = control::evaluate(a, x);
      const control::LawOutput<double> ub = control::evaluate(b, x);
      EXPECT_EQ(ua.flags, control::kLawOk);
      EXPECT_EQ(ub.flags, control::kLawOk);
      return std::array<double, 2>{ua.voltage_v - ub.voltage_v, ub.voltage_v};
    };
    const std::array<double, 2> near = at(1e-3);
    const std::array<double, 2> nearer = at(1e-4);
    if (std::abs(near[1]) < 1e-6) continue;  // a direction with u ~ 0: the ratio says nothing
    const double rel = std::abs(near[0]) / std::abs(near[1]);
    EXPECT_LT(rel, 2e-5) << "direction " << i;
    worst_rel = std::max(worst_rel, rel);
    if (std::abs(near[0]) > 1e-13) {
      const double ratio = std::abs(nearer[0]) / std::abs(near[0]);  // ~1e-3 for a cubic remainder
      EXPECT_LT(ratio, 2e-3) << "direction " << i;
      worst_ratio = std::max(worst_ratio, ratio);
    }
  }
  RecordProperty("worst_relative_difference_at_1e-3", bt::sci(worst_rel));
  RecordProperty("worst_shrink_ratio_for_10x_smaller_state", bt::sci(worst_ratio));
}

TEST(LawSelection, EveryKindSaturatesAndIsSafeOnNonFiniteInput) {
  const model::Coefficients<double> k = model::coefficients(model::table1<double>());
  const control::Gains<double> K{2019.25, 808.5, 215.25, 6};
  for (const LawKind kind : {LawKind::kLinearizing, LawKind::kPolePlacement, LawKind::kLqr}) {
    control::LawConfig<double> cfg = law(kind, k, K);
    if (kind == LawKind::kLqr) cfg.state_gains = {34.1449, 3.77139, -1.0, -0.487469};
    cfg.saturation_v = 20.0;
    const control::LawOutput<double> big = control::evaluate(cfg, model::State<double>{0.9, 0, 0, 0});
    EXPECT_EQ(big.flags, control::kLawSaturated) << control::to_string(kind);
    EXPECT_EQ(big.voltage_v, -20.0) << control::to_string(kind);  // theta1 > 0: push the wheel back
    EXPECT_LT(big.unsaturated_v, -20.0) << control::to_string(kind);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const control::LawOutput<double> bad = control::evaluate(cfg, model::State<double>{0.01, nan, 0, 0});
    EXPECT_EQ(bad.flags, control::kLawNonFinite);
    EXPECT_EQ(bad.voltage_v, 0.0);
    control::Setpoint<double> invalid{};  // valid = false: no upright state
    const control::LawOutput<double> no_ref = control::evaluate(cfg, model::State<double>{}, &invalid);
    EXPECT_EQ(no_ref.flags, control::kLawNonFinite);
    EXPECT_EQ(no_ref.voltage_v, 0.0);
  }
  // The domain guard is (a)'s (L_g L_f^3 h -> 0 at pi/2); the linear laws are defined everywhere.
  control::LawConfig<double> a = law(LawKind::kLinearizing, k, K);
  control::LawConfig<double> b = law(LawKind::kPolePlacement, k, K);
  EXPECT_EQ(control::evaluate(a, model::State<double>{1.55, 0, 0, 0}).flags, control::kLawOutsideDomain);
  const control::LawOutput<double> ub = control::evaluate(b, model::State<double>{1.55, 0, 0, 0});
  EXPECT_EQ(ub.unsaturated_v, -b.state_gains[0] * 1.55);
  // A value outside the enumeration (a corrupted configuration): 0 V.
  b.kind = static_cast<LawKind>(7);
  const control::LawOutput<double> corrupt = control::evaluate(b, model::State<double>{0.01, 0, 0, 0});
  EXPECT_EQ(corrupt.flags, control::kLawNonFinite);
  EXPECT_EQ(corrupt.voltage_v, 0.0);
}

// With a setpoint, (a) closes v = xi1_ref'''' - K (xi - xi_ref) and the linear
// kinds u = u_ref - K_x (x - x_ref). Written out here from those formulas and
// (37) for a setpoint of a point-to-point move, at states around it.
TEST(LawSelection, SetpointsAreTrackedByTheirErrors) {
  const model::Coefficients<double> k = model::coefficients(model::table1<double>());
  const control::Gains<double> K{2019.25, 808.5, 215.25, 6};
  control::ReferenceSpec<double> ref{};
  ref.kind = control::ReferenceKind::kPointToPoint;
  ref.start_s = 0.0;
  ref.theta2_end_rad = 3.0;
  ref.duration_s = 1.5;
  const control::Setpoint<double> sp = control::setpoint(k, control::flat_output(ref, 0.6));
  ASSERT_TRUE(sp.valid);
  bt::Sampler s(133);
  for (int i = 0; i < 100; ++i) {
    const model::State<double> x{sp.x[0] + s.uniform(-0.05, 0.05), sp.x[1] + s.uniform(-0.5, 0.5),
                                 sp.x[2] + s.uniform(-0.5, 0.5), sp.x[3] + s.uniform(-1, 1)};
    // (a): (37) with v = xi1'''' - K (xi - xi_ref), written out.
    const double m = k.br_minus_cq();
    const double xi[4] = {k.r * x[0] - k.c * x[2], k.r * x[1] - k.c * x[3], m * std::sin(x[0]),
                          m * x[1] * std::cos(x[0])};
    double v = sp.xi1_d4;
    for (std::size_t j = 0; j < 4; ++j) v -= K[j] * (xi[j] - sp.xi[j]);
    const double lf4 = -m * x[1] * x[1] * std::sin(x[0]) + m * (k.a * x[3] + k.b * std::sin(x[0])) * std::cos(x[0]);
    const double want_a = (v - lf4) / (k.c * m * std::cos(x[0]));
    EXPECT_NEAR(control::evaluate(law(LawKind::kLinearizing, k, K), x, &sp).unsaturated_v, want_a,
                1e-9 * std::max(1.0, std::abs(want_a)));
    // (b): u_ref - K_x (x - x_ref).
    const control::LawConfig<double> b = law(LawKind::kPolePlacement, k, K);
    double want_b = sp.u_v;
    for (std::size_t j = 0; j < 4; ++j) want_b -= b.state_gains[j] * (x[j] - sp.x[j]);
    EXPECT_NEAR(control::evaluate(b, x, &sp).unsaturated_v, want_b, 1e-9 * std::max(1.0, std::abs(want_b)));
  }
  // On the reference itself both give its nominal input u_ref.
  EXPECT_NEAR(control::evaluate(law(LawKind::kLinearizing, k, K), sp.x, &sp).unsaturated_v, sp.u_v,
              1e-9 * std::abs(sp.u_v));
  EXPECT_EQ(control::evaluate(law(LawKind::kPolePlacement, k, K), sp.x, &sp).unsaturated_v, sp.u_v);
  // A reference at rest at 0 is regulation.
  const control::Setpoint<double> zero = control::setpoint(k, control::FlatOutput<double>{});
  ASSERT_TRUE(zero.valid);
  for (const LawKind kind : {LawKind::kLinearizing, LawKind::kPolePlacement}) {
    const model::State<double> x{0.05, -0.2, 0.3, 1.0};
    EXPECT_DOUBLE_EQ(control::evaluate(law(kind, k, K), x, &zero).unsaturated_v,
                     control::evaluate(law(kind, k, K), x).unsaturated_v);
  }
}

// The float instantiation (the board's) of each kind against the double one.
TEST(LawSelection, FloatLawsFollowTheDoubleOnes) {
  const model::Coefficients<double> k = model::coefficients(model::table1<double>());
  const control::Gains<double> K{2019.25, 808.5, 215.25, 6};
  bt::Sampler s(134);
  for (const LawKind kind : {LawKind::kLinearizing, LawKind::kPolePlacement}) {
    const control::LawConfig<double> d = law(kind, k, K);
    control::LawConfig<float> f{};
    f.coefficients = k.cast<float>();
    f.gains = {2019.25F, 808.5F, 215.25F, 6.0F};
    f.kind = kind;
    f.state_gains = control::linearized_state_gains(f.coefficients, f.gains);
    f.saturation_v = 1e30F;
    for (int i = 0; i < 200; ++i) {
      const model::State<double> x{s.uniform(-0.5, 0.5), s.uniform(-3, 3), s.uniform(-3, 3), s.uniform(-10, 10)};
      const model::State<float> xf{static_cast<float>(x[0]), static_cast<float>(x[1]), static_cast<float>(x[2]),
                                   static_cast<float>(x[3])};
      const double ud = control::evaluate(d, x).unsaturated_v;
      const double uf = control::evaluate(f, xf).unsaturated_v;
      // float carries 6e-8; the sums cancel to ~1e-3 of their terms at worst here.
      EXPECT_NEAR(uf, ud, 1e-4 * (1.0 + std::abs(ud))) << control::to_string(kind) << " " << i;
    }
  }
}

}  // namespace
