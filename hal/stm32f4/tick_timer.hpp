#pragma once
// The 1 kHz tick: TIM2's update interrupt (RM0090 §18.3.2 upcounting mode,
// §18.4). Counter clock 1 MHz (PSC = timer clock / 1 MHz - 1), period
// tick_counts (ARR = 999), so the interrupt fires every 1000 counter cycles,
// exactly 1 ms of the timer's clock. TIM2 is one of the timers QEMU emulates.
//
// Calling context: start() once from main() (interrupts may be enabled
// afterwards); acknowledge() and overrun() from TIM2_IRQHandler only.

#include <cstdint>

#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"

namespace ballwheel::hal::stm32f4 {

struct TickTimerSetup {
  bool ok = false;              ///< false: the timer clock is not a multiple of 1 MHz
  std::uint32_t prescaler = 0;  ///< PSC written
  std::uint32_t reload = 0;     ///< ARR written
};

/// Configures TIM2 and enables its interrupt in the NVIC at board.tick_priority.
/// The counter does not run until enable().
[[nodiscard]] TickTimerSetup configure_tick_timer(const ClockTree& clocks, const Stm32f4Board& board);

/// Starts counting: the first interrupt comes one period later.
void enable_tick_timer();

/// Clears the update flag: the first statement of the tick interrupt.
void acknowledge_tick();

/// True when the next update already happened while this tick ran (an overrun).
[[nodiscard]] bool tick_overrun();

}  // namespace ballwheel::hal::stm32f4
