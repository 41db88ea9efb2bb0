#pragma once
// Velocity estimation as on the paper's DSP board: the angular displacement per
// sample period (a backward difference of the quantized angle) followed by a
// digital low-pass filter.
//
// The filter is a Butterworth low-pass of order 1..4, discretized with the
// bilinear transform with the cutoff pre-warped, realised as a cascade of
// first- and second-order sections (transposed direct form II).
//
// Defaults (docs/velocity-estimation.md says why): 2nd order, 50 Hz cutoff at
// the 1 kHz loop rate.
//
// configure() computes coefficients (one tan per section); call it at start-up,
// not in the interrupt. update() is ~20 flops: callable from the 1 kHz
// interrupt. No heap, no exceptions.

#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>

namespace ballwheel::control {

/// One section: y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) x.
template <typename T>
struct FilterSection {
  T b0{T(1)}, b1{T(0)}, b2{T(0)}, a1{T(0)}, a2{T(0)};
  T s1{T(0)}, s2{T(0)};  // state

  constexpr T step(T x) {
    const T y = b0 * x + s1;
    s1 = b1 * x - a1 * y + s2;
    s2 = b2 * x - a2 * y;
    return y;
  }
  /// Scales the state: the output then is what it would have been for an input scaled so.
  constexpr void scale_state(T factor) {
    s1 *= factor;
    s2 *= factor;
  }
  /// Sets the state as if the input had been x forever (DC gain of a low-pass is 1).
  constexpr void settle_at(T x) {
    const T y = x;  // unit DC gain
    s2 = b2 * x - a2 * y;
    s1 = b1 * x - a1 * y + s2;
  }
};

template <typename T>
struct LowPassDesign {
  T cutoff_hz{T(50)};
  unsigned order{2};  ///< 1..4
  T sample_period_s{T(0.001)};
};

enum class FilterError { kNone, kBadOrder, kCutoffNotBelowNyquist, kNonPositive };

/// Butterworth low-pass of order 1..4 as a cascade of at most two sections.
template <typename T>
class ButterworthLowPass {
 public:
  static constexpr unsigned kMaxOrder = 4;

  /// Computes the coefficients; the state is cleared. Returns an error (and
  /// leaves a pass-through filter) on an order outside 1..4 or a cutoff that is
  /// not in (0, Nyquist).
  FilterError configure(const LowPassDesign<T>& d) {
    sections_ = {};
    count_ = 0;
    if (d.order < 1 || d.order > kMaxOrder) return FilterError::kBadOrder;
    if (!(d.cutoff_hz > T(0)) || !(d.sample_period_s > T(0))) return FilterError::kNonPositive;
    if (!(d.cutoff_hz * d.sample_period_s < T(0.5))) return FilterError::kCutoffNotBelowNyquist;
    const T pi = std::numbers::pi_v<T>;
    const T K = std::tan(pi * d.cutoff_hz * d.sample_period_s);  // pre-warped
    const unsigned n = d.order;
    for (unsigned k = 1; k <= n / 2; ++k) {
      // Pole pair k of the analog Butterworth prototype: Q = 1 / (2 sin((2k-1) pi / 2n)).
      const T q = T(1) / (T(2) * std::sin(T(2 * k - 1) * pi / T(2 * n)));
      const T norm = T(1) / (T(1) + K / q + K * K);
      FilterSection<T>& s = sections_[count_++];
      s.b0 = K * K * norm;
      s.b1 = T(2) * s.b0;
      s.b2 = s.b0;
      s.a1 = T(2) * (K * K - T(1)) * norm;
      s.a2 = (T(1) - K / q + K * K) * norm;
    }
    if (n % 2 == 1) {
      const T norm = T(1) / (T(1) + K);
      FilterSection<T>& s = sections_[count_++];
      s.b0 = K * norm;
      s.b1 = s.b0;
      s.b2 = T(0);
      s.a1 = (K - T(1)) * norm;
      s.a2 = T(0);
    }
    return FilterError::kNone;
  }

  constexpr T step(T x) {
    for (std::size_t i = 0; i < count_; ++i) x = sections_[i].step(x);
    return x;
  }
  constexpr void settle_at(T x) {
    for (std::size_t i = 0; i < count_; ++i) sections_[i].settle_at(x);
  }
  /// As if every past input had been scaled by factor (the filter is linear).
  constexpr void scale_state(T factor) {
    for (std::size_t i = 0; i < count_; ++i) sections_[i].scale_state(factor);
  }
  [[nodiscard]] constexpr std::size_t section_count() const { return count_; }
  [[nodiscard]] constexpr const FilterSection<T>& section(std::size_t i) const {
    return sections_[i];
  }

 private:
  std::array<FilterSection<T>, 2> sections_{};
  std::size_t count_{0};
};

/// Backward difference of an (unwrapped) angle, low-pass filtered.
template <typename T>
class VelocityEstimator {
 public:
  FilterError configure(const LowPassDesign<T>& d) {
    period_s_ = d.sample_period_s;
    primed_ = false;
    return filter_.configure(d);
  }

  /// The same with a filter configured beforehand (its coefficients computed
  /// outside the interrupt): a copy, no maths.
  constexpr void configure(const ButterworthLowPass<T>& filter, T sample_period_s) {
    filter_ = filter;
    period_s_ = sample_period_s;
    primed_ = false;
  }

  /// Swaps in another filter without restarting: the last sample stays, and
  /// the new filter is settled at the current estimate, so the estimate goes
  /// on from where it was (as if the input had been that rate forever).
  constexpr void replace_filter(const ButterworthLowPass<T>& filter, T sample_period_s) {
    filter_ = filter;
    filter_.settle_at(rate_rad_s_);
    period_s_ = sample_period_s;
  }

  /// Feeds one angle sample [rad] taken one period after the previous one;
  /// returns the estimated rate [rad/s]. The first sample after configure()
  /// or reset() only primes the difference and returns 0.
  constexpr T update(T angle_rad) {
    if (!primed_) {
      reset(angle_rad);
      return T(0);
    }
    const T raw = (angle_rad - last_rad_) / period_s_;
    last_rad_ = angle_rad;
    rate_rad_s_ = filter_.step(raw);
    return rate_rad_s_;
  }

  /// Moves the angle's origin by origin_rad: the next sample is taken as
  /// (angle - origin_rad), and the previous sample is shifted by the same
  /// amount, so the rate estimate does not see the change of origin.
  constexpr void shift_origin(T origin_rad) { last_rad_ -= origin_rad; }

  /// The angle's scale changes by factor (a new sensor gain, or sign -1): the
  /// estimate and the filter's state are scaled with it, as if every past
  /// sample had been converted so. Pair with shift_origin() for the last sample.
  constexpr void rescale(T factor) {
    filter_.scale_state(factor);
    rate_rad_s_ *= factor;
  }

  /// Restarts at rest at the given angle.
  constexpr void reset(T angle_rad) {
    last_rad_ = angle_rad;
    filter_.settle_at(T(0));
    rate_rad_s_ = T(0);
    primed_ = true;
  }

  [[nodiscard]] constexpr T rate_rad_s() const { return rate_rad_s_; }

 private:
  ButterworthLowPass<T> filter_{};
  T period_s_{T(0.001)};
  T last_rad_{T(0)};
  T rate_rad_s_{T(0)};
  bool primed_{false};
};

}  // namespace ballwheel::control
