// The two forms of the plant agree, and both obey the physics they came from:
//  - (19) with a..r and (14)-(15)+(17) give the same accelerations;
//  - the power balance of the Lagrangian: along (14)-(15) the energy
//    E = T + V changes at the rate of the generalized force, dE/dt = tau theta2_dot;
//  - the normal force (16) at its two limits.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>

#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel_test/lie.hpp"
#include "ballwheel_test/random.hpp"

namespace {

namespace model = ballwheel::model;
using model::PlantParameters;
using State = model::State<double>;

constexpr double kEps = std::numeric_limits<double>::epsilon();

// Each acceleration is a handful of products and one 2x2 solve whose
// determinant R (7 I_w + 2 r_w^2 m_b) is a sum of positive terms (no
// cancellation). 64 eps of the sum of the magnitudes of the terms bounds the
// rounding of both forms.
constexpr double kRel = 64.0 * kEps;

void expect_forms_agree(const PlantParameters<double>& P, const State& x, double u_v) {
  const model::Coefficients<double> k = model::coefficients(P);
  const State ss = model::state_derivative(k, x, u_v);
  const State el = model::euler_lagrange_derivative(P, x, u_v);
  const double s1 = std::sin(x[0]);
  const double scale2 = std::abs(k.a * x[3]) + std::abs(k.b * s1) + std::abs(k.c * u_v);
  const double scale4 = std::abs(k.p * x[3]) + std::abs(k.q * s1) + std::abs(k.r * u_v);
  EXPECT_EQ(ss[0], el[0]);
  EXPECT_NEAR(ss[1], el[1], kRel * scale2) << "x1=" << x[0] << " x4=" << x[3] << " u=" << u_v;
  EXPECT_EQ(ss[2], el[2]);
  EXPECT_NEAR(ss[3], el[3], kRel * scale4) << "x1=" << x[0] << " x4=" << x[3] << " u=" << u_v;
}

TEST(PlantForms, StateSpaceMatchesEulerLagrangeForTable1) {
  ballwheel::test::Sampler s(30);
  const PlantParameters<double> P = model::table1<double>();
  for (int i = 0; i < 2000; ++i) {
    const State x = s.state_in_domain(0.0, 50.0);
    expect_forms_agree(P, x, s.uniform(-30.0, 30.0));
  }
}

TEST(PlantForms, StateSpaceMatchesEulerLagrangeForRandomParameters) {
  ballwheel::test::Sampler s(31);
  for (int i = 0; i < 2000; ++i) {
    const PlantParameters<double> P = s.parameters();
    // (19) holds everywhere, not only in the domain (24): use the whole circle.
    State x = s.state_in_domain(0.0, 50.0);
    x[0] = s.uniform(-3.2, 3.2);
    expect_forms_agree(P, x, s.uniform(-30.0, 30.0));
  }
}

// Energy of the Lagrangian in the paper (T with the rolling condition (7), V).
template <typename S>
S energy_j(const PlantParameters<double>& P, const std::array<S, 4>& x) {
  using std::cos;
  const double R = P.wheel_radius_m + P.ball_radius_m;
  const double mb = P.ball_mass_kg;
  const S slip = P.wheel_radius_m * x[3] - R * x[1];  // r_b theta3_dot, from (7)
  return 0.5 * P.wheel_inertia_kg_m2 * x[3] * x[3] + 0.5 * mb * R * R * x[1] * x[1] +
         0.2 * mb * slip * slip + mb * P.gravity_m_s2 * R * cos(x[0]);
}

// dE/dt along the Euler-Lagrange field with torque tau is tau * theta2_dot:
// this checks (14) and (15) against the Lagrangian they were derived from,
// independently of how they were solved.
TEST(PlantForms, EulerLagrangePowerBalance) {
  ballwheel::test::Sampler s(32);
  for (int i = 0; i < 2000; ++i) {
    const PlantParameters<double> P = i == 0 ? model::table1<double>() : s.parameters();
    State x = s.state_in_domain(0.0, 50.0);
    x[0] = s.uniform(-3.2, 3.2);
    const double tau = s.uniform(-2.0, 2.0);
    const auto acc = model::euler_lagrange_accelerations(P, x[0], tau);
    const State xdot{x[1], acc[0], x[3], acc[1]};
    const auto E = [&P](const auto& y) { return energy_j(P, y); };
    const double dE = ballwheel::test::directional_derivative(E, x, xdot);
    // The terms of grad E . xdot, in magnitude: the budget of their rounding.
    double scale = 0.0;
    for (std::size_t j = 0; j < 4; ++j) {
      State e{};
      e[j] = 1.0;
      scale += std::abs(ballwheel::test::directional_derivative(E, x, e) * xdot[j]);
    }
    EXPECT_NEAR(dE, tau * x[3], 256.0 * kEps * (scale + std::abs(tau * x[3])));
  }
}

// The same along (19) with the motor (17): dE/dt = tau(u, theta2_dot) theta2_dot,
// which for u = 0 is -K_m^2 / R_a theta2_dot^2 <= 0 (the motor only brakes).
TEST(PlantForms, StateSpacePowerBalanceWithMotor) {
  ballwheel::test::Sampler s(33);
  const PlantParameters<double> P = model::table1<double>();
  const model::Coefficients<double> k = model::coefficients(P);
  const auto E = [&P](const auto& y) { return energy_j(P, y); };
  for (int i = 0; i < 2000; ++i) {
    const State x = s.state_in_domain(0.0, 50.0);
    const double u = (i % 2 == 0) ? 0.0 : s.uniform(-20.0, 20.0);
    const State xdot = model::state_derivative(k, x, u);
    const double dE = ballwheel::test::directional_derivative(E, x, xdot);
    const double power = model::motor_torque_n_m(P, u, x[3]) * x[3];
    double scale = 0.0;
    for (std::size_t j = 0; j < 4; ++j) {
      State e{};
      e[j] = 1.0;
      scale += std::abs(ballwheel::test::directional_derivative(E, x, e) * xdot[j]);
    }
    EXPECT_NEAR(dE, power, 256.0 * kEps * (scale + std::abs(power)));
    if (u == 0.0) {
      EXPECT_LE(dE, 256.0 * kEps * scale);
    }
  }
}

// (16): at rest on top the wheel carries the ball's weight; N vanishes exactly
// at the speed where gravity alone supplies the centripetal force,
// theta1_dot^2 = g cos theta1 / (r_w + r_b).
TEST(NormalForce, LimitsOf16) {
  const PlantParameters<double> P = model::table1<double>();
  const double weight_n = P.ball_mass_kg * P.gravity_m_s2;  // 0.412 N
  EXPECT_NEAR(model::normal_force_n(P, 0.0, 0.0), weight_n, 4.0 * kEps * weight_n);
  for (const double th : {0.0, 0.3, 0.8, 1.2}) {
    const double w_lift = std::sqrt(P.gravity_m_s2 * std::cos(th) /
                                    (P.wheel_radius_m + P.ball_radius_m));
    // Rounding of two products of size m_b g: 8 eps of the weight.
    EXPECT_NEAR(model::normal_force_n(P, th, w_lift), 0.0, 8.0 * kEps * weight_n);
    EXPECT_GT(model::normal_force_n(P, th, 0.99 * w_lift), 0.0);
    EXPECT_LT(model::normal_force_n(P, th, -1.01 * w_lift), 0.0);
  }
}

}  // namespace
