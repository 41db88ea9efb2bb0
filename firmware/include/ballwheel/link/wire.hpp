#pragma once
// Explicit little-endian field encoding for the link's messages (docs/link.md).
//
// A message lists its fields once, in a static function template
//   template <class S, class V> static constexpr void fields(S& self, V& v) { v(self.a); v(self.b); ... }
// and the three visitors below walk that list: Writer encodes, Reader decodes
// (checking every length and value range it can), Sizer counts the bytes. So
// the wire layout is the order of the v(...) calls, never the compiler's
// layout of the struct (no memcpy of a padded struct anywhere).
//
// Field types: std::uint8_t, std::uint16_t, std::uint32_t, std::int16_t,
// std::int32_t (little-endian, two's complement), float (IEEE 754 binary32,
// its bits little-endian), bool (one byte, 0 or 1), Text<N> (a length byte
// 0..N, then the bytes) and List<T, N> (a count byte 0..N, then the items'
// fields).
//
// Freestanding, header-only, no heap, no exceptions.

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace ballwheel::link {

/// A short string on the wire: a length byte, then that many bytes (not 0-terminated).
template <std::size_t N>
struct Text {
  static_assert(N <= 255);
  std::uint8_t size = 0;
  std::array<char, N> data{};

  /// Copies at most N bytes of s (the rest is cut).
  constexpr void assign(std::string_view s) {
    size = static_cast<std::uint8_t>(s.size() < N ? s.size() : N);
    for (std::size_t i = 0; i < size; ++i) data[i] = s[i];
  }
  [[nodiscard]] constexpr std::string_view view() const { return {data.data(), size}; }
  friend constexpr bool operator==(const Text& a, const Text& b) { return a.view() == b.view(); }
};

/// Up to N items on the wire: a count byte, then each item's fields.
template <class T, std::size_t N>
struct List {
  static_assert(N <= 255);
  std::uint8_t size = 0;
  std::array<T, N> items{};

  constexpr bool push_back(const T& item) {
    if (size >= N) return false;
    items[size++] = item;
    return true;
  }
  friend constexpr bool operator==(const List& a, const List& b) {
    if (a.size != b.size) return false;
    for (std::size_t i = 0; i < a.size; ++i) {
      if (!(a.items[i] == b.items[i])) return false;
    }
    return true;
  }
};

/// Encodes into a fixed buffer; ok() turns false (and stays so) when it overflows.
class Writer {
 public:
  constexpr explicit Writer(std::span<std::uint8_t> out) : out_(out) {}

  constexpr void operator()(const std::uint8_t& v) { put(v); }
  constexpr void operator()(const bool& v) { put(v ? 1U : 0U); }
  constexpr void operator()(const std::uint16_t& v) { put_le(v, 2); }
  constexpr void operator()(const std::uint32_t& v) { put_le(v, 4); }
  constexpr void operator()(const std::int16_t& v) { put_le(static_cast<std::uint16_t>(v), 2); }
  constexpr void operator()(const std::int32_t& v) { put_le(static_cast<std::uint32_t>(v), 4); }
  constexpr void operator()(const float& v) { put_le(std::bit_cast<std::uint32_t>(v), 4); }
  template <std::size_t N>
  constexpr void operator()(const Text<N>& t) {
    put(t.size);
    for (std::size_t i = 0; i < t.size; ++i) put(static_cast<std::uint8_t>(t.data[i]));
  }
  template <class T, std::size_t N>
  constexpr void operator()(const List<T, N>& l) {
    put(l.size);
    for (std::size_t i = 0; i < l.size; ++i) T::fields(l.items[i], *this);
  }

  [[nodiscard]] constexpr bool ok() const { return ok_; }
  [[nodiscard]] constexpr std::size_t size() const { return pos_; }

 private:
  constexpr void put(std::uint32_t byte) {
    if (pos_ >= out_.size()) {
      ok_ = false;
      return;
    }
    out_[pos_++] = static_cast<std::uint8_t>(byte & 0xFFU);
  }
  constexpr void put_le(std::uint32_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) put(v >> (8U * static_cast<unsigned>(i)));
  }
  std::span<std::uint8_t> out_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

/// Decodes from a buffer; ok() turns false on a read past the end, a length or
/// count above its capacity, or a bool other than 0 and 1. complete(): ok and
/// every byte consumed (a message must fill its payload exactly).
class Reader {
 public:
  constexpr explicit Reader(std::span<const std::uint8_t> in) : in_(in) {}

  constexpr void operator()(std::uint8_t& v) { v = static_cast<std::uint8_t>(get_le(1)); }
  constexpr void operator()(bool& v) {
    const std::uint32_t b = get_le(1);
    if (b > 1U) ok_ = false;
    v = b == 1U;
  }
  constexpr void operator()(std::uint16_t& v) { v = static_cast<std::uint16_t>(get_le(2)); }
  constexpr void operator()(std::uint32_t& v) { v = get_le(4); }
  constexpr void operator()(std::int16_t& v) { v = static_cast<std::int16_t>(static_cast<std::uint16_t>(get_le(2))); }
  constexpr void operator()(std::int32_t& v) { v = static_cast<std::int32_t>(get_le(4)); }
  constexpr void operator()(float& v) { v = std::bit_cast<float>(get_le(4)); }
  template <std::size_t N>
  constexpr void operator()(Text<N>& t) {
    const auto n = static_cast<std::uint8_t>(get_le(1));
    if (n > N) {
      ok_ = false;
      t.size = 0;
      return;
    }
    t.size = n;
    for (std::size_t i = 0; i < n; ++i) t.data[i] = static_cast<char>(get_le(1));
  }
  template <class T, std::size_t N>
  constexpr void operator()(List<T, N>& l) {
    const auto n = static_cast<std::uint8_t>(get_le(1));
    if (n > N) {
      ok_ = false;
      l.size = 0;
      return;
    }
    l.size = n;
    for (std::size_t i = 0; i < n && ok_; ++i) T::fields(l.items[i], *this);
  }

  [[nodiscard]] constexpr bool ok() const { return ok_; }
  [[nodiscard]] constexpr bool complete() const { return ok_ && pos_ == in_.size(); }

 private:
  constexpr std::uint32_t get_le(int bytes) {
    std::uint32_t v = 0;
    for (int i = 0; i < bytes; ++i) {
      if (pos_ >= in_.size()) {
        ok_ = false;
        return 0;
      }
      v |= static_cast<std::uint32_t>(in_[pos_++]) << (8U * static_cast<unsigned>(i));
    }
    return v;
  }
  std::span<const std::uint8_t> in_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

/// Counts encoded bytes: Text and List at their capacity (the largest encoding).
class Sizer {
 public:
  constexpr void operator()(const std::uint8_t& /*v*/) { size_ += 1; }
  constexpr void operator()(const bool& /*v*/) { size_ += 1; }
  constexpr void operator()(const std::uint16_t& /*v*/) { size_ += 2; }
  constexpr void operator()(const std::uint32_t& /*v*/) { size_ += 4; }
  constexpr void operator()(const std::int16_t& /*v*/) { size_ += 2; }
  constexpr void operator()(const std::int32_t& /*v*/) { size_ += 4; }
  constexpr void operator()(const float& /*v*/) { size_ += 4; }
  template <std::size_t N>
  constexpr void operator()(const Text<N>& /*t*/) {
    size_ += 1 + N;
    variable_ = true;
  }
  template <class T, std::size_t N>
  constexpr void operator()(const List<T, N>& /*l*/) {
    size_ += 1;
    const T item{};
    for (std::size_t i = 0; i < N; ++i) T::fields(item, *this);
    variable_ = true;
  }
  [[nodiscard]] constexpr std::size_t size() const { return size_; }
  [[nodiscard]] constexpr bool variable() const { return variable_; }

 private:
  std::size_t size_ = 0;
  bool variable_ = false;
};

/// The largest payload of message M [bytes].
template <class M>
[[nodiscard]] constexpr std::size_t max_payload_size() {
  Sizer s;
  const M m{};
  M::fields(m, s);
  return s.size();
}

/// Whether M's payload has a fixed size (no Text, no List).
template <class M>
[[nodiscard]] constexpr bool fixed_size() {
  Sizer s;
  const M m{};
  M::fields(m, s);
  return !s.variable();
}

}  // namespace ballwheel::link
