#pragma once
// Consistent Overhead Byte Stuffing (Cheshire and Baker, 1999): the frame body
// is re-coded so that it contains no 0x00 byte, and 0x00 then ends a frame.
// A receiver that starts in the middle of a stream, or loses bytes, is back in
// step at the next 0x00. Overhead: one byte per started block of 254 bytes
// (a frame body of at most 256 bytes: two bytes at most, one for the
// telemetry frame).
//
// Freestanding, header-only, no heap, no exceptions; O(n).

#include <cstddef>
#include <cstdint>
#include <span>

namespace ballwheel::link {

/// The largest encoding of n bytes (without the 0x00 delimiter).
[[nodiscard]] constexpr std::size_t cobs_max_encoded_size(std::size_t n) { return n + n / 254U + 1U; }

/// Encodes `in` into `out` (no delimiter). Returns the encoded length, or 0
/// when `out` is shorter than cobs_max_encoded_size(in.size()).
[[nodiscard]] constexpr std::size_t cobs_encode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out) {
  if (out.size() < cobs_max_encoded_size(in.size())) return 0;
  std::size_t code_pos = 0;
  std::size_t w = 1;
  std::uint8_t code = 1;
  bool full = false;  // the last block was closed because it held 254 bytes
  for (const std::uint8_t b : in) {
    full = false;
    if (b == 0U) {
      out[code_pos] = code;
      code_pos = w++;
      code = 1;
    } else {
      out[w++] = b;
      ++code;
      if (code == 0xFFU) {
        out[code_pos] = code;
        code_pos = w++;
        code = 1;
        full = true;
      }
    }
  }
  if (full) return w - 1;  // data ending with a full block needs no final code byte
  out[code_pos] = code;
  return w;
}

struct CobsDecoded {
  bool ok = false;
  std::size_t size = 0;  ///< decoded bytes in `out` (when ok)
};

/// Decodes one frame's bytes (the delimiter removed). Fails on a 0x00 inside,
/// a block that runs past the end, or output that does not fit `out`.
[[nodiscard]] constexpr CobsDecoded cobs_decode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out) {
  std::size_t r = 0;
  std::size_t w = 0;
  while (r < in.size()) {
    const std::uint8_t code = in[r++];
    if (code == 0U) return {};
    for (std::uint32_t i = 1; i < code; ++i) {
      if (r >= in.size() || in[r] == 0U || w >= out.size()) return {};
      out[w++] = in[r++];
    }
    if (code != 0xFFU && r < in.size()) {
      if (w >= out.size()) return {};
      out[w++] = 0;
    }
  }
  return {true, w};
}

}  // namespace ballwheel::link
