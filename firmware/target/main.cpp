// The board image: clocks, peripherals, the 1 kHz tick interrupt that runs
// ControlLoop::tick(), and a main loop that prints status lines on USART1 and
// takes one-letter commands.
//
// Contexts:
//   TIM2_IRQHandler (1 kHz, highest priority in use but the fault and PVD
//     handlers): applies a pending command, runs the loop's tick (which reads
//     the ball sample TIM2's compare event converted before the period, and ends
//     by refreshing the watchdog through the HAL's tick_completed(): only a
//     completed tick keeps the board alive), measures its own cost, and every
//     status_period_ticks hands
//     a snapshot to the main loop through a one-slot mailbox. It never formats
//     text, never waits on the UART, never blocks.
//   main() (thread mode): formats the snapshots, drains the UART ring buffer,
//     reads commands, sleeps (WFI) when idle.
//
// The status line and the commands are documented in docs/hardware.md; what an
// emulator run shows in docs/emulator.md.
//
// BALLWHEEL_EMULATOR_RUN (the emulator image only): arms the loop at the first
// tick and re-arms it after every fault, so that the law's branch runs on
// QEMU's synthetic sensor values; after BALLWHEEL_EMULATOR_STATUS_LINES status
// lines it prints an end line and exits QEMU through semihosting.

#include <atomic>
#include <cstdint>
#include <type_traits>

#include "ballwheel/firmware/control_loop.hpp"
#include "stm32f4/board_peripherals.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"
#include "stm32f4/cycle_counter.hpp"
#include "stm32f4/fault.hpp"
#include "stm32f4/gpio.hpp"
#include "stm32f4/semihosting.hpp"
#include "stm32f4/tick_timer.hpp"
#include "stm32f4/uart.hpp"
#include "stm32f4/watchdog.hpp"
#include "fault_test.hpp"
#include "text_line.hpp"

#ifndef BALLWHEEL_EMULATOR_RUN
#define BALLWHEEL_EMULATOR_RUN 0
#endif
#ifndef BALLWHEEL_EMULATOR_STATUS_LINES
#define BALLWHEEL_EMULATOR_STATUS_LINES 20
#endif
#ifndef BALLWHEEL_IMAGE_NAME
#define BALLWHEEL_IMAGE_NAME "ballwheel_stm32f4"
#endif

namespace {

namespace fw = ballwheel::firmware;
namespace bw = ballwheel::hal::stm32f4;
using fw::target::TextLine;

constexpr const bw::Stm32f4Board& kBoard = bw::kStm32f4Board;

/// Table 1, the paper's gains and filter (default_loop_config), with this
/// rig's conversions and sensor zero, and the supervisor's defaults.
fw::LoopConfig make_loop_config() {
  fw::LoopConfig cfg = fw::default_loop_config();
  cfg.board = kBoard.description();
  fw::derive_physical_limits(cfg);
#if BALLWHEEL_EMULATOR_RUN
  // QEMU has no plant: its ADC is a ramp of +7 codes per read, TIM3 a free
  // running counter, and TIM5 does not count TIM2's updates (no slave mode).
  // So that the law's branch runs at all, the emulator image opens the arming
  // window and turns off the checks those synthetic values would trip at every
  // tick (encoder jump, tick timing). The checks are still computed every tick,
  // so the measured cost is the board image's.
  cfg.arm_max_abs_theta1_rad = 2.0F;
  cfg.arm_max_abs_theta1_dot_rad_s = 1.0e6F;
  cfg.max_encoder_step_counts = 65536;
  cfg.supervise_tick_timing = false;
#endif
  return cfg;
}

// Static objects: constructed before main() by the start-up code's
// .init_array loop; none needs a destructor (there is no exit).
bw::BoardPeripherals g_board;
fw::ControlLoop g_loop{g_board, make_loop_config()};
bw::Uart g_uart;
static_assert(std::is_trivially_destructible_v<fw::ControlLoop>);
static_assert(std::is_trivially_destructible_v<bw::BoardPeripherals>);
static_assert(std::is_trivially_destructible_v<bw::Uart>);

/// Cost and timing of the ticks in one status period, in SysTick counts (core
/// cycles on silicon; docs/emulator.md for QEMU).
struct TickWindow {
  std::uint32_t ticks = 0;
  std::uint32_t cost_sum = 0;
  std::uint32_t cost_max = 0;
  std::uint32_t law_ticks = 0;  ///< ticks that ended balancing: the law was evaluated
  std::uint32_t law_cost_sum = 0;
  std::uint32_t law_cost_max = 0;
  std::uint32_t period_min = 0xFFFF'FFFFU;  ///< between successive interrupt entries
  std::uint32_t period_max = 0;
};

struct Snapshot {
  fw::Telemetry telemetry;
  TickWindow window;
  std::uint32_t overruns = 0;
  std::uint32_t stale_samples = 0;
  bool amplifier_enabled = false;
};

// Tick-interrupt state (written by the interrupt only).
TickWindow g_window;
std::uint32_t g_last_entry = 0;
bool g_have_last_entry = false;
std::uint32_t g_overruns = 0;
std::uint32_t g_snapshots_dropped = 0;

// Hand-over between the contexts.
Snapshot g_mailbox;
std::atomic<bool> g_mailbox_full{false};
std::atomic<std::uint8_t> g_command{0};  ///< a command letter from the UART, 0 = none
static_assert(std::atomic<bool>::is_always_lock_free);
static_assert(std::atomic<std::uint8_t>::is_always_lock_free);

void apply_command(std::uint8_t c) {
  switch (c) {
    case 'a': g_loop.arm(); break;
    case 'd': g_loop.disarm(); break;
    case 'r': g_loop.reset_fault(); break;
    default: break;
  }
}

void update_leds(const fw::Telemetry& t) {
  bw::gpio::write(kBoard.led_fault, t.mode == fw::Mode::kFault);
  bw::gpio::write(kBoard.led_balancing, t.mode == fw::Mode::kBalancing);
  if (t.tick % 500U == 0U) bw::gpio::toggle(kBoard.led_heartbeat);
}

void account(std::uint32_t entry, std::uint32_t cost, bool law) {
  TickWindow& w = g_window;
  ++w.ticks;
  w.cost_sum += cost;
  if (cost > w.cost_max) w.cost_max = cost;
  if (law) {
    ++w.law_ticks;
    w.law_cost_sum += cost;
    if (cost > w.law_cost_max) w.law_cost_max = cost;
  }
  if (g_have_last_entry) {
    const std::uint32_t period = (g_last_entry - entry) & ballwheel::hal::stm32f4::reg::systick::kMax;
    if (period < w.period_min) w.period_min = period;
    if (period > w.period_max) w.period_max = period;
  }
  g_last_entry = entry;
  g_have_last_entry = true;
}

}  // namespace

extern "C" void TIM2_IRQHandler() {
  const std::uint32_t entry = bw::cycles::now();
  bw::acknowledge_tick();
  apply_command(g_command.exchange(0, std::memory_order_acquire));
#if BALLWHEEL_EMULATOR_RUN
  if (g_loop.mode() == fw::Mode::kFault) g_loop.reset_fault();
  g_loop.arm();
#endif
  g_loop.tick();  // ends with g_board.tick_completed(): the watchdog refresh
  const fw::Telemetry& t = g_loop.telemetry();
  fw::target::fault_test::in_tick(t);
  update_leds(t);
  const std::uint32_t cost = bw::cycles::since(entry);

  account(entry, cost, t.mode == fw::Mode::kBalancing);
  if (t.tick % kBoard.status_period_ticks == 0U) {
    if (!g_mailbox_full.load(std::memory_order_acquire)) {
      g_mailbox.telemetry = t;
      g_mailbox.window = g_window;
      g_mailbox.overruns = g_overruns;
      g_mailbox.stale_samples = g_board.stale_samples();
      g_mailbox.amplifier_enabled = g_board.amplifier_enabled();
      g_mailbox_full.store(true, std::memory_order_release);
    } else {
      ++g_snapshots_dropped;
    }
    g_window = TickWindow{};
  }
  if (bw::tick_overrun()) ++g_overruns;  // the next period began before this one ended
}

namespace {

void print_boot(const bw::ClockTree& clocks, const bw::TickTimerSetup& tick, const char* reset_cause) {
  TextLine<384> l;
  l.text("BW boot image=").text(BALLWHEEL_IMAGE_NAME);
  l.text(" clk=").text(bw::to_string(clocks.source));
  l.text(" sysclk_hz=").u32(clocks.sysclk_hz);
  l.text(" hse=").text(clocks.hse_started ? "ok" : "timeout");
  l.text(" pll=").text(clocks.pll_locked ? "locked" : "timeout");
  l.text(" flash_ws=").u32(clocks.flash_wait_states);
  l.text(" reset=").text(reset_cause);
  if (const bw::FaultRecord* f = bw::previous_fault()) {
    l.text(" last_fault=exc").u32(f->exception).text(" pc=").hex32(f->pc).text(" lr=").hex32(f->lr);
    l.text(" xpsr=").hex32(f->xpsr).text(" cfsr=").hex32(f->cfsr).text(" hfsr=").hex32(f->hfsr);
    l.text(" mmfar=").hex32(f->mmfar).text(" bfar=").hex32(f->bfar).text(" sp=").hex32(f->sp);
    l.text(" stop=").u32(f->flags & bw::kFlagStopStored);
  } else {
    l.text(" last_fault=none");
  }
  l.text(" tick_psc=").u32(tick.prescaler).text(" tick_arr=").u32(tick.reload);
  l.text(" adc_ccr=").u32(bw::reg::tim2().CCR2);
  l.text(" uart_brr=").u32(g_uart.baud_register());
  (void)g_uart.write(l.end_line().view());
  (void)g_uart.write("BW commands: a=arm d=disarm r=reset-fault\r\n");
}

void print_status(const Snapshot& s) {
  const fw::Telemetry& t = s.telemetry;
  const TickWindow& w = s.window;
  TextLine<384> l;
  l.text("BW t=").u32(t.tick);
  l.text(" mode=").text(fw::to_string(t.mode));
  l.text(" fault=").text(fw::to_string(t.fault));
  l.text(" arm=").text(fw::to_string(t.arm));
  l.text(" skip=").u32(t.skipped_periods);
  l.text(" th1_rad=").fixed(t.theta1_rad, 4);
  l.text(" th2_rad=").fixed(t.theta2_rad, 3);
  l.text(" u_v=").fixed(t.commanded_v, 2);
  l.text(" dac=").u32(t.dac_code);
  l.text(" amp=").text(s.amplifier_enabled ? "on" : "off");
  l.text(" origin=").text(fw::to_string(t.wheel_origin));
  l.text(" adc_to=").u32(s.stale_samples);
  l.text(" ticks=").u32(w.ticks);
  l.text(" cyc_avg=").u32(w.ticks > 0 ? w.cost_sum / w.ticks : 0U);
  l.text(" cyc_max=").u32(w.cost_max);
  l.text(" law_ticks=").u32(w.law_ticks);
  l.text(" law_avg=").u32(w.law_ticks > 0 ? w.law_cost_sum / w.law_ticks : 0U);
  l.text(" law_max=").u32(w.law_cost_max);
  l.text(" per_min=").u32(w.period_min == 0xFFFF'FFFFU ? 0U : w.period_min);
  l.text(" per_max=").u32(w.period_max);
  l.text(" ovr=").u32(s.overruns);
  (void)g_uart.write(l.end_line().view());
}

[[noreturn]] void halt_with_message(const char* message) {
  bw::emergency_stop();
  (void)g_uart.write(message);
  for (;;) (void)g_uart.poll_tx();
}

}  // namespace

int main() {
  bw::cycles::start();
  fw::target::fault_test::begin();
  const bw::ClockTree clocks = bw::configure_clocks(kBoard.clocks);
  g_board.init(clocks, kBoard,
               fw::target::fault_test::sample_trigger(BALLWHEEL_EMULATOR_RUN ? bw::SampleTrigger::kSoftwareForEmulator
                                                                             : bw::SampleTrigger::kTimerCompare));
  bw::gpio::configure_output_low(kBoard.led_heartbeat);
  bw::gpio::configure_output_low(kBoard.led_fault);
  bw::gpio::configure_output_low(kBoard.led_balancing);
  g_uart.init(clocks, kBoard);
  const char* reset_cause = bw::watchdog::take_reset_cause();

  const bw::TickTimerSetup tick = bw::configure_tick_timer(clocks, kBoard);
  print_boot(clocks, tick, reset_cause);
  if (!tick.ok) halt_with_message("BW error: timer clock is not a multiple of 1 MHz; loop not started\r\n");

  bw::watchdog::start(kBoard);
  bw::enable_tick_timer();
  __asm volatile("cpsie i" ::: "memory");

  [[maybe_unused]] std::uint32_t lines = 0;
  for (;;) {
    g_board.note_main_loop_pass();  // the tick's watch on this loop (main_loop_stalled)
    const int c = g_uart.read();
    if (c == 'a' || c == 'd' || c == 'r') g_command.store(static_cast<std::uint8_t>(c), std::memory_order_release);

    if (g_mailbox_full.load(std::memory_order_acquire)) {
      const Snapshot s = g_mailbox;
      g_mailbox_full.store(false, std::memory_order_release);
      print_status(s);
      ++lines;
    }
    const bool busy = g_uart.poll_tx();
    fw::target::fault_test::in_main_loop(lines, g_uart);

#if BALLWHEEL_EMULATOR_RUN
    if (lines >= BALLWHEEL_EMULATOR_STATUS_LINES && !busy) {
      TextLine<128> l;
      l.text("BW end lines=").u32(lines).text(" ticks=").u32(g_loop.telemetry().tick);
      l.text(" uart_dropped=").u32(g_uart.dropped()).text(" snapshots_dropped=").u32(g_snapshots_dropped);
      (void)g_uart.write(l.end_line().view());
      while (g_uart.poll_tx()) {
      }
      bw::semihosting_exit(true);
    }
#endif
    if (!busy && !g_mailbox_full.load(std::memory_order_acquire)) __asm volatile("wfi");
  }
}
