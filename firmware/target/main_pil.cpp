// The processor-in-the-loop image (docs/pil.md): the board image's loop,
// application layer, USART1 and TIM2, with two differences only: the loop's
// hal::Peripherals is pil::LinkPeripherals (the host's simulated sensors in,
// the DAC code and the enable back, over the link), and its tick comes from
// pil::PilServer (lockstep: a sensor frame pends TIM2's interrupt; real time:
// TIM2's 1 kHz update). The parameters live in RAM (the host sends them
// before every run; QEMU has no flash interface); no motor is driven, so the
// watchdog is not started (a hung image shows as the host's time-out).
//
// Two byte transports, one image each (docs/pil.md "Transports"); everything
// else (LinkPeripherals, PilServer, the application layer, the loop below) is
// the same source:
//   ballwheel_stm32f4_pil.elf           USART1 (hal/stm32f4/uart.hpp): a
//     board's, and QEMU's -serial; flash this one.
//   ballwheel_stm32f4_pil_semihost.elf  (BALLWHEEL_PIL_SEMIHOST) semihosting
//     file I/O on the two host files named by QEMU's -semihosting-config
//     arg=IN,arg=OUT (hal/stm32f4/semihost_port.hpp): QEMU only, never a
//     board (its BKPT 0xAB faults without a debugger). Its port cannot wake a
//     WFI, so its main loop polls instead of sleeping.
//
// Contexts:
//   USART1_IRQHandler (priority 1, above the tick): hal/stm32f4/uart.hpp's
//     rings (USART image).
//   TIM2_IRQHandler (priority 2): the update flag set means a period of the
//     board's clock ended -> PilServer::timer_period() (the link's time-out;
//     real time: the tick); then PilServer::run_pending(): a session's start
//     or stop, the tick of a sensor frame (lockstep), or else the
//     application's queued requests (main() pends the interrupt on
//     take_tick_request(): no request waits for a timer period).
//   main() (thread mode): Application::poll() (frames in; PIL frames to the
//     server), PilServer::poll() (answers out), WFI once nothing is left to
//     do, checked with interrupts masked (USART image; the semihosting image
//     polls its port instead).

#include <cstddef>
#include <cstdint>
#include <new>
#include <optional>
#include <type_traits>
#include <utility>

#include "ballwheel/app/application.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "late.hpp"
#include "board_state.hpp"
#include "ballwheel/firmware/parameter_store.hpp"
#include "ballwheel/pil/pil_server.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"
#include "stm32f4/cycle_counter.hpp"
#include "stm32f4/fault.hpp"
#include "stm32f4/power.hpp"
#include "stm32f4/ram_flash.hpp"
#include "stm32f4/registers.hpp"
#include "stm32f4/tick_timer.hpp"
#include "stm32f4/watchdog.hpp"
#if BALLWHEEL_PIL_SEMIHOST
#include "stm32f4/semihost_port.hpp"
#include "stm32f4/semihosting.hpp"
#else
#include "stm32f4/uart.hpp"
#endif

#ifndef BALLWHEEL_IMAGE_NAME
#if BALLWHEEL_PIL_SEMIHOST
#define BALLWHEEL_IMAGE_NAME "ballwheel_stm32f4_pil_semihost"
#else
#define BALLWHEEL_IMAGE_NAME "ballwheel_stm32f4_pil"
#endif
#endif
#ifndef BALLWHEEL_GIT_HASH
#define BALLWHEEL_GIT_HASH "unknown"
#endif
#ifndef BALLWHEEL_BUILD_TYPE
#define BALLWHEEL_BUILD_TYPE "Release"
#endif

namespace {

namespace fw = ballwheel::firmware;
namespace bw = ballwheel::hal::stm32f4;
namespace app = ballwheel::app;
namespace pil = ballwheel::pil;

constexpr const bw::Stm32f4Board& kBoard = bw::kStm32f4Board;

using ballwheel::target::Late;  // late.hpp

#if BALLWHEEL_PIL_SEMIHOST
bw::SemihostPort g_port;

/// The host's two files, named by QEMU's -semihosting-config arg=IN,arg=OUT
/// (SYS_GET_CMDLINE: "IN OUT"); without them, or if they do not open, the
/// image says so on QEMU's stderr and ends the run (status 1).
void open_port() {
  char line[256] = {};
  char* out = nullptr;
  if (bw::semihosting_command_line(line, sizeof line)) {
    for (char* c = line; *c != '\0'; ++c) {
      if (*c == ' ') {
        *c = '\0';
        out = c + 1;
        break;
      }
    }
  }
  if (out == nullptr || line[0] == '\0' || *out == '\0' || !g_port.open(line, out)) {
    bw::semihosting_write("BW pil_semihost: no host files (-semihosting-config enable=on,target=native,arg=IN,arg=OUT)\n");
    bw::semihosting_exit(false);
  }
}

/// Idle: the port cannot wake a WFI; the next read is the wait.
void idle(const app::Application& /*link*/, const pil::PilServer& /*server*/) {}
#else
bw::Uart g_port;

/// Idle: sleep until an interrupt (a received byte, the timer) unless work
/// waits: received bytes (unless behind a frame that waits for the tick), or
/// what the tick queued after the pass (answers, results), or a tick to pend. Checked with PRIMASK set: an interrupt that
/// queues work after the check is pending and still ends the WFI.
void idle(const app::Application& link, const pil::PilServer& server) {
  __asm volatile("cpsid i" ::: "memory");
  if (link.idle(g_port.rx_empty()) && server.idle()) __asm volatile("wfi");
  __asm volatile("cpsie i" ::: "memory");
}
#endif
bw::RamFlash g_flash;  // the parameters in RAM: the host sends them before each run
pil::LinkPeripherals g_hw;
std::optional<fw::ControlLoop> g_loop;  // rebuilt in place by each PilStart
Late<fw::ParameterStore> g_store;
Late<app::Application> g_link;
Late<pil::PilServer> g_pil;
static_assert(std::is_trivially_destructible_v<std::optional<fw::ControlLoop>>);
static_assert(std::is_trivially_destructible_v<pil::LinkPeripherals>);

/// Thread mode: a sensor frame waits for its tick (lockstep). One store.
void request_tick() {
  bw::reg::nvic().ISPR[kBoard.tick_irq / 32U] = 1U << (kBoard.tick_irq % 32U);
}

ballwheel::link::FaultRecord to_link(const bw::FaultRecord* f) {
  ballwheel::link::FaultRecord r{};
  if (f == nullptr) return r;
  r.valid = true;
  r.exception = static_cast<std::uint8_t>(f->exception);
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
  if (bw::tick_overrun()) {  // TIM2's update flag: a period of the board's clock ended
    bw::acknowledge_tick();
    g_pil->timer_period();
  }
  g_pil->run_pending();  // a pended sensor frame's tick (lockstep)
}

#if BALLWHEEL_PIL_SEMIHOST
extern "C" void USART1_IRQHandler() {}  // the vector table's; never enabled here (no USART set up)
#else
extern "C" void USART1_IRQHandler() { g_port.on_interrupt(); }
#endif

int main() {
  bw::cycles::start();
  const bw::ClockTree clocks = bw::configure_clocks(kBoard.clocks);
#if BALLWHEEL_PIL_SEMIHOST
  open_port();
  const std::uint32_t baud = 0;  // no USART: no baud to be off
  const bool baud_ok = true;
#else
  const bw::UartSetup uart = g_port.init(clocks, kBoard);
  const std::uint32_t baud = uart.actual_baud;
  const bool baud_ok = uart.baud_ok;
#endif
  // Configured now (it runs from enable_tick_timer() below): its rate is Hello's.
  const bw::TickTimerSetup tick = bw::configure_tick_timer(clocks, kBoard);
  // The loop drives no motor here (pil::LinkPeripherals): it arms on any
  // clock (Hello says so, and which clock it is).
  const ballwheel::target::BootClock clock =
      ballwheel::target::boot_clock(clocks, tick, baud, baud_ok, true, bw::supply_low_at_boot());

  static constexpr app::ImageInfo kImage{BALLWHEEL_IMAGE_NAME, BALLWHEEL_GIT_HASH, BALLWHEEL_BUILD_TYPE "+PIL"};
  app::BootInfo boot{};
  boot.reset_cause = bw::watchdog::take_reset_cause();
  boot.last_fault = to_link(bw::previous_fault());
  boot.board = clock.state;
  fw::ParameterStore& store = g_store.emplace(g_flash);
  boot.parameters = store.load();
  const ballwheel::hal::BoardDescription board = kBoard.description();
  fw::ControlLoop& loop = g_loop.emplace(g_hw, app::loop_config_for(boot.parameters.settings, board, nullptr));
  app::Application& link = g_link.emplace(loop, g_port, &store, board, boot, kImage, nullptr);
  pil::PilServer& server = g_pil.emplace(g_loop, g_hw, link);
  server.set_cycle_counter({&bw::cycles::now, &bw::cycles::since});
  link.set_extension(&server);
  link.announce();

  if (tick.ok) bw::enable_tick_timer();  // else no clock: lockstep ticks still run, the time-out does not
  __asm volatile("cpsie i" ::: "memory");

  for (;;) {
    // A pass that moves a frame measures its own cost (the tick interrupt's
    // taken out): PilActuator::frame_cycles, docs/pil.md. A frame split over
    // passes (USART: a byte at a time) counts only its last pass.
    const std::uint32_t moved = server.frames_moved();
    const std::uint32_t ticks_before = server.tick_cycles_total();
    const std::uint32_t start = bw::cycles::now();
    link.poll();
    if (server.take_tick_request()) request_tick();
    server.poll();
    const std::uint32_t pass = bw::cycles::since(start);
    const std::uint32_t in_tick = server.tick_cycles_total() - ticks_before;
    if (server.frames_moved() != moved) server.note_frame_cycles(pass > in_tick ? pass - in_tick : 0U);
    idle(link, server);
  }
}
