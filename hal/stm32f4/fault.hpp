#pragma once
// Fault handling: every fault and every unexpected exception or interrupt
// stops the motor (emergency_stop()), records what happened in RAM that
// survives a reset (.noinit), and spins. The watchdog, if already running,
// then resets the board into idle within 14..38 ms; the next boot prints the
// record (docs/hardware.md, "Reading the boot line").
//
// The handlers are named in firmware/target/startup.cpp's vector table:
// NMI_Handler (also the clock security system's HSE-loss interrupt),
// HardFault_Handler, MemManage_Handler, BusFault_Handler, UsageFault_Handler
// and Unexpected_Handler (SVCall, DebugMon, PendSV, SysTick and every
// interrupt the image does not use).

#include <cstdint>

namespace ballwheel::hal::stm32f4 {

struct FaultRecord {
  std::uint32_t magic = 0;
  std::uint32_t exception = 0;  ///< IPSR: 2 NMI, 3 HardFault, 4 MemManage, 5 BusFault, 6 UsageFault, 16+n IRQ n
  std::uint32_t cfsr = 0;       ///< SCB->CFSR (DUI 0553 §4.3.10)
  std::uint32_t hfsr = 0;       ///< SCB->HFSR
  std::uint32_t bfar = 0;       ///< SCB->BFAR (valid when CFSR.BFARVALID)
};

/// The record of a fault before the last reset, if there was one (then cleared).
[[nodiscard]] bool take_fault_record(FaultRecord& out);

}  // namespace ballwheel::hal::stm32f4

extern "C" {
[[noreturn]] void NMI_Handler();
[[noreturn]] void HardFault_Handler();
[[noreturn]] void MemManage_Handler();
[[noreturn]] void BusFault_Handler();
[[noreturn]] void UsageFault_Handler();
[[noreturn]] void Unexpected_Handler();
}
