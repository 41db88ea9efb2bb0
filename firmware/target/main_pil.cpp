// The processor-in-the-loop image (docs/pil.md): the board image's loop,
// application layer, USART1 and TIM2, with two differences only: the loop's
// hal::Peripherals is pil::LinkPeripherals (the host's simulated sensors in,
// the DAC code and the enable back, over the link), and its tick comes from
// pil::PilServer (lockstep: a sensor frame pends TIM2's interrupt; real time:
// TIM2's 1 kHz update). The parameters live in RAM (the host sends them
// before every run; QEMU has no flash interface); no motor is driven, so the
// watchdog is not started (a hung image shows as the host's time-out).
//
// Contexts:
//   TIM2_IRQHandler (priority 1): the update flag set means a period of the
//     board's clock ended -> PilServer::timer_period() (the link's time-out;
//     real time: the tick); then PilServer::run_pending() runs the tick of a
//     sensor frame (lockstep: the interrupt main() pends on take_tick_request()).
//   USART1_IRQHandler (priority 2): hal/stm32f4/uart.hpp's rings.
//   main() (thread mode): Application::poll() (frames in; PIL frames to the
//     server), PilServer::poll() (answers out), WFI while idle.

#include <cstddef>
#include <cstdint>
#include <new>
#include <optional>
#include <type_traits>
#include <utility>

#include "ballwheel/app/application.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "late.hpp"
#include "ballwheel/firmware/parameter_store.hpp"
#include "ballwheel/pil/pil_server.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"
#include "stm32f4/cycle_counter.hpp"
#include "stm32f4/fault.hpp"
#include "stm32f4/ram_flash.hpp"
#include "stm32f4/registers.hpp"
#include "stm32f4/tick_timer.hpp"
#include "stm32f4/uart.hpp"
#include "stm32f4/watchdog.hpp"

#ifndef BALLWHEEL_IMAGE_NAME
#define BALLWHEEL_IMAGE_NAME "ballwheel_stm32f4_pil"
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

bw::Uart g_uart;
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

extern "C" void USART1_IRQHandler() { g_uart.on_interrupt(); }

int main() {
  bw::cycles::start();
  const bw::ClockTree clocks = bw::configure_clocks(kBoard.clocks);
  (void)g_uart.init(clocks, kBoard);

  static constexpr app::ImageInfo kImage{BALLWHEEL_IMAGE_NAME, BALLWHEEL_GIT_HASH, BALLWHEEL_BUILD_TYPE "+PIL"};
  app::BootInfo boot{};
  boot.reset_cause = bw::watchdog::take_reset_cause();
  boot.last_fault = to_link(bw::previous_fault());
  fw::ParameterStore& store = g_store.emplace(g_flash);
  boot.parameters = store.load();
  const ballwheel::hal::BoardDescription board = kBoard.description();
  fw::ControlLoop& loop = g_loop.emplace(g_hw, app::loop_config_for(boot.parameters.settings, board, nullptr));
  app::Application& link = g_link.emplace(loop, g_uart, &store, board, boot, kImage, nullptr);
  pil::PilServer& server = g_pil.emplace(g_loop, g_hw, link);
  link.set_extension(&server);
  link.announce();

  const bw::TickTimerSetup tick = bw::configure_tick_timer(clocks, kBoard);
  if (tick.ok) bw::enable_tick_timer();  // else no clock: lockstep ticks still run, the time-out does not
  __asm volatile("cpsie i" ::: "memory");

  for (;;) {
    link.poll();
    if (server.take_tick_request()) request_tick();
    server.poll();
    __asm volatile("cpsid i" ::: "memory");
    if (g_uart.rx_empty()) __asm volatile("wfi");
    __asm volatile("cpsie i" ::: "memory");
  }
}
