#pragma once
// A fixed-capacity text line with integer-only number formatting: no printf
// (newlib's would promote float to double and pull in its allocator), no heap.
// Text that does not fit is cut and the line marked truncated.
//
// Calling context: the main loop (thread mode). A status line costs a few
// thousand cycles to format, which is why the tick interrupt only hands over a
// snapshot and never formats.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace ballwheel::firmware::target {

template <std::size_t Capacity>
class TextLine {
 public:
  TextLine& text(std::string_view s) {
    for (const char c : s) put(c);
    return *this;
  }
  TextLine& u32(std::uint32_t v) {
    std::array<char, 10> digits{};
    std::size_t n = 0;
    do {
      digits[n++] = static_cast<char>('0' + v % 10U);
      v /= 10U;
    } while (v != 0U);
    while (n > 0) put(digits[--n]);
    return *this;
  }
  TextLine& i32(std::int32_t v) {
    if (v < 0) {
      put('-');
      return u32(static_cast<std::uint32_t>(-(static_cast<std::int64_t>(v))));
    }
    return u32(static_cast<std::uint32_t>(v));
  }
  TextLine& hex32(std::uint32_t v) {
    text("0x");
    for (int shift = 28; shift >= 0; shift -= 4) {
      put("0123456789abcdef"[(v >> static_cast<unsigned>(shift)) & 0xFU]);
    }
    return *this;
  }
  /// A float with `decimals` (0..6) digits after the point, rounded half away
  /// from zero; "nan" for a non-finite value and "ovf" beyond +-2e9 units of
  /// the last digit.
  TextLine& fixed(float v, unsigned decimals) {
    if (!(v == v) || v - v != 0.0F) return text("nan");
    std::uint32_t scale = 1;
    for (unsigned i = 0; i < decimals; ++i) scale *= 10U;
    const float scaled = v * static_cast<float>(scale);
    if (scaled > 2.0e9F || scaled < -2.0e9F) return text("ovf");
    const float rounded = scaled >= 0.0F ? scaled + 0.5F : scaled - 0.5F;
    const auto units = static_cast<std::int32_t>(rounded);  // truncates toward zero
    const std::uint32_t mag =
        units < 0 ? static_cast<std::uint32_t>(-static_cast<std::int64_t>(units))
                  : static_cast<std::uint32_t>(units);
    if (units < 0) put('-');
    u32(mag / scale);
    if (decimals > 0) {
      put('.');
      std::uint32_t frac = mag % scale;
      for (std::uint32_t d = scale / 10U; d > 0; d /= 10U) {
        put(static_cast<char>('0' + frac / d));
        frac %= d;
      }
    }
    return *this;
  }
  TextLine& end_line() {
    if (size_ + 2 > Capacity) {
      size_ = Capacity - 2;
      truncated_ = true;
    }
    data_[size_++] = '\r';
    data_[size_++] = '\n';
    return *this;
  }

  [[nodiscard]] std::string_view view() const { return {data_.data(), size_}; }
  /// The text, NUL-terminated (for semihosting), without a line end unless added.
  [[nodiscard]] const char* c_str() {
    if (size_ >= Capacity) size_ = Capacity - 1;
    data_[size_] = '\0';
    return data_.data();
  }
  [[nodiscard]] bool truncated() const { return truncated_; }

 private:
  void put(char c) {
    if (size_ + 2 < Capacity) {  // keep room for "\r\n"
      data_[size_++] = c;
    } else {
      truncated_ = true;
    }
  }
  std::array<char, Capacity> data_{};
  std::size_t size_ = 0;
  bool truncated_ = false;
};

}  // namespace ballwheel::firmware::target
