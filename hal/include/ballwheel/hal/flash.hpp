#pragma once
// The flash sectors reserved for the parameter store (firmware::ParameterStore,
// two slots, one per sector; docs/link.md has the record layout).
//
// Backends: hal/host's SimulatedFlash (tests: erased bytes read 0xFF,
// programming only clears bits, power cut at any byte) and, in issue 14's phase
// B, the STM32F4's flash interface over two sectors the linker script keeps out
// of the image.
//
// What a backend must guarantee (the store's power-cut safety rests on it):
//  - erase(s) sets every byte of sector s, and only of sector s, to 0xFF; a
//    power cut during it may leave any byte of s in any state, never a byte of
//    another sector;
//  - program(s, offset, bytes) writes bytes into sector s that were erased
//    before; a bit can only go from 1 to 0 (a byte that would need a 1 where
//    the flash holds 0 ends as the AND of both, and program() returns false);
//    a power cut may leave the byte being written, and the ones after it, in
//    any state, never a byte before it or in another sector;
//  - read() returns what the flash holds now (on the STM32F4: the ART
//    accelerator's caches flushed after an erase or a program);
//  - erase() and program() return only when the operation has ended, and
//    false when the flash controller reports an error (on the STM32F4: PGSERR,
//    PGPERR, PGAERR, WRPERR, OPERR in FLASH_SR).
//
// Calling context and time: thread mode only, with the loop not balancing
// (the store's caller checks: firmware/app's save). erase() of a 128 KB STM32F4
// sector takes about 1-2 s, during which the CPU cannot fetch from flash: the
// board's backend runs its erase and program loops from RAM, with interrupts
// whose code is in flash masked, and refreshes the independent watchdog
// (20 ms) from there. program() takes ~16 us per byte (x8 parallelism, which
// works at any supply voltage). read() is a copy.
//
// A public non-virtual function checks the sector and the byte range, then
// calls the backend's private virtual: a backend never sees an access outside
// its sectors. No heap, no exceptions.

#include <cstddef>
#include <cstdint>
#include <span>

namespace ballwheel::hal {

class FlashSectors {
 public:
  FlashSectors(const FlashSectors&) = delete;
  FlashSectors& operator=(const FlashSectors&) = delete;

  static constexpr std::uint8_t kErased = 0xFF;

  /// How many sectors are reserved, and the size of each [bytes].
  [[nodiscard]] std::size_t sector_count() const { return count_; }
  [[nodiscard]] std::size_t sector_size() const { return size_; }

  /// Every byte of the sector to 0xFF. False: no such sector, or the flash failed.
  bool erase(std::size_t sector) { return sector < count_ && do_erase(sector); }

  /// Programs bytes at offset in the sector (only 1 -> 0 transitions take).
  /// False: outside the sector, or the flash failed or could not take a bit.
  bool program(std::size_t sector, std::size_t offset, std::span<const std::uint8_t> bytes) {
    return in_range(sector, offset, bytes.size()) && do_program(sector, offset, bytes);
  }

  /// Reads bytes at offset in the sector. False: outside the sector.
  bool read(std::size_t sector, std::size_t offset, std::span<std::uint8_t> out) {
    return in_range(sector, offset, out.size()) && do_read(sector, offset, out);
  }

 protected:
  FlashSectors(std::size_t sector_count, std::size_t sector_size) : count_(sector_count), size_(sector_size) {}
  ~FlashSectors() = default;

 private:
  [[nodiscard]] bool in_range(std::size_t sector, std::size_t offset, std::size_t n) const {
    return sector < count_ && offset <= size_ && n <= size_ - offset;
  }
  virtual bool do_erase(std::size_t sector) = 0;
  virtual bool do_program(std::size_t sector, std::size_t offset, std::span<const std::uint8_t> bytes) = 0;
  virtual bool do_read(std::size_t sector, std::size_t offset, std::span<std::uint8_t> out) = 0;

  std::size_t count_;
  std::size_t size_;
};

}  // namespace ballwheel::hal
