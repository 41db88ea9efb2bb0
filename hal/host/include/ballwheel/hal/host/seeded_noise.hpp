#pragma once
// Noise whose stream is defined by the seed alone, on every compiler and
// standard library: std::mt19937_64 (its output sequence is fixed by the C++
// standard) turned into uniform and Gaussian draws by our own arithmetic
// (std::uniform_real_distribution and std::normal_distribution are
// implementation-defined, so they are not used).
//
// Host only. No heap; a draw is a few dozen flops plus one log, sqrt and cos.

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>

namespace ballwheel::hal::host {

/// SplitMix64 (Steele, Lea, Flood 2014): derives independent seeds for several
/// streams from one scenario seed, so that switching one noise source on or off
/// does not shift the others' draws.
[[nodiscard]] constexpr std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27U)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31U);
}

class SeededNoise {
 public:
  explicit SeededNoise(std::uint64_t seed) : engine_(seed) {}

  /// Uniform in (0, 1]: the top 53 bits of one draw, plus one, times 2^-53.
  double uniform_open0() {
    const std::uint64_t bits = engine_() >> 11U;
    return (static_cast<double>(bits) + 1.0) * 0x1.0p-53;
  }

  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) {
    return lo + (hi - lo) * (static_cast<double>(engine_() >> 11U) * 0x1.0p-53);
  }

  /// Standard normal draw (Box-Muller; the second value of each pair is kept
  /// for the next call).
  double standard_normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = uniform_open0();  // (0, 1]: log(u1) is finite
    const double u2 = uniform_open0();
    const double radius = std::sqrt(-2.0 * std::log(u1));
    const double angle = 2.0 * std::numbers::pi * u2;
    spare_ = radius * std::sin(angle);
    has_spare_ = true;
    return radius * std::cos(angle);
  }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace ballwheel::hal::host
