#pragma once
// hal::Peripherals on the STM32F405/407: the wheel encoder (TIM3 in encoder
// mode), the ball sensor (ADC1), the motor command (DAC channel 1) and the
// amplifier enable (a GPIO), as kStm32f4Board wires them.
//
// Timing: tick_period_count() is TIM5's count of TIM2's update events
// (tick_timer.hpp), and tick_completed() refreshes the independent watchdog:
// only a tick that completes keeps the board out of reset.
//
// Calling context: init() once from main() after configure_clocks(), with
// interrupts disabled. Everything else from the 1 kHz tick interrupt only
// (start_ball_conversion() first, then ControlLoop::tick() calls the
// hal::Peripherals methods). Budget: each call is a few register accesses,
// < 0.1 us, except ball_adc_code(), which waits for the conversion started at
// the top of the tick for at most adc_timeout_us (2 us).
//
// Sensor supervision (in the HAL, below the loop): after adc_timeouts_to_fault
// consecutive conversion time-outs the HAL latches a sensor fault; from then on
// the DAC is held at 0 V and the amplifier disabled, whatever the loop asks,
// until reset. (QEMU's ADC never raises EOC, so an emulator run shows this
// path: docs/emulator.md.)

#include <cstdint>

#include "ballwheel/hal/peripherals.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"

namespace ballwheel::hal::stm32f4 {

// Final, a static object of main.cpp, never deleted through the base (whose
// destructor is protected): the implicit public destructor is fine.
class BoardPeripherals final : public hal::Peripherals {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  constexpr BoardPeripherals() = default;

  void init(const ClockTree& clocks, const Stm32f4Board& board);

  /// Starts one ADC conversion of the ball sensor (a single register write).
  void start_ball_conversion();

  std::uint16_t encoder_count() override;
  std::uint16_t ball_adc_code() override;
  void write_motor_dac(std::uint16_t code) override;
  void set_amplifier_enabled(bool enabled) override;
  std::uint16_t tick_period_count() override;
  void tick_completed() override;

  [[nodiscard]] std::uint32_t adc_timeouts() const { return adc_timeouts_; }
  [[nodiscard]] bool sensor_fault() const { return sensor_fault_; }
  [[nodiscard]] bool amplifier_enabled() const { return amplifier_enabled_; }

 private:
  const Stm32f4Board* board_ = nullptr;
  std::uint32_t adc_timeout_counts_ = 0;
  std::uint32_t adc_timeouts_ = 0;
  std::uint32_t consecutive_timeouts_ = 0;
  std::uint16_t zero_volt_code_ = 2048;
  bool sensor_fault_ = false;
  bool amplifier_enabled_ = false;
};

/// Motor off from any context, including a fault handler: DAC to the 0 V code,
/// amplifier enable low, fault LED on. Plain stores, no stack, no clock
/// assumptions (stores to a peripheral whose clock is off are ignored, and the
/// enable line's pull-down then keeps the amplifier off).
void emergency_stop();

}  // namespace ballwheel::hal::stm32f4
