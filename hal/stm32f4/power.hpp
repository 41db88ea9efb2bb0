#pragma once
// Supply supervision (RM0090 §5.2.3): the programmable voltage detector at
// kStm32f4Board.pvd_level_code (2.8 V), whose interrupt (EXTI line 16, IRQ 1,
// the highest priority) enters the fault path while VDD falls through it:
// motor off, clock to the HSI, record, wait for the watchdog (fault.hpp).
// Why this and not BOR level 3: board_stm32f4.hpp, docs/safety.md.
//
// A supply that is already low at boot: the EXTI edge is armed before the
// detector is switched on, so that no fall is missed, and then the detector's
// output PWR_CSR.PVDO is read. If it is set, the edge it made by switching on
// is cleared (the fault path would halt the board before its first Hello, and
// the watchdog would reset it again and again): the board boots, announces
// itself (Hello::board_flags kBoardSupplyLowAtBoot), and the loop refuses to
// arm while PVDO stays set (hal::Peripherals::supply_low():
// ArmResult::kRefusedSupplyLow) and checks it at every balancing tick
// (FaultReason::kSupplyLow). A fall after the supply was good is an edge: the
// fault path, as before.
//
// Calling context: start_supply_supervisor() once, from the reset handler
// (startup.cpp), with interrupts disabled (the interrupt is taken once main()
// enables them; an edge before that stays pending); a few register stores and
// a wait of about 50 us on the reset clock for the detector's output.
// supply_below_threshold(), supply_low_at_boot(): any context, one load.

#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4 {

/// Arms the PVD's interrupt, switches the detector on, reads its output.
/// Returns whether VDD was below the threshold at boot (its edge cleared).
[[nodiscard]] bool start_supply_supervisor(const Stm32f4Board& board);

/// PWR_CSR.PVDO: VDD below the PVD's threshold now.
[[nodiscard]] inline bool supply_below_threshold() { return (reg::pwr().CSR & reg::pwr_csr::kPvdo) != 0U; }

/// The reset handler keeps start_supply_supervisor()'s answer here once .bss
/// is zeroed; main() reads it for Hello.
void record_supply_at_boot(bool low);
[[nodiscard]] bool supply_low_at_boot();

}  // namespace ballwheel::hal::stm32f4
