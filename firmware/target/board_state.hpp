#pragma once
// What an image's Hello says about the clock and the supply it booted on
// (app::BoardState, docs/link.md "Hello"), from the clock tree, the tick
// timer and the USART as main() set them up, and whether the loop may arm on
// that clock (hal/stm32f4/board_peripherals.hpp clock_as_planned()). Both
// mains (main.cpp, main_pil.cpp) call it once at boot. constexpr, no I/O.

#include <cstdint>

#include "ballwheel/app/application.hpp"
#include "ballwheel/link/messages.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"
#include "stm32f4/tick_timer.hpp"

namespace ballwheel::target {

struct BootClock {
  app::BoardState state{};
  /// The loop may arm: the planned clock with its tick and baud, or an
  /// image that arms on any clock (and says so).
  bool may_arm = false;
};

/// `baud`: the USART's (0 and baud_ok true where the image has none);
/// `waived`: the image arms on any clock (an emulator image: QEMU models no
/// clock tree; a PIL image: its loop drives no motor).
[[nodiscard]] constexpr BootClock boot_clock(const hal::stm32f4::ClockTree& clocks,
                                             const hal::stm32f4::TickTimerSetup& tick, std::uint32_t baud,
                                             bool baud_ok, bool waived, bool supply_low_at_boot) {
  namespace bw = hal::stm32f4;
  BootClock b{};
  switch (clocks.source) {
    case bw::ClockSource::kHsePll: b.state.clock_source = link::ClockSource::kHsePll; break;
    case bw::ClockSource::kHsiPll: b.state.clock_source = link::ClockSource::kHsiPll; break;
    case bw::ClockSource::kHsi: b.state.clock_source = link::ClockSource::kHsi; break;
  }
  b.state.core_clock_hz = clocks.sysclk_hz;
  b.state.tick_rate_millihz = tick.ok ? tick.rate_millihz : 0U;
  b.state.uart_baud = baud;
  constexpr const bw::Stm32f4Board& board = bw::kStm32f4Board;
  const bool planned = bw::is_planned(clocks, board.clocks) && tick.ok &&
                       tick.rate_millihz == board.tick_counter_hz / board.tick_counts * 1000U && baud_ok;
  b.may_arm = planned || waived;
  b.state.flags = static_cast<std::uint8_t>((planned ? link::kBoardClockPlanned : 0U) |
                                            (waived ? link::kBoardClockCheckWaived : 0U) |
                                            (baud_ok ? link::kBoardBaudOk : 0U) |
                                            (supply_low_at_boot ? link::kBoardSupplyLowAtBoot : 0U));
  return b;
}

}  // namespace ballwheel::target
