// Claims about the coefficients a..r of (19): the identity (20) ar = cp, and
// the closed forms of br - cq and c(br - cq) in physical parameters that the
// paper prints for L_g L_f^3 h after (36).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "ballwheel/model/parameters.hpp"
#include "ballwheel_test/random.hpp"

namespace {

using ballwheel::model::Coefficients;
using ballwheel::model::PlantParameters;

constexpr double kEps = std::numeric_limits<double>::epsilon();

// ar and cp are each a product of two coefficients, each coefficient ~8 flops:
// at most ~20 roundings of relative size eps/2 on either side. 32 eps bounds it.
constexpr double kIdentityRel = 32.0 * kEps;

void expect_ar_equals_cp(const PlantParameters<double>& P) {
  const Coefficients<double> k = ballwheel::model::coefficients(P);
  const double ar = k.a * k.r;
  const double cp = k.c * k.p;
  EXPECT_LT(ar, 0.0);  // a < 0 and r > 0 for positive parameters
  EXPECT_NEAR(ar, cp, kIdentityRel * std::abs(cp));
}

TEST(Coefficients, ArEqualsCpForTable1) {
  expect_ar_equals_cp(ballwheel::model::table1<double>());
}

TEST(Coefficients, ArEqualsCpForRandomPositiveParameters) {
  ballwheel::test::Sampler s(20);
  for (int i = 0; i < 1000; ++i) expect_ar_equals_cp(s.parameters());
}

// Signs the rest of the paper relies on: b, c, q, r > 0, a, p < 0, and
// br - cq > 0 (so that xi3 = (br - cq) sin x1 is a diffeomorphism on (24)).
TEST(Coefficients, SignsForRandomPositiveParameters) {
  ballwheel::test::Sampler s(21);
  for (int i = 0; i < 1000; ++i) {
    const Coefficients<double> k = ballwheel::model::coefficients(s.parameters());
    EXPECT_LT(k.a, 0.0);
    EXPECT_GT(k.b, 0.0);
    EXPECT_GT(k.c, 0.0);
    EXPECT_LT(k.p, 0.0);
    EXPECT_GT(k.q, 0.0);
    EXPECT_GT(k.r, 0.0);
    EXPECT_GT(k.br_minus_cq(), 0.0);
  }
}

// The paper, after (36): L_g L_f^3 h = c (br - cq) cos x1
//   = 10 r_w K_m^2 g / (R_a^2 (7 I_w + 2 r_w^2 m_b)^2 (r_w + r_b)^2) cos x1.
// Working the algebra by hand, br - cq = 5 g K_m / (R_a (7 I_w + 2 r_w^2 m_b)(r_w + r_b)).
void expect_physical_forms(const PlantParameters<double>& P) {
  const Coefficients<double> k = ballwheel::model::coefficients(P);
  const double D = 7.0 * P.wheel_inertia_kg_m2 +
                   2.0 * P.wheel_radius_m * P.wheel_radius_m * P.ball_mass_kg;
  const double R = P.wheel_radius_m + P.ball_radius_m;
  const double Km = P.motor_constant_n_m_per_a;
  const double Ra = P.armature_resistance_ohm;
  const double g = P.gravity_m_s2;
  const double m_expected = 5.0 * g * Km / (Ra * D * R);
  const double lglf3h_expected = 10.0 * P.wheel_radius_m * Km * Km * g / (Ra * Ra * D * D * R * R);
  // br - cq subtracts: cq / br = 4 r_w^2 m_b / (35 I_w + 14 r_w^2 m_b) < 2/7 for
  // any positive parameters (70 / 4697 for Table 1), so the subtraction
  // magnifies the products' rounding by (br + cq) / (br - cq) < 9/5 at most.
  const double cancel = (std::abs(k.b * k.r) + std::abs(k.c * k.q)) / std::abs(k.br_minus_cq());
  EXPECT_NEAR(k.br_minus_cq(), m_expected, kIdentityRel * cancel * m_expected);
  EXPECT_NEAR(k.c * k.br_minus_cq(), lglf3h_expected, kIdentityRel * cancel * lglf3h_expected);
}

TEST(Coefficients, LgLf3hPhysicalFormForTable1) {
  expect_physical_forms(ballwheel::model::table1<double>());
}

TEST(Coefficients, LgLf3hPhysicalFormForRandomPositiveParameters) {
  ballwheel::test::Sampler s(22);
  for (int i = 0; i < 1000; ++i) expect_physical_forms(s.parameters());
}

// The float coefficients the board computes at start-up agree with the double
// ones to float rounding: each is ~8 float flops, so 16 float eps relative.
TEST(Coefficients, FloatAgreesWithDoubleForTable1) {
  const Coefficients<double> kd = ballwheel::model::coefficients(ballwheel::model::table1<double>());
  const Coefficients<float> kf = ballwheel::model::coefficients(ballwheel::model::table1<float>());
  const double tol = 16.0 * static_cast<double>(std::numeric_limits<float>::epsilon());
  EXPECT_NEAR(kf.a, kd.a, tol * std::abs(kd.a));
  EXPECT_NEAR(kf.b, kd.b, tol * std::abs(kd.b));
  EXPECT_NEAR(kf.c, kd.c, tol * std::abs(kd.c));
  EXPECT_NEAR(kf.p, kd.p, tol * std::abs(kd.p));
  EXPECT_NEAR(kf.q, kd.q, tol * std::abs(kd.q));
  EXPECT_NEAR(kf.r, kd.r, tol * std::abs(kd.r));
}

}  // namespace
