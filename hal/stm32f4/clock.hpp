#pragma once
// Clock tree bring-up: 8 MHz HSE -> PLL -> 168 MHz, with a time-out on every
// ready flag and two fallbacks (RM0090 §7.2):
//   1. the crystal does not start -> the PLL runs from the 16 MHz HSI, still 168 MHz;
//   2. the PLL does not lock, or the flash wait states do not read back, or the
//      switch is not acknowledged -> stay on the HSI at 16 MHz (0 wait states).
// The flash wait states are raised before the clock is (RM0090 §3.5.1), and read
// back: running 168 MHz on too few wait states executes garbage.
//
// Calling context: once, from main(), before any peripheral is configured and
// with interrupts disabled. Takes at most the sum of its time-outs (~103 ms if
// nothing answers; ~0.3 ms on a healthy board). Needs cycles::start() first.

#include <cstdint>

#include "stm32f4/board_stm32f4.hpp"

namespace ballwheel::hal::stm32f4 {

enum class ClockSource : std::uint8_t {
  kHsePll,  ///< the crystal through the PLL: the intended 168 MHz
  kHsiPll,  ///< crystal failed: the HSI through the PLL, 168 MHz at +-1 %
  kHsi,     ///< PLL unavailable: the reset clock, 16 MHz
};

[[nodiscard]] const char* to_string(ClockSource s);

/// What the clock tree actually runs at (every driver derives its dividers from this).
struct ClockTree {
  ClockSource source = ClockSource::kHsi;
  std::uint32_t sysclk_hz = 16'000'000;
  std::uint32_t hclk_hz = 16'000'000;
  std::uint32_t pclk1_hz = 16'000'000;
  std::uint32_t pclk2_hz = 16'000'000;
  std::uint32_t apb1_timer_hz = 16'000'000;  ///< x2 when the APB1 divider is not 1 (RM0090 §7.2)
  std::uint32_t apb2_timer_hz = 16'000'000;
  std::uint32_t flash_wait_states = 0;
  bool hse_started = false;
  bool pll_locked = false;
  bool flash_latency_ok = false;  ///< the wait states read back as written
  bool switch_acknowledged = false;
};

[[nodiscard]] ClockTree configure_clocks(const ClockPlan& plan);

/// Whether the tree is the planned one: the crystal through the PLL at the
/// plan's SYSCLK (what the loop's timing and the link's baud were designed for).
[[nodiscard]] constexpr bool is_planned(const ClockTree& tree, const ClockPlan& plan) {
  return tree.source == ClockSource::kHsePll && tree.sysclk_hz == plan.pll_sysclk_hz();
}

}  // namespace ballwheel::hal::stm32f4
