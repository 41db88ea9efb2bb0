#pragma once
// The wait at the end of a flash erase or program (flash.cpp's RAM-resident
// routine), on its own so that the host can test it against a simulated
// flash interface (tests/target/flash_wait_test.cpp): QEMU has none.
//
// While the flash is busy (FLASH_SR.BSY) nothing may be fetched from it, and
// FLASH_CR may not be written: RM0090 §3.6 (note in "Data management"): "Any
// attempt to write to it with the BSY bit set will cause the AHB bus to stall
// until the BSY bit is cleared". So the routine never returns to
// flash-resident code, nor touches FLASH_CR, while BSY is set:
//  - it waits for BSY to clear, refreshing the watchdog;
//  - past `limit` counts (the operation took longer than its bound, twice the
//    datasheet's maximum) it goes on waiting, and the caller reports the
//    operation as timed out once BSY has cleared: a failed save, answered;
//  - past `hard_limit` counts (a flash that does not finish) it stops
//    refreshing the watchdog, which then resets the board (14-38 ms): the one
//    way out that does not run code from a busy flash.
//
// Calling context: inlined (always_inline) into the RAM routine, with every
// interrupt masked; `busy()`, `counts()` (SysTick counts since its previous
// call) and `feed()` are inlined register accesses there. No call, no
// literal outside the caller's section.

#include <cstdint>

namespace ballwheel::hal::stm32f4 {

/// Waits until busy() is false. Returns whether more than `limit` counts
/// elapsed (timed out); counts() is added up saturating at 2^32 - 1.
template <class Busy, class Counts, class Feed>
[[gnu::always_inline]] inline bool wait_while_flash_busy(Busy busy, Counts counts, Feed feed, std::uint32_t limit,
                                                          std::uint32_t hard_limit) {
  std::uint32_t elapsed = 0;
  while (busy()) {
    if (elapsed <= hard_limit) feed();  // past it: the watchdog resets the board
    const std::uint32_t d = counts();
    elapsed = d > 0xFFFF'FFFFU - elapsed ? 0xFFFF'FFFFU : elapsed + d;
  }
  return elapsed > limit;
}

}  // namespace ballwheel::hal::stm32f4
