// The 1 kHz loop against a scripted fake of the HAL: the conversions from raw
// codes, the encoder unwrapping, the operating states, and that every check
// trips when its condition is provoked and the DAC then commands 0 V.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>

#include "ballwheel/firmware/control_loop.hpp"

namespace {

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

class FakePeripherals final : public ballwheel::hal::Peripherals {
 public:
  std::uint16_t encoder = 0;
  std::uint16_t adc = 2048;
  std::uint16_t dac = 0xFFFF;  // nothing written yet
  bool amplifier = true;       // must be switched off by the loop
  int writes = 0;

  std::uint16_t encoder_count() override { return encoder; }
  std::uint16_t ball_adc_code() override { return adc; }
  void write_motor_dac(std::uint16_t code) override {
    dac = code;
    ++writes;
  }
  void set_amplifier_enabled(bool enabled) override { amplifier = enabled; }
};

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
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  // Walk the ball slowly outwards (0.1 mrad/tick, so N stays ~ m g cos theta1).
  const int k = ticks_until_fault(loop, 20000, [&](int tick) {
    hw.adc = adc_code_for(0.5 + 1e-4 * tick);
  });
  ASSERT_GT(k, 0);
  expect_safe(loop, hw, FaultReason::kTheta1OutOfRange);
  // The limit is 0.9 rad: the fault comes within one ADC step of crossing it.
  const double theta1_at_fault = 0.5 + 1e-4 * k;
  EXPECT_NEAR(theta1_at_fault, 0.9, 2 * kAdcLsbRad);
}

TEST(ControlLoopFaults, LowNormalForceTrips) {
  // A ball moving at 12 rad/s: (16) gives N = m_b (g cos th1 - (r_w + r_b) th1'^2)
  // = 0.042 (9.81 cos th1 - 0.086 * 144) < 0 for every th1: the ball is leaving.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  const int k = ticks_until_fault(loop, 150, [&](int tick) {
    hw.adc = adc_code_for(-0.7 + 0.012 * tick);
  });
  ASSERT_GT(k, 0);
  expect_safe(loop, hw, FaultReason::kNormalForceLow);
  // The rate estimate must first rise through sqrt((g - 0.02/m_b)/0.086) = 10.4 rad/s:
  // a few filter time constants (50 Hz: ~3 ms each), well before theta1 leaves the range.
  EXPECT_GT(k, 2);
  EXPECT_LT(k, 40);
  EXPECT_LT(loop.telemetry().normal_force_n, 0.02F);
}

TEST(ControlLoopFaults, SlowBallKeepsNormalForcePositive) {
  // Control for the test above: the same sweep at 1.2 rad/s (N ~ 0.41 N) runs clean.
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  const int k = ticks_until_fault(loop, 1000, [&](int tick) {
    hw.adc = adc_code_for(-0.6 + 0.0012 * tick);
  });
  EXPECT_EQ(k, 0);
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
}

TEST(ControlLoopFaults, NonFiniteCalibrationTrips) {
  LoopConfig cfg = default_loop_config();
  cfg.board.ball_zero_offset_rad = std::numeric_limits<float>::quiet_NaN();
  FakePeripherals hw;
  ControlLoop loop(hw, cfg);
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
  FakePeripherals hw;
  hw.adc = 4095;  // the top of the ADC: 1.08 rad
  ControlLoop loop(hw, cfg);
  EXPECT_EQ(ticks_until_fault(loop, 5, [](int) {}), 1);
  expect_safe(loop, hw, FaultReason::kLawOutsideDomain);
}

TEST(ControlLoopFaults, FaultStaysLatchedUntilReset) {
  FakePeripherals hw;
  ControlLoop loop(hw, default_loop_config());
  hw.adc = adc_code_for(0.95);
  loop.arm();
  loop.tick();
  ASSERT_EQ(loop.mode(), Mode::kFault);
  // The condition goes away; the fault does not, and neither arm() nor time clears it.
  hw.adc = adc_code_for(0.0);
  loop.arm();
  for (int i = 0; i < 100; ++i) loop.tick();
  expect_safe(loop, hw, FaultReason::kTheta1OutOfRange);
  loop.reset_fault();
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
  hw.adc = adc_code_for(0.2);
  loop.arm();
  loop.tick();
  ASSERT_NE(hw.dac, kZeroVoltCode);
  loop.disarm();
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_EQ(hw.dac, kZeroVoltCode);
  EXPECT_FALSE(hw.amplifier);
}

}  // namespace
