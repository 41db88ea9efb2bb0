#include "ballwheel/hal/host/simulated_flash.hpp"

#include <thread>

namespace ballwheel::hal::host {

SimulatedFlash::SimulatedFlash(std::size_t sector_count, std::size_t sector_size, std::uint64_t seed)
    : FlashSectors(sector_count, sector_size),
      sectors_(sector_count, std::vector<std::uint8_t>(sector_size, kErased)),
      noise_(splitmix64(seed)) {}

SimulatedFlash::SimulatedFlash(const std::vector<std::vector<std::uint8_t>>& contents, std::uint64_t seed)
    : FlashSectors(contents.size(), contents.empty() ? 0 : contents.front().size()),
      sectors_(contents),
      noise_(splitmix64(seed)) {
  for (auto& s : sectors_) s.resize(sector_size(), kErased);
}

SimulatedFlash::Step SimulatedFlash::step() {
  if (!powered_) return Step::kOff;
  if (budget_ == 0) {
    powered_ = false;
    return Step::kCut;
  }
  if (budget_ != kUnlimited) --budget_;
  ++operations_;
  return Step::kDone;
}

std::uint8_t SimulatedFlash::random_byte() {
  return static_cast<std::uint8_t>(static_cast<unsigned>(noise_.uniform(0.0, 256.0)) & 0xFFU);
}

bool SimulatedFlash::do_erase(std::size_t sector) {
  if (erase_duration_.count() > 0) std::this_thread::sleep_for(erase_duration_);
  std::vector<std::uint8_t>& s = sectors_[sector];
  for (std::uint8_t& b : s) {
    const Step st = step();
    if (st != Step::kDone) {
      if (st == Step::kCut) b = static_cast<std::uint8_t>(b | random_byte());  // some bits erased
      return false;
    }
    b = kErased;
  }
  ++erases_;
  return true;
}

bool SimulatedFlash::do_program(std::size_t sector, std::size_t offset, std::span<const std::uint8_t> bytes) {
  std::vector<std::uint8_t>& s = sectors_[sector];
  bool all_taken = true;
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    std::uint8_t& b = s[offset + i];
    const auto wanted = static_cast<std::uint8_t>(b & bytes[i]);
    const Step st = step();
    if (st != Step::kDone) {
      if (st == Step::kCut) {  // half-way: some of the bits to be cleared are
        const auto to_clear = static_cast<std::uint8_t>(b & ~bytes[i]);
        b = static_cast<std::uint8_t>(b & ~(to_clear & random_byte()));
      }
      return false;
    }
    if (wanted != bytes[i]) {
      ++set_bit_attempts_;
      all_taken = false;
    }
    b = wanted;
  }
  return all_taken;
}

bool SimulatedFlash::do_read(std::size_t sector, std::size_t offset, std::span<std::uint8_t> out) {
  if (!powered_) return false;
  const std::vector<std::uint8_t>& s = sectors_[sector];
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = s[offset + i];
  return true;
}

}  // namespace ballwheel::hal::host
