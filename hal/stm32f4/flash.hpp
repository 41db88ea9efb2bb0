#pragma once
// The STM32F405/407's embedded flash (RM0090 §3) as the parameter store's
// hal::FlashSectors: sectors 10 and 11 (board.param_*), which the linker
// script's PARAMS region keeps out of the image.
//
// How each operation runs (RM0090 §3.6, §3.7):
//  - unlock FLASH_CR with its two keys, clear stale error flags, set PSIZE,
//    SER + SNB (erase) or PG (program), start, wait for BSY to clear, check
//    FLASH_SR's error flags (OPERR, WRPERR, PGAERR, PGPERR, PGSERR), clear
//    SER/PG, lock FLASH_CR again;
//  - erase: PSIZE x32 (1-2 s for a 128 KB sector; VDD >= 2.7 V, which the PVD
//    at 2.8 V guards); program: PSIZE x8, one byte at a time (16 us each:
//    ~6.5 ms for the store's 404 B record), read back: a byte that could not
//    take its value (a 0 bit asked to become 1) makes program() false;
//  - the CPU cannot fetch from flash while it erases or programs, so the
//    loops that start an operation and wait for it are in RAM (section
//    .ramfunc, which the start-up code copies with .data), with every
//    interrupt masked (PRIMASK: the vector table and the handlers are in
//    flash), and they refresh the independent watchdog while they wait;
//  - each wait is bounded (board.flash_*_timeout, twice the datasheet's
//    maximum): past it the operation counts as failed, reported once BSY has
//    cleared (the loop never writes FLASH_CR nor returns to flash while BSY
//    is set, which would stall the bus unwatched: flash_wait.hpp); a flash
//    still busy at board.flash_hard_limit_ms stops being waited for with the
//    watchdog fed, and the watchdog resets the board;
//  - afterwards the ART accelerator's caches are reset, so that read() sees
//    the new contents.
//
// Refused (erase() and program() return false, nothing touched) while the
// amplifier is enabled (BoardPeripherals::amplifier_enabled()), so that even a
// caller that bypassed the application's check cannot stall a balancing loop
// for 2 s. The application layer (firmware/app) already saves only with the
// loop not balancing and arming locked out until the save ends.
//
// Calling context: thread mode only. erase(): 1-2 s with interrupts masked
// (the tick does not run: the loop is idle by then, and its tick timing is
// supervised only while balancing); program(): ~16 us per byte, interrupts
// masked for each byte. QEMU has no flash interface: the emulator images use
// stm32f4/ram_flash.hpp instead. No heap, no exceptions.

#include <cstddef>
#include <cstdint>
#include <span>

#include "ballwheel/hal/flash.hpp"
#include "stm32f4/board_peripherals.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"

namespace ballwheel::hal::stm32f4 {

class InternalFlash final : public hal::FlashSectors {  // NOLINT(cppcoreguidelines-virtual-class-destructor): final, never deleted through the base
 public:
  /// `clocks` gives the core clock the waits are timed with; `peripherals`
  /// says whether the amplifier is on (then every write is refused).
  InternalFlash(const Stm32f4Board& board, const ClockTree& clocks, const BoardPeripherals& peripherals);

  /// The address of byte `offset` of sector `sector` (0 or 1).
  [[nodiscard]] std::uintptr_t address(std::size_t sector, std::size_t offset) const {
    return base_ + sector * sector_size() + offset;
  }
  /// FLASH_SR's error flags of the last failed operation (0: none), and
  /// whether it timed out.
  [[nodiscard]] std::uint32_t last_error() const { return last_error_; }
  [[nodiscard]] bool timed_out() const { return timed_out_; }

 private:
  bool do_erase(std::size_t sector) override;
  bool do_program(std::size_t sector, std::size_t offset, std::span<const std::uint8_t> bytes) override;
  bool do_read(std::size_t sector, std::size_t offset, std::span<std::uint8_t> out) override;
  bool finish(std::uint32_t result);

  std::uintptr_t base_;
  std::uint32_t first_sector_;
  std::uint32_t erase_timeout_counts_;
  std::uint32_t program_timeout_counts_;
  std::uint32_t hard_limit_counts_;
  const BoardPeripherals& peripherals_;
  bool layout_ok_;
  std::uint32_t last_error_ = 0;
  bool timed_out_ = false;
};

}  // namespace ballwheel::hal::stm32f4
