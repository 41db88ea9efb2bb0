#pragma once
// SysTick as a free-running 24-bit cycle counter (no interrupt): the time base
// of every hardware time-out and of the tick-cost measurement.
//
// On silicon it counts core clock cycles (16 MHz HSI until the clock tree is
// configured, 168 MHz after). Under QEMU it counts virtual time at the
// machine's fixed 168 MHz (docs/emulator.md). Wraps every 2^24 counts
// (0.1 s at 168 MHz): intervals are measured modulo 2^24.
//
// Calling context: any (thread or interrupt). now() is one load (a few
// cycles); no function here blocks except wait_until(), which is bounded by
// its time-out.

#include <cstdint>

#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4::cycles {

/// Starts the counter. Call once, first thing in main().
inline void start() {
  auto& st = reg::systick_regs();
  st.CTRL = 0;
  st.LOAD = reg::systick::kMax;
  st.VAL = 0;
  st.CTRL = reg::systick::kEnable | reg::systick::kClkSourceCpu;
}

/// The current count (counts down).
[[nodiscard]] inline std::uint32_t now() { return reg::systick_regs().VAL; }

/// Counts elapsed since `start_count` (a value of now()), modulo 2^24.
[[nodiscard]] inline std::uint32_t since(std::uint32_t start_count) {
  return (start_count - now()) & reg::systick::kMax;
}

/// The longest wait the counter can time: 2^24 - 2 counts (0.1 s at 168 MHz,
/// 1 s at 16 MHz).
inline constexpr std::uint32_t kMaxWait = reg::systick::kMax - 1U;

/// Microseconds -> counts at a core clock [Hz], saturated to the counter's range.
[[nodiscard]] constexpr std::uint32_t from_us(std::uint32_t us, std::uint32_t core_hz) {
  const std::uint64_t c = static_cast<std::uint64_t>(us) * (core_hz / 1'000'000U);
  return c > reg::systick::kMax - 1U ? reg::systick::kMax - 1U : static_cast<std::uint32_t>(c);
}

/// Polls `ready` until it returns true or `timeout_counts` have elapsed.
/// Returns whether it became ready. Bounded: at most timeout_counts plus one
/// poll.
template <typename Ready>
[[nodiscard]] inline bool wait_until(Ready ready, std::uint32_t timeout_counts) {
  const std::uint32_t t0 = now();
  while (!ready()) {
    if (since(t0) >= timeout_counts) return ready();
  }
  return true;
}

}  // namespace ballwheel::hal::stm32f4::cycles
