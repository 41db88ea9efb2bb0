// The fault matrix: every fault the simulator can inject ([faults] keys, a
// knock-off tap, model mismatch), through the real loop and the real
// integrator. The paper's experiment without its tap balances for 3 s; at
// t = 3 s (tick 3000) the fault comes. For each fault the loop can detect the
// test asserts the reason code, the detection tick against the bound that
// follows from that check's definition (firmware/control_loop.hpp,
// docs/safety.md), that the applied voltage is 0 V with the amplifier off from
// that tick on, and that no number in any row is NaN or infinite; the ASan +
// UBSan build (`cmake --workflow --preset asan`) runs the same matrix to show
// that nothing is read out of bounds. Faults the loop cannot see by design
// (a weaker amplifier, missed encoder counts, steps and noise inside the
// physical bounds, model mismatch) have their own expectations. NaN inside
// the law and the law's domain guard cannot be injected through raw codes;
// tests/firmware covers them.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;
using firmware::FaultReason;

constexpr std::uint32_t kInjectTick = 3000;  // t = 3 s at 1 kHz
constexpr std::uint16_t kZeroVoltCode = 2048;  // 1.50 V of the 3.0 V DAC: 0 V at the motor

/// The paper's experiment without its tap, plus the injection, for duration_s.
sim::RunResult run_injected(const std::vector<std::string>& injection, double duration_s = 3.8) {
  std::vector<std::string> sets = {"disturbance.tap_time_s=[]", "disturbance.tap_theta1_dot_rad_s=[]",
                                   "output.plots=false", "run.duration_s=" + std::to_string(duration_s)};
  sets.insert(sets.end(), injection.begin(), injection.end());
  return simtest::run_file("paper_experiment.toml", sets);
}

/// Every number the run recorded is finite: the true state and the loop's
/// measurements, estimates and commands.
void expect_all_finite(const sim::RunResult& r) {
  for (const sim::Row& row : r.rows) {
    for (const double v : row.x) ASSERT_TRUE(std::isfinite(v)) << row.tick;
    for (const double v : {row.u_v, row.normal_force_n, row.current_a, row.law_v}) ASSERT_TRUE(std::isfinite(v)) << row.tick;
    for (const float v : {row.meas_theta1_rad, row.meas_theta2_rad, row.est_theta1_dot_rad_s,
                          row.est_theta2_dot_rad_s, row.est_normal_force_n, row.commanded_v}) {
      ASSERT_TRUE(std::isfinite(v)) << row.tick;
    }
  }
}

/// From `tick` on (every row, also a last separation row) no voltage reaches the motor.
void expect_no_drive_from(const sim::RunResult& r, std::uint32_t tick) {
  for (const sim::Row& row : r.rows) {
    if (row.tick < tick) continue;
    ASSERT_EQ(row.u_v, 0.0) << row.tick;
    ASSERT_FALSE(row.amplifier_on) << row.tick;
  }
}

/// The ball was balanced when the fault came: the injection hits a working loop.
void expect_balanced_at_injection(const sim::RunResult& r) {
  ASSERT_GT(r.rows.size(), kInjectTick);
  const sim::Row& row = r.rows.at(kInjectTick - 1);  // the last tick before the fault
  EXPECT_EQ(row.mode, static_cast<std::uint8_t>(firmware::Mode::kBalancing));
  EXPECT_LT(std::fabs(row.x[model::kTheta1]), 0.01);
}

struct Detected {
  const char* name;
  std::vector<std::string> injection;
  FaultReason reason;
  std::uint32_t min_ticks;  ///< after the injection tick, from the check's definition
  std::uint32_t max_ticks;
};

void expect_detected(const Detected& c, const sim::RunResult& r) {
  SCOPED_TRACE(c.name);
  expect_balanced_at_injection(r);
  expect_all_finite(r);
  ASSERT_TRUE(r.fault.has_value());
  EXPECT_EQ(r.fault->reason, c.reason) << firmware::to_string(r.fault->reason);
  EXPECT_GE(r.fault->tick, kInjectTick + c.min_ticks);
  EXPECT_LE(r.fault->tick, kInjectTick + c.max_ticks);
  const sim::Row& at = r.rows.at(r.fault->tick);
  EXPECT_EQ(at.mode, static_cast<std::uint8_t>(firmware::Mode::kFault));
  EXPECT_EQ(at.fault, static_cast<std::uint8_t>(c.reason));
  EXPECT_EQ(at.commanded_v, 0.0F);
  EXPECT_EQ(at.dac_code, kZeroVoltCode);
  expect_no_drive_from(r, r.fault->tick);
  if (r.separation) {
    EXPECT_LT(r.fault->time_s, r.separation->time_s);
  }
  EXPECT_FALSE(r.watchdog_reset.has_value());
}

TEST(FaultMatrix, EachSensorAndTimingFaultIsDetectedInItsBound) {
  const Detected cases[] = {
      // The rail check reads this tick's code: detected in the tick it appears.
      {"ADC at the top rail (open sensor)", {"faults.adc_rail_time_s=3"}, FaultReason::kBallSensorRail, 0, 0},
      {"ADC at the bottom rail (shorted sensor)", {"faults.adc_rail_time_s=3", "faults.adc_rail_code=0"},
       FaultReason::kBallSensorRail, 0, 0},
      // A 0.05 rad step is 94.6 codes, beyond the 23 codes N > 0 allows per tick: that tick.
      {"sensor step of 0.05 rad", {"faults.ball_jump_time_s=3"}, FaultReason::kBallSensorJump, 0, 0},
      // Noise of 0.02 rad (37.9 codes) std: a sample pair differs by more than
      // 23 codes with probability 0.54 at the first sample and 0.67 after
      // (difference std 53.6 codes), so ten quiet ticks have probability < 1e-4.
      {"noise burst of 0.02 rad", {"faults.noise_burst_time_s=3"}, FaultReason::kBallSensorJump, 0, 10},
      // Check (b): the reading unchanged for 500 samples. The last change was
      // at or before the tick the ADC stuck, so at most 500 ticks later (check
      // (a) may come first, when the wheel accelerates).
      {"ADC stuck at its last code", {"faults.adc_stuck_time_s=3"}, FaultReason::kBallSensorFrozen, 1, 500},
      // The converter stops delivering: the first stale sample is the fault, that tick.
      {"ADC delivers no conversion", {"faults.adc_timeout_time_s=3"}, FaultReason::kSensorTimeout, 0, 0},
      // 1000 counts in one tick, beyond the 481 of the motor's no-load speed: that tick.
      {"encoder jump of 1000 counts", {"faults.encoder_jump_time_s=3"}, FaultReason::kEncoderJump, 0, 0},
      // Ticks 3000..3002 do not run; tick 3003 sees the period count advanced by 4.
      {"three ticks skipped", {"faults.skip_ticks_time_s=3", "faults.skip_ticks_count=3"},
       FaultReason::kTickSkipped, 3, 3},
      // The period count changes within the tick: found at that tick's end.
      {"a tick overruns its period", {"faults.overrun_time_s=3"}, FaultReason::kTickOverrun, 0, 0},
  };
  for (const Detected& c : cases) expect_detected(c, run_injected(c.injection));
}

TEST(FaultMatrix, SkippedTicksAreCountedAsTheyHappen) {
  // The rows of the skipped periods say so, and the DAC held its code (the
  // amplifier still drove) until the loop ran again and faulted.
  const sim::RunResult r = run_injected({"faults.skip_ticks_time_s=3", "faults.skip_ticks_count=3"});
  for (std::uint32_t k = kInjectTick; k < kInjectTick + 3; ++k) {
    EXPECT_EQ(r.rows.at(k).event, sim::RowEvent::kSkipped);
    EXPECT_TRUE(r.rows.at(k).amplifier_on);
    EXPECT_EQ(r.rows.at(k).u_v, r.rows.at(kInjectTick - 1).u_v);
  }
  // Every tick that ran completed, and only those refreshed the watchdog.
  std::uint32_t ran = 0;
  for (const sim::Row& row : r.rows) ran += row.event == sim::RowEvent::kTick ? 1U : 0U;
  EXPECT_EQ(r.completed_ticks, ran);
}

TEST(FaultMatrix, SaturationHeldLongerThanTheLimitTripsAtTheLimit) {
  // The law limited to 2 V and a 3 rad/s tap at 3 s: the law saturates and
  // cannot win. The fault comes at the 101st consecutive saturated tick
  // (controller.max_saturation_s = 0.1 s is 100 ticks; "longer than").
  const Detected c{"saturation too long",
                   {"controller.saturation_v=2", "disturbance.tap_time_s=[3]", "disturbance.tap_theta1_dot_rad_s=[3]"},
                   FaultReason::kSaturationTooLong,
                   101,
                   400};
  const sim::RunResult r = run_injected(c.injection);
  expect_detected(c, r);
  ASSERT_TRUE(r.fault.has_value());
  const std::uint32_t f = r.fault->tick;
  for (std::uint32_t k = f - 100; k <= f; ++k) {
    EXPECT_NE(r.rows.at(k).law_flags & control::kLawSaturated, 0U) << k;
  }
  EXPECT_EQ(r.rows.at(f - 101).law_flags & control::kLawSaturated, 0U);
}

TEST(FaultMatrix, ATapThatKnocksTheBallOffTripsTheNormalForceCheckBeforeItLeaves) {
  // 9 rad/s at the top: N = m_b (g - (r_w + r_b) 81) = 0.12 N just after the
  // tap, and the ball, accelerating away, cannot be held (7 rad/s already is
  // not). The loop sees the tap at the next tick at the earliest; the bound
  // that matters physically is the separation: the amplifier must be off
  // before the ball leaves the wheel.
  const Detected c{"tap of 9 rad/s",
                   {"disturbance.tap_time_s=[3]", "disturbance.tap_theta1_dot_rad_s=[9]"},
                   FaultReason::kNormalForceLow,
                   1,
                   200};
  const sim::RunResult r = run_injected(c.injection);
  expect_detected(c, r);
  ASSERT_TRUE(r.separation.has_value());
  ASSERT_TRUE(r.fault.has_value());
  EXPECT_LT(r.fault->time_s, r.separation->time_s);
}

TEST(FaultMatrix, AStuckDacIsFoundThroughWhatFollows) {
  // No readback reaches the loop, so it sees the stuck amplifier only by the
  // ball it can no longer hold: one of the operating-state checks trips, and
  // before the ball leaves the wheel (the amplifier's enable still works, so
  // 0 V really follows). The earliest possible: the ball must first travel
  // from the top to the 0.9 rad limit, which at its largest acceleration
  // (649 rad/s^2, (14)-(15)) takes sqrt(2 * 0.89 / 649) = 52 ms.
  const sim::RunResult r = run_injected({"faults.dac_stuck_time_s=3"});
  expect_balanced_at_injection(r);
  expect_all_finite(r);
  ASSERT_TRUE(r.fault.has_value());
  const FaultReason why = r.fault->reason;
  EXPECT_TRUE(why == FaultReason::kTheta1OutOfRange || why == FaultReason::kNormalForceLow ||
              why == FaultReason::kSaturationTooLong)
      << firmware::to_string(why);
  EXPECT_GE(r.fault->tick, kInjectTick + 52);
  if (r.separation) {
    EXPECT_LT(r.fault->time_s, r.separation->time_s);
  }
  expect_no_drive_from(r, r.fault->tick);
}

TEST(FaultMatrix, AnAmplifierTooWeakToHoldTheBallIsFoundThroughWhatFollows) {
  // Clipped at 0.05 V from 3 s (the loop believes in 20 V): the ball drifts
  // off and the range or N check trips before it leaves.
  const sim::RunResult r =
      run_injected({"faults.weak_amplifier_time_s=3", "faults.weak_amplifier_limit_v=0.05"}, 4.5);
  expect_balanced_at_injection(r);
  expect_all_finite(r);
  ASSERT_TRUE(r.fault.has_value());
  EXPECT_TRUE(r.fault->reason == FaultReason::kTheta1OutOfRange || r.fault->reason == FaultReason::kNormalForceLow)
      << firmware::to_string(r.fault->reason);
  if (r.separation) {
    EXPECT_LT(r.fault->time_s, r.separation->time_s);
  }
  expect_no_drive_from(r, r.fault->tick);
}

TEST(FaultMatrix, TooManySkippedTicksLetTheWatchdogResetTheBoard) {
  // 30 ticks do not run. The watchdog (13 periods, the IWDG's earliest 13.6 ms)
  // expires at the 14th period start after the last completed tick (2999):
  // tick 3013. The loop never sees the gap; the reset switches the amplifier
  // off and the board boots into idle.
  const sim::RunResult r = run_injected({"faults.skip_ticks_time_s=3", "faults.skip_ticks_count=30"});
  expect_balanced_at_injection(r);
  expect_all_finite(r);
  ASSERT_TRUE(r.watchdog_reset.has_value());
  EXPECT_EQ(r.watchdog_reset->tick, kInjectTick + 13);
  EXPECT_FALSE(r.fault.has_value());
  expect_no_drive_from(r, r.watchdog_reset->tick);
  for (const sim::Row& row : r.rows) {
    if (row.tick > r.watchdog_reset->tick) {
      EXPECT_EQ(row.mode, static_cast<std::uint8_t>(firmware::Mode::kIdle));
    }
  }
}

/// Balances to the end: no fault, on the wheel, |theta1| below 2e-3 rad (4
/// codes; the loop's quantization limit cycle is 3.6e-4 rad) over the last 0.5 s.
void expect_still_balances(const sim::RunResult& r, double duration_s) {
  expect_all_finite(r);
  EXPECT_FALSE(r.fault.has_value()) << firmware::to_string(r.fault->reason);
  EXPECT_FALSE(r.separation.has_value());
  EXPECT_FALSE(r.watchdog_reset.has_value());
  EXPECT_LT(simtest::max_over(r, duration_s - 0.5, duration_s, [](const sim::Row& row) { return row.x[0]; }),
            2e-3);
}

TEST(FaultMatrixUndetectable, AWeakerAmplifierThatStillSufficesChangesNothingVisible) {
  // 10 V instead of 20 V: balancing at the top needs far less (the paper's
  // start peaks at 1.92 V), so the loop balances and never learns of it.
  const sim::RunResult r = run_injected({"faults.weak_amplifier_time_s=3", "faults.weak_amplifier_limit_v=10"}, 5.0);
  expect_balanced_at_injection(r);
  expect_still_balances(r, 5.0);
  EXPECT_LE(simtest::max_over(r, 3.0, 5.0, [](const sim::Row& row) { return row.u_v; }), 10.0);
}

TEST(FaultMatrixUndetectable, MissedEncoderCountsShiftTheWheelButTheBallStaysUp) {
  // 100 counts missed, one per moving tick: every step stays plausible, so the
  // loop regulates its shifted wheel angle to 0 and the true wheel ends up to
  // 100 counts (0.0785 rad) away from where the fault-free run leaves it.
  const sim::RunResult ref = run_injected({}, 8.0);
  const sim::RunResult r = run_injected({"faults.encoder_missed_time_s=3"}, 8.0);
  expect_balanced_at_injection(r);
  expect_still_balances(r, 8.0);
  const double count_rad = 2.0 * std::numbers::pi / 8000.0;
  const double shift = std::fabs(r.rows.back().x[model::kTheta2] - ref.rows.back().x[model::kTheta2]);
  // The limit cycle moves the final wheel angle by a few counts either way.
  EXPECT_GT(shift, 50.0 * count_rad);
  EXPECT_LT(shift, 110.0 * count_rad);
}

TEST(FaultMatrixUndetectable, StepsAndNoiseInsideThePhysicalBoundsAreNoFault) {
  // A 0.01 rad step (18.9 codes) is motion the ball could make in one tick,
  // and 0.002 rad of noise (3.8 codes std) stays far inside the 23-code bound:
  // the loop treats both as the ball and keeps it on the wheel.
  for (const auto& injection : {std::vector<std::string>{"faults.ball_jump_time_s=3", "faults.ball_jump_rad=0.01"},
                                std::vector<std::string>{"faults.noise_burst_time_s=3", "faults.noise_burst_std_rad=0.002"}}) {
    const sim::RunResult r = run_injected(injection, 5.0);
    expect_balanced_at_injection(r);
    expect_all_finite(r);
    EXPECT_FALSE(r.fault.has_value());
    EXPECT_FALSE(r.separation.has_value());
  }
}

TEST(FaultMatrixUndetectable, ModelMismatchInsideTheToleranceBalancesOutsideItIsCaughtByItsConsequence) {
  // A wheel 10 % heavier than the model from 3 s (docs/safety.md: tolerated up
  // to +13.8 %) still balances. A motor with 4x the armature resistance cannot
  // keep up: the ball drifts off and a check trips before it leaves the wheel.
  const sim::RunResult ok = run_injected({"mismatch.time_s=3", "mismatch.wheel_inertia_fraction=0.1"}, 8.0);
  expect_balanced_at_injection(ok);
  expect_still_balances(ok, 8.0);
  const sim::RunResult bad = run_injected({"mismatch.time_s=3", "mismatch.armature_resistance_fraction=3"}, 6.0);
  expect_balanced_at_injection(bad);
  expect_all_finite(bad);
  ASSERT_TRUE(bad.fault.has_value());
  if (bad.separation) {
    EXPECT_LT(bad.fault->time_s, bad.separation->time_s);
  }
  expect_no_drive_from(bad, bad.fault->tick);
}

}  // namespace
