#pragma once
// Checksums of the link (docs/link.md):
//   crc16_ccitt  CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection,
//                no final xor; check value 0x29B1 for "123456789"): every frame;
//   crc32        CRC-32/ISO-HDLC (the zlib/Ethernet CRC: reflected poly
//                0xEDB88320, init and final xor 0xFFFFFFFF; check value
//                0xCBF43926): the stored parameter slots and the parameter-set
//                hash that Hello reports.
//
// Freestanding, header-only: the image and the host tools compile this very
// file. Table-driven (the tables are computed at compile time: 512 B and 1 KiB
// of read-only data); a byte costs a shift, an xor and a load. No heap, no
// exceptions, no floating point.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

namespace ballwheel::link {

namespace detail {

constexpr std::array<std::uint16_t, 256> make_crc16_table() {
  std::array<std::uint16_t, 256> t{};
  for (std::uint32_t i = 0; i < 256U; ++i) {
    std::uint32_t c = i << 8U;
    for (int bit = 0; bit < 8; ++bit) c = (c & 0x8000U) != 0U ? (c << 1U) ^ 0x1021U : c << 1U;
    t[i] = static_cast<std::uint16_t>(c & 0xFFFFU);
  }
  return t;
}

constexpr std::array<std::uint32_t, 256> make_crc32_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256U; ++i) {
    std::uint32_t c = i;
    for (int bit = 0; bit < 8; ++bit) c = (c & 1U) != 0U ? (c >> 1U) ^ 0xEDB8'8320U : c >> 1U;
    t[i] = c;
  }
  return t;
}

inline constexpr std::array<std::uint16_t, 256> kCrc16Table = make_crc16_table();
inline constexpr std::array<std::uint32_t, 256> kCrc32Table = make_crc32_table();

}  // namespace detail

/// CRC-16/CCITT-FALSE of `data`, continuing from `crc` (0xFFFF to start).
[[nodiscard]] constexpr std::uint16_t crc16_ccitt(std::span<const std::uint8_t> data,
                                                  std::uint16_t crc = 0xFFFFU) {
  std::uint32_t c = crc;
  for (const std::uint8_t b : data) {
    c = ((c << 8U) & 0xFF00U) ^ detail::kCrc16Table[((c >> 8U) ^ b) & 0xFFU];
  }
  return static_cast<std::uint16_t>(c);
}

/// Incremental CRC-32: start with kCrc32Init, feed with crc32_update, finish with crc32_final.
inline constexpr std::uint32_t kCrc32Init = 0xFFFF'FFFFU;
[[nodiscard]] constexpr std::uint32_t crc32_update(std::uint32_t state, std::span<const std::uint8_t> data) {
  for (const std::uint8_t b : data) state = (state >> 8U) ^ detail::kCrc32Table[(state ^ b) & 0xFFU];
  return state;
}
[[nodiscard]] constexpr std::uint32_t crc32_final(std::uint32_t state) { return state ^ 0xFFFF'FFFFU; }

/// CRC-32/ISO-HDLC of `data`.
[[nodiscard]] constexpr std::uint32_t crc32(std::span<const std::uint8_t> data) {
  return crc32_final(crc32_update(kCrc32Init, data));
}

}  // namespace ballwheel::link
