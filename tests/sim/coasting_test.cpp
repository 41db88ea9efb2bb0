// The plant between ticks when the amplifier is off: the loop is made to fault
// in its first tick (controller.max_abs_theta1_rad below theta1(0)), so from
// t = 0 the motor carries no current and the simulator integrates (14)-(15)
// with zero torque, restarting at every 1 ms tick as it always does. Two
// invariants of the paper's Lagrangian then hold exactly: the energy and the
// wheel's momentum (theta2 is cyclic). They also give, in closed form, the
// angle at which the ball leaves the wheel, which checks the root finding.
#include <gtest/gtest.h>

#include <cmath>

#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;
using simtest::energy_j;
using simtest::Table1;
using simtest::wheel_momentum;

sim::RunResult coast_from(double theta1_rad, const std::vector<std::string>& more = {}) {
  std::vector<std::string> sets = {"run.mode=firmware", "initial.theta1_rad=" + std::to_string(theta1_rad),
                                   "controller.max_abs_theta1_rad=0.01", "run.duration_s=3"};
  sets.insert(sets.end(), more.begin(), more.end());
  return simtest::run_file("fig10_ball_leaves.toml", sets);
}

TEST(Coasting, TheLoopFaultsAtOnceAndTheAmplifierStaysOff) {
  const sim::RunResult r = coast_from(0.3);
  ASSERT_TRUE(r.fault.has_value());
  EXPECT_EQ(r.fault->reason, firmware::FaultReason::kTheta1OutOfRange);
  EXPECT_EQ(r.fault->tick, 0U);
  for (const sim::Row& row : r.rows) {
    EXPECT_FALSE(row.amplifier_on);
    EXPECT_EQ(row.u_v, 0.0);
  }
}

TEST(Coasting, EnergyAndWheelMomentumAreConservedAcrossEveryTick) {
  const sim::RunResult r = coast_from(0.3);
  const double e0 = energy_j(r.rows.front().x);
  const double scale = Table1::mb * Table1::g * Table1::R;  // 0.035 J, the potential energy's scale
  double worst_e = 0.0;
  double worst_p = 0.0;
  for (const sim::Row& row : r.rows) {
    worst_e = std::max(worst_e, std::fabs(energy_j(row.x) - e0));
    worst_p = std::max(worst_p, std::fabs(wheel_momentum(row.x)));  // starts at rest: p2 = 0
  }
  // rtol 1e-8 bounds each 1 ms step's error relative to the state; the ~100 steps
  // of the fall (~0.1 J s of action) keep the drift far below 1e-8 of the energy
  // scale. A missed restart, a wrong torque or a mis-held input would show at
  // 1e-4 and above.
  EXPECT_LT(worst_e, 1e-8 * scale);
  // p2's scale: I_w times a few rad/s, ~1e-2 kg m^2/s; same relative bound.
  EXPECT_LT(worst_p, 1e-10);
}

/// From rest at theta0 with p2 = 0: theta2_dot = alpha theta1_dot, so
/// T = M/2 theta1_dot^2 with M = I_w alpha^2 + m_b R^2 + (2/5) m_b (r_w alpha - R)^2,
/// and energy gives M theta1_dot^2 = 2 m_b g R (cos theta0 - cos theta1).
/// N = 0 in (16) is g cos theta1 = R theta1_dot^2, hence
/// cos theta_sep = beta cos theta0 / (1 + beta), beta = 2 m_b R^2 / M.
double separation_angle_rad(double Iw, double rw, double mb, double R, double theta0) {
  const double alpha = 0.4 * mb * rw * R / (Iw + 0.4 * mb * rw * rw);
  const double M = Iw * alpha * alpha + mb * R * R + 0.4 * mb * (rw * alpha - R) * (rw * alpha - R);
  const double beta = 2.0 * mb * R * R / M;
  return std::acos(beta * std::cos(theta0) / (1.0 + beta));
}

TEST(Coasting, BallLeavesWhereEnergyAndMomentumSayItMust) {
  using T = Table1;
  const double theta0 = 0.3;
  const double theta_sep = separation_angle_rad(T::Iw, T::rw, T::mb, T::R, theta0);

  const sim::RunResult r = coast_from(theta0);
  ASSERT_TRUE(r.separation.has_value());
  // The root is located to the integrator's accuracy (rtol 1e-8 of ~1 rad).
  EXPECT_NEAR(r.separation->x[model::kTheta1], theta_sep, 1e-7);
  // The last row is the separation instant, N = 0 there.
  EXPECT_EQ(r.rows.back().event, sim::RowEvent::kSeparation);
  EXPECT_NEAR(r.rows.back().normal_force_n, 0.0, 1e-9);
  // N was positive at every tick before.
  for (std::size_t i = 0; i + 1 < r.rows.size(); ++i) EXPECT_GT(r.rows[i].normal_force_n, 0.0);
}

TEST(ModelMismatch, ThePlantMovesWithItsOwnParametersNotTheControllers) {
  // A plant with twice the wheel inertia and a heavier ball than the controller
  // believes: the separation angle of the coasting plant follows the plant's
  // parameters (the closed form above), N of (16) the plant's ball mass, while
  // the loop's own N estimate keeps the controller's Table 1 mass.
  using T = Table1;
  const double Iw = 2.0 * T::Iw;
  const double mb = 0.05;
  const sim::RunResult r =
      coast_from(0.3, {"plant.wheel_inertia_kg_m2=" + std::to_string(Iw), "plant.ball_mass_kg=0.05"});
  ASSERT_TRUE(r.separation.has_value());
  EXPECT_NEAR(r.separation->x[model::kTheta1], separation_angle_rad(Iw, T::rw, mb, T::R, 0.3), 1e-7);
  // And not the nominal plant's angle (they differ by 2e-3 rad).
  EXPECT_GT(std::fabs(r.separation->x[model::kTheta1] - separation_angle_rad(T::Iw, T::rw, T::mb, T::R, 0.3)),
            1e-4);
  EXPECT_NEAR(r.rows.front().normal_force_n, mb * T::g * std::cos(0.3), 1e-12);
  // The loop measured theta1 within half an ADC step and used m_b = 0.042 kg.
  EXPECT_NEAR(r.rows.front().est_normal_force_n, T::mb * T::g * std::cos(0.3), 0.042 * 9.81 * 0.5 * 5.28e-4 + 1e-6);  // |dN/dtheta1| <= m_b g
}

}  // namespace
