#pragma once
// The emulator's fault-test image, ballwheel_stm32f4_fault_test (tests/target
// `fault` and `stall` runs; docs/emulator.md): the emulator image plus one
// event injected from inside the running image, chosen by QEMU's command line
// (-semihosting-config ...,arg=KIND): a stack overflow inside the tick, a null
// pointer, a bad address, an undefined instruction, a divide by zero, the PVD
// interrupt, main() stalling, the board's ADC trigger (which QEMU ignores), or
// the supply below the PVD's threshold from boot (PVDO reported set: QEMU
// models no PWR).
// A fault is injected at tick 150 of the first boot only; the fault path then
// resets the machine (QEMU has no watchdog) and the second boot prints the
// record in its Hello (the link's FaultRecord). Never flashed: it uses
// semihosting, and its reports (the stalls, the end line) go through
// semihosting to QEMU's stderr, so that USART1 carries only link frames.
//
// Unlike the emulator image it arms the loop at every tick and resets each
// fault at the next (main.cpp), with the arming window open, so that the
// checks that run only while balancing (sensor_timeout, main_loop_stalled)
// run under QEMU's synthetic sensors. It exits QEMU (status 0) at tick
// kExitTick of a boot, once USART1 has sent everything queued.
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

#ifndef BALLWHEEL_FAULT_TEST
#define BALLWHEEL_FAULT_TEST 0
#endif

namespace ballwheel::firmware::target::fault_test {

/// What in_main_loop() sees of the image.
struct MainLoopView {
  std::uint32_t tick = 0;           ///< the loop's tick counter
  bool tx_idle = false;             ///< USART1 has sent every queued byte
  std::uint32_t stale_samples = 0;  ///< BoardPeripherals::stale_samples()
  std::uint32_t rx_overruns = 0;    ///< Uart::rx_overruns()
};
inline constexpr std::uint32_t kExitTick = 800;

#if BALLWHEEL_FAULT_TEST
void begin();
[[nodiscard]] hal::stm32f4::SampleTrigger sample_trigger(hal::stm32f4::SampleTrigger normal);
[[nodiscard]] hal::stm32f4::SupplyReading supply_reading(hal::stm32f4::SupplyReading normal);
[[nodiscard]] bool supply_low_at_boot(bool measured);
void in_tick(const Telemetry& t);
/// The tick interrupt's whole cost [SysTick counts], from its entry to after
/// the link's tick_end(), for the end line's maxima (tests/target `cost`).
void after_tick(const Telemetry& t, std::uint32_t cycles);
void in_main_loop(const MainLoopView& v);
#else
inline void begin() {}
[[nodiscard]] inline hal::stm32f4::SampleTrigger sample_trigger(hal::stm32f4::SampleTrigger normal) {
  return normal;
}
[[nodiscard]] inline hal::stm32f4::SupplyReading supply_reading(hal::stm32f4::SupplyReading normal) { return normal; }
[[nodiscard]] inline bool supply_low_at_boot(bool measured) { return measured; }
inline void in_tick(const Telemetry& /*t*/) {}
inline void after_tick(const Telemetry& /*t*/, std::uint32_t /*cycles*/) {}
inline void in_main_loop(const MainLoopView& /*v*/) {}
#endif

}  // namespace ballwheel::firmware::target::fault_test
