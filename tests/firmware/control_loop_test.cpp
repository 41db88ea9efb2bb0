// The 1 kHz loop against a scripted fake of the HAL: the conversions from raw
// codes, the encoder unwrapping, the arming window, and that every supervisor
// check trips when its condition is provoked (and not just inside its bound),
// in the tick its definition says, and that the DAC then commands 0 V with the
// amplifier off. The bounds are computed here from the paper's Table 1 and the
// rig's numbers written out, independently of firmware/'s own derivation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <algorithm>
#include <limits>

#include "ballwheel/firmware/control_loop.hpp"

namespace {

using ballwheel::firmware::ArmResult;
using ballwheel::firmware::ControlLoop;
using ballwheel::firmware::default_loop_config;
using ballwheel::firmware::FaultReason;
using ballwheel::firmware::LoopConfig;
using ballwheel::firmware::Mode;

// The rig of docs/hardware.md, written out here independently of board.hpp:
// converters referenced to the Discovery's 3.0 V; the ball sensor's 9.2 V/rad
// through a stage 1.50 V + 0.1507 v_b into a 12-bit ADC; a 12-bit DAC into an
// amplifier u = 16 (v_dac - 1.50 V).
constexpr double kVref = 3.0;
constexpr double kCodesPerVolt = 4096.0 / kVref;

// The DAC code that the amplifier turns into 0 V: 1.50 V = mid-scale, 2048.
constexpr std::uint16_t kZeroVoltCode = 2048;

std::uint16_t adc_code_for(double theta1_rad) {
  return static_cast<std::uint16_t>(std::lround((1.5 + 0.1507 * 9.2 * theta1_rad) * kCodesPerVolt));
}
constexpr double kAdcLsbRad = 1.0 / (kCodesPerVolt * 0.1507 * 9.2);  // 5.28e-4 rad
constexpr double kEncoderRadPerCount = 2.0 * 3.14159265358979323846 / 8000.0;

// The fake's tick timer advances one period per completed tick (the next
// tick starts in the next period); a test adds periods to skip ticks, or sets
// `overrun` to make the period end inside the next tick.
class FakePeripherals final : public ballwheel::hal::Peripherals {
 public:
  std::uint16_t encoder = 0;
  std::uint16_t adc = 2048;
  std::uint16_t dac = 0xFFFF;  // nothing written yet
  bool amplifier = true;       // must be switched off by the loop
  int writes = 0;
  std::uint16_t period = 0;
  bool overrun = false;        // one tick: the second read in that tick sees the next period
  int period_reads = 0;        // in the current tick
  int completed = 0;           // tick_completed() calls
  int writes_at_completion = -1;  // DAC writes when tick_completed() came last

  bool fresh = true;           // the ADC delivered this tick's conversion
  bool main_ran = true;        // the thread-mode loop ran since the previous tick
  bool supply_is_low = false;  // the PVD's output
  bool planned_clock = true;   // the board runs on its planned clock
  bool supply_low() override { return supply_is_low; }
  bool clock_as_planned() override { return planned_clock; }
  bool index_pending = false;  // an index edge latched ...
  std::uint16_t index_count = 0;  // ... at this count
  std::uint16_t encoder_count() override { return encoder; }
  std::uint16_t ball_adc_code() override { return adc; }
  bool ball_sample_fresh() override { return fresh; }
  bool main_loop_ran() override { return main_ran; }
  bool encoder_index(std::uint16_t& count) override {
    if (!index_pending) return false;
    index_pending = false;
    count = index_count;
    return true;
  }
  void write_motor_dac(std::uint16_t code) override {
    dac = code;
    ++writes;
  }
  void set_amplifier_enabled(bool enabled) override { amplifier = enabled; }
  std::uint16_t tick_period_count() override {
    const bool late = overrun && period_reads++ > 0;
    return late ? static_cast<std::uint16_t>(period + 1U) : period;
  }
  bool exact_angles(float& theta1_rad, float& theta2_rad) override {
    if (!use_exact) return false;
    theta1_rad = exact_theta1;
    theta2_rad = exact_theta2;
    return true;
  }
  bool use_exact = false;  // the host's quantization-free seam, for tests that need exact angles
  float exact_theta1 = 0.0F;
  float exact_theta2 = 0.0F;
  void tick_completed() override {
    ++completed;
    writes_at_completion = writes;
    if (overrun) overrun = false;
    period_reads = 0;
    period = static_cast<std::uint16_t>(period + 1U);
  }
};

/// The configuration of a research run far from the top: the arming window
/// opened (the tests below that start out there say so).
LoopConfig wide_window_config() {
  LoopConfig cfg = default_loop_config();
  cfg.arm_max_abs_theta1_rad = 1.5F;
  cfg.arm_max_abs_theta1_dot_rad_s = 100.0F;
  return cfg;
}

TEST(ControlLoop, IdleCommandsZeroVoltsWithAmplifierOff) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.adc = adc_code_for(0.3);  // a ball far from the top: idle must not react
  for (int i = 0; i < 10; ++i) loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_EQ(hw.writes, 10);  // every tick writes the DAC
  EXPECT_EQ(hw.dac, kZeroVoltCode);
  EXPECT_FALSE(hw.amplifier);
}

TEST(ControlLoop, ConvertsAdcCodeToBallAngleWithinOneLsb) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  for (const double theta1 : {-0.8, -0.08, 0.0, 0.0123, 0.5, 0.8}) {
    hw.adc = adc_code_for(theta1);
    loop.tick();
    // Rounding to the nearest code: error at most half an LSB (plus float rounding).
    EXPECT_NEAR(loop.telemetry().theta1_rad, theta1, 0.5 * kAdcLsbRad + 1e-6) << theta1;
  }
}

TEST(ControlLoop, UnwrapsTheSixteenBitEncoderCount) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  // Start just below the wrap and turn forward by 7 counts per tick across it,
  // then back again: the unwrapped angle follows the total count.
  std::int32_t total = 65530;
  hw.encoder = static_cast<std::uint16_t>(total);
  loop.tick();
  // The first sample sets the origin at the counter's signed value: 65530 -> -6.
  std::int32_t expected_counts = -6;
  EXPECT_NEAR(loop.telemetry().theta2_rad, expected_counts * kEncoderRadPerCount, 1e-6);
  for (int i = 0; i < 20; ++i) {
    total += 7;
    expected_counts += 7;
    hw.encoder = static_cast<std::uint16_t>(total & 0xFFFF);
    loop.tick();
    ASSERT_NEAR(loop.telemetry().theta2_rad, expected_counts * kEncoderRadPerCount, 1e-5) << i;
  }
  for (int i = 0; i < 40; ++i) {
    total -= 5;
    expected_counts -= 5;
    hw.encoder = static_cast<std::uint16_t>(total & 0xFFFF);
    loop.tick();
    ASSERT_NEAR(loop.telemetry().theta2_rad, expected_counts * kEncoderRadPerCount, 1e-5) << i;
  }
}

TEST(ControlLoop, ZeroWheelPutsTheOriginWhereTheWheelIsForAnyBootCount) {
  // Whatever the counter held at boot (the first sample takes it as a signed
  // 16-bit value: 40000 reads as -25536 counts, -20.06 rad), after zero_wheel()
  // theta2 counts from where the wheel was.
  for (const std::uint16_t boot : {std::uint16_t{0}, std::uint16_t{123}, std::uint16_t{32767},
                                   std::uint16_t{32768}, std::uint16_t{40000}, std::uint16_t{65535}}) {
    FakePeripherals hw;
    ControlLoop loop(hw, default_loop_config());
    hw.encoder = boot;
    loop.tick();
    ASSERT_TRUE(loop.zero_wheel());
    hw.encoder = static_cast<std::uint16_t>(boot + 5U);  // the wheel moved 5 counts meanwhile
    loop.tick();
    EXPECT_EQ(loop.telemetry().theta2_rad, 0.0F) << boot;
    for (int i = 1; i <= 30; ++i) {
      hw.encoder = static_cast<std::uint16_t>(boot + 5U + 3U * static_cast<unsigned>(i));
      loop.tick();
    }
    EXPECT_NEAR(loop.telemetry().theta2_rad, 90.0 * kEncoderRadPerCount, 1e-6) << boot;
  }
}

TEST(ControlLoop, ZeroWheelLeavesTheRateEstimateAlone) {
  // Zeroing while the wheel turns at 4 counts per tick (3.14 rad/s): the
  // estimate must not see the jump of the origin (a 2.4 rad step would read
  // as 2400 rad/s through the backward difference).
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  for (int i = 0; i < 300; ++i) {
    hw.encoder = static_cast<std::uint16_t>(4 * i);
    loop.tick();
    if (i == 200) {
      ASSERT_TRUE(loop.zero_wheel());
    }
    if (i >= 150) {
      ASSERT_NEAR(loop.telemetry().theta2_dot_rad_s, 4.0 * kEncoderRadPerCount / 1e-3, 1e-3) << i;
    }
  }
  EXPECT_NEAR(loop.telemetry().theta2_rad, 4.0 * (299 - 201) * kEncoderRadPerCount, 1e-5);
}

TEST(ControlLoop, ZeroWheelIsRefusedWhileBalancingAndComesBeforeAnArmInTheSameTick) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.encoder = 500;
  loop.tick();
  // Zero and arm in one go: the tick zeroes first, then grants the arm.
  ASSERT_TRUE(loop.zero_wheel());
  loop.arm();
  loop.tick();
  ASSERT_EQ(loop.mode(), Mode::kBalancing);
  EXPECT_EQ(loop.telemetry().theta2_rad, 0.0F);
  // While balancing a zero would be a step in xi1: refused, theta2 keeps counting.
  hw.encoder = 510;
  EXPECT_FALSE(loop.zero_wheel());
  loop.tick();
  EXPECT_NEAR(loop.telemetry().theta2_rad, 10.0 * kEncoderRadPerCount, 1e-6);
}

TEST(ControlLoop, EstimatesWheelRateOfAConstantRotation) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  // 4 counts per 1 ms tick = 4 * 2 pi / 8000 rad/ms = 3.1416 rad/s.
  for (int i = 0; i < 300; ++i) {
    hw.encoder = static_cast<std::uint16_t>(4 * i);
    loop.tick();
  }
  // After 300 ms the 50 Hz filter has long settled on the exact difference.
  EXPECT_NEAR(loop.telemetry().theta2_dot_rad_s, 4.0 * kEncoderRadPerCount / 1e-3, 1e-3);
}

TEST(ControlLoop, BalancingAtTheTopCommandsAboutZeroVolts) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  loop.arm();
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
  EXPECT_TRUE(hw.amplifier);
  EXPECT_EQ(hw.dac, kZeroVoltCode);  // x = 0 gives u = 0 exactly
}

TEST(ControlLoop, BalancingPushesTheWheelTowardTheBall) {
  // Ball displaced to +0.08 rad at rest: the law (37) at x = [0.08, 0, 0, 0]
  // is u = -(K1 r + (K3 + b)(br-cq) sin / x1 ...) / ... < 0: about -1.83 V for
  // Table 1 and the paper's gains (the paper's experiment starts at -0.08 rad
  // and Fig. 8 opens with a positive voltage of that size).
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.adc = adc_code_for(0.08);
  loop.arm();
  loop.tick();
  const double u = loop.telemetry().commanded_v;
  EXPECT_LT(u, -1.5);
  EXPECT_GT(u, -2.2);
  // The DAC code is the amplifier's inverse: (1.5 V + u / 16) * 4096 / 3.0 V (+-0.5 code).
  EXPECT_NEAR(hw.dac, (1.5 + u / 16.0) * kCodesPerVolt, 0.5 + 1e-3);
}

// Runs the loop armed; returns the tick (1-based) at which it latched a fault, 0 if none.
template <typename Script>
int ticks_until_fault(ControlLoop& loop, int max_ticks, Script script) {
  loop.arm();
  for (int k = 1; k <= max_ticks; ++k) {
    script(k);
    loop.tick();
    if (loop.mode() == Mode::kFault) return k;
  }
  return 0;
}

void expect_safe(const ControlLoop& loop, const FakePeripherals& hw, FaultReason reason) {
  EXPECT_EQ(loop.mode(), Mode::kFault);
  EXPECT_EQ(loop.telemetry().fault, reason);
  EXPECT_EQ(hw.dac, kZeroVoltCode) << "0 V in the tick the fault is detected";
  EXPECT_FALSE(hw.amplifier);
  EXPECT_EQ(loop.telemetry().commanded_v, 0.0F);
}

TEST(ControlLoopFaults, Theta1BeyondTheSensorRangeTrips) {
  // On either side of the top.
  for (const double side : {1.0, -1.0}) {
    FakePeripherals hw;
    LoopConfig cfg = wide_window_config();
    cfg.max_saturated_ticks = 100000;  // the law saturates beyond ~0.75 rad: that check would come first
    ControlLoop loop(hw, cfg);
    // Walk the ball slowly outwards (0.1 mrad/tick, so N stays ~ m g cos theta1).
    const int k = ticks_until_fault(loop, 20000, [&](int tick) {
      hw.adc = adc_code_for(side * (0.5 + 1e-4 * tick));
    });
    ASSERT_GT(k, 0) << side;
    expect_safe(loop, hw, FaultReason::kTheta1OutOfRange);
    // The limit is 0.9 rad: the fault comes within one ADC step of crossing it.
    const double theta1_at_fault = 0.5 + 1e-4 * k;
    EXPECT_NEAR(theta1_at_fault, 0.9, 2 * kAdcLsbRad) << side;
  }
}

TEST(ControlLoopFaults, LowNormalForceTrips) {
  // A ball moving at 11 rad/s: (16) gives N = m_b (g cos th1 - (r_w + r_b) th1'^2)
  // = 0.042 (9.81 cos th1 - 0.086 * 121) < 0 for every th1: the ball is leaving.
  // (11 mrad per tick is 20.8 codes, inside the 23-code jump bound.)
  FakePeripherals hw;
  ControlLoop loop(hw, wide_window_config());
  const int k = ticks_until_fault(loop, 150, [&](int tick) {
    hw.adc = adc_code_for(-0.7 + 0.011 * tick);
  });
  ASSERT_GT(k, 0);
  expect_safe(loop, hw, FaultReason::kNormalForceLow);
  // The rate estimate must first rise through sqrt((g - 0.02/m_b)/0.086) = 10.4 rad/s:
  // a few filter time constants (50 Hz: ~3 ms each), well before theta1 leaves the range.
  EXPECT_GT(k, 2);
  EXPECT_LT(k, 40);
  EXPECT_LT(loop.telemetry().normal_force_check_n, 0.02F);
}

TEST(ControlLoopFaults, SlowBallKeepsNormalForcePositive) {
  // Control for the test above: the same sweep at 1.2 rad/s (N ~ 0.41 N) runs clean.
  FakePeripherals hw;
  ControlLoop loop(hw, wide_window_config());
  const int k = ticks_until_fault(loop, 1000, [&](int tick) {
    hw.adc = adc_code_for(-0.6 + 0.0012 * tick);
  });
  EXPECT_EQ(k, 0);
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
}

TEST(ControlLoopFaults, NonFiniteCalibrationIsNeverArmed) {
  // A NaN ball angle is outside every window: the loop refuses to arm.
  LoopConfig cfg = default_loop_config();
  cfg.board.ball_zero_offset_rad = std::numeric_limits<float>::quiet_NaN();
  FakePeripherals hw;
  ControlLoop loop(hw, cfg);
  EXPECT_EQ(ticks_until_fault(loop, 5, [](int) {}), 0);
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_EQ(loop.telemetry().arm, ArmResult::kRefusedTheta1);
  EXPECT_EQ(hw.dac, kZeroVoltCode);
  EXPECT_FALSE(hw.amplifier);
}

TEST(ControlLoopFaults, NonFiniteMeasurementTrips) {
  // A NaN wheel angle (through the exact-angle seam: no code can be NaN) while
  // the ball reading is fine: armed, then the state check trips in that tick.
  FakePeripherals hw;
  hw.use_exact = true;
  hw.exact_theta2 = std::numeric_limits<float>::quiet_NaN();
  ControlLoop loop(hw, default_loop_config());
  EXPECT_EQ(ticks_until_fault(loop, 5, [](int) {}), 1);
  expect_safe(loop, hw, FaultReason::kNonFinite);
}

TEST(ControlLoopFaults, NonFiniteLawTrips) {
  LoopConfig cfg = default_loop_config();
  cfg.law.gains[0] = std::numeric_limits<float>::infinity();
  FakePeripherals hw;
  hw.adc = adc_code_for(0.05);  // xi1 != 0, so K1 xi1 is infinite
  ControlLoop loop(hw, cfg);
  EXPECT_EQ(ticks_until_fault(loop, 5, [](int) {}), 1);
  expect_safe(loop, hw, FaultReason::kNonFinite);
}

TEST(ControlLoopFaults, LawDomainGuardTrips) {
  // With the range check opened up, the law's own guard (|x1| -> pi/2) is the
  // last line: a ball at 1.0 rad with the guard set at 0.95 rad.
  LoopConfig cfg = default_loop_config();
  cfg.max_abs_theta1_rad = 10.0F;
  cfg.normal_force_margin_n = -1.0F;
  cfg.law.min_cos_theta1 = std::cos(0.95F);
  cfg.adc_rail_margin_codes = 0;  // and the rail check off: 4095 is a rail
  cfg.arm_max_abs_theta1_rad = 1.5F;
  FakePeripherals hw;
  hw.adc = 4095;  // the top of the ADC: 1.08 rad
  ControlLoop loop(hw, cfg);
  EXPECT_EQ(ticks_until_fault(loop, 5, [](int) {}), 1);
  expect_safe(loop, hw, FaultReason::kLawOutsideDomain);
}

TEST(ControlLoopFaults, FaultStaysLatchedUntilReset) {
  FakePeripherals hw;
  ControlLoop loop(hw, wide_window_config());
  hw.adc = adc_code_for(0.95);
  loop.arm();
  loop.tick();
  ASSERT_EQ(loop.mode(), Mode::kFault);
  // The condition goes away; the fault does not, and neither arm() nor time clears it.
  hw.adc = adc_code_for(0.0);
  loop.tick();
  loop.arm();
  for (int i = 0; i < 100; ++i) loop.tick();
  expect_safe(loop, hw, FaultReason::kTheta1OutOfRange);
  EXPECT_EQ(loop.telemetry().arm, ArmResult::kRefusedFault);
  loop.reset_fault();
  hw.adc = static_cast<std::uint16_t>(hw.adc + 1U);  // the sensor moves (a frozen code would trip)
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_EQ(loop.telemetry().fault, FaultReason::kNone);
  EXPECT_EQ(hw.dac, kZeroVoltCode);
  loop.arm();
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
  EXPECT_TRUE(hw.amplifier);
}

TEST(ControlLoop, DisarmReturnsToIdleAtZeroVolts) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.adc = adc_code_for(0.12);
  loop.arm();
  loop.tick();
  ASSERT_NE(hw.dac, kZeroVoltCode);
  loop.disarm();
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_EQ(hw.dac, kZeroVoltCode);
  EXPECT_FALSE(hw.amplifier);
}

// ---------------------------------------------------------------------------
// Arming

/// Ticks with the ball held at theta1 (at rest), then an arm request and one tick.
ArmResult arm_at(FakePeripherals& hw, ControlLoop& loop, double theta1_rad) {
  hw.adc = adc_code_for(theta1_rad);
  for (int i = 0; i < 20; ++i) loop.tick();  // the rate estimate settles at 0
  loop.arm();
  loop.tick();
  return loop.telemetry().arm;
}

TEST(ControlLoopArming, ThePapersStartIsArmable) {
  // Fig. 6: theta1(0) = -0.08 rad at rest must be inside the default window.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  EXPECT_EQ(arm_at(hw, loop, -0.08), ArmResult::kArmed);
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
  EXPECT_TRUE(hw.amplifier);
}

TEST(ControlLoopArming, TheWindowIsTheDocumentedAngle) {
  // 0.15 rad (docs/safety.md); the measured angle is the code's, within half an LSB.
  for (const double theta1 : {0.15 - kAdcLsbRad, -(0.15 - kAdcLsbRad)}) {
    FakePeripherals hw;
    ControlLoop loop(hw, default_loop_config());
    EXPECT_EQ(arm_at(hw, loop, theta1), ArmResult::kArmed) << theta1;
  }
  for (const double theta1 : {0.15 + kAdcLsbRad, -(0.15 + kAdcLsbRad), 0.2617, 0.8}) {
    FakePeripherals hw;
    ControlLoop loop(hw, default_loop_config());
    EXPECT_EQ(arm_at(hw, loop, theta1), ArmResult::kRefusedTheta1) << theta1;
    EXPECT_EQ(loop.mode(), Mode::kIdle);
    EXPECT_EQ(hw.dac, kZeroVoltCode);
    EXPECT_FALSE(hw.amplifier);
  }
}

TEST(ControlLoopArming, AMovingBallIsRefusedAndTheRequestIsNotKept) {
  // Either way: 1 rad/s = 1.89 codes per tick, inside the angle window: refused on the rate.
  for (const double way : {1.0, -1.0}) {
    FakePeripherals hw;
    ControlLoop loop(hw, default_loop_config());
    double theta1 = -0.05 * way;
    for (int i = 0; i < 50; ++i) {
      theta1 += 1e-3 * way;
      hw.adc = adc_code_for(theta1);
      loop.tick();
    }
    loop.arm();
    theta1 += 1e-3 * way;
    hw.adc = adc_code_for(theta1);
    loop.tick();
    EXPECT_EQ(loop.telemetry().arm, ArmResult::kRefusedRate) << way;
    EXPECT_EQ(loop.mode(), Mode::kIdle);
    // The ball stops inside the window: a refused request does not arm it later.
    for (int i = 0; i < 100; ++i) {
      hw.adc = static_cast<std::uint16_t>(adc_code_for(0.0) + (i % 2));  // at rest, one code of flicker
      loop.tick();
    }
    EXPECT_EQ(loop.mode(), Mode::kIdle);
    EXPECT_FALSE(hw.amplifier);
  }
}

TEST(ControlLoopArming, DisarmStopsAtOnceAndDropsAPendingRequest) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  loop.arm();
  loop.disarm();
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_EQ(loop.telemetry().arm, ArmResult::kNone);
}

// ---------------------------------------------------------------------------
// The supervisor's checks. Each starts balancing at the top, then provokes
// one condition; the fault must come in the tick the check's definition says.

/// Arms at theta1 = 0 and runs `ticks` quiet ticks (the code flickers by one
/// so that no check but the one under test can trip).
void balance_at_top(FakePeripherals& hw, ControlLoop& loop, int ticks = 30) {
  hw.adc = adc_code_for(0.0);
  loop.arm();
  for (int i = 0; i < ticks; ++i) {
    hw.adc = static_cast<std::uint16_t>(adc_code_for(0.0) + (i % 2));
    loop.tick();
    ASSERT_EQ(loop.mode(), Mode::kBalancing) << i;
  }
}

TEST(ControlLoopSupervisor, BallSensorAtARailTripsInThatTick) {
  // Rails: codes 0..7 and 4088..4095 (an 8-code margin).
  for (const std::uint16_t code : {std::uint16_t{4095}, std::uint16_t{4088}, std::uint16_t{0}, std::uint16_t{7}}) {
    FakePeripherals hw;
    ControlLoop loop(hw, default_loop_config());
    balance_at_top(hw, loop);
    hw.adc = code;
    loop.tick();
    expect_safe(loop, hw, FaultReason::kBallSensorRail);
  }
}

TEST(ControlLoopSupervisor, JustInsideTheRailsIsNoRail) {
  // 8 and 4087 are no rail; walk there slowly (3 codes per tick) with the
  // angle check opened so that only the rail check could trip.
  for (const int target : {8, 4087}) {
    LoopConfig cfg = default_loop_config();
    cfg.max_abs_theta1_rad = 10.0F;
    cfg.normal_force_margin_n = -1.0F;
    cfg.law.min_cos_theta1 = -1.0F;
    cfg.max_saturated_ticks = 100000;
    FakePeripherals hw;
    ControlLoop loop(hw, cfg);
    balance_at_top(hw, loop);
    int code = 2048;
    while (code != target) {
      code += target > code ? std::min(3, target - code) : -std::min(3, code - target);
      hw.adc = static_cast<std::uint16_t>(code);
      loop.tick();
      ASSERT_NE(loop.telemetry().fault, FaultReason::kBallSensorRail) << code;
    }
  }
}

/// The largest physically possible change of the ball code in one tick:
/// N > 0 needs theta1_dot^2 < g / (r_w + r_b) (16), and one tick is 1 ms;
/// plus 2 codes for quantization and noise. Table 1 written out.
int max_ball_step_codes() {
  const double max_rate = std::sqrt(9.81 / (0.075 + 0.011));  // 10.68 rad/s
  return static_cast<int>(std::ceil(max_rate * 1e-3 / kAdcLsbRad)) + 2;  // 21 + 2
}

TEST(ControlLoopSupervisor, BallSensorJumpBeyondThePhysicalBoundTripsInThatTick) {
  ASSERT_EQ(max_ball_step_codes(), 23);
  for (const int sign : {1, -1}) {
    FakePeripherals hw;
    ControlLoop loop(hw, default_loop_config());
    balance_at_top(hw, loop);
    hw.adc = static_cast<std::uint16_t>(hw.adc + sign * (max_ball_step_codes() + 1));
    loop.tick();
    expect_safe(loop, hw, FaultReason::kBallSensorJump);
  }
}

TEST(ControlLoopSupervisor, BallStepAtThePhysicalBoundIsNoJump) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  balance_at_top(hw, loop);
  hw.adc = static_cast<std::uint16_t>(hw.adc + max_ball_step_codes());
  loop.tick();
  EXPECT_NE(loop.telemetry().fault, FaultReason::kBallSensorJump);
}

TEST(ControlLoopSupervisor, FrozenBallSensorTripsAfterHalfASecond) {
  // The reading never changes while balancing: check (b) trips when it has
  // been the same for 500 consecutive samples, i.e. 500 ticks after the last
  // change, not before.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  balance_at_top(hw, loop);
  const std::uint16_t frozen = static_cast<std::uint16_t>(hw.adc + 1U);  // the last change
  int k = 0;
  for (; k < 600 && loop.mode() != Mode::kFault; ++k) {
    hw.adc = frozen;
    loop.tick();
  }
  // Tick 0 is the change itself; ticks 1..500 repeat it.
  EXPECT_EQ(k, 501);
  expect_safe(loop, hw, FaultReason::kBallSensorFrozen);
}

TEST(ControlLoopSupervisor, ABallHeldStillBeforeArmingIsNoFrozenSensor) {
  // Check (b) counts unchanged readings while balancing: a ball held still
  // by the user's hand (or a very quiet, averaged sensor) for 2 s before the
  // arm is granted balances, and trips only after 500 balancing ticks with
  // the same reading, not at the arm.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.adc = adc_code_for(0.0);
  for (int i = 0; i < 2000; ++i) loop.tick();
  ASSERT_EQ(loop.mode(), Mode::kIdle);
  loop.arm();
  int k = 0;
  for (; k < 600 && loop.mode() != Mode::kFault; ++k) loop.tick();
  EXPECT_EQ(loop.telemetry().arm, ArmResult::kArmed);
  // The arming tick is the first balancing tick with the held reading: the
  // 500th such tick trips (k counts the ticks from the arming one on).
  EXPECT_EQ(k, 500);
  expect_safe(loop, hw, FaultReason::kBallSensorFrozen);
}

/// Check (a)'s bound, from (14) and the paper's Table 1: a ball held within
/// one code q over W = 50 ms by a constant acceleration has |theta1''| <= 8 q / W^2,
/// so the wheel's rate may change over W by (7 R / 2 r_w) 8 q / W plus the
/// gravity term (5 g W / 2 r_w)(|theta1| + q), with a 0.25 rad/s margin for the estimate.
double frozen_rate_bound(double theta1) {
  const double rw = 0.075, rb = 0.011, g = 9.81, W = 0.05;
  const double R = rw + rb;
  return 0.25 + 7.0 * R / (2.0 * rw) * 8.0 * kAdcLsbRad / W + 5.0 * g * W / (2.0 * rw) * (std::fabs(theta1) + kAdcLsbRad);
}

/// Balancing at the top, the ball code frozen while the encoder follows a
/// parabola of angular acceleration accel (rad/s^2). Returns the number of
/// frozen samples at the fault (0: none within 400).
int frozen_with_wheel_acceleration(double accel) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  balance_at_top(hw, loop);
  const std::uint16_t frozen = static_cast<std::uint16_t>(hw.adc + 1U);
  for (int n = 0; n <= 400; ++n) {
    const double t = n * 1e-3;
    hw.adc = frozen;
    hw.encoder = static_cast<std::uint16_t>(static_cast<int>(std::floor(0.5 * accel * t * t / kEncoderRadPerCount)) & 0xFFFF);
    loop.tick();
    if (loop.mode() == Mode::kFault) {
      EXPECT_EQ(loop.telemetry().fault, FaultReason::kBallSensorFrozen);
      EXPECT_EQ(hw.dac, kZeroVoltCode);
      EXPECT_FALSE(hw.amplifier);
      return n;
    }
  }
  return 0;
}

TEST(ControlLoopSupervisor, FrozenBallSensorWhileTheWheelAcceleratesTripsAtTheFirstWindow) {
  // About 0.61 rad/s per 50 ms near the top: a wheel accelerating at 1.5x
  // that trips at the first check, 20 samples of lead-in + 50 of window after
  // the last change; at 0.5x it does not (check (b) would, at 500).
  const double bound = frozen_rate_bound(kAdcLsbRad);
  EXPECT_NEAR(bound, 0.61, 0.01);
  for (const double way : {1.0, -1.0}) {  // the rate's change either way
    EXPECT_EQ(frozen_with_wheel_acceleration(way * 1.5 * bound / 0.05), 70) << way;
    EXPECT_EQ(frozen_with_wheel_acceleration(way * 0.5 * bound / 0.05), 0) << way;
  }
}

TEST(ControlLoopSupervisor, FrozenCheckAAllowsMoreWheelAccelerationAwayFromTheTop) {
  // At theta1 = 0.1 rad gravity alone accelerates the ball, so the wheel may
  // change its rate by (5 g W / 2 r_w)(|theta1| + q) more while the ball stays
  // within one code: 2.23 rad/s per 50 ms instead of the top's 0.61. The ball
  // held at 0.1 rad while the wheel accelerates at 0.7x that bound is no fault
  // (until check (b)); at 1.5x it trips at the first window.
  const double theta1 = 0.1;
  const double bound = frozen_rate_bound(theta1);
  EXPECT_NEAR(bound, 2.23, 0.01);
  for (const double factor : {0.7, 1.5}) {
    FakePeripherals hw;
    ControlLoop loop(hw, default_loop_config());
    const std::uint16_t held = adc_code_for(theta1);
    hw.adc = held;
    loop.arm();
    for (int i = 0; i < 30; ++i) {  // balancing at 0.1 rad, the code flickering by one
      hw.adc = static_cast<std::uint16_t>(held + (i % 2));
      loop.tick();
    }
    ASSERT_EQ(loop.mode(), Mode::kBalancing);
    const double accel = factor * bound / 0.05;
    int frozen_at = 0;
    for (int n = 0; n <= 400 && frozen_at == 0; ++n) {
      const double t = n * 1e-3;
      hw.adc = static_cast<std::uint16_t>(held + 2U);  // sample 0 is the last change
      hw.encoder = static_cast<std::uint16_t>(static_cast<int>(std::floor(0.5 * accel * t * t / kEncoderRadPerCount)) & 0xFFFF);
      loop.tick();
      if (loop.mode() == Mode::kFault) frozen_at = n;
    }
    if (factor < 1.0) {
      EXPECT_EQ(frozen_at, 0) << "tripped " << ballwheel::firmware::to_string(loop.telemetry().fault);
    } else {
      EXPECT_EQ(frozen_at, 70);
      expect_safe(loop, hw, FaultReason::kBallSensorFrozen);
    }
  }
}

TEST(ControlLoopSupervisor, EncoderJumpBeyondTheMotorsNoLoadSpeedTrips) {
  // u / K_m = 20 / 0.0662 = 302 rad/s, 384.6 counts per 1 ms tick; +25 %: 481.
  const double no_load_counts = 20.0 / 0.0662 * 1e-3 / kEncoderRadPerCount;
  const int bound = static_cast<int>(std::ceil(1.25 * no_load_counts));
  ASSERT_EQ(bound, 481);
  for (const int step : {bound + 1, -(bound + 1), 30000}) {
    FakePeripherals hw;
    ControlLoop loop(hw, default_loop_config());
    balance_at_top(hw, loop);
    hw.encoder = static_cast<std::uint16_t>(hw.encoder + step);
    loop.tick();
    expect_safe(loop, hw, FaultReason::kEncoderJump);
  }
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  balance_at_top(hw, loop);
  hw.encoder = static_cast<std::uint16_t>(hw.encoder + bound);
  loop.tick();
  EXPECT_NE(loop.telemetry().fault, FaultReason::kEncoderJump);
}

TEST(ControlLoopSupervisor, SkippedTicksTripAtTheNextTick) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  balance_at_top(hw, loop);
  hw.period = static_cast<std::uint16_t>(hw.period + 2U);  // two periods without a tick
  loop.tick();
  expect_safe(loop, hw, FaultReason::kTickSkipped);
  EXPECT_EQ(loop.telemetry().skipped_periods, 2U);
}

TEST(ControlLoopSupervisor, TheCountWrapsWithoutAFault) {
  // The period count is 16 bits: 65535 -> 0 is one period.
  FakePeripherals hw;
  hw.period = 65530;
  ControlLoop loop(hw, default_loop_config());
  balance_at_top(hw, loop, 20);
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
  EXPECT_LT(hw.period, 65530U);
}

TEST(ControlLoopSupervisor, AnOverrunTripsInTheTickThatOverranAndItsOutputIsZero) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  balance_at_top(hw, loop);
  for (int i = 0; i < 10; ++i) {  // walk out to 100 codes (0.053 rad): the law commands about -1.2 V
    hw.adc = static_cast<std::uint16_t>(hw.adc + 10U);
    loop.tick();
  }
  ASSERT_EQ(loop.mode(), Mode::kBalancing);
  ASSERT_LT(loop.telemetry().commanded_v, -0.5F);
  hw.adc = static_cast<std::uint16_t>(hw.adc + 10U);
  hw.overrun = true;
  const int writes_before = hw.writes;
  loop.tick();
  expect_safe(loop, hw, FaultReason::kTickOverrun);
  // The law's voltage was written, then replaced by 0 V within the same tick.
  EXPECT_EQ(hw.writes, writes_before + 2);
}

TEST(ControlLoopSupervisor, TimingChecksCanBeTurnedOffForTheEmulator) {
  LoopConfig cfg = default_loop_config();
  cfg.supervise_tick_timing = false;
  FakePeripherals hw;
  ControlLoop loop(hw, cfg);
  balance_at_top(hw, loop);
  hw.period = static_cast<std::uint16_t>(hw.period + 7U);
  loop.tick();
  hw.overrun = true;
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
}

TEST(ControlLoopSupervisor, SaturationLongerThanTheLimitTrips) {
  // The law limited to 1 V and the ball held at 0.1 rad: (37) asks for about
  // -2.3 V, so every tick saturates; the fault comes when the count exceeds
  // 100, i.e. at the 101st saturated tick, and not before.
  LoopConfig cfg = default_loop_config();
  cfg.law.saturation_v = 1.0F;
  FakePeripherals hw;
  ControlLoop loop(hw, cfg);
  int k = 0;
  const int fault_tick = ticks_until_fault(loop, 200, [&](int tick) {
    k = tick;
    hw.adc = static_cast<std::uint16_t>(adc_code_for(0.1) + (tick % 2));
  });
  EXPECT_EQ(fault_tick, 101);
  expect_safe(loop, hw, FaultReason::kSaturationTooLong);
  EXPECT_EQ(k, 101);
}

TEST(ControlLoopSupervisor, SaturationInShortBurstsNeverTripsAndEachUnsaturatedTickRestartsTheCount) {
  // "More than 100 consecutive ticks": a ball swinging slowly about the angle
  // where (37) reaches the 1 V limit saturates in bursts shorter than that,
  // many more than 100 saturated ticks in all. The count the loop reports is
  // the length of the current burst (recounted here from each tick's
  // saturation flag), 0 after every unsaturated tick, and nothing trips.
  LoopConfig cfg = default_loop_config();
  cfg.law.saturation_v = 1.0F;
  FakePeripherals hw;
  ControlLoop loop(hw, cfg);
  const double kPeriodTicks = 120.0;
  std::uint32_t run = 0;
  std::uint32_t longest = 0;
  int saturated = 0;
  int bursts = 0;
  const int k = ticks_until_fault(loop, 1200, [&](int tick) {
    // 0.045 +- 0.02 rad over 120 ms: at most 1.1 rad/s, 2 codes per tick.
    hw.adc = adc_code_for(0.045 + 0.02 * std::sin(2.0 * 3.14159265358979 * tick / kPeriodTicks));
    if (tick > 1) {
      const bool sat = (loop.telemetry().law_flags & ballwheel::control::kLawSaturated) != 0U;
      bursts += sat && run == 0 ? 1 : 0;
      run = sat ? run + 1U : 0U;
      saturated += sat ? 1 : 0;
      longest = std::max(longest, run);
      ASSERT_EQ(loop.telemetry().saturated_ticks, run) << tick;
    }
  });
  EXPECT_EQ(k, 0) << "tripped " << ballwheel::firmware::to_string(loop.telemetry().fault);
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
  EXPECT_GT(saturated, 300);  // in all, three times the limit
  EXPECT_GE(bursts, 5);
  EXPECT_LE(longest, 100U);
}

TEST(ControlLoopSupervisor, ArmRequestsWhileBalancingDoNotRestartTheSaturationCount) {
  // arm() decides only in idle: requests repeated while the law saturates
  // (a script, a second operator) neither re-arm nor restart the count, so the
  // fault still comes at the 101st saturated tick.
  LoopConfig cfg = default_loop_config();
  cfg.law.saturation_v = 1.0F;
  FakePeripherals hw;
  ControlLoop loop(hw, cfg);
  const int fault_tick = ticks_until_fault(loop, 200, [&](int tick) {
    hw.adc = static_cast<std::uint16_t>(adc_code_for(0.1) + (tick % 2));
    if (tick > 1) loop.arm();
  });
  EXPECT_EQ(fault_tick, 101);
  expect_safe(loop, hw, FaultReason::kSaturationTooLong);
}

TEST(ControlLoopSupervisor, TheFirstFaultsReasonIsKept) {
  // Latched faults keep the reason that stopped the motor: a later report (the
  // PIL link timing out after the loop stopped) does not replace it.
  FakePeripherals hw;
  ControlLoop loop(hw, wide_window_config());
  hw.adc = adc_code_for(0.95);
  loop.arm();
  loop.tick();
  ASSERT_EQ(loop.telemetry().fault, FaultReason::kTheta1OutOfRange);
  loop.report_fault(FaultReason::kLinkTimeout);
  loop.tick();
  expect_safe(loop, hw, FaultReason::kTheta1OutOfRange);
}

TEST(ControlLoopSupervisor, ResetFaultActsOnlyOnALatchedFault) {
  // reset_fault() clears a latched fault to idle; while balancing it is not a
  // disarm (a reset sent over the link must not drop a balancing ball), and
  // in idle it leaves a pending arm request alone.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  balance_at_top(hw, loop);
  loop.reset_fault();
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
  for (int i = 0; i < 5; ++i) {
    hw.adc = static_cast<std::uint16_t>(adc_code_for(0.0) + (i % 2));
    loop.tick();
  }
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
  EXPECT_TRUE(hw.amplifier);
  EXPECT_EQ(loop.telemetry().arm, ArmResult::kArmed);

  loop.disarm();
  loop.tick();
  ASSERT_EQ(loop.mode(), Mode::kIdle);
  loop.arm();
  loop.reset_fault();
  hw.adc = static_cast<std::uint16_t>(hw.adc + 1U);
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
}

TEST(ControlLoopSupervisor, EveryTickEndsWithOneCompletionAfterItsLastWrite) {
  // The watchdog is refreshed by tick_completed() only: once per tick, in
  // every mode, after the tick's outputs.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  for (int i = 0; i < 5; ++i) loop.tick();  // idle
  balance_at_top(hw, loop, 5);
  hw.adc = 4095;
  loop.tick();  // fault
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kFault);
  EXPECT_EQ(hw.completed, 12);
  EXPECT_EQ(hw.writes_at_completion, hw.writes);
}

TEST(ControlLoopNormalForce, TheLagCompensatedRateIsExactForAConstantAcceleration) {
  // A ball accelerating uniformly, theta1 = -0.5 + 0.5 a t^2 (exact angles, no
  // quantization): the filtered backward difference lags the true rate by
  // T/2 + the filter's DC group delay (sqrt 2 / w_c for a 2nd-order Butterworth,
  // ~4.5 ms; 5.0 ms in all), and the lag-compensated rate the N check uses has
  // no lag once the filter has settled. N of (16) from the true state:
  const double a = 60.0, mb = 0.042, g = 9.81, R = 0.086;
  FakePeripherals hw;
  hw.use_exact = true;
  ControlLoop loop(hw, wide_window_config());
  loop.arm();
  double err_check = 0.0;
  double err_plain = 0.0;
  for (int k = 0; k <= 120; ++k) {
    const double t = k * 1e-3;
    const double theta1 = -0.5 + 0.5 * a * t * t;
    hw.exact_theta1 = static_cast<float>(theta1);
    loop.tick();
    if (k >= 60) {  // 60 ms: ten filter time constants
      const double n_true = mb * (g * std::cos(theta1) - R * (a * t) * (a * t));
      err_check = std::max(err_check, std::fabs(loop.telemetry().normal_force_check_n - n_true));
      err_plain = std::max(err_plain, std::fabs(loop.telemetry().normal_force_n - n_true));
    }
  }
  // The plain estimate is 5 ms x 60 rad/s^2 = 0.3 rad/s slow at 7.2 rad/s:
  // dN = 2 m_b R w dw = 0.016 N. The compensated one only suffers float
  // rounding of the rate (1e-6 rad / 1 ms ~ 1e-3 rad/s, x 2 m_b R w): < 1e-3 N.
  EXPECT_GT(err_plain, 0.01);
  EXPECT_LT(err_check, 1e-3);
}

// ---- issue 10: the HAL's converter time-out and the thread-mode watch as loop faults ----

TEST(ControlLoopSupervisor, AStaleBallSampleTripsSensorTimeoutInThatTick) {
  // The converter did not deliver this tick's sample: the code is the previous
  // one and no check on it can be trusted, so the first stale tick latches the
  // fault; reset_fault() clears it like any other, and a fresh sample arms again.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  const int k = ticks_until_fault(loop, 50, [&](int tick) { hw.fresh = tick != 20; });
  EXPECT_EQ(k, 20);
  expect_safe(loop, hw, FaultReason::kSensorTimeout);
  hw.fresh = true;  // the converter recovered
  loop.reset_fault();
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_EQ(loop.telemetry().fault, FaultReason::kNone);
  loop.arm();
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
}

TEST(ControlLoopSupervisor, StaleSamplesInIdleOnlyReport) {
  // In idle the loop only reports: stale samples latch nothing (and the output
  // stays 0 V, amplifier off); arming on a stale sample faults in that tick.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.fresh = false;
  for (int i = 0; i < 10; ++i) loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_EQ(hw.dac, kZeroVoltCode);
  EXPECT_FALSE(hw.amplifier);
  loop.arm();
  loop.tick();
  expect_safe(loop, hw, FaultReason::kSensorTimeout);
}

TEST(ControlLoopSupervisor, AMainLoopSilentForMoreThan100msTripsAtThe101stTick) {
  // The documented bound: 100 ms of silence at 1 kHz = 100 ticks are tolerated,
  // the 101st consecutive tick without a pass of main() latches the fault.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  const int stall_from = 30;
  const int k = ticks_until_fault(loop, 400, [&](int tick) { hw.main_ran = tick < stall_from; });
  EXPECT_EQ(k, stall_from + 100);
  expect_safe(loop, hw, FaultReason::kMainLoopStalled);
  EXPECT_EQ(loop.telemetry().main_loop_silent_ticks, 101U);
}

TEST(ControlLoopSupervisor, AMainLoopThatRunsEvery100TicksNeverTrips) {
  // Silent for 99 ticks, then one pass, over and over: never more than the bound.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  int k = ticks_until_fault(loop, 450, [&](int tick) {
    hw.main_ran = tick % 100 == 0;
    hw.adc = static_cast<std::uint16_t>(2048 + (tick / 50) % 2);  // one code of motion: not frozen
  });
  EXPECT_EQ(k, 0);
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
  // Off (0): a loop that never runs is not watched.
  LoopConfig cfg = default_loop_config();
  cfg.max_main_loop_silence_ticks = 0;
  FakePeripherals hw2;
  ControlLoop off(hw2, cfg);
  hw2.main_ran = false;
  k = ticks_until_fault(off, 450, [&](int tick) { hw2.adc = static_cast<std::uint16_t>(2048 + (tick / 50) % 2); });
  EXPECT_EQ(k, 0);
}

// ---- issue 10: the wheel's origin from the encoder's index and from a reference ----

constexpr std::uint16_t kBootCounts[] = {0, 123, 32767, 32768, 40000, 65535};

TEST(ControlLoopWheelOrigin, TheIndexGivesTheRightAngleForAnyBootCount) {
  // The index sits at theta2 = 0.5 rad (configured). Whatever the counter held
  // at boot, once the wheel has passed the index (the HAL latched the count at
  // the edge) theta2 is 0.5 rad plus the counts turned since the edge.
  LoopConfig cfg = default_loop_config();
  cfg.encoder_index_theta2_rad = 0.5F;
  const double index_counts = std::round(0.5 / kEncoderRadPerCount);  // 637 counts
  for (const std::uint16_t boot : kBootCounts) {
    FakePeripherals hw;
    ControlLoop loop(hw, cfg);
    hw.encoder = boot;
    loop.tick();
    EXPECT_EQ(loop.telemetry().wheel_origin, ballwheel::firmware::WheelOrigin::kCounter);
    // Turned by hand 3000 counts (more than a third of a turn), through the
    // index at 1000 counts from boot; the tick sees it 7 counts later.
    hw.encoder = static_cast<std::uint16_t>(boot + 1007U);
    hw.index_count = static_cast<std::uint16_t>(boot + 1000U);
    hw.index_pending = true;
    loop.tick();
    EXPECT_EQ(loop.telemetry().wheel_origin, ballwheel::firmware::WheelOrigin::kIndex) << boot;
    EXPECT_NEAR(loop.telemetry().theta2_rad, (index_counts + 7.0) * kEncoderRadPerCount, 1e-5) << boot;
    hw.encoder = static_cast<std::uint16_t>(boot + 3000U);
    loop.tick();
    EXPECT_NEAR(loop.telemetry().theta2_rad, (index_counts + 2000.0) * kEncoderRadPerCount, 1e-5) << boot;
  }
}

TEST(ControlLoopWheelOrigin, TheIndexIsNotAppliedWhileBalancingAndAnExplicitZeroWins) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.encoder = 100;
  loop.arm();
  loop.tick();
  ASSERT_EQ(loop.mode(), Mode::kBalancing);
  // While balancing an origin jump would be a step in xi1: the capture is dropped.
  hw.encoder = 110;
  hw.index_count = 105;
  hw.index_pending = true;
  loop.tick();
  EXPECT_NEAR(loop.telemetry().theta2_rad, 110.0 * kEncoderRadPerCount, 1e-6);
  EXPECT_EQ(loop.telemetry().wheel_origin, ballwheel::firmware::WheelOrigin::kCounter);
  // Idle: the next index pass is used ...
  loop.disarm();
  hw.encoder = 300;
  hw.index_count = 290;
  hw.index_pending = true;
  loop.tick();
  EXPECT_NEAR(loop.telemetry().theta2_rad, 10.0 * kEncoderRadPerCount, 1e-6);
  // ... until the user zeroes the wheel: then later passes leave the origin alone.
  ASSERT_TRUE(loop.zero_wheel());
  hw.encoder = 400;
  loop.tick();
  EXPECT_EQ(loop.telemetry().theta2_rad, 0.0F);
  hw.encoder = 500;
  hw.index_count = 490;
  hw.index_pending = true;
  loop.tick();
  EXPECT_NEAR(loop.telemetry().theta2_rad, 100.0 * kEncoderRadPerCount, 1e-6);
  EXPECT_EQ(loop.telemetry().wheel_origin, ballwheel::firmware::WheelOrigin::kZeroed);
}

TEST(ControlLoopWheelOrigin, AnIndexPassLeavesTheRateEstimateAlone) {
  // The wheel turns at 4 counts per tick (3.14 rad/s) through the index: the
  // origin moves by thousands of counts, the rate estimate must not see it.
  LoopConfig cfg = default_loop_config();
  cfg.encoder_index_theta2_rad = -2.0F;
  FakePeripherals hw;
  ControlLoop loop(hw, cfg);
  for (int i = 0; i < 300; ++i) {
    hw.encoder = static_cast<std::uint16_t>(40000 + 4 * i);
    if (i == 200) {
      hw.index_count = static_cast<std::uint16_t>(40000 + 4 * i - 2);
      hw.index_pending = true;
    }
    loop.tick();
    if (i >= 150) {
      ASSERT_NEAR(loop.telemetry().theta2_dot_rad_s, 4.0 * kEncoderRadPerCount / 1e-3, 1e-3) << i;
    }
  }
  EXPECT_NEAR(loop.telemetry().theta2_rad, std::round(-2.0 / kEncoderRadPerCount) * kEncoderRadPerCount +
                                                (2.0 + 4.0 * 99) * kEncoderRadPerCount, 1e-5);
}

TEST(ControlLoopWheelOrigin, AReferenceGivesTheRightAngleForAnyBootCountAndIsRefusedWhileBalancing) {
  // The rig was zeroed at theta2 = 0 when the counter read c, then turned by
  // 101 counts (0.0793 rad, the paper's theta2(0) = 0.08 rad as counted) before
  // the first tick: theta2 must read those 101 counts whatever c is.
  for (const std::uint16_t c : kBootCounts) {
    FakePeripherals hw;
    ControlLoop loop(hw, default_loop_config());
    ASSERT_TRUE(loop.set_wheel_reference(c, 0.0F));
    hw.encoder = static_cast<std::uint16_t>(c + 101U);
    loop.arm();
    loop.tick();
    ASSERT_EQ(loop.mode(), Mode::kBalancing);
    EXPECT_EQ(loop.telemetry().wheel_origin, ballwheel::firmware::WheelOrigin::kReference);
    EXPECT_NEAR(loop.telemetry().theta2_rad, 101.0 * kEncoderRadPerCount, 1e-6) << c;
    EXPECT_FALSE(loop.set_wheel_reference(0, 0.0F));
    hw.encoder = static_cast<std::uint16_t>(c + 111U);
    loop.tick();
    EXPECT_NEAR(loop.telemetry().theta2_rad, 111.0 * kEncoderRadPerCount, 1e-6) << c;
  }
}

// ---------------------------------------------------------------------------
// The board's own state: its supply and its clock

TEST(ControlLoopArming, ALowSupplyIsRefusedWithItsOwnReasonAndArmsOnceItRecovers) {
  // The PVD's output set (VDD below 2.8 V, e.g. from boot): an arm at the
  // paper's start, inside the window, is refused for the supply, 0 V, off.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.supply_is_low = true;
  EXPECT_EQ(arm_at(hw, loop, -0.08), ArmResult::kRefusedSupplyLow);
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_EQ(hw.dac, kZeroVoltCode);
  EXPECT_FALSE(hw.amplifier);
  hw.supply_is_low = false;
  EXPECT_EQ(arm_at(hw, loop, -0.08), ArmResult::kArmed);
}

TEST(ControlLoopArming, AClockOtherThanThePlannedOneIsRefused) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.planned_clock = false;
  EXPECT_EQ(arm_at(hw, loop, 0.0), ArmResult::kRefusedClock);
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_FALSE(hw.amplifier);
  // Both: the supply is named first.
  hw.supply_is_low = true;
  EXPECT_EQ(arm_at(hw, loop, 0.0), ArmResult::kRefusedSupplyLow);
}

TEST(ControlLoopSupervisor, ASupplyFallingWhileBalancingTripsInThatTick) {
  // The PVD's interrupt is the fault path; the tick checks the output as well
  // (an edge lost, or cleared at boot): supply_low in the tick that sees it.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  balance_at_top(hw, loop);
  hw.supply_is_low = true;
  loop.tick();
  expect_safe(loop, hw, FaultReason::kSupplyLow);
}

}  // namespace
