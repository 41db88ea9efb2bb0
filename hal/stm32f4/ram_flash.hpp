#pragma once
// A RAM-backed hal::FlashSectors for the emulator images: QEMU 7.2's
// netduinoplus2 models no flash interface ("Flash Int" is unimplemented in
// `info mtree`), so the emulator image keeps its two parameter sectors in
// SRAM. Everything above it (the ParameterStore, the link's ParamSave) runs
// unchanged; what it saves lasts until the next reset, and Hello says so
// (build_type "Release+RAMflash", docs/emulator.md). The board image uses the
// real flash (stm32f4/flash.hpp).
//
// It keeps the backend's contract (hal/flash.hpp) where RAM can: erased bytes
// read 0xFF, program() only clears bits (a byte that would need a 1 back ends
// as the AND and program() returns false).
//
// Calling context: thread mode; erase() and program() are loops over the
// sector (~1 KiB: a few microseconds). No heap, no exceptions.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "ballwheel/hal/flash.hpp"

namespace ballwheel::hal::stm32f4 {

class RamFlash final : public hal::FlashSectors {
 public:
  static constexpr std::size_t kSectorBytes = 1024;  ///< >= the store's largest record (404 B)
  static constexpr std::size_t kSectors = 2;

  RamFlash() : FlashSectors(kSectors, kSectorBytes) {
    for (auto& s : sectors_) s.fill(kErased);
  }

 private:
  bool do_erase(std::size_t sector) override {
    sectors_[sector].fill(kErased);
    return true;
  }
  bool do_program(std::size_t sector, std::size_t offset, std::span<const std::uint8_t> bytes) override {
    bool ok = true;
    for (std::size_t i = 0; i < bytes.size(); ++i) {
      std::uint8_t& cell = sectors_[sector][offset + i];
      const auto now = static_cast<std::uint8_t>(cell & bytes[i]);
      ok = ok && now == bytes[i];
      cell = now;
    }
    return ok;
  }
  bool do_read(std::size_t sector, std::size_t offset, std::span<std::uint8_t> out) override {
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = sectors_[sector][offset + i];
    return true;
  }

  std::array<std::array<std::uint8_t, kSectorBytes>, kSectors> sectors_{};
};

}  // namespace ballwheel::hal::stm32f4
