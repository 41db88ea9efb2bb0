// hal/host's simulated peripherals against the rig's numbers written out here
// (docs/hardware.md: 2000 lines x 4 = 8000 counts/rev, 16-bit counter; 9.2 V/rad
// through 1.50 V + 0.1507 v_b into a 12-bit ADC referenced to 3.0 V; a 12-bit DAC
// on 3.0 V into u = 16 (v_dac - 1.50 V), clipped at +-20 V), independently of
// board.hpp's formulas.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "ballwheel/hal/host/seeded_noise.hpp"
#include "ballwheel/hal/host/simulated_peripherals.hpp"

namespace {

using ballwheel::hal::kBoard;
using ballwheel::hal::host::SeededNoise;
using ballwheel::hal::host::SensorOptions;
using ballwheel::hal::host::SimulatedPeripherals;

constexpr double kCountRad = 2.0 * std::numbers::pi / 8000.0;  // one quadrature count
constexpr double kCodesPerVolt = 4096.0 / 3.0;                 // both converters
constexpr double kAdcLsbRad = 1.0 / (kCodesPerVolt * 0.1507 * 9.2);  // 5.28e-4 rad
constexpr double kAdcFullRangeRad = 1.5 / (0.1507 * 9.2);      // +-1.082 rad
constexpr double kDacVoltsPerCode = 16.0 / kCodesPerVolt;      // 11.7 mV at the motor

TEST(HostEncoder, CountsFloorOfTheAngleInQuadratureSteps) {
  EXPECT_EQ(SimulatedPeripherals::encoder_count_for(kBoard, 0.0, 0), 0);
  EXPECT_EQ(SimulatedPeripherals::encoder_count_for(kBoard, 10.5 * kCountRad, 0), 10);
  EXPECT_EQ(SimulatedPeripherals::encoder_count_for(kBoard, 10.99 * kCountRad, 0), 10);
  // One revolution is 8000 counts (2000 lines in quadrature).
  EXPECT_EQ(SimulatedPeripherals::encoder_count_for(kBoard, 2.0 * std::numbers::pi + 0.5 * kCountRad, 0),
            8000);
}

TEST(HostEncoder, SixteenBitCounterWrapsBothWays) {
  // Just below zero the counter reads 65535 (a 16-bit register counting down).
  EXPECT_EQ(SimulatedPeripherals::encoder_count_for(kBoard, -0.5 * kCountRad, 0), 65535);
  // From an offset of 65530, ten counts forward wrap to 4.
  EXPECT_EQ(SimulatedPeripherals::encoder_count_for(kBoard, 10.5 * kCountRad, 65530), 4);
  // Nine revolutions (72000 counts) is 72000 - 65536 = 6464.
  EXPECT_EQ(SimulatedPeripherals::encoder_count_for(kBoard, 9.0 * 2.0 * std::numbers::pi + 0.5 * kCountRad,
                                                    0),
            6464);
}

TEST(HostBallAdc, RoundsToTheNearestCodeAroundMidScale) {
  // code = 2048 + theta1 / kAdcLsbRad = 2048 + 1892.98 theta1.
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, 0.0), 2048);
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, 0.4 * kAdcLsbRad), 2048);
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, 0.6 * kAdcLsbRad), 2049);
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, -0.6 * kAdcLsbRad), 2047);
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, -0.08), 2048 - 151);  // 151.44 rounds to 151
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, 0.5), 2048 + 946);    // 946.49 rounds to 946
}

TEST(HostBallAdc, ClampsOutsideTheConverterRange) {
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, 1.0), 2048 + 1893);
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, kAdcFullRangeRad), 4095);  // 4096 does not exist
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, 1.3), 4095);
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, -1.3), 0);
  EXPECT_EQ(SimulatedPeripherals::adc_code_for(kBoard, std::nan("")), 0);
}

TEST(HostBallAdc, TheLoopsConversionRecoversTheAngleWithinHalfAnLsb) {
  for (double theta1 = -1.07; theta1 < 1.07; theta1 += 0.0137) {
    const std::uint16_t code = SimulatedPeripherals::adc_code_for(kBoard, theta1);
    // Half an LSB from rounding, plus float rounding of the conversion (~1e-7 rad).
    EXPECT_NEAR(kBoard.ball_angle_rad(code), theta1, 0.5 * kAdcLsbRad + 1e-6) << theta1;
  }
}

TEST(HostAmplifier, DacCodesMapOntoPlusMinusTwentyVolts) {
  // u = 11.72 mV * (code - 2048), clipped at +-20 V (from 2048 -+ 1706.7 codes on).
  EXPECT_NEAR(SimulatedPeripherals::amplifier_output_v(kBoard, 2048), 0.0, 1e-5);
  EXPECT_NEAR(SimulatedPeripherals::amplifier_output_v(kBoard, 2048 + 853), 853 * kDacVoltsPerCode, 1e-5);
  EXPECT_NEAR(SimulatedPeripherals::amplifier_output_v(kBoard, 2048 - 1706), -1706 * kDacVoltsPerCode, 1e-5);
  EXPECT_NEAR(SimulatedPeripherals::amplifier_output_v(kBoard, 0), -20.0, 1e-5);
  EXPECT_NEAR(SimulatedPeripherals::amplifier_output_v(kBoard, 4095), 20.0, 1e-5);
  // Codes above the top are clamped, as the interface promises.
  EXPECT_NEAR(SimulatedPeripherals::amplifier_output_v(kBoard, 60000), 20.0, 1e-5);
}

TEST(HostAmplifier, DisabledAmplifierDrivesNoCurrent) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  hw.begin_tick(0.0, 0.0);
  hw.write_motor_dac(4095);
  hw.set_amplifier_enabled(false);
  EXPECT_FALSE(hw.motor_drive().enabled);
  EXPECT_EQ(hw.motor_drive().voltage_v, 0.0);
  hw.set_amplifier_enabled(true);
  EXPECT_TRUE(hw.motor_drive().enabled);
  EXPECT_NEAR(hw.motor_drive().voltage_v, 20.0, 1e-5);
}

TEST(HostAmplifier, OnePeriodOutputDelayAppliesLastTicksCommand) {
  SensorOptions opt;
  opt.output_delay_ticks = 1;
  SimulatedPeripherals hw(kBoard, opt);
  hw.begin_tick(0.0, 0.0);  // tick 0
  hw.write_motor_dac(2048 + 853);  // +10.0 V
  hw.set_amplifier_enabled(true);
  EXPECT_FALSE(hw.motor_drive().enabled);  // still what was there before tick 0: off
  hw.begin_tick(0.0, 0.0);  // tick 1
  hw.write_motor_dac(2048 - 853);  // -10.0 V
  EXPECT_TRUE(hw.motor_drive().enabled);
  EXPECT_NEAR(hw.motor_drive().voltage_v, 853 * kDacVoltsPerCode, 1e-5);  // tick 0's command
  hw.begin_tick(0.0, 0.0);  // tick 2
  EXPECT_NEAR(hw.motor_drive().voltage_v, -853 * kDacVoltsPerCode, 1e-5);
}

TEST(HostSeam, ExactAnglesOnlyWhenQuantizationIsOff) {
  SimulatedPeripherals quantized(kBoard, SensorOptions{});
  quantized.begin_tick(0.0123456, 0.5);
  float a = 0.0F;
  float b = 0.0F;
  EXPECT_FALSE(quantized.exact_angles(a, b));

  SensorOptions opt;
  opt.quantize = false;
  SimulatedPeripherals exact(kBoard, opt);
  exact.begin_tick(0.0123456, 0.5);
  ASSERT_TRUE(exact.exact_angles(a, b));
  EXPECT_EQ(a, 0.0123456F);
  EXPECT_EQ(b, 0.5F);
  // The command seam: the float voltage, not the 12-bit code, drives the motor.
  exact.write_motor_dac(3072);
  exact.set_amplifier_enabled(true);
  exact.use_exact_command(1.2345F);
  EXPECT_NEAR(exact.motor_drive().voltage_v, 1.2345, 1e-6);
}

TEST(SeededNoise, SplitMix64MatchesItsPublishedFirstOutput) {
  // SplitMix64 seeded with 0 first returns 0xE220A8397B1DCDAF (Steele et al.'s
  // reference implementation, as used to seed xoshiro).
  EXPECT_EQ(ballwheel::hal::host::splitmix64(0), 0xE220A8397B1DCDAFULL);
}

TEST(SeededNoise, SameSeedSameStreamOtherSeedOtherStream) {
  SeededNoise a(42);
  SeededNoise b(42);
  SeededNoise c(43);
  int differ = 0;
  for (int i = 0; i < 100; ++i) {
    const double x = a.standard_normal();
    EXPECT_EQ(x, b.standard_normal());
    differ += x != c.standard_normal() ? 1 : 0;
  }
  EXPECT_EQ(differ, 100);
}

TEST(SeededNoise, GaussianDrawsHaveUnitVarianceAndZeroMean) {
  SeededNoise n(7);
  const int count = 40000;
  double sum = 0.0;
  double sum2 = 0.0;
  double sum4 = 0.0;
  for (int i = 0; i < count; ++i) {
    const double x = n.standard_normal();
    sum += x;
    sum2 += x * x;
    sum4 += x * x * x * x;
  }
  const double mean = sum / count;
  const double var = sum2 / count - mean * mean;
  // 5 standard errors: 5 / sqrt(n) = 0.025 for the mean, 5 sqrt(2 / n) = 0.035 for
  // the variance; the fourth moment of a normal is 3 (standard error ~ sqrt(96/n) = 0.05).
  EXPECT_NEAR(mean, 0.0, 0.025);
  EXPECT_NEAR(var, 1.0, 0.035);
  EXPECT_NEAR(sum4 / count, 3.0, 0.25);
}

TEST(HostBallAdc, NoiseIsAddedBeforeQuantizationWithTheGivenDeviation) {
  SensorOptions opt;
  opt.ball_noise_std_rad = 0.01;
  opt.seed = 3;
  SimulatedPeripherals hw(kBoard, opt);
  double sum2 = 0.0;
  const int count = 4000;
  for (int i = 0; i < count; ++i) {
    hw.begin_tick(0.0, 0.0);
    const double noise = hw.latched_ball_noise_rad();
    sum2 += noise * noise;
    EXPECT_EQ(hw.ball_adc_code(), SimulatedPeripherals::adc_code_for(kBoard, noise));
  }
  // Standard deviation within 5 standard errors (5 / sqrt(2 n) = 5.6 %).
  EXPECT_NEAR(std::sqrt(sum2 / count), 0.01, 0.01 * 0.056);
}

// ---------------------------------------------------------------------------
// The ball sensor's slip-ring glitches and polynomial (hal/host/ball_sensor.hpp)
// and the amplifier's current limit (hal/host/power_stage.hpp).

// Unfiltered, a sample falls into one of the dropouts (rate lambda, length d)
// with probability 1 - e^{-lambda d} and then reads the top code.
TEST(HostBallSensor, UnfilteredGlitchesReadTheTopRailAtTheirRate) {
  SensorOptions opt;
  opt.ball_sensor.glitch_rate_hz = 50.0;
  opt.ball_sensor.glitch_duration_s = 2e-4;  // p = 0.995 %
  opt.seed = 11;
  SimulatedPeripherals hw(kBoard, opt);
  const int count = 100000;
  int rail = 0;
  for (int i = 0; i < count; ++i) {
    hw.begin_tick(0.1, 0.0);
    if (hw.latched_glitch()) {
      ++rail;
      EXPECT_EQ(hw.ball_adc_code(), 4095);
    } else {
      EXPECT_EQ(hw.ball_adc_code(), SimulatedPeripherals::adc_code_for(kBoard, 0.1));
    }
  }
  const double p = 1.0 - std::exp(-50.0 * 2e-4);
  const double sd = std::sqrt(count * p * (1.0 - p));
  EXPECT_NEAR(rail, count * p, 5.0 * sd);
  EXPECT_NEAR(SimulatedPeripherals::ball_rail_rad(kBoard), kAdcFullRangeRad - kAdcLsbRad, 1e-6);  // code 4095
}

// Filtered, each dropout of the period at offset s in [0, T) adds (rail - p)(e^{w d} - 1) e^{w s}
// to the filter's state at the sample: between 1 and e^{w T} times the pulse, and as often as a
// Poisson process of rate lambda has arrivals in T.
TEST(HostBallSensor, FilteredGlitchesAreSpikesOfTheDropoutThroughTheFilter) {
  SensorOptions opt;
  opt.ball_sensor.glitch_rate_hz = 100.0;
  opt.ball_sensor.glitch_duration_s = 1e-4;
  opt.ball_sensor.filter_cutoff_hz = 200.0;
  opt.seed = 12;
  SimulatedPeripherals hw(kBoard, opt);
  const double w = 2.0 * std::numbers::pi * 200.0;
  const double reading = 0.05;
  const double rail = kAdcFullRangeRad - kAdcLsbRad;  // the top code, 4095
  const double pulse = (rail - reading) * std::expm1(w * 1e-4);
  const int count = 50000;
  int with_glitch = 0;
  for (int i = 0; i < count; ++i) {
    hw.begin_tick(reading, 0.0);
    EXPECT_FALSE(hw.latched_glitch());  // the filter's output is sampled, never the rail itself
    const double jump = hw.filter_glitch_input_rad(reading, 1e-3);
    if (jump == 0.0) continue;
    ++with_glitch;
    EXPECT_GE(jump, pulse * (1.0 - 1e-3));
    if (jump > pulse * std::exp(w * 1e-3) * 1.001) {
      EXPECT_GE(jump, 2.0 * pulse);  // more than one dropout in the period
    }
  }
  const double p = 1.0 - std::exp(-100.0 * 1e-3);
  const double sd = std::sqrt(count * p * (1.0 - p));
  EXPECT_NEAR(with_glitch, count * p, 5.0 * sd);
}

TEST(HostBallSensor, ThePolynomialIsTheReadingAndItsSlope) {
  ballwheel::hal::host::BallSensorModel m;
  EXPECT_TRUE(m.linear());
  EXPECT_EQ(m.reading_rad(0.3), 0.3);
  m.polynomial = {0.01, 1.1, -0.2, 0.05, 0.0, 0.02};
  for (const double th : {-0.9, -0.2, 0.0, 0.4, 1.0}) {
    const double p = 0.01 + 1.1 * th - 0.2 * th * th + 0.05 * th * th * th + 0.02 * std::pow(th, 5);
    const double dp = 1.1 - 0.4 * th + 0.15 * th * th + 0.1 * std::pow(th, 4);
    EXPECT_NEAR(m.reading_rad(th), p, 1e-15);
    EXPECT_NEAR(m.slope(th), dp, 1e-15);
  }
}

TEST(HostPowerStage, TheCurrentLimitClampsTheDemandOrTheRate) {
  using ballwheel::hal::host::PowerStage;
  const PowerStage off{};
  const PowerStage on{2.75};
  // Resistive armature: (u - e) / R, clamped.
  const auto free = resistive_armature_current(off, 20.0, 2.0, 0.6558);
  EXPECT_NEAR(free.delivered_a, 18.0 / 0.6558, 1e-12);
  EXPECT_FALSE(free.limited);
  const auto held = resistive_armature_current(on, 20.0, 2.0, 0.6558);
  EXPECT_EQ(held.delivered_a, 2.75);
  EXPECT_NEAR(held.demanded_a, 18.0 / 0.6558, 1e-12);
  EXPECT_TRUE(held.limited);
  EXPECT_EQ(resistive_armature_current(on, -20.0, 2.0, 0.6558).delivered_a, -2.75);
  EXPECT_FALSE(resistive_armature_current(on, 2.0, 1.0, 0.6558).limited);
  // Inductive armature: the free rate (u - R i - e) / L far from the limit, at most (I - i) / 20 us near it.
  const auto r0 = inductive_armature_current_rate(on, 20.0, 0.0, 0.0, 0.6558, 5e-4);
  EXPECT_NEAR(r0.rate_a_s, 20.0 / 5e-4, 1e-6);
  EXPECT_FALSE(r0.limited);
  const auto r1 = inductive_armature_current_rate(on, 20.0, 0.0, 2.7, 0.6558, 5e-4);
  EXPECT_NEAR(r1.rate_a_s, 0.05 / 20e-6, 1e-6);
  EXPECT_TRUE(r1.limited);
  EXPECT_LE(inductive_armature_current_rate(on, 20.0, 0.0, 2.75, 0.6558, 5e-4).rate_a_s, 0.0);
}

// ---------------------------------------------------------------------------
// The simulated timer, watchdog and injected faults (hal/host's side of
// docs/safety.md's fault injection).

using ballwheel::hal::host::InjectedFaults;

TEST(HostTimer, ThePeriodCountAdvancesOncePerPeriodWhetherOrNotTheTickRuns) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  hw.begin_tick(0.0, 0.0);
  const std::uint16_t first = hw.tick_period_count();
  EXPECT_EQ(hw.tick_period_count(), first);  // a second read in the same period
  hw.tick_completed();
  hw.skip_tick();
  hw.skip_tick();
  hw.begin_tick(0.0, 0.0);
  EXPECT_EQ(hw.tick_period_count(), static_cast<std::uint16_t>(first + 3U));
}

TEST(HostTimer, AnOverrunShowsOnTheSecondReadOfThatTickOnly) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  hw.begin_tick(0.0, 0.0);
  InjectedFaults f{};
  f.overrun = true;
  hw.set_faults(f);
  const std::uint16_t start = hw.tick_period_count();
  EXPECT_EQ(hw.tick_period_count(), static_cast<std::uint16_t>(start + 1U));  // the period ended inside
  hw.tick_completed();
  hw.begin_tick(0.0, 0.0);  // the late tick's successor: one period on, not skipped
  EXPECT_EQ(hw.tick_period_count(), static_cast<std::uint16_t>(start + 1U));
  EXPECT_EQ(hw.tick_period_count(), static_cast<std::uint16_t>(start + 1U));
}

TEST(HostWatchdog, ExpiresAtTheFourteenthPeriodWithoutACompletedTickAndCutsTheAmplifier) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  hw.begin_tick(0.0, 0.0);
  hw.write_motor_dac(3000);
  hw.set_amplifier_enabled(true);
  hw.tick_completed();
  for (int i = 1; i <= 13; ++i) {
    hw.skip_tick();
    ASSERT_FALSE(hw.watchdog_expired()) << i;
    ASSERT_TRUE(hw.motor_drive().enabled) << i;  // the DAC and enable hold while ticks are missing
  }
  hw.skip_tick();  // the 14th: more than 13.6 ms, the IWDG's earliest
  EXPECT_TRUE(hw.watchdog_expired());
  EXPECT_FALSE(hw.motor_drive().enabled);
  hw.reboot();
  EXPECT_FALSE(hw.watchdog_expired());
  EXPECT_EQ(hw.completed_ticks(), 1U);
}

TEST(HostFaults, StuckAndForcedAdcCodes) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  hw.begin_tick(0.1, 0.0);
  const std::uint16_t at_stick = hw.latched_adc_code();
  InjectedFaults f{};
  f.adc_stuck = true;
  hw.set_faults(f);
  hw.begin_tick(-0.3, 0.0);
  EXPECT_EQ(hw.latched_adc_code(), at_stick);  // the last code, whatever the ball does
  f.adc_forced_code = 4095;
  hw.set_faults(f);
  hw.begin_tick(0.0, 0.0);
  EXPECT_EQ(hw.latched_adc_code(), 4095);  // a rail wins over stuck
  f = InjectedFaults{};
  f.ball_offset_rad = 0.05;
  hw.set_faults(f);
  hw.begin_tick(0.0, 0.0);
  EXPECT_EQ(hw.latched_adc_code(), 2048 + 95);  // 0.05 rad = 94.65 codes, nearest
}

TEST(HostFaults, EncoderJumpsAtOnceAndMissesOneEdgePerMovingTick) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  hw.begin_tick(0.0, 0.5 * kCountRad);
  EXPECT_EQ(hw.latched_encoder_count(), 0);
  InjectedFaults f{};
  f.encoder_jump_counts = 1000;
  hw.set_faults(f);
  hw.begin_tick(0.0, 0.5 * kCountRad);
  EXPECT_EQ(hw.latched_encoder_count(), 1000);
  f.encoder_missed_counts = 2;
  hw.set_faults(f);
  hw.begin_tick(0.0, 0.5 * kCountRad);  // not moving: nothing missed
  EXPECT_EQ(hw.latched_encoder_count(), 1000);
  hw.begin_tick(0.0, 5.5 * kCountRad);  // +5 counts, one missed
  EXPECT_EQ(hw.latched_encoder_count(), 1004);
  hw.begin_tick(0.0, 3.5 * kCountRad);  // -2 counts, one missed (backwards)
  EXPECT_EQ(hw.latched_encoder_count(), 1003);
  hw.begin_tick(0.0, 10.5 * kCountRad);  // +7, all counted: both missed already
  EXPECT_EQ(hw.latched_encoder_count(), 1010);
}

TEST(HostFaults, AStuckDacKeepsItsCodeButTheEnableStillCutsAndAWeakAmplifierClips) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  hw.begin_tick(0.0, 0.0);
  hw.write_motor_dac(2048 + 853);  // +10 V
  hw.set_amplifier_enabled(true);
  InjectedFaults f{};
  f.dac_stuck = true;
  hw.set_faults(f);
  hw.begin_tick(0.0, 0.0);
  hw.write_motor_dac(2048);
  EXPECT_NEAR(hw.motor_drive().voltage_v, 853 * kDacVoltsPerCode, 1e-5);
  hw.set_amplifier_enabled(false);
  EXPECT_FALSE(hw.motor_drive().enabled);
  f = InjectedFaults{};
  f.amplifier_limit_v = 5.0;
  hw.set_faults(f);
  hw.write_motor_dac(4095);
  hw.set_amplifier_enabled(true);
  EXPECT_EQ(hw.motor_drive().voltage_v, 5.0);
}

TEST(HostFaults, AConverterTimeOutHoldsTheCodeAndSaysTheSampleIsStale) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  hw.begin_tick(0.1, 0.0);
  const std::uint16_t before = hw.ball_adc_code();
  EXPECT_TRUE(hw.ball_sample_fresh());
  InjectedFaults f{};
  f.adc_timeout = true;
  hw.set_faults(f);
  hw.begin_tick(-0.2, 0.0);  // the ball moved, but no conversion arrives
  EXPECT_EQ(hw.ball_adc_code(), before);
  EXPECT_FALSE(hw.ball_sample_fresh());
  hw.set_faults(InjectedFaults{});
  hw.begin_tick(-0.2, 0.0);
  EXPECT_TRUE(hw.ball_sample_fresh());
  EXPECT_EQ(hw.ball_adc_code(), SimulatedPeripherals::adc_code_for(kBoard, -0.2));
}

TEST(HostFaults, AStalledMainLoopIsReported) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  EXPECT_TRUE(hw.main_loop_ran());
  InjectedFaults f{};
  f.main_loop_stalled = true;
  hw.set_faults(f);
  EXPECT_FALSE(hw.main_loop_ran());
}

TEST(HostEncoderIndex, LatchesTheCountAtTheIndexAngleOncePerPass) {
  // The index at 1.0 rad, the counter 40000 at theta2 = 0: at 1.0 rad it reads
  // 40000 + floor(1.0 / (2 pi / 8000)) = 40000 + 1273.
  SensorOptions opt;
  opt.wheel_origin = ballwheel::hal::host::WheelOrigin::kIndex;
  opt.encoder_index_rad = 1.0;
  opt.encoder_offset_counts = 40000;
  SimulatedPeripherals hw(kBoard, opt);
  std::uint16_t c = 0;
  hw.begin_tick(0.9, 0.0);  // first sample: homed through the nearest index before the run
  ASSERT_TRUE(hw.encoder_index(c));
  EXPECT_EQ(c, 40000 + 1273);
  EXPECT_FALSE(hw.encoder_index(c));  // reported once
  hw.begin_tick(0.0, 0.95);
  EXPECT_FALSE(hw.encoder_index(c));
  hw.begin_tick(0.0, 1.05);  // passed it
  ASSERT_TRUE(hw.encoder_index(c));
  EXPECT_EQ(c, 40000 + 1273);
  hw.begin_tick(0.0, 1.0 + 2.0 * std::numbers::pi + 0.01);  // the next turn's index
  ASSERT_TRUE(hw.encoder_index(c));
  EXPECT_EQ(c, static_cast<std::uint16_t>(40000 + 1273 + 8000));
  hw.begin_tick(0.0, 0.99);  // back through both (not physical in 1 ms): the latest edge passed
  ASSERT_TRUE(hw.encoder_index(c));
  EXPECT_EQ(c, 40000 + 1273);
}

TEST(HostEncoderIndex, NoIndexUnlessTheRigHasOne) {
  SimulatedPeripherals hw(kBoard, SensorOptions{});
  std::uint16_t c = 7;
  for (const double theta2 : {0.0, 3.0, 7.0, -7.0}) {
    hw.begin_tick(0.0, theta2);
    EXPECT_FALSE(hw.encoder_index(c));
  }
  EXPECT_EQ(c, 7);
}

}  // namespace
