// The wheel's origin in the simulator (sensors.wheel_origin), through the real
// loop and the simulated encoder: the encoder counter's value at theta2 = 0
// (sensors.encoder_offset_counts) must not matter once the rig is zeroed or
// homed through the index, and the paper's experiment keeps its
// theta2(0) = 0.08 rad. Expectations come from the paper's initial state and
// the encoder's 8000 counts per revolution, not from the loop's own output.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>
#include <vector>

#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;

constexpr double kRadPerCount = 2.0 * std::numbers::pi / 8000.0;
// theta2(0) = 0.08 rad is 101.86 counts: the counter has passed 101 edges.
constexpr double kTheta2AtStartCounted = 101.0 * kRadPerCount;

sim::RunResult run(const std::vector<std::string>& sets, double duration_s = 2.0) {
  std::vector<std::string> all = {"output.plots=false", "run.duration_s=" + std::to_string(duration_s)};
  all.insert(all.end(), sets.begin(), sets.end());
  return simtest::run_file("paper_experiment.toml", all);
}

TEST(WheelOrigin, AZeroedRigReadsTheSameTrajectoryWhateverTheCounterHeldAtTheOrigin) {
  const sim::RunResult base = run({});
  ASSERT_FALSE(base.rows.empty());
  EXPECT_NEAR(base.rows.front().meas_theta2_rad, kTheta2AtStartCounted, 1e-6);
  for (const int offset : {123, 32767, 32768, 40000, 65535}) {
    SCOPED_TRACE(offset);
    const sim::RunResult r = run({"sensors.encoder_offset_counts=" + std::to_string(offset)});
    ASSERT_EQ(r.rows.size(), base.rows.size());
    EXPECT_NEAR(r.rows.front().meas_theta2_rad, kTheta2AtStartCounted, 1e-6);
    for (std::size_t i = 0; i < r.rows.size(); ++i) {
      // The loop sees the same motion: every measurement and command is the same.
      ASSERT_EQ(r.rows[i].meas_theta2_rad, base.rows[i].meas_theta2_rad) << i;
      ASSERT_EQ(r.rows[i].commanded_v, base.rows[i].commanded_v) << i;
      ASSERT_EQ(r.rows[i].x[model::kTheta2], base.rows[i].x[model::kTheta2]) << i;
      ASSERT_EQ(r.rows[i].encoder_count,
                static_cast<std::uint16_t>((base.rows[i].encoder_count + offset) & 0xFFFF)) << i;
    }
  }
}

TEST(WheelOrigin, WithoutZeroingTheCounterValueBecomesTheAngle) {
  // The raw counter as origin: 40000 + 101 counts read as the signed 16-bit
  // -25435 counts, -19.98 rad: the transient the zeroing exists to avoid.
  const sim::RunResult r = run({"sensors.wheel_origin=\"counter\"", "sensors.encoder_offset_counts=40000"}, 0.01);
  ASSERT_FALSE(r.rows.empty());
  EXPECT_NEAR(r.rows.front().meas_theta2_rad, (40101.0 - 65536.0) * kRadPerCount, 1e-4);
}

TEST(WheelOrigin, TheIndexGivesTheWheelAngleFromTheLatestIndexPassForAnyIndexAngleAndOffset) {
  // The rig homed through the index at a before the run (the one nearest the
  // start, n0 = round((theta2(0) - a) / 2 pi) turns away), and every later pass
  // while the loop is not balancing makes the count there a again: the loop's
  // theta2 is theta2 - 2 pi n, n the whole turns to the latest index passed,
  // within one count. The wheel coasts at 5 rad/s under the ball resting at
  // the top, while the loop stays idle (its ADC railed from t = 0: the arm
  // request is refused, the motor off), so the wheel passes the index again
  // and again while the counter wraps.
  constexpr double kTurn = 2.0 * std::numbers::pi;
  for (const double index_rad : {0.0, 2.5, -3.0}) {
    for (const int offset : {0, 40000, 65535}) {
      SCOPED_TRACE(std::to_string(index_rad) + " rad, offset " + std::to_string(offset));
      const sim::RunResult r =
          run({"sensors.wheel_origin=\"index\"", "sensors.encoder_index_rad=" + std::to_string(index_rad),
               "sensors.encoder_offset_counts=" + std::to_string(offset), "initial.theta1_rad=0",
               "faults.adc_rail_time_s=0", "initial.theta2_dot_rad_s=5.0", "disturbance.tap_time_s=[]",
               "disturbance.tap_theta1_dot_rad_s=[]"},
              3.0);
      ASSERT_GT(r.rows.size(), 2000U);
      const double a = index_rad;
      const double home_turns = std::round((0.08 - a) / kTurn);
      const double start_turns = std::floor((0.08 - a) / kTurn);
      int passes = 0;
      double last_turns = start_turns;
      for (const sim::Row& row : r.rows) {
        if (row.event != sim::RowEvent::kTick) continue;
        ASSERT_EQ(row.mode, static_cast<std::uint8_t>(firmware::Mode::kIdle));
        const double theta2 = row.x[model::kTheta2];
        const double turns = std::floor((theta2 - a) / kTurn);
        if (turns != last_turns) ++passes;
        last_turns = turns;
        const double n = turns == start_turns ? home_turns : turns;
        const double expected = theta2 - n * kTurn;
        ASSERT_NEAR(row.meas_theta2_rad, expected, 1.5 * kRadPerCount + 1e-6 * std::fabs(theta2)) << row.tick;
      }
      EXPECT_GE(passes, 2);  // 15 rad in 3 s: two or three index passes
    }
  }
}

}  // namespace
