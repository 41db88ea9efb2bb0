#pragma once
// Supply supervision (RM0090 §5.2.3): the programmable voltage detector at
// kStm32f4Board.pvd_level_code (2.8 V), whose interrupt (EXTI line 16, IRQ 1,
// the highest priority) enters the fault path while VDD falls through it:
// motor off, clock to the HSI, record, wait for the watchdog (fault.hpp).
// Why this and not BOR level 3: board_stm32f4.hpp, docs/safety.md.
//
// Calling context: once, from the reset handler (startup.cpp), with
// interrupts disabled (the interrupt is taken once main() enables them; an
// edge before that stays pending). A few register stores; no waiting.

#include "stm32f4/board_stm32f4.hpp"

namespace ballwheel::hal::stm32f4 {

void start_supply_supervisor(const Stm32f4Board& board);

}  // namespace ballwheel::hal::stm32f4
