// The board image: it only wires. Clocks and peripherals, the parameters from
// flash, the loop, the link's application layer (firmware/app, tested on the
// host), USART1 and the two interrupts; docs/link.md "The board's side".
//
// Contexts (docs/performance.md "Interrupts" has each one's worst case):
//   USART1_IRQHandler (NVIC priority 1, above the tick: a received byte must
//     be read within one byte time, 10.85 us, whatever the tick costs): bytes
//     between USART1 and its ring buffers (hal/stm32f4/uart.hpp), a bounded
//     handler.
//   TIM2_IRQHandler (1 kHz, priority 2): link.tick_begin() applies the
//     requests queued for this tick, loop.tick() runs the loop (it reads the
//     ball sample TIM2's compare event converted before the period, and ends
//     by refreshing the watchdog through the HAL's tick_completed(): only a
//     completed tick keeps the board alive), link.tick_end() queues the tick's
//     telemetry with the interrupt's own cost so far (USART1's preemption
//     taken out); its whole own cost is kept as the largest since boot
//     (Counters). No encoding, no UART access, nothing blocks.
//   PVD_IRQHandler and the faults (priority 0 and above): the fault path.
//   main() (thread mode): boot, then link.poll() (deframes requests, answers,
//     encodes telemetry into frames) and WFI once nothing is left to do,
//     checked with interrupts masked.
//
// At boot the image sends one unsolicited Hello: image, parameter source,
// reset cause, the previous boot's fault record (hal/stm32f4/fault.hpp), the
// clock it runs on and whether the supply was low at boot. On a clock other
// than the planned one (the crystal failed, or the USART's baud is off) the
// loop never arms (ArmResult::kRefusedClock); the emulator images, on QEMU's
// clock, are excepted and say so (Hello::board_flags).
//
// Images (firmware/target/CMakeLists.txt):
//   ballwheel_stm32f4           the board; the parameters in flash sectors 10
//                               and 11 (stm32f4/flash.hpp).
//   ballwheel_stm32f4_emulator  QEMU (BALLWHEEL_EMULATOR_RUN): the ADC started
//                               by software, the checks QEMU's synthetic
//                               sensors trip at every tick off (emulator_adjust),
//                               the parameters in RAM (QEMU has no flash
//                               interface). It never arms by itself.
//   ballwheel_stm32f4_fault_test  ... plus one injected fault (fault_test.hpp),
//                               arming at every tick, and an exit at its end.

#include <cstddef>
#include <cstdint>
#include <new>
#include <type_traits>
#include <utility>

#include "ballwheel/app/application.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "late.hpp"
#include "ballwheel/firmware/parameter_store.hpp"
#include "stm32f4/board_peripherals.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"
#include "stm32f4/cycle_counter.hpp"
#include "stm32f4/fault.hpp"
#include "stm32f4/gpio.hpp"
#include "stm32f4/power.hpp"
#include "stm32f4/tick_timer.hpp"
#include "stm32f4/uart.hpp"
#include "stm32f4/watchdog.hpp"
#include "board_state.hpp"
#include "fault_test.hpp"

#ifndef BALLWHEEL_EMULATOR_RUN
#define BALLWHEEL_EMULATOR_RUN 0
#endif
#ifndef BALLWHEEL_IMAGE_NAME
#define BALLWHEEL_IMAGE_NAME "ballwheel_stm32f4"
#endif
#ifndef BALLWHEEL_GIT_HASH
#define BALLWHEEL_GIT_HASH "unknown"
#endif
#ifndef BALLWHEEL_BUILD_TYPE
#define BALLWHEEL_BUILD_TYPE "Release"
#endif

#if BALLWHEEL_EMULATOR_RUN
#include "stm32f4/ram_flash.hpp"
#else
#include "stm32f4/flash.hpp"
#endif

namespace {

namespace fw = ballwheel::firmware;
namespace bw = ballwheel::hal::stm32f4;
namespace app = ballwheel::app;
using LinkFaultRecord = ballwheel::link::FaultRecord;

constexpr const bw::Stm32f4Board& kBoard = bw::kStm32f4Board;
// A save's answer comes within the time the host waits for it (docs/link.md):
// the flash driver's last resort, then the largest record byte by byte.
static_assert(kBoard.flash_hard_limit_ms + (fw::ParameterStore::kMaxRecordBytes * kBoard.flash_program_timeout_us + 999U) / 1000U <=
                  ballwheel::link::kParamSaveMaxMs,
              "link::kParamSaveMaxMs covers the flash driver's bounds");

using ballwheel::target::Late;  // late.hpp

#if BALLWHEEL_EMULATOR_RUN
/// The emulator image's research overrides, applied after every derivation
/// (app::ConfigAdjust), so that a parameter change keeps them: QEMU's TIM3 is
/// a free-running counter (every tick an "encoder jump") and TIM5 does not
/// count TIM2's updates (no slave mode: every tick "skipped"). The checks are
/// still computed every tick, so the measured cost is the board image's.
void emulator_adjust(fw::LoopConfig& cfg) {
  cfg.max_encoder_step_counts = 65536;
  cfg.supervise_tick_timing = false;
#if BALLWHEEL_FAULT_TEST
  // The fault-test image arms at every tick (fault_test.hpp): open the window.
  cfg.arm_max_abs_theta1_rad = 2.0F;
  cfg.arm_max_abs_theta1_dot_rad_s = 1.0e6F;
#endif
}
constexpr app::ConfigAdjust kAdjust = emulator_adjust;
constexpr const char* kBuildType = BALLWHEEL_BUILD_TYPE "+RAMflash";
#else
constexpr app::ConfigAdjust kAdjust = nullptr;
constexpr const char* kBuildType = BALLWHEEL_BUILD_TYPE;
#endif

// Static objects: constructed before main() by the start-up code's
// .init_array loop; none needs a destructor (there is no exit).
bw::BoardPeripherals g_board;
bw::Uart g_uart;
#if BALLWHEEL_EMULATOR_RUN
bw::RamFlash g_flash;  // QEMU has no flash interface: the parameter sectors live in RAM
#else
Late<bw::InternalFlash> g_internal_flash;  // sectors 10 and 11; its waits are timed on the clock tree
#endif
Late<fw::ParameterStore> g_store;
Late<fw::ControlLoop> g_loop;
Late<app::Application> g_link;
static_assert(std::is_trivially_destructible_v<bw::BoardPeripherals>);

void update_leds(const fw::Telemetry& t) {
  bw::gpio::write(kBoard.led_fault, t.mode == fw::Mode::kFault);
  bw::gpio::write(kBoard.led_balancing, t.mode == fw::Mode::kBalancing);
  if (t.tick % 500U == 0U) bw::gpio::toggle(kBoard.led_heartbeat);
}

/// issue 10's record, field by field into the link's (Hello::last_fault).
LinkFaultRecord to_link(const bw::FaultRecord* f) {
  LinkFaultRecord r{};
  if (f == nullptr) return r;
  r.valid = true;
  r.exception = static_cast<std::uint8_t>(f->exception);  // IPSR 2..97
  r.pc = f->pc;
  r.lr = f->lr;
  r.xpsr = f->xpsr;
  r.cfsr = f->cfsr;
  r.hfsr = f->hfsr;
  r.mmfar = f->mmfar;
  r.bfar = f->bfar;
  r.sp = f->sp;
  r.exc_return = f->exc_return;
  r.flags = f->flags;
  return r;
}

}  // namespace

extern "C" void TIM2_IRQHandler() {
  const std::uint32_t entry = bw::cycles::now();
  const std::uint32_t uart_at_entry = g_uart.interrupt_cycles_total();
  // The tick's own cost since entry: USART1's interrupt, which preempts it,
  // taken out (its own worst is measured apart: docs/performance.md).
  const auto own = [entry, uart_at_entry] {
    return bw::cycles::since(entry) - (g_uart.interrupt_cycles_total() - uart_at_entry);
  };
  bw::acknowledge_tick();
  g_link->tick_begin();
#if BALLWHEEL_FAULT_TEST
  if (g_loop->mode() == fw::Mode::kFault) g_loop->reset_fault();
  g_loop->arm();
#endif
  g_loop->tick();  // ends with g_board.tick_completed(): the watchdog refresh
  const fw::Telemetry& t = g_loop->telemetry();
  fw::target::fault_test::in_tick(t);
  update_leds(t);
  g_link->tick_end(own());
  fw::target::fault_test::after_tick(t, own());  // empty but in the fault-test image
  g_link->note_interrupt_cycles(own());          // Counters::tick_isr_max_cycles
}

extern "C" void USART1_IRQHandler() { g_uart.on_interrupt(); }

int main() {
  bw::cycles::start();
  fw::target::fault_test::begin();
  const bw::ClockTree clocks = bw::configure_clocks(kBoard.clocks);
  g_board.init(clocks, kBoard,
               fw::target::fault_test::sample_trigger(BALLWHEEL_EMULATOR_RUN ? bw::SampleTrigger::kSoftwareForEmulator
                                                                             : bw::SampleTrigger::kTimerCompare),
               fw::target::fault_test::supply_reading(bw::SupplyReading::kPvdOutput));
  bw::gpio::configure_output_low(kBoard.led_heartbeat);
  bw::gpio::configure_output_low(kBoard.led_fault);
  bw::gpio::configure_output_low(kBoard.led_balancing);
  const bw::UartSetup uart = g_uart.init(clocks, kBoard);  // baud_ok false only on the PLL-less HSI (and QEMU)
  // Configured now (it runs from enable_tick_timer() below): its rate is Hello's.
  const bw::TickTimerSetup tick = bw::configure_tick_timer(clocks, kBoard);
  const ballwheel::target::BootClock clock =
      ballwheel::target::boot_clock(clocks, tick, uart.actual_baud, uart.baud_ok, BALLWHEEL_EMULATOR_RUN != 0,
                                    fw::target::fault_test::supply_low_at_boot(bw::supply_low_at_boot()));
  g_board.set_clock_as_planned(clock.may_arm);

  static constexpr app::ImageInfo kImage{BALLWHEEL_IMAGE_NAME, BALLWHEEL_GIT_HASH, kBuildType};
  app::BootInfo boot{};
  boot.reset_cause = bw::watchdog::take_reset_cause();
  boot.last_fault = to_link(bw::previous_fault());
  boot.board = clock.state;
#if BALLWHEEL_EMULATOR_RUN
  ballwheel::hal::FlashSectors& flash = g_flash;
#else
  // Never while the amplifier is on: an erase masks every interrupt for 1-2 s.
  ballwheel::hal::FlashSectors& flash =
      g_internal_flash.emplace(kBoard, clocks, g_board);
#endif
  fw::ParameterStore& store = g_store.emplace(flash);
  boot.parameters = store.load();
  const ballwheel::hal::BoardDescription board = kBoard.description();
  fw::ControlLoop& loop = g_loop.emplace(g_board, app::loop_config_for(boot.parameters.settings, board, kAdjust));
  app::Application& link = g_link.emplace(loop, g_uart, &store, board, boot, kImage, kAdjust);
  link.announce();

  if (tick.ok) {
    bw::watchdog::start(kBoard);
    bw::enable_tick_timer();
  } else {
    // The timer clock is not a multiple of 1 MHz: no loop. The link still
    // answers (Hello's uptime stays 0), the motor stays off.
    bw::emergency_stop();
  }
  __asm volatile("cpsie i" ::: "memory");

  for (;;) {
    g_board.note_main_loop_pass();  // the tick's watch on this loop (main_loop_stalled)
    link.poll();
    // No tick interrupt at all (the timer clock failed): the requests are
    // applied here, so that they are answered and the answers after them too
    // (the loop never ticks: nothing arms).
    if (!tick.ok) link.apply_requests();
    fw::target::fault_test::in_main_loop(
        {loop.telemetry().tick, g_uart.tx_idle(), g_board.stale_samples(), g_uart.rx_overruns()});
    // Sleep until the next interrupt unless work waits: the received bytes
    // (unless they wait behind a frame for the tick), and whatever the tick
    // queued after poll() returned (an answer, a result, telemetry). Checked
    // with PRIMASK set, so that an interrupt that queues work after the check
    // still ends the WFI (it is pending).
    __asm volatile("cpsid i" ::: "memory");
    if (link.idle(g_uart.rx_empty())) __asm volatile("wfi");
    __asm volatile("cpsie i" ::: "memory");
  }
}
