#include "stm32f4/flash.hpp"

#include "stm32f4/flash_wait.hpp"
#include "stm32f4/registers.hpp"

extern "C" {
// Linker script (firmware/target/stm32f405_407.ld): the PARAMS region.
extern std::uint8_t _sparams[];  // NOLINT(bugprone-reserved-identifier,cert-dcl37-c,cert-dcl51-cpp)
extern std::uint8_t _eparams[];  // NOLINT(bugprone-reserved-identifier,cert-dcl37-c,cert-dcl51-cpp)
}

namespace ballwheel::hal::stm32f4 {

namespace {

/// Set in a RAM routine's result when its wait ran out.
constexpr std::uint32_t kTimedOut = 1U << 31;
static_assert((kTimedOut & reg::flash_sr::kErrors) == 0U);

// The RAM-resident part: no call out of it (every register access is a
// volatile pointer here, no helper), no literal outside its own section. RAM
// at 0x20000000 is beyond a BL's reach from flash: the linker inserts a
// long-branch veneer (__ram_operation_veneer, in flash), which the size
// report follows to the function.
#define BALLWHEEL_RAMFUNC [[gnu::section(".ramfunc"), gnu::noinline]]

/// Starts the operation `cr` (with PSIZE, SER/SNB or PG) and, for a program,
/// writes `value` to `address`; waits for BSY to clear with the watchdog
/// refreshed (flash_wait.hpp: past `limit` SysTick counts it is a time-out,
/// reported once BSY clears; past `hard_limit` the watchdog resets the board).
/// Interrupts masked throughout. Returns FLASH_SR's error flags, | kTimedOut.
BALLWHEEL_RAMFUNC std::uint32_t ram_operation(std::uint32_t cr, std::uintptr_t address, std::uint8_t value,
                                              std::uint32_t limit, std::uint32_t hard_limit) {
  auto* const flash = reinterpret_cast<reg::Flash*>(reg::kFlashBase);  // NOLINT(performance-no-int-to-ptr)
  auto* const systick = reinterpret_cast<volatile std::uint32_t*>(reg::kSysTickBase);  // NOLINT(performance-no-int-to-ptr)
  auto* const iwdg_kr = reinterpret_cast<volatile std::uint32_t*>(reg::kIwdgBase);  // NOLINT(performance-no-int-to-ptr)
  std::uint32_t primask = 0;
  __asm volatile("mrs %0, primask\n cpsid i" : "=r"(primask)::"memory");
  if ((flash->CR & reg::flash_cr::kLock) != 0U) {
    flash->KEYR = reg::flash_key::kKey1;
    // A volatile register: each key write is a separate bus access the interface acts on.
    // cppcheck-suppress redundantAssignment
    flash->KEYR = reg::flash_key::kKey2;
  }
  flash->SR = reg::flash_sr::kErrors | reg::flash_sr::kEop;  // rc_w1: stale flags off
  flash->CR = cr;
  if ((cr & reg::flash_cr::kPg) != 0U && address != 0U) {  // an erase passes no address
    *reinterpret_cast<volatile std::uint8_t*>(address) = value;  // NOLINT(performance-no-int-to-ptr)
  } else {
    flash->CR = cr | reg::flash_cr::kStrt;
  }
  std::uint32_t last = systick[2];  // SYST_CVR, counting down
  const bool timed_out = wait_while_flash_busy(
      [flash] { return (flash->SR & reg::flash_sr::kBsy) != 0U; },
      [systick, &last] {
        const std::uint32_t now = systick[2];
        const std::uint32_t d = (last - now) & reg::systick::kMax;
        last = now;
        return d;
      },
      [iwdg_kr] { *iwdg_kr = reg::iwdg_bits::kKeyReload; }, limit, hard_limit);
  // BSY is clear: FLASH_CR may be written again without stalling the bus.
  std::uint32_t result = timed_out ? kTimedOut : 0U;
  result |= flash->SR & reg::flash_sr::kErrors;
  // SER/PG off first, then LOCK: each a bus access the interface acts on.
  // cppcheck-suppress redundantAssignment
  flash->CR = 0;
  // cppcheck-suppress redundantAssignment
  flash->CR = reg::flash_cr::kLock;
  __asm volatile("msr primask, %0" ::"r"(primask) : "memory");
  return result;
}

/// Resets the ART accelerator's caches (RM0090 §3.5.2: each only while it is
/// disabled), so that reads see what the flash holds now.
void reset_caches() {
  reg::Flash& f = reg::flash();
  const std::uint32_t acr = f.ACR;
  const std::uint32_t off = acr & ~(reg::flash_acr::kIcen | reg::flash_acr::kDcen);
  // Four bus accesses to a volatile register, each acted on: off, reset, release, on.
  f.ACR = off;
  // cppcheck-suppress redundantAssignment
  f.ACR = off | reg::flash_acr::kIcrst | reg::flash_acr::kDcrst;
  // cppcheck-suppress redundantAssignment
  f.ACR = off;
  // cppcheck-suppress redundantAssignment
  f.ACR = acr;
}

std::uint32_t counts(std::uint32_t us, std::uint32_t core_hz) {
  const std::uint64_t c = static_cast<std::uint64_t>(us) * (core_hz / 1'000'000U);
  return c > 0xFFFF'FFFFU ? 0xFFFF'FFFFU : static_cast<std::uint32_t>(c);
}

}  // namespace

InternalFlash::InternalFlash(const Stm32f4Board& board, const ClockTree& clocks, const BoardPeripherals& peripherals)
    : FlashSectors(board.param_sector_count, board.param_sector_bytes),
      base_(reinterpret_cast<std::uintptr_t>(_sparams)),
      first_sector_(board.param_first_sector),
      erase_timeout_counts_(counts(board.flash_erase_timeout_ms * 1000U, clocks.sysclk_hz)),
      program_timeout_counts_(counts(board.flash_program_timeout_us, clocks.sysclk_hz)),
      hard_limit_counts_(counts(board.flash_hard_limit_ms * 1000U, clocks.sysclk_hz)),
      peripherals_(peripherals),
      // The linker's region and the board's sectors must be the same bytes.
      layout_ok_(base_ == board.param_base_address &&
                 static_cast<std::size_t>(_eparams - _sparams) ==
                     static_cast<std::size_t>(board.param_sector_count) * board.param_sector_bytes) {}

bool InternalFlash::finish(std::uint32_t result) {
  reset_caches();
  timed_out_ = (result & kTimedOut) != 0U;
  last_error_ = result & ~kTimedOut;
  return result == 0U;
}

bool InternalFlash::do_erase(std::size_t sector) {
  if (!layout_ok_ || peripherals_.amplifier_enabled()) return false;
  const std::uint32_t snb = first_sector_ + static_cast<std::uint32_t>(sector);
  const std::uint32_t cr = reg::flash_cr::kSer | (snb << reg::flash_cr::kSnbShift) | reg::flash_cr::kPsizeX32;
  return finish(ram_operation(cr, 0, 0, erase_timeout_counts_, hard_limit_counts_));
}

bool InternalFlash::do_program(std::size_t sector, std::size_t offset, std::span<const std::uint8_t> bytes) {
  if (!layout_ok_ || peripherals_.amplifier_enabled()) return false;
  std::uint32_t result = 0;
  for (std::size_t i = 0; i < bytes.size() && result == 0U; ++i) {
    static_assert(reg::flash_cr::kPsizeX8 == 0U, "PSIZE = 00: byte parallelism, PG alone selects it");
    result = ram_operation(reg::flash_cr::kPg, address(sector, offset + i), bytes[i], program_timeout_counts_,
                           hard_limit_counts_);
  }
  if (!finish(result)) return false;
  // A bit that had to go from 0 to 1 did not: the byte holds the AND.
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    if (*reinterpret_cast<const volatile std::uint8_t*>(address(sector, offset + i)) != bytes[i]) return false;  // NOLINT(performance-no-int-to-ptr)
  }
  return true;
}

bool InternalFlash::do_read(std::size_t sector, std::size_t offset, std::span<std::uint8_t> out) {
  if (!layout_ok_) return false;
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = *reinterpret_cast<const volatile std::uint8_t*>(address(sector, offset + i));  // NOLINT(performance-no-int-to-ptr)
  }
  return true;
}

}  // namespace ballwheel::hal::stm32f4
