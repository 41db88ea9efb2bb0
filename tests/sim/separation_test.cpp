// Fig. 10: from theta1(0) = 0.8 rad at rest the ball leaves the wheel (N = 0)
// at about 0.1 s. Checked in ideal mode against SciPy, and through the 1 kHz
// loop, where the loop's normal-force check faults first and the plant's N
// reaches zero later (docs/simulator.md explains the difference).
#include <gtest/gtest.h>

#include <cmath>

#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;

TEST(Fig10, IdealModeBallLeavesTheWheelWhenSciPySays) {
  const sim::RunResult r = simtest::run_file("fig10_ball_leaves.toml");
  ASSERT_TRUE(r.separation.has_value());
  // SciPy (solve_ivp DOP853, rtol 1e-12, an event on N of (16), the model (19),
  // the law with 20 V saturation, g = 9.81): 0.0975892 s, the paper's "0.1 s".
  // The root is found to the integrator's accuracy (rtol 1e-8 of 0.1 s): 1e-6 s.
  EXPECT_NEAR(r.separation->time_s, 0.0975892, 1e-6);
  EXPECT_EQ(r.rows.back().event, sim::RowEvent::kSeparation);
  EXPECT_NEAR(r.rows.back().normal_force_n, 0.0, 1e-9);
  // The run ends there: the rolling model (14)-(15) no longer holds.
  EXPECT_LT(r.rows.back().t_s, 0.0976);
  // The voltage saturates at the start (|u(0)| = 21.4 V from (37)).
  EXPECT_TRUE(sim::summarize(r).saturated);
}

TEST(Fig10, SampledLoopWithoutTheNormalForceCheckMatchesTheSampledReference) {
  // With the check disabled and exact sensors, the loop acts like the paper's
  // law sampled at 1 kHz with the voltage held and the velocities estimated by
  // backward difference + 50 Hz Butterworth. The independent SciPy model of
  // exactly that (tests/sim/reference/sampled_loop_reference.py) separates at
  // 0.08317691 s; the float loop differs by ~1e-7 s; bound 1e-6 s.
  const sim::RunResult r = simtest::run_file(
      "fig10_ball_leaves.toml",
      {"run.mode=firmware", "sensors.quantize=false", "controller.normal_force_margin_n=-1"});
  ASSERT_TRUE(r.separation.has_value());
  EXPECT_FALSE(r.fault.has_value());
  EXPECT_NEAR(r.separation->time_s, 0.08317691436985163, 1e-6);
}

TEST(Fig10, QuantizedSampledLoopSeparatesWithinATickOfTheExactOne) {
  // Same with the 12-bit ADC and the encoder: near theta1 = 0.8 rad the ball
  // moves ~10 rad/s, so a code step (4.9e-4 rad) is ~0.05 ms of motion; the
  // separation may move by a fraction of a tick, not more.
  const sim::RunResult r = simtest::run_file(
      "fig10_ball_leaves.toml", {"run.mode=firmware", "controller.normal_force_margin_n=-1"});
  ASSERT_TRUE(r.separation.has_value());
  EXPECT_NEAR(r.separation->time_s, 0.08317691436985163, 1e-3);
}

TEST(Fig10, LoopFaultsOnLowNormalForceBeforeThePlantsNReachesZero) {
  const sim::RunResult r = simtest::run_file("fig10_ball_leaves.toml", {"run.mode=firmware"});
  ASSERT_TRUE(r.fault.has_value());
  ASSERT_TRUE(r.separation.has_value());
  EXPECT_EQ(r.fault->reason, firmware::FaultReason::kNormalForceLow);
  // Golden values from this simulator (default scenario, rtol 1e-8; re-recorded
  // when the N check got its lag compensation, docs/safety.md): the loop faults
  // at tick 67 and the plant, coasting with the amplifier off, loses the ball
  // at 0.15433 s. +-2 ticks: one ADC step moves the estimate's crossing of the
  // margin by about a tick.
  EXPECT_NEAR(static_cast<double>(r.fault->tick), 67.0, 2.0);
  EXPECT_NEAR(r.separation->time_s, 0.15433, 2e-3);
  // Independent of the golden numbers: the check fires before N reaches 0, and
  // with the estimator's lag compensated the true N at the fault tick is near
  // the 0.02 N margin (within 0.005 N: what is left is the change of the
  // ball's acceleration over the 5 ms lag), not already far below it.
  EXPECT_LT(r.fault->time_s, r.separation->time_s);
  const sim::Row& at_fault = r.rows.at(r.fault->tick);
  EXPECT_NEAR(at_fault.normal_force_n, 0.02, 0.005);
  // From the fault on the motor carries no current: the plant coasts, and the
  // energy and the wheel's momentum at separation equal those at the fault.
  const double e_fault = simtest::energy_j(at_fault.x);
  const double p_fault = simtest::wheel_momentum(at_fault.x);
  EXPECT_NEAR(simtest::energy_j(r.separation->x), e_fault, 1e-9);
  EXPECT_NEAR(simtest::wheel_momentum(r.separation->x), p_fault, 1e-10);
  for (std::size_t i = r.fault->tick; i < r.rows.size(); ++i) EXPECT_FALSE(r.rows[i].amplifier_on);
}

TEST(Fig10, WithoutTheLagCompensationTheCheckTripsLaterWithTheTrueNFarBelowTheMargin) {
  // The plain estimate (controller.normal_force_lead_s = 0) lags the
  // accelerating ball by 5 ms: it trips 11 ticks later (golden: tick 78, the
  // behaviour before the compensation), when the true N is already below a
  // third of the margin.
  const sim::RunResult plain =
      simtest::run_file("fig10_ball_leaves.toml", {"run.mode=firmware", "controller.normal_force_lead_s=0"});
  ASSERT_TRUE(plain.fault.has_value());
  EXPECT_EQ(plain.fault->reason, firmware::FaultReason::kNormalForceLow);
  EXPECT_NEAR(static_cast<double>(plain.fault->tick), 78.0, 2.0);
  EXPECT_LT(plain.rows.at(plain.fault->tick).normal_force_n, 0.02 / 3.0);
  const sim::RunResult lead = simtest::run_file("fig10_ball_leaves.toml", {"run.mode=firmware"});
  ASSERT_TRUE(lead.fault.has_value());
  EXPECT_GE(plain.fault->tick, lead.fault->tick + 5U);  // the 5 ms lag, in ticks
}

}  // namespace
