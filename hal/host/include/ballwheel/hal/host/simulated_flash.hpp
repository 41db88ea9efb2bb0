#pragma once
// hal::FlashSectors on the host: NOR flash as the STM32F4's behaves, for the
// parameter store's tests.
//
//  - a new device reads 0xFF everywhere (erased);
//  - erase(s) sets sector s to 0xFF, one byte after the other;
//  - program() can only clear bits: a byte becomes (old AND new), and a
//    program that would have to set a bit returns false (set_bit_attempts()
//    counts them);
//  - power cuts: cut_power_after(n) lets n more byte operations (an erased
//    byte or a programmed byte each) complete; the byte under way when the
//    power goes is left half-done (erase: some bits set, program: some of its
//    bits cleared, drawn from the seed), and from then on nothing changes and
//    every call fails, until restore_power() (the next boot);
//  - set_erase_duration(d): every sector erase also blocks its caller for d,
//    as the board's CPU stalls while its flash erases (a 128 KB sector of the
//    STM32F405/407 takes 1-2 s: docs/link.md "Saving"), so that a tool's
//    wait for a save can be tested against a board that is deaf meanwhile.
//
// Host only; the sectors are std::vectors (test code, not the loop's path).

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "ballwheel/hal/flash.hpp"
#include "ballwheel/hal/host/seeded_noise.hpp"

namespace ballwheel::hal::host {

class SimulatedFlash final : public FlashSectors {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  SimulatedFlash(std::size_t sector_count, std::size_t sector_size, std::uint64_t seed = 1);
  /// A device holding these contents (all sectors the same size, at least one):
  /// a copy of another's state, e.g. to cut a save short at every byte from the same start.
  explicit SimulatedFlash(const std::vector<std::vector<std::uint8_t>>& contents, std::uint64_t seed = 1);

  /// The next n byte operations complete, the one after is cut half-way.
  void cut_power_after(std::uint64_t n) { budget_ = n; }
  /// Power back on (a reboot): operations complete again.
  void restore_power() {
    budget_ = kUnlimited;
    powered_ = true;
  }
  [[nodiscard]] bool powered() const { return powered_; }
  /// Every erase from now on blocks the caller this long (0: none).
  void set_erase_duration(std::chrono::milliseconds d) { erase_duration_ = d; }

  /// Byte operations completed since construction (erased + programmed bytes).
  [[nodiscard]] std::uint64_t byte_operations() const { return operations_; }
  [[nodiscard]] std::uint64_t erases() const { return erases_; }
  [[nodiscard]] std::uint64_t set_bit_attempts() const { return set_bit_attempts_; }

  /// The raw contents (tests inspect and corrupt them).
  [[nodiscard]] std::vector<std::uint8_t>& sector(std::size_t i) { return sectors_.at(i); }
  [[nodiscard]] const std::vector<std::vector<std::uint8_t>>& contents() const { return sectors_; }

 private:
  static constexpr std::uint64_t kUnlimited = std::numeric_limits<std::uint64_t>::max();
  enum class Step { kDone, kCut, kOff };
  /// One byte operation: kCut for the one the power goes in, kOff after that.
  Step step();
  [[nodiscard]] std::uint8_t random_byte();
  bool do_erase(std::size_t sector) override;
  bool do_program(std::size_t sector, std::size_t offset, std::span<const std::uint8_t> bytes) override;
  bool do_read(std::size_t sector, std::size_t offset, std::span<std::uint8_t> out) override;

  std::vector<std::vector<std::uint8_t>> sectors_;
  SeededNoise noise_;
  std::uint64_t budget_ = kUnlimited;
  bool powered_ = true;
  std::uint64_t operations_ = 0;
  std::uint64_t erases_ = 0;
  std::uint64_t set_bit_attempts_ = 0;
  std::chrono::milliseconds erase_duration_{0};
};

}  // namespace ballwheel::hal::host
