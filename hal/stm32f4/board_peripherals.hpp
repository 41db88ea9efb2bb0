#pragma once
// hal::Peripherals on the STM32F405/407: the wheel encoder (TIM3 in encoder
// mode, its index on TIM3 channel 3's input capture), the ball sensor (ADC1,
// converted on TIM2's compare event), the motor command (DAC channel 1) and
// the amplifier enable (a GPIO), as kStm32f4Board wires them.
//
// Timing: tick_period_count() is TIM5's count of TIM2's update events
// (tick_timer.hpp), and tick_completed() refreshes the independent watchdog:
// only a tick that completes keeps the board out of reset.
//
// The ball sample: TIM2's channel 2 starts each conversion in hardware, a few
// us before the update that starts the tick (tick_timer.hpp), so
// ball_adc_code() only reads the result: the end-of-conversion flag says
// whether it arrived (ball_sample_fresh()), nothing waits. A stale sample is
// the loop's fault (FaultReason::kSensorTimeout), which reset_fault() clears;
// the HAL keeps no fault of its own, only the count (stale_samples()).
//
// The board's own state the loop asks about before it arms: supply_low() is
// the PVD's output PWR_CSR.PVDO (read at an arm and at every balancing tick),
// clock_as_planned() what main() found when it set the clock tree up
// (set_clock_as_planned(): the crystal's PLL, the 1 kHz tick and the link's
// baud; the emulator images waive it, QEMU having no clock tree).
//
// Calling context: init() and set_clock_as_planned() once from main() after
// configure_clocks() and before the tick starts, with interrupts disabled;
// note_main_loop_pass() from main()'s loop (thread mode), once per pass;
// everything else from the 1 kHz tick interrupt only (ControlLoop::tick()
// calls the hal::Peripherals methods). Budget: each call is a few register
// accesses, < 0.1 us; none waits.

#include <atomic>
#include <cstdint>

#include "ballwheel/hal/peripherals.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"
#include "stm32f4/power.hpp"

namespace ballwheel::hal::stm32f4 {

/// How ADC1's conversions are started.
enum class SampleTrigger : std::uint8_t {
  /// The board: TIM2's CC2 event, in hardware; the tick reads the result and
  /// its end-of-conversion flag.
  kTimerCompare,
  /// The emulator image only: QEMU 7.2's ADC ignores external triggers, never
  /// sets EOC, and converts when the data register is read with SWSTART set
  /// (hw/adc/stm32f2xx_adc.c), so the tick sets SWSTART and reads at once, and
  /// the sample counts as fresh. One store more than the board's path.
  kSoftwareForEmulator,
};

/// Where supply_low() reads the supply from.
enum class SupplyReading : std::uint8_t {
  kPvdOutput,             ///< the board: PWR_CSR.PVDO (stm32f4/power.hpp)
  kLowForEmulatorTest,    ///< the fault-test image's `supply_low` run only: always low (QEMU models no PWR)
};

// Final, a static object of main.cpp, never deleted through the base (whose
// destructor is protected): the implicit public destructor is fine.
class BoardPeripherals final : public hal::Peripherals {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  constexpr BoardPeripherals() = default;

  void init(const ClockTree& clocks, const Stm32f4Board& board,
            SampleTrigger trigger = SampleTrigger::kTimerCompare,
            SupplyReading supply = SupplyReading::kPvdOutput);
  /// Thread mode, at boot before the tick starts: whether the loop may arm
  /// on this clock (clock_as_planned()).
  void set_clock_as_planned(bool planned) { clock_as_planned_ = planned; }

  /// Thread mode: main()'s loop calls this once per pass (one store); the
  /// tick's main_loop_ran() then answers true once.
  void note_main_loop_pass() { main_loop_pass_.store(true, std::memory_order_relaxed); }

  std::uint16_t encoder_count() override;
  std::uint16_t ball_adc_code() override;
  bool ball_sample_fresh() override { return sample_fresh_; }
  bool encoder_index(std::uint16_t& count) override;
  bool main_loop_ran() override { return main_loop_pass_.exchange(false, std::memory_order_relaxed); }
  void write_motor_dac(std::uint16_t code) override;
  void set_amplifier_enabled(bool enabled) override;
  std::uint16_t tick_period_count() override;
  void tick_completed() override;
  bool supply_low() override { return supply_forced_low_ || supply_below_threshold(); }
  bool clock_as_planned() override { return clock_as_planned_; }

  /// Ticks whose ball sample had not arrived (stale) since boot.
  [[nodiscard]] std::uint32_t stale_samples() const { return stale_samples_; }
  [[nodiscard]] bool amplifier_enabled() const { return amplifier_enabled_; }

 private:
  const Stm32f4Board* board_ = nullptr;
  std::uint32_t stale_samples_ = 0;
  SampleTrigger trigger_ = SampleTrigger::kTimerCompare;
  bool sample_fresh_ = false;
  bool amplifier_enabled_ = false;
  bool supply_forced_low_ = false;
  bool clock_as_planned_ = false;
  std::atomic<bool> main_loop_pass_{false};
};
static_assert(std::atomic<bool>::is_always_lock_free);

/// Motor off from any context: DAC to the 0 V code, amplifier enable low,
/// fault LED on. Plain stores, no clock assumptions (stores to a peripheral
/// whose clock is off are ignored, and the enable line's pull-down then keeps
/// the amplifier off). The fault handlers do the same stores in assembly
/// before they touch the stack (fault.cpp).
void emergency_stop();

/// The first thing the reset handler does (startup.cpp), before the clock
/// set-up and the static constructors: amplifier enable driven low (its LED
/// too) and the DAC enabled at its 0 V code. Runs on the 16 MHz reset clock
/// in about 3 us; uses no RAM but its own stack frame.
void safe_outputs_at_reset();

}  // namespace ballwheel::hal::stm32f4
