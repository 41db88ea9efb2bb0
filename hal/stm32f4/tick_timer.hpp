#pragma once
// The 1 kHz tick: TIM2's update interrupt (RM0090 §18.3.2 upcounting mode,
// §18.4). Counter clock 1 MHz (PSC = timer clock / 1 MHz - 1), period
// tick_counts (ARR = 999), so the interrupt fires every 1000 counter cycles,
// exactly 1 ms of the timer's clock. TIM2 is one of the timers QEMU emulates.
//
// The period count: TIM5 (32-bit) in external clock mode 1 on ITR0, which is
// TIM2's TRGO, with TIM2's update event as TRGO: TIM5 counts TIM2's update
// events in hardware, one per elapsed period whether or not the interrupt ran
// (RM0090 §18.3.15 "Timer synchronization" and the internal trigger table of §18.4.3). Started before TIM2, so
// it reads k during the k-th period's tick. (QEMU does not emulate the slave
// mode: there TIM5 free-runs and the count is meaningless; docs/emulator.md.)
//
// The ball sensor's conversion trigger: TIM2 channel 2 in PWM mode 2 with
// CCR2 = ARR + 1 - lead, so OC2REF rises at CNT = CCR2, lead counts (us)
// before each update; ADC1 converts on that edge (EXTSEL = TIM2_CC2,
// board_peripherals.cpp) and its result is ready when the tick starts. CC2E is
// set (the ADC takes the channel's output); TIM2_CH2's pins stay unconnected
// (PA1 is the analog input, PB3 keeps its debug function). QEMU stores CCR2
// but models no compare event and no ADC trigger (docs/emulator.md).
//
// Calling context: start() once from main() (interrupts may be enabled
// afterwards); acknowledge(), overrun() and period_count() from
// TIM2_IRQHandler only.

#include <cstdint>

#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"

namespace ballwheel::hal::stm32f4 {

struct TickTimerSetup {
  bool ok = false;              ///< false: the timer clock is not a multiple of 1 MHz
  std::uint32_t prescaler = 0;  ///< PSC written
  std::uint32_t reload = 0;     ///< ARR written
  std::uint32_t adc_trigger_count = 0;  ///< CCR2 written: the conversion starts at this count of each period
  std::uint32_t rate_millihz = 0;  ///< the update rate the timer clock gives [mHz] (1 000 000: 1 kHz; 0 unless ok)
};

/// Configures TIM2 and TIM5 (the period count) and enables TIM2's interrupt in
/// the NVIC at board.tick_priority. The counters do not run until enable().
[[nodiscard]] TickTimerSetup configure_tick_timer(const ClockTree& clocks, const Stm32f4Board& board);

/// Starts counting: the first interrupt comes one period later.
void enable_tick_timer();

/// Clears the update flag: the first statement of the tick interrupt.
void acknowledge_tick();

/// True when the next update already happened while this tick ran (an overrun).
[[nodiscard]] bool tick_overrun();

/// TIM2 update events since enable_tick_timer(), modulo 2^32 (TIM5's counter).
/// One register read.
[[nodiscard]] std::uint32_t tick_period_count();

}  // namespace ballwheel::hal::stm32f4
