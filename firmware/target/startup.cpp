// Start-up for the STM32F405/407: the vector table, the reset handler, and the
// C++ runtime hooks a freestanding image needs.
//
// Reset sequence, safe before fast (docs/safety.md, "Boot"):
//   1. Reset_Handler (naked, assembly only): masks interrupts (cpsid i: they
//      stay masked until main() has the vector table, the NVIC and the tick
//      ready), sets SP, enables the FPU (CPACR CP10/CP11 full access, DUI 0553
//      §4.6.1) and synchronises (DSB, ISB). Nothing compiled from C++ has run
//      yet, so no prologue can have touched an FPU register while the FPU was
//      off (that would be a UsageFault).
//   2. ballwheel_reset_continue(), first: amplifier enable low and the DAC at
//      its 0 V code (safe_outputs_at_reset(), ~3 us on the reset clock), long
//      before the clock set-up in main() (up to ~103 ms when the crystal times
//      out) and the static constructors; then VTOR written (the image also
//      works behind a boot loader), the fault handling (SHCSR, DIV_0_TRP, the
//      MPU's stack guard and null-pointer region) and the supply supervisor
//      (PVD: its edge armed, then the detector on and its output read); then
//      .data copied from flash, .bss zeroed, the previous fault's record taken
//      out of .noinit, whether the supply was low at boot kept, the static
//      constructors (.preinit_array, .init_array), main().
//
// The vector table follows RM0090 §12.2 Table 61 (STM32F405xx/07xx): 16 core
// exceptions, then 82 interrupts. TIM2 (IRQ 28) runs the loop, USART1 (IRQ 37)
// moves the link's bytes, the PVD (IRQ 1)
// enters the fault path; every other entry goes to the fault path too, which
// stops the motor (hal/stm32f4/fault.hpp).

#include <cstddef>
#include <cstdint>

#include "stm32f4/board_peripherals.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/fault.hpp"
#include "stm32f4/power.hpp"
#include "stm32f4/registers.hpp"

extern "C" {
// Linker script symbols (firmware/target/stm32f405_407.ld).
extern std::uint32_t _estack;
extern std::uint32_t _sidata, _sdata, _edata, _sbss, _ebss;
using InitFunction = void (*)();
// The names the linker script and the C++ ABI define: reserved, and fixed.
extern InitFunction __preinit_array_start[], __preinit_array_end[];  // NOLINT(bugprone-reserved-identifier,cert-dcl37-c,cert-dcl51-cpp)
extern InitFunction __init_array_start[], __init_array_end[];  // NOLINT(bugprone-reserved-identifier,cert-dcl37-c,cert-dcl51-cpp)

// main() (firmware/target/main.cpp), reached through an assembler name: ISO
// C++ forbids calling main from the program itself.
int application_main() __asm__("main");
void TIM2_IRQHandler();    // firmware/target/main.cpp
void USART1_IRQHandler();  // firmware/target/main.cpp
[[noreturn]] void Reset_Handler();
[[noreturn]] void ballwheel_reset_continue();
}

extern "C" [[noreturn]] __attribute__((naked)) void Reset_Handler() {
  __asm volatile(
      "cpsid i                 \n"  // until the vector table and the NVIC are ready
      "ldr r0, =_estack        \n"
      "mov sp, r0              \n"
      "ldr r0, =0xE000ED88     \n"  // CPACR
      "ldr r1, [r0]            \n"
      "orr r1, r1, #0x00F00000 \n"  // CP10, CP11: full access
      "str r1, [r0]            \n"
      "dsb                     \n"
      "isb                     \n"
      "b ballwheel_reset_continue \n"
      ".ltorg                  \n");
}

namespace {
void point_vtor_at_the_vector_table();  // below, next to the table
}

extern "C" void ballwheel_reset_continue() {
  namespace bw = ballwheel::hal::stm32f4;
  bw::safe_outputs_at_reset();  // first: the motor off, whatever follows
  point_vtor_at_the_vector_table();
  bw::configure_fault_handling();
  const bool supply_low = bw::start_supply_supervisor(bw::kStm32f4Board);
  // Word copies through volatile pointers: the compiler may not turn these
  // loops into memcpy/memset calls before .data exists.
  volatile std::uint32_t* dst = &_sdata;
  const volatile std::uint32_t* src = &_sidata;
  // The bounds are linker symbols at the two ends of one section, which
  // cppcheck cannot know (comparePointers).
  // cppcheck-suppress comparePointers
  while (dst < &_edata) *dst++ = *src++;
  // cppcheck-suppress comparePointers
  for (volatile std::uint32_t* p = &_sbss; p < &_ebss;) *p++ = 0U;
  bw::take_fault_record_at_boot();
  bw::record_supply_at_boot(supply_low);
  // cppcheck-suppress comparePointers
  for (InitFunction* f = __preinit_array_start; f < __preinit_array_end; ++f) (*f)();
  // cppcheck-suppress comparePointers
  for (InitFunction* f = __init_array_start; f < __init_array_end; ++f) (*f)();
  (void)application_main();
  Unexpected_Handler();  // main never returns; if it did: motor off, wait for the watchdog
}

// A pure virtual call can only be a bug: stop the motor.
extern "C" [[noreturn]] void __cxa_pure_virtual() {  // NOLINT(bugprone-reserved-identifier,cert-dcl37-c,cert-dcl51-cpp)
  Unexpected_Handler();
}

namespace {

using Vector = void (*)();
constexpr std::size_t kCoreVectors = 16;
constexpr std::size_t kIrqVectors = 82;  // IRQ 0 (WWDG) .. IRQ 81 (FPU)
constexpr std::size_t kTim2Irq = 28;
constexpr std::size_t kPvdIrq = 1;
constexpr std::size_t kUsart1Irq = 37;

struct VectorTable {
  std::uint32_t* initial_sp;
  Vector entries[kCoreVectors - 1 + kIrqVectors];
};

constexpr VectorTable make_vector_table() {
  VectorTable t{&_estack, {}};
  for (Vector& v : t.entries) v = Unexpected_Handler;
  t.entries[0] = Reset_Handler;       // 1
  t.entries[1] = NMI_Handler;         // 2 (also the clock security system)
  t.entries[2] = HardFault_Handler;   // 3
  t.entries[3] = MemManage_Handler;   // 4
  t.entries[4] = BusFault_Handler;    // 5
  t.entries[5] = UsageFault_Handler;  // 6
  for (std::size_t i = 6; i < 10; ++i) t.entries[i] = nullptr;  // 7-10 reserved
  t.entries[12] = nullptr;                                        // 13 reserved
  t.entries[kCoreVectors - 1 + kPvdIrq] = PVD_IRQHandler;
  t.entries[kCoreVectors - 1 + kTim2Irq] = TIM2_IRQHandler;
  t.entries[kCoreVectors - 1 + kUsart1Irq] = USART1_IRQHandler;
  return t;
}

}  // namespace

[[gnu::section(".isr_vector"), gnu::used]] constinit const VectorTable g_vector_table =
    make_vector_table();
static_assert(kPvdIrq == ballwheel::hal::stm32f4::kStm32f4Board.pvd_irq);
static_assert(kUsart1Irq == ballwheel::hal::stm32f4::kStm32f4Board.uart_irq);
static_assert(kTim2Irq == ballwheel::hal::stm32f4::kStm32f4Board.tick_irq);

namespace {
void point_vtor_at_the_vector_table() {
  ballwheel::hal::stm32f4::reg::scb().VTOR =
      static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(&g_vector_table));
  __asm volatile("dsb\n isb" ::: "memory");
}
}  // namespace
static_assert(sizeof(VectorTable) == 4 * (kCoreVectors + kIrqVectors));
