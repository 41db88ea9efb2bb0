#pragma once
// The independent watchdog (RM0090 §21): once started it cannot be stopped;
// it resets the MCU unless refresh() is called within its period (20 ms
// nominal, 13.6..37.6 ms over the LSI's tolerance: board_stm32f4.hpp).
// The image refreshes it only at the end of a completed tick, so a stuck or
// missing tick interrupt resets the board into idle (amplifier off).
// It is frozen while a debugger halts the core (DBGMCU_APB1_FZ).
//
// Calling context: start() once from main(), right before the tick timer
// starts; refresh() from the tick interrupt (one store).

#include <cstdint>

#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4::watchdog {

void start(const Stm32f4Board& board);

inline void refresh() { reg::iwdg().KR = reg::iwdg_bits::kKeyReload; }

/// Reset causes latched in RCC_CSR since the last clear (RM0090 §7.3.21);
/// clears them. The most specific cause, for the boot line: "iwdg", "software",
/// "power-on", "pin", ... or "none" (no flag set: the case under QEMU).
[[nodiscard]] const char* take_reset_cause();

}  // namespace ballwheel::hal::stm32f4::watchdog

