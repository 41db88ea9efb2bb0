// Start-up for the STM32F405/407: the vector table, the reset handler, and the
// C++ runtime hooks a freestanding image needs.
//
// Reset sequence:
//   1. Reset_Handler (naked, assembly only): sets SP, enables the FPU (CPACR
//      CP10/CP11 full access, DUI 0553 §4.6.1) and synchronises (DSB, ISB).
//      Nothing compiled from C++ has run yet, so no prologue can have touched
//      an FPU register while the FPU was off (that would be a UsageFault).
//   2. ballwheel_reset_continue(): copies .data from flash, zeroes .bss, runs
//      the static constructors (.preinit_array, .init_array), calls main().
//
// The vector table follows RM0090 §12.2 Table 61 (STM32F405xx/07xx): 16 core
// exceptions, then 82 interrupts. Only TIM2 (IRQ 28) is used; every other entry
// goes to a handler that stops the motor (hal/stm32f4/fault.hpp).

#include <cstddef>
#include <cstdint>

#include "stm32f4/fault.hpp"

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
void TIM2_IRQHandler();  // firmware/target/main.cpp
[[noreturn]] void Reset_Handler();
[[noreturn]] void ballwheel_reset_continue();
}

extern "C" [[noreturn]] __attribute__((naked)) void Reset_Handler() {
  __asm volatile(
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

extern "C" void ballwheel_reset_continue() {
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
  t.entries[kCoreVectors - 1 + kTim2Irq] = TIM2_IRQHandler;
  return t;
}

}  // namespace

[[gnu::section(".isr_vector"), gnu::used]] constinit const VectorTable g_vector_table =
    make_vector_table();
static_assert(sizeof(VectorTable) == 4 * (kCoreVectors + kIrqVectors));
