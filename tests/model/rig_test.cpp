// The rig's effects beyond (14)-(17) (model/rig.hpp), checked against the
// Lagrangian they are added to and their own definitions:
//  - with no generalized forces the extended Euler-Lagrange solve is (14)-(15) exactly;
//  - the power balance: along the extended equations dE/dt = tau theta2_dot + Q1 theta1_dot
//    + Q2 theta2_dot, for the paper's energy E (independent of how the 2x2 system is solved);
//  - rolling resistance and wheel friction only dissipate, and at speeds well above v_s they are
//    the unsmoothed Coulomb laws;
//  - the armature's current equation and torque.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>

#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel/model/rig.hpp"
#include "ballwheel_test/lie.hpp"
#include "ballwheel_test/random.hpp"

namespace {

namespace model = ballwheel::model;
using model::PlantParameters;
using State = model::State<double>;

constexpr double kEps = std::numeric_limits<double>::epsilon();

// The paper's energy (T with the rolling condition (7), V), as in plant_forms_test.
template <typename S>
S energy_j(const PlantParameters<double>& P, const std::array<S, 4>& x) {
  using std::cos;
  const double R = P.wheel_radius_m + P.ball_radius_m;
  const double mb = P.ball_mass_kg;
  const S slip = P.wheel_radius_m * x[3] - R * x[1];
  return 0.5 * P.wheel_inertia_kg_m2 * x[3] * x[3] + 0.5 * mb * R * R * x[1] * x[1] + 0.2 * mb * slip * slip +
         mb * P.gravity_m_s2 * R * cos(x[0]);
}

TEST(RigModel, WithoutGeneralizedForcesTheExtendedSolveIsTheSame) {
  ballwheel::test::Sampler s(40);
  for (int i = 0; i < 500; ++i) {
    const PlantParameters<double> P = s.parameters();
    const double th = s.uniform(-1.5, 1.5);
    const double tau = s.uniform(-2.0, 2.0);
    const auto a = model::euler_lagrange_accelerations(P, th, tau);
    const auto b = model::euler_lagrange_accelerations(P, th, tau, model::GeneralizedForces<double>{});
    EXPECT_EQ(a[0], b[0]);
    EXPECT_EQ(a[1], b[1]);
  }
}

// Q1 and Q2 enter (1) as generalized forces: the energy changes at their power.
TEST(RigModel, PowerBalanceWithGeneralizedForces) {
  ballwheel::test::Sampler s(41);
  for (int i = 0; i < 2000; ++i) {
    const PlantParameters<double> P = i == 0 ? model::table1<double>() : s.parameters();
    State x = s.state_in_domain(0.0, 50.0);
    const double tau = s.uniform(-2.0, 2.0);
    const model::GeneralizedForces<double> Q{s.uniform(-0.01, 0.01), s.uniform(-0.01, 0.01)};
    const auto acc = model::euler_lagrange_accelerations(P, x[0], tau, Q);
    const State xdot{x[1], acc[0], x[3], acc[1]};
    const auto E = [&P](const auto& y) { return energy_j(P, y); };
    const double dE = ballwheel::test::directional_derivative(E, x, xdot);
    const double power = tau * x[3] + Q.theta1_n_m * x[1] + Q.theta2_n_m * x[3];
    double scale = 0.0;
    for (std::size_t j = 0; j < 4; ++j) {
      State e{};
      e[j] = 1.0;
      scale += std::abs(ballwheel::test::directional_derivative(E, x, e) * xdot[j]);
    }
    EXPECT_NEAR(dE, power, 256.0 * kEps * (scale + std::abs(tau * x[3]) + std::abs(Q.theta1_n_m * x[1]) +
                                           std::abs(Q.theta2_n_m * x[3])));
  }
}

// The ball's spin relative to the wheel from (7): the ball turns at
// ((r_w + r_b) theta1_dot - r_w theta2_dot) / r_b (counterclockwise), the wheel at theta2_dot.
TEST(RigModel, RelativeSpinFollowsFromTheRollingCondition) {
  const PlantParameters<double> P = model::table1<double>();
  const double rw = 0.075;
  const double rb = 0.011;
  for (const auto& [w1, w2] : {std::pair{1.0, 0.0}, {0.0, 1.0}, {-0.3, 2.0}, {0.5, 0.5}}) {
    const double ball = ((rw + rb) * w1 - rw * w2) / rb;
    EXPECT_NEAR(model::ball_relative_spin_rad_s(P, w1, w2), ball - w2, 1e-14 * (1.0 + std::abs(ball)));
  }
  // Wheel and ball turning together as one body: no relative spin.
  EXPECT_EQ(model::ball_relative_spin_rad_s(P, 0.7, 0.7), 0.0);
}

TEST(RigModel, RollingResistanceDissipatesAndIsDeltaNAtSpeed) {
  const PlantParameters<double> P = model::table1<double>();
  model::RigParameters<double> R{};
  R.ball_rolling_resistance_m = 5e-5;
  ballwheel::test::Sampler s(42);
  for (int i = 0; i < 1000; ++i) {
    const double w1 = s.uniform(-3.0, 3.0);
    const double w2 = s.uniform(-3.0, 3.0);
    const double n = s.uniform(0.0, 0.5);
    const auto Q = model::rolling_resistance_forces(P, R, n, w1, w2);
    const double power = -(Q.theta1_n_m * w1 + Q.theta2_n_m * w2);
    EXPECT_GE(power, 0.0);
    const double spin = model::ball_relative_spin_rad_s(P, w1, w2);
    if (std::abs(spin) > 10.0 * R.friction_smoothing_rad_s) {
      // tanh(10) = 1 - 4e-9: the Coulomb law delta N |spin|.
      EXPECT_NEAR(power, R.ball_rolling_resistance_m * n * std::abs(spin), 1e-8 * R.ball_rolling_resistance_m * n * std::abs(spin));
    }
  }
  // No normal force (the ball off the wheel), no rolling resistance.
  const auto Q0 = model::rolling_resistance_forces(P, R, -0.1, 1.0, 0.0);
  EXPECT_EQ(Q0.theta1_n_m, 0.0);
  EXPECT_EQ(Q0.theta2_n_m, 0.0);
}

TEST(RigModel, WheelFrictionIsCoulombPlusViscousAwayFromRest) {
  model::RigParameters<double> R{};
  R.wheel_coulomb_friction_n_m = 0.004;
  R.wheel_viscous_friction_n_m_s = 2e-5;
  for (const double w : {-50.0, -1.0, -0.2, 0.2, 1.0, 50.0}) {
    const double expected = 0.004 * (w > 0.0 ? 1.0 : -1.0) + 2e-5 * w;
    EXPECT_NEAR(model::wheel_friction_torque_n_m(R, w), expected, 1e-12);
    EXPECT_GE(model::wheel_friction_torque_n_m(R, w) * w, 0.0);
  }
  EXPECT_EQ(model::wheel_friction_torque_n_m(R, 0.0), 0.0);
  // Within v_s the sign is smoothed: half of T_c at v_s atanh(0.5).
  EXPECT_NEAR(model::wheel_friction_torque_n_m(R, R.friction_smoothing_rad_s * std::atanh(0.5)),
              0.002 + 2e-5 * R.friction_smoothing_rad_s * std::atanh(0.5), 1e-15);
}

TEST(RigModel, ArmatureCurrentEquationAndTorque) {
  const PlantParameters<double> P = model::table1<double>();
  const double L = 5e-4;
  // At the steady current of (17) the current does not change.
  const double u = 7.0;
  const double w2 = 30.0;
  const double i_ss = (u - 0.0662 * w2) / 0.6558;
  EXPECT_NEAR(model::armature_current_rate_a_s(P, L, u, i_ss, w2), 0.0, 1e-9);
  // From no current at a standstill it rises at u / L.
  EXPECT_NEAR(model::armature_current_rate_a_s(P, L, u, 0.0, 0.0), u / L, 1e-9);
  // Torque K_m i; with i of (17) it is (17).
  EXPECT_NEAR(model::motor_torque_from_current_n_m(P, i_ss), model::motor_torque_n_m(P, u, w2), 1e-15);
}

}  // namespace
