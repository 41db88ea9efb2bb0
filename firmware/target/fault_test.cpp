// The fault-test image's injections (fault_test.hpp). Linked only into
// ballwheel_stm32f4_fault_test, which runs only under QEMU.
#include "fault_test.hpp"

#include <atomic>
#include <cstdint>
#include <string_view>

#include "stm32f4/registers.hpp"
#include "stm32f4/semihosting.hpp"
#include "text_line.hpp"

extern "C" {
extern std::uint32_t _sstack;  // linker script: the bottom of the main stack, the guard below
// The injections that need exact instructions, as their own symbols, so that
// the test can compare the recorded PC with the ELF's symbol table.
[[noreturn]] void ballwheel_fault_test_overflow();
[[noreturn]] void ballwheel_fault_test_undefined();
[[noreturn]] void ballwheel_fault_test_divide();
void ballwheel_fault_test_pend_pvd();
[[noreturn]] void ballwheel_fault_halt();
}

namespace ballwheel::firmware::target::fault_test {

namespace {

namespace bw = hal::stm32f4;

enum class Kind : std::uint8_t {
  kNone,
  kStackOverflow,    ///< SP 16 B above the guard inside the tick, then a 32 B push
  kNullPointer,      ///< a load from address 4 (the MPU's null region)
  kBadAddress,       ///< a load from 0x40080000 (reserved on the F405/407; unmapped in QEMU)
  kUndefined,        ///< udf
  kDivideByZero,     ///< sdiv by 0 with DIV_0_TRP
  kPvd,              ///< the PVD interrupt pended in the NVIC (QEMU models no PWR)
  kMainStall,        ///< main() stalls 60 ticks, then 150 ticks
  kBoardAdcTrigger,  ///< the board's TIM2-compare ADC trigger instead of the emulator's software start
  kSupplyLowAtBoot,  ///< PWR_CSR.PVDO reported set from boot on (the supply below 2.8 V)
};

constexpr std::uint32_t kInjectTick = 150;
constexpr std::uint32_t kInjectedMagic = 0x1DEC'7ED0U;

struct Name {
  std::string_view word;
  Kind kind;
};
constexpr Name kNames[] = {
    {"stack_overflow", Kind::kStackOverflow}, {"null_pointer", Kind::kNullPointer},
    {"bad_address", Kind::kBadAddress},       {"undefined_instruction", Kind::kUndefined},
    {"divide_by_zero", Kind::kDivideByZero},  {"pvd", Kind::kPvd},
    {"main_stall", Kind::kMainStall},         {"board_adc_trigger", Kind::kBoardAdcTrigger},
    {"supply_low_at_boot", Kind::kSupplyLowAtBoot},
};

Kind g_kind = Kind::kNone;
bool g_inject = false;  ///< this boot injects the fault (the first boot only)
// Survives the reset the fault path requests: set just before the injection.
[[gnu::section(".noinit")]] std::uint32_t g_injected;
std::atomic<std::uint32_t> g_tick{0};
std::atomic<std::uint32_t> g_first_stall_fault_tick{0};
volatile std::uintptr_t g_null_address = 4;
std::atomic<std::uint32_t> g_isr_max{0};      ///< the whole tick interrupt, any tick [SysTick counts]
std::atomic<std::uint32_t> g_isr_law_max{0};  ///< ... ticks that ended balancing (the law ran)  // volatile: the compiler may not see the null

bool is_fault(Kind k) {
  return k != Kind::kNone && k != Kind::kMainStall && k != Kind::kBoardAdcTrigger && k != Kind::kSupplyLowAtBoot;
}

[[noreturn]] void inject(Kind k) {
  switch (k) {
    case Kind::kStackOverflow: ballwheel_fault_test_overflow();
    case Kind::kNullPointer:
      (void)*reinterpret_cast<volatile std::uint32_t*>(g_null_address);  // NOLINT(performance-no-int-to-ptr)
      break;
    case Kind::kBadAddress:
      (void)*reinterpret_cast<volatile std::uint32_t*>(std::uintptr_t{0x4008'0000U});  // NOLINT(performance-no-int-to-ptr)
      break;
    case Kind::kUndefined: ballwheel_fault_test_undefined();
    case Kind::kDivideByZero: ballwheel_fault_test_divide();
    case Kind::kPvd: ballwheel_fault_test_pend_pvd(); break;
    default: break;
  }
  for (;;) {
    __asm volatile("" ::: "memory");  // not reached when the fault path works
  }
}

/// Main stalls (interrupts on) until n more ticks have run; reports what the
/// loop did meanwhile.
void stall(std::uint32_t n) {
  g_first_stall_fault_tick.store(0, std::memory_order_relaxed);
  const std::uint32_t from = g_tick.load(std::memory_order_relaxed);
  while (g_tick.load(std::memory_order_relaxed) - from < n) {
  }
  TextLine<128> l;
  l.text("BW stall ticks=").u32(n).text(" from=").u32(from);
  l.text(" fault_tick=").u32(g_first_stall_fault_tick.load(std::memory_order_relaxed)).text("\n");
  bw::semihosting_write(l.c_str());
}

}  // namespace

void begin() {
  char word[40] = {};
  if (bw::semihosting_command_line(word, sizeof word)) {
    const std::string_view w(word);
    for (const Name& n : kNames) {
      if (w == n.word) g_kind = n.kind;
    }
  }
  g_inject = is_fault(g_kind) && g_injected != kInjectedMagic;
  g_injected = 0;
}

bw::SampleTrigger sample_trigger(bw::SampleTrigger normal) {
  return g_kind == Kind::kBoardAdcTrigger ? bw::SampleTrigger::kTimerCompare : normal;
}

bw::SupplyReading supply_reading(bw::SupplyReading normal) {
  return g_kind == Kind::kSupplyLowAtBoot ? bw::SupplyReading::kLowForEmulatorTest : normal;
}

bool supply_low_at_boot(bool measured) { return measured || g_kind == Kind::kSupplyLowAtBoot; }

void in_tick(const Telemetry& t) {
  g_tick.store(t.tick, std::memory_order_relaxed);
  if (t.fault == FaultReason::kMainLoopStalled && g_first_stall_fault_tick.load(std::memory_order_relaxed) == 0U) {
    g_first_stall_fault_tick.store(t.tick, std::memory_order_relaxed);
  }
  if (g_inject && t.tick == kInjectTick) {
    g_inject = false;
    g_injected = kInjectedMagic;
    inject(g_kind);
  }
}

void after_tick(const Telemetry& t, std::uint32_t cycles) {
  if (cycles > g_isr_max.load(std::memory_order_relaxed)) g_isr_max.store(cycles, std::memory_order_relaxed);
  if (t.mode == Mode::kBalancing && cycles > g_isr_law_max.load(std::memory_order_relaxed)) {
    g_isr_law_max.store(cycles, std::memory_order_relaxed);
  }
}

void in_main_loop(const MainLoopView& v) {
  static std::uint32_t stalls = 0;
  // Below the 100-tick bound first (at tick 200), then beyond it (at 400).
  if (g_kind == Kind::kMainStall && stalls < 2U && v.tick >= (stalls == 0U ? 200U : 400U)) {
    stall(stalls == 0U ? 60U : 150U);
    ++stalls;
    return;
  }
  if (v.tick >= kExitTick && v.tx_idle) {
    TextLine<192> l;
    l.text("BW end ticks=").u32(v.tick).text(" stale_samples=").u32(v.stale_samples);
    l.text(" rx_overruns=").u32(v.rx_overruns);
    l.text(" isr_max_cycles=").u32(g_isr_max.load(std::memory_order_relaxed));
    l.text(" isr_law_max_cycles=").u32(g_isr_law_max.load(std::memory_order_relaxed)).text("\n");
    bw::semihosting_write(l.c_str());
    bw::semihosting_exit(true);
  }
}

}  // namespace ballwheel::firmware::target::fault_test

extern "C" {

// The stack "runs out" inside the tick: SP 16 B above the guard, then a push
// of 32 B whose lowest words land in the guard.
__attribute__((naked)) void ballwheel_fault_test_overflow() {
  __asm volatile(
      "ldr   r0, =_sstack   \n"
      "adds  r0, #16        \n"
      "msr   msp, r0        \n"
      "push  {r4-r11}       \n"
      "b     .              \n"
      ".ltorg               \n");
}

__attribute__((naked)) void ballwheel_fault_test_undefined() {
  __asm volatile(
      "udf   #0             \n"
      "b     .              \n");
}

__attribute__((naked)) void ballwheel_fault_test_divide() {
  __asm volatile(
      "movs  r0, #7         \n"
      "movs  r1, #0         \n"
      "sdiv  r0, r0, r1     \n"
      "b     .              \n");
}

[[gnu::noinline]] void ballwheel_fault_test_pend_pvd() {
  namespace bw = ballwheel::hal::stm32f4;
  bw::reg::nvic().ISPR[0] = 1U << bw::kStm32f4Board.pvd_irq;
  __asm volatile("dsb\n isb\n nop\n nop" ::: "memory");
}

// QEMU has no watchdog: the fault path ends in a system reset (AIRCR), which
// QEMU models, so that the next boot prints the record.
void ballwheel_fault_halt() {
  namespace bw = ballwheel::hal::stm32f4;
  __asm volatile("dsb" ::: "memory");
  bw::reg::scb().AIRCR = bw::reg::scb_bits::kAircrVectkey | bw::reg::scb_bits::kAircrSysresetreq;
  __asm volatile("dsb" ::: "memory");
  for (;;) {
  }
}

}  // extern "C"
