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

sim::RunResult coast_from(double theta1_rad) {
  return simtest::run_file("fig10_ball_leaves.toml",
                           {"run.mode=firmware", "initial.theta1_rad=" + std::to_string(theta1_rad),
                            "controller.max_abs_theta1_rad=0.01", "run.duration_s=3"});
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

TEST(Coasting, BallLeavesWhereEnergyAndMomentumSayItMust) {
  // From rest at theta0 with p2 = 0: theta2_dot = alpha theta1_dot, so
  // T = M/2 theta1_dot^2 with M = I_w alpha^2 + m_b R^2 + (2/5) m_b (r_w alpha - R)^2,
  // and energy gives M theta1_dot^2 = 2 m_b g R (cos theta0 - cos theta1).
  // N = 0 in (16) is g cos theta1 = R theta1_dot^2, hence
  // cos theta_sep = beta cos theta0 / (1 + beta), beta = 2 m_b R^2 / M.
  using T = Table1;
  const double theta0 = 0.3;
  const double alpha = 0.4 * T::mb * T::rw * T::R / (T::Iw + 0.4 * T::mb * T::rw * T::rw);
  const double M = T::Iw * alpha * alpha + T::mb * T::R * T::R +
                   0.4 * T::mb * (T::rw * alpha - T::R) * (T::rw * alpha - T::R);
  const double beta = 2.0 * T::mb * T::R * T::R / M;
  const double theta_sep = std::acos(beta * std::cos(theta0) / (1.0 + beta));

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

}  // namespace
