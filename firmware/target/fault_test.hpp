#pragma once
// The emulator's fault-test image, ballwheel_stm32f4_fault_test (tests/target
// `fault` and `stall` runs; docs/emulator.md): the emulator image plus one
// event injected from inside the running image, chosen by QEMU's command line
// (-semihosting-config ...,arg=KIND): a stack overflow inside the tick, a null
// pointer, a bad address, an undefined instruction, a divide by zero, the PVD
// interrupt, main() stalling, or the board's ADC trigger (which QEMU ignores).
// A fault is injected at tick 150 of the first boot only; the fault path then
// resets the machine (QEMU has no watchdog) and the second boot prints the
// record. Never flashed: it uses semihosting like the emulator image.
//
// In every other image BALLWHEEL_FAULT_TEST is 0 and the hooks below are empty
// inline functions: main() calls them unconditionally.
//
// Calling context: begin() from main() before the peripherals; in_tick() from
// the tick interrupt after ControlLoop::tick(); in_main_loop() from main()'s
// loop once per pass.

#include <cstdint>

#include "ballwheel/firmware/control_loop.hpp"
#include "stm32f4/board_peripherals.hpp"
#include "stm32f4/uart.hpp"

#ifndef BALLWHEEL_FAULT_TEST
#define BALLWHEEL_FAULT_TEST 0
#endif

namespace ballwheel::firmware::target::fault_test {

#if BALLWHEEL_FAULT_TEST
void begin();
[[nodiscard]] hal::stm32f4::SampleTrigger sample_trigger(hal::stm32f4::SampleTrigger normal);
void in_tick(const Telemetry& t);
void in_main_loop(std::uint32_t status_lines, hal::stm32f4::Uart& uart);
#else
inline void begin() {}
[[nodiscard]] inline hal::stm32f4::SampleTrigger sample_trigger(hal::stm32f4::SampleTrigger normal) {
  return normal;
}
inline void in_tick(const Telemetry& /*t*/) {}
inline void in_main_loop(std::uint32_t /*status_lines*/, hal::stm32f4::Uart& /*uart*/) {}
#endif

}  // namespace ballwheel::firmware::target::fault_test
