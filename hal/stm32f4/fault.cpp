#include "stm32f4/fault.hpp"

#include "stm32f4/board_peripherals.hpp"
#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4 {

namespace {

constexpr std::uint32_t kFaultMagic = 0xFA17'B00CU;

// Not zeroed at start-up (linker script: .noinit), so it survives the
// watchdog reset that follows a fault.
[[gnu::section(".noinit")]] FaultRecord g_fault_record;

[[noreturn]] void stop_and_record() {
  emergency_stop();  // first: the motor
  std::uint32_t ipsr = 0;
  __asm volatile("mrs %0, ipsr" : "=r"(ipsr));
  const reg::Scb& scb = reg::scb();
  g_fault_record.exception = ipsr & 0x1FFU;
  g_fault_record.cfsr = scb.CFSR;
  g_fault_record.hfsr = scb.HFSR;
  g_fault_record.bfar = scb.BFAR;
  g_fault_record.magic = kFaultMagic;
  for (;;) {
    __asm volatile("" ::: "memory");  // wait for the watchdog
  }
}

}  // namespace

bool take_fault_record(FaultRecord& out) {
  if (g_fault_record.magic != kFaultMagic) return false;
  out = g_fault_record;
  g_fault_record.magic = 0;
  return true;
}

}  // namespace ballwheel::hal::stm32f4

using ballwheel::hal::stm32f4::stop_and_record;

extern "C" {
void NMI_Handler() { stop_and_record(); }
void HardFault_Handler() { stop_and_record(); }
void MemManage_Handler() { stop_and_record(); }
void BusFault_Handler() { stop_and_record(); }
void UsageFault_Handler() { stop_and_record(); }
void Unexpected_Handler() { stop_and_record(); }
}
