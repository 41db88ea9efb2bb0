#pragma once
// A scripted hal::Peripherals for tests: the test sets the encoder count and
// the ADC code each tick reads; the fake records what the loop wrote. Its tick
// timer advances one period per completed tick (add to `period` to skip).
#include <cstdint>

#include "ballwheel/hal/peripherals.hpp"

namespace ballwheel::test {

class FakePeripherals final : public hal::Peripherals {
 public:
  std::uint16_t encoder = 0;
  std::uint16_t adc = 2048;
  std::uint16_t dac = 0xFFFF;  ///< nothing written yet
  bool amplifier = false;
  std::uint16_t period = 0;
  int completed = 0;
  bool fresh = true;     ///< the ball's conversion arrived in time
  bool main_ran = true;  ///< the thread-mode loop ran since the last tick

  std::uint16_t encoder_count() override { return encoder; }
  std::uint16_t ball_adc_code() override { return adc; }
  bool ball_sample_fresh() override { return fresh; }
  bool main_loop_ran() override { return main_ran; }
  void write_motor_dac(std::uint16_t code) override { dac = code; }
  void set_amplifier_enabled(bool enabled) override { amplifier = enabled; }
  std::uint16_t tick_period_count() override { return period; }
  void tick_completed() override {
    ++completed;
    period = static_cast<std::uint16_t>(period + 1U);
  }
};

}  // namespace ballwheel::test
