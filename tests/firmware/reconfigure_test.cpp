// ControlLoop::reconfigure(), the step a parameter change over the link takes:
// refused while balancing; the tick counter, the wheel's origin and the rate
// estimates go on as if nothing happened (a new filter is settled at the
// current estimate); and a changed calibration can only make the arming check
// more careful, never let a moving ball look still.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel_test/fake_peripherals.hpp"

namespace {

namespace fw = ballwheel::firmware;
using ballwheel::test::FakePeripherals;

std::uint16_t adc_code_for(double theta1_rad) {
  return static_cast<std::uint16_t>(std::lround((1.5 + 0.1507 * 9.2 * theta1_rad) * 4096.0 / 3.0));
}

fw::PreparedConfig with(void (*change)(fw::LoopSettings<float>&)) {
  fw::LoopSettings<float> s{};
  change(s);
  EXPECT_TRUE(fw::validate(s).ok());
  return fw::prepare(fw::make_loop_config(s));
}

TEST(ControlLoopReconfigure, IsRefusedWhileBalancingAndChangesNothingThen) {
  FakePeripherals hw;
  fw::ControlLoop loop(hw, fw::default_loop_config());
  hw.adc = adc_code_for(0.0);
  for (int i = 0; i < 30; ++i) loop.tick();
  loop.arm();
  loop.tick();
  ASSERT_EQ(loop.mode(), fw::Mode::kBalancing);
  const auto narrow = with([](fw::LoopSettings<float>& s) { s.saturation_v = 5.0F; });
  EXPECT_FALSE(loop.reconfigure(narrow));
  EXPECT_EQ(loop.config().law.saturation_v, 20.0F);
  loop.disarm();
  loop.tick();
  EXPECT_TRUE(loop.reconfigure(narrow));
  EXPECT_EQ(loop.config().law.saturation_v, 5.0F);
}

TEST(ControlLoopReconfigure, TheTickTheOriginAndTheRatesGoOn) {
  // Two loops on the same ramps (ball +1 code, wheel +4 counts per tick); one
  // gets a new filter cutoff at tick 100 and both keep running.
  FakePeripherals hw_a, hw_b;
  fw::ControlLoop a(hw_a, fw::default_loop_config());
  fw::ControlLoop b(hw_b, fw::default_loop_config());
  std::uint16_t code = adc_code_for(-0.1);
  std::uint16_t count = 5000;
  for (int k = 0; k < 160; ++k) {
    code = static_cast<std::uint16_t>(code + 1U);
    count = static_cast<std::uint16_t>(count + 4U);
    hw_a.adc = hw_b.adc = code;
    hw_a.encoder = hw_b.encoder = count;
    if (k == 20) {
      ASSERT_TRUE(a.zero_wheel());
      ASSERT_TRUE(b.zero_wheel());
    }
    if (k == 100) {
      ASSERT_TRUE(b.reconfigure(with([](fw::LoopSettings<float>& s) { s.velocity_filter_cutoff_hz = 20.0F; })));
    }
    a.tick();
    b.tick();
    const fw::Telemetry& ta = a.telemetry();
    const fw::Telemetry& tb = b.telemetry();
    ASSERT_EQ(tb.tick, ta.tick);
    ASSERT_EQ(tb.theta2_rad, ta.theta2_rad) << k;  // the origin set at tick 20 stays
    // On a ramp both filters settle to the same rate: the swap makes no step
    // (the new filter starts settled at the estimate the old one had).
    if (k >= 60) {
      EXPECT_NEAR(tb.theta1_dot_rad_s, ta.theta1_dot_rad_s, 1e-3 * std::fabs(ta.theta1_dot_rad_s)) << k;
      EXPECT_NEAR(tb.theta2_dot_rad_s, ta.theta2_dot_rad_s, 1e-3 * std::fabs(ta.theta2_dot_rad_s)) << k;
    }
  }
  EXPECT_EQ(b.config().velocity_filter.cutoff_hz, 20.0F);
  EXPECT_NEAR(a.telemetry().theta2_dot_rad_s, 4 * 2 * 3.14159265358979 / 8000 / 1e-3, 1e-3);
}

TEST(ControlLoopReconfigure, ACalibrationChangeNeverMakesAMovingBallLookStill) {
  struct Change {
    const char* what;
    float zero, gain, sign;
  };
  const Change changes[] = {{"zero +0.01 rad", 0.01F, 9.2F, 1.0F}, {"zero -0.01 rad", -0.01F, 9.2F, 1.0F},
                            {"zero +0.1 rad", 0.1F, 9.2F, 1.0F},   {"zero -0.1 rad", -0.1F, 9.2F, 1.0F},
                            {"gain 8 V/rad", 0.0F, 8.0F, 1.0F},     {"gain 12 V/rad", 0.0F, 12.0F, 1.0F},
                            {"sign -1", 0.0F, 9.2F, -1.0F}};
  for (const Change& c : changes) {
    SCOPED_TRACE(c.what);
    FakePeripherals hw;
    fw::LoopSettings<float> wide{};
    wide.arm_max_abs_theta1_rad = 1.0F;  // only the rate check can refuse
    fw::ControlLoop loop(hw, fw::make_loop_config(wide));
    // The ball moving at 2 codes per tick (1.06 rad/s): outside the 0.5 rad/s window.
    std::uint16_t code = adc_code_for(-0.1);
    float rate_before = 0.0F;
    for (int k = 0; k < 100; ++k) {
      code = static_cast<std::uint16_t>(code + 2U);
      hw.adc = code;
      if (k == 60) {
        rate_before = loop.telemetry().theta1_dot_rad_s;
        fw::LoopSettings<float> s = wide;
        s.ball_zero_offset_rad = c.zero;
        s.ball_sensor_v_per_rad = c.gain;
        s.ball_sign = c.sign;
        ASSERT_TRUE(loop.reconfigure(fw::prepare(fw::make_loop_config(s))));
      }
      if (k >= 55) loop.arm();  // asked at every tick around the change
      loop.tick();
      ASSERT_NE(loop.mode(), fw::Mode::kBalancing) << k;
      if (k >= 50) {
        EXPECT_GT(std::fabs(loop.telemetry().theta1_dot_rad_s), 0.5F) << k;
      }
      if (k == 60) {
        // The estimate goes on in the new terms: the same motion at the new scale, no pulse.
        const float scale = c.sign * 9.2F / c.gain;
        EXPECT_NEAR(loop.telemetry().theta1_dot_rad_s, scale * rate_before, 0.02F * std::fabs(rate_before));
      }
    }
  }
}

TEST(ControlLoopReconfigure, AnEncoderSignFlipTurnsTheWheelsRateWithoutAPulse) {
  FakePeripherals hw;
  fw::ControlLoop loop(hw, fw::default_loop_config());
  std::uint16_t count = 0;
  for (int k = 0; k < 120; ++k) {
    count = static_cast<std::uint16_t>(count + 4U);
    hw.encoder = count;
    if (k == 80) {
      ASSERT_TRUE(loop.reconfigure(with([](fw::LoopSettings<float>& s) { s.encoder_sign = -1.0F; })));
    }
    loop.tick();
    if (k >= 40) {
      const double rate = 4 * 2 * 3.14159265358979 / 8000 / 1e-3 * (k >= 80 ? -1.0 : 1.0);
      EXPECT_NEAR(loop.telemetry().theta2_dot_rad_s, rate, 1e-3) << k;
    }
  }
}

}  // namespace
