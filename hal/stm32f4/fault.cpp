#include "stm32f4/fault.hpp"

#include <array>
#include <bit>
#include <cstddef>
#include <type_traits>

#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/registers.hpp"

extern "C" {
// Linker script symbols (firmware/target/stm32f405_407.ld).
extern std::uint32_t _sguard, _eguard, _sstack, _estack, _efault_stack;

/// The motor-off stores of the naked entry, as four words it loads with one
/// ldm: the DAC's data register and the 0 V code, GPIOD's BSRR and the word
/// that drives the amplifier enable and its LED low and the fault LED high.
struct FaultStopStores {
  std::uint32_t dac_address;
  std::uint32_t dac_zero_code;
  std::uint32_t bsrr_address;
  std::uint32_t bsrr_value;
};
extern const FaultStopStores ballwheel_fault_stop_stores;
[[noreturn]] void ballwheel_fault_record(std::uint32_t sp, std::uint32_t exc_return);
[[noreturn]] void ballwheel_fault_entry();
}

namespace ballwheel::hal::stm32f4 {

namespace {

constexpr const Stm32f4Board& kB = kStm32f4Board;
// One BSRR store can only reach one port: the three pins share GPIOD.
static_assert(kB.amplifier_enable.port == kB.led_enabled.port && kB.led_enabled.port == kB.led_fault.port);

constexpr FaultStopStores make_stop_stores() {
  return FaultStopStores{
      static_cast<std::uint32_t>(reg::kDacBase + offsetof(reg::Dac, DHR12R1)),
      kB.zero_volt_dac_code(),
      static_cast<std::uint32_t>(reg::kGpioBase + static_cast<std::uint32_t>(kB.amplifier_enable.port) * reg::kGpioStride +
                                 offsetof(reg::Gpio, BSRR)),
      (1U << (kB.amplifier_enable.number + 16U)) | (1U << (kB.led_enabled.number + 16U)) |
          (1U << kB.led_fault.number)};
}

constexpr std::uint32_t kFaultMagic = 0xFA17'B00CU;

constexpr std::size_t kRecordWords = sizeof(FaultRecord) / sizeof(std::uint32_t);
static_assert(sizeof(FaultRecord) == kRecordWords * sizeof(std::uint32_t));
using RecordWords = std::array<std::uint32_t, kRecordWords>;

/// The record as it sits in .noinit, with what makes it trustworthy after a
/// power-up (SRAM then holds noise). Plain words: a trivial type, so no
/// constructor ever runs over it at boot.
struct StoredRecord {
  std::uint32_t magic;
  RecordWords words;
  std::uint32_t check;
};
static_assert(std::is_trivially_default_constructible_v<StoredRecord>);

// Not zeroed at start-up (linker script: .noinit), so it survives the reset
// that follows a fault.
[[gnu::section(".noinit")]] StoredRecord g_stored;

FaultRecord g_previous{};
bool g_have_previous = false;

std::uint32_t checksum(const RecordWords& words) {
  std::uint32_t x = 0x9E37'79B9U;
  for (const std::uint32_t w : words) {
    x = ((x << 5U) | (x >> 27U)) ^ w;
    x *= 0x0100'0193U;
  }
  return x;
}

/// The frame at sp can be read: it lies in the main stack (never in the
/// guard, which the MPU forbids to the configurable-priority handlers) and
/// this entry's stacking did not fail.
bool frame_readable(std::uint32_t sp, std::uint32_t cfsr) {
  using namespace reg::scb_bits;
  constexpr std::uint32_t kStackingErrors = kCfsrMstkerr | kCfsrMlsperr | kCfsrStkerr | kCfsrLsperr;
  if ((cfsr & kStackingErrors) != 0U) return false;
  const auto lo = reinterpret_cast<std::uintptr_t>(&_sstack);
  const auto hi = reinterpret_cast<std::uintptr_t>(&_estack);
  return sp >= lo && sp + 32U <= hi && (sp & 3U) == 0U;
}

/// MPU region: base (aligned to its size), size 2^log2_size bytes, no access, never executed.
void no_access_region(std::uint32_t region, std::uintptr_t base, unsigned log2_size) {
  reg::Mpu& m = reg::mpu();
  m.RNR = region;
  m.RBAR = static_cast<std::uint32_t>(base);
  m.RASR = reg::mpu_bits::kRasrXn | ((log2_size - 1U) << reg::mpu_bits::kRasrSizeShift) |
           reg::mpu_bits::kRasrEnable;
}

}  // namespace

void configure_fault_handling() {
  using namespace reg::scb_bits;
  reg::Scb& scb = reg::scb();
  scb.CCR = scb.CCR | kCcrDiv0Trp;
  // The guard: the 1 KiB below the main stack (linker script), larger than
  // any single frame of the image (the size report checks it), so an overflow
  // cannot step over it. Null pointers: the boot alias of flash at 0, unused
  // once VTOR points at 0x08000000. PRIVDEFENA keeps the default map
  // elsewhere; HFNMIENA = 0 lets HardFault and NMI run without the MPU.
  const auto guard = reinterpret_cast<std::uintptr_t>(&_sguard);
  no_access_region(0, guard, 10);  // 1 KiB
  no_access_region(1, 0x0000'0000U, 20);  // 1 MiB
  reg::mpu().CTRL = reg::mpu_bits::kCtrlEnable | reg::mpu_bits::kCtrlPrivdefena;
  scb.SHCSR = scb.SHCSR | kShcsrMemfaultena | kShcsrBusfaultena | kShcsrUsgfaultena;
  __asm volatile("dsb\n isb" ::: "memory");
}

void take_fault_record_at_boot() {
  if (g_stored.magic == kFaultMagic && g_stored.check == checksum(g_stored.words)) {
    g_previous = std::bit_cast<FaultRecord>(g_stored.words);
    g_have_previous = true;
  }
  g_stored.magic = 0;
}

const FaultRecord* previous_fault() { return g_have_previous ? &g_previous : nullptr; }

}  // namespace ballwheel::hal::stm32f4

extern "C" {

[[gnu::used]] constinit const FaultStopStores ballwheel_fault_stop_stores =
    ballwheel::hal::stm32f4::make_stop_stores();

/// The C++ half of the fault path, on the fault stack: records, drops the
/// clock to the HSI, halts. Reached only from ballwheel_fault_entry, after
/// its stores.
[[noreturn]] void ballwheel_fault_record(std::uint32_t sp, std::uint32_t exc_return) {
  namespace bw = ballwheel::hal::stm32f4;
  const bw::reg::Scb& scb = bw::reg::scb();
  bw::FaultRecord r{};
  r.flags = bw::kFlagStopStored;
  std::uint32_t ipsr = 0;
  __asm volatile("mrs %0, ipsr" : "=r"(ipsr));
  r.exception = ipsr & 0x1FFU;
  r.cfsr = scb.CFSR;
  r.hfsr = scb.HFSR;
  r.mmfar = scb.MMFAR;
  r.bfar = scb.BFAR;
  r.sp = sp;
  r.exc_return = exc_return;
  r.pc = r.lr = r.xpsr = bw::kNotStacked;
  if (bw::frame_readable(sp, r.cfsr)) {
    // Exception frame (DUI 0553 §2.3.7): r0-r3, r12, lr, pc, xPSR.
    const auto* frame = reinterpret_cast<const volatile std::uint32_t*>(sp);  // NOLINT(performance-no-int-to-ptr)
    r.lr = frame[5];
    r.pc = frame[6];
    r.xpsr = frame[7];
    r.flags |= bw::kFlagFrameRead;
  }
  // SYSCLK back to the 16 MHz HSI: valid whatever the supply does next (the
  // PVD's brown-out) with the wait states already set.
  bw::reg::Rcc& rcc = bw::reg::rcc();
  rcc.CFGR = rcc.CFGR & ~bw::reg::rcc_cfgr_sw::kMask;
  bw::g_stored.words = std::bit_cast<bw::RecordWords>(r);
  bw::g_stored.check = bw::checksum(bw::g_stored.words);
  bw::g_stored.magic = bw::kFaultMagic;
  ballwheel_fault_halt();
}

[[gnu::weak]] void ballwheel_fault_halt() {
  for (;;) {
    __asm volatile("" ::: "memory");  // the watchdog resets the board (14..38 ms)
  }
}

/// Every fault vector: the stop's two stores first (no stack: SP may point
/// into the guard or below SRAM), then SP moves to the fault stack and the
/// C++ half records. r0 = the SP the frame was pushed on, r1 = EXC_RETURN.
[[noreturn]] __attribute__((naked)) void ballwheel_fault_entry() {
  __asm volatile(
      "cpsid i                          \n"
      "ldr   r0, =ballwheel_fault_stop_stores \n"
      "ldm   r0, {r0-r3}                \n"
      "str   r1, [r0]                   \n"  // DAC: the 0 V code
      "str   r3, [r2]                   \n"  // enable low, its LED off, fault LED on
      "tst   lr, #4                     \n"
      "ite   eq                         \n"
      "mrseq r0, msp                    \n"
      "mrsne r0, psp                    \n"
      "mov   r1, lr                     \n"
      "ldr   r2, =_efault_stack         \n"
      "mov   sp, r2                     \n"
      "b     ballwheel_fault_record     \n"
      ".ltorg                           \n");
}

// Each vector is its own symbol (the size report and a debugger name them)
// and one branch into the entry: still no stack touched before the stores.
#define BALLWHEEL_FAULT_VECTOR(name) \
  [[noreturn]] __attribute__((naked)) void name() { __asm volatile("b ballwheel_fault_entry"); }
BALLWHEEL_FAULT_VECTOR(NMI_Handler)
BALLWHEEL_FAULT_VECTOR(HardFault_Handler)
BALLWHEEL_FAULT_VECTOR(MemManage_Handler)
BALLWHEEL_FAULT_VECTOR(BusFault_Handler)
BALLWHEEL_FAULT_VECTOR(UsageFault_Handler)
BALLWHEEL_FAULT_VECTOR(PVD_IRQHandler)
BALLWHEEL_FAULT_VECTOR(Unexpected_Handler)
#undef BALLWHEEL_FAULT_VECTOR

}  // extern "C"
