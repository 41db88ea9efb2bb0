#pragma once
// Fault handling: every fault, every unexpected exception or interrupt and the
// supply supervisor's PVD interrupt enter one naked entry that stops the motor
// with two stores before it touches the stack (the stack may be what failed),
// moves SP to a stack of its own, and then records what happened in RAM that
// survives a reset (.noinit), drops the clock to the 16 MHz HSI and waits for
// the watchdog (14..38 ms) to reset the board into idle. The next boot prints
// the record (docs/hardware.md, "What the board prints").
//
// The handlers are named in firmware/target/startup.cpp's vector table, all
// the same entry: NMI_Handler (also the clock security system's HSE-loss
// interrupt), HardFault_Handler, MemManage_Handler, BusFault_Handler,
// UsageFault_Handler, PVD_IRQHandler and Unexpected_Handler (SVCall, DebugMon,
// PendSV, SysTick and every interrupt the image does not use).
//
// Protection set up at reset (configure_fault_handling()): MemManage, BusFault
// and UsageFault enabled (SHCSR), so each reports as itself instead of
// escalating to HardFault; integer division by zero traps (CCR.DIV_0_TRP); the
// MPU makes the 1 KiB below the main stack (the guard) and the 1 MiB boot
// alias at address 0 (null pointers) inaccessible, so a stack overflow faults
// at its first push below the stack and a null dereference at once.

#include <cstdint>

namespace ballwheel::hal::stm32f4 {

/// What the fault handler found. Addresses and registers as the core gave
/// them (ARM DUI 0553 §2.3.7, §4.3.10-§4.3.13).
struct FaultRecord {
  std::uint32_t exception = 0;  ///< IPSR: 2 NMI, 3 HardFault, 4 MemManage, 5 BusFault, 6 UsageFault, 16+n IRQ n (17: PVD)
  std::uint32_t pc = 0;         ///< stacked PC: the faulting instruction (or the next one); kNotStacked if unreadable
  std::uint32_t lr = 0;         ///< stacked LR of the interrupted code; kNotStacked if unreadable
  std::uint32_t xpsr = 0;       ///< stacked xPSR; kNotStacked if unreadable
  std::uint32_t cfsr = 0;       ///< SCB->CFSR: MMFSR | BFSR << 8 | UFSR << 16
  std::uint32_t hfsr = 0;       ///< SCB->HFSR (bit 30 FORCED: escalated)
  std::uint32_t mmfar = 0;      ///< SCB->MMFAR (valid when CFSR.MMARVALID)
  std::uint32_t bfar = 0;       ///< SCB->BFAR (valid when CFSR.BFARVALID)
  std::uint32_t sp = 0;         ///< SP at the handler's entry: where the frame was pushed (in the guard: stack overflow)
  std::uint32_t exc_return = 0;  ///< LR at the handler's entry (EXC_RETURN)
  std::uint32_t flags = 0;      ///< kFlagStopStored | kFlagFrameRead
};

inline constexpr std::uint32_t kNotStacked = 0xFFFF'FFFFU;
/// The handler reached its C++ part, which only runs after the two motor-off
/// stores of the naked entry (the stores themselves cannot be seen otherwise
/// where no DAC or GPIO exists, e.g. under QEMU).
inline constexpr std::uint32_t kFlagStopStored = 1U << 0;
/// The stacked frame lay inside the main stack and its stacking did not fail
/// (no MSTKERR/STKERR/lazy-FP error): pc, lr and xpsr are its values.
inline constexpr std::uint32_t kFlagFrameRead = 1U << 1;

/// Reset context (startup.cpp, before .data/.bss and the static
/// constructors): SHCSR, CCR.DIV_0_TRP and the MPU regions above. A few
/// register stores.
void configure_fault_handling();

/// Reset context, after .bss is zeroed: takes the record of a fault before
/// the last reset out of .noinit (checked by its magic and checksum, then
/// cleared there), for previous_fault().
void take_fault_record_at_boot();

/// The record of the fault before this boot, or nullptr if there was none.
/// Any context, no side effects: the boot line prints it, the link's Hello
/// can send it.
[[nodiscard]] const FaultRecord* previous_fault();

}  // namespace ballwheel::hal::stm32f4

extern "C" {
[[noreturn]] void NMI_Handler();
[[noreturn]] void HardFault_Handler();
[[noreturn]] void MemManage_Handler();
[[noreturn]] void BusFault_Handler();
[[noreturn]] void UsageFault_Handler();
[[noreturn]] void PVD_IRQHandler();
[[noreturn]] void Unexpected_Handler();
/// The fault path's last step: wait for the watchdog (spins). Weak: the
/// emulator's fault-test image requests a system reset instead (QEMU has no
/// watchdog). Called with the motor stopped and the record written.
[[noreturn]] void ballwheel_fault_halt();
}
