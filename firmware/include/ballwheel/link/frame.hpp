#pragma once
// Frames of the link (docs/link.md):
//
//   on the wire:  COBS(body) 0x00
//   body:         version u8 | message id u8 | sequence u16 | payload (0..250 B) | CRC-16 u16
//
// The CRC (CRC-16/CCITT-FALSE, crc.hpp) covers version, id, sequence and
// payload; multi-byte fields are little-endian (wire.hpp). Each direction
// numbers its frames with its own sequence counter (+1 per frame, modulo
// 2^16), so a receiver sees a lost frame as a gap. A 0x00 on its own is an
// empty frame, which receivers ignore: a sender may send one at any time to
// put the receiver back in step.
//
// Deframer takes bytes one at a time (from a UART's receive interrupt ring
// buffer on the board, a socket on the host) and hands back whole frames whose
// COBS, length and CRC are good, or says why a frame was discarded. It never
// reads or writes outside its buffers, whatever the bytes.
//
// Freestanding, header-only, no heap, no exceptions. encode_frame() is a few
// microseconds of thread-mode work per frame on the board (never in the tick).

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "ballwheel/link/cobs.hpp"
#include "ballwheel/link/crc.hpp"
#include "ballwheel/link/wire.hpp"

namespace ballwheel::link {

/// Bumped whenever a message's layout or meaning changes (docs/link.md).
inline constexpr std::uint8_t kProtocolVersion = 3;

inline constexpr std::size_t kHeaderSize = 4;    ///< version, id, sequence
inline constexpr std::size_t kCrcSize = 2;
inline constexpr std::size_t kMaxPayload = 250;  ///< bytes
inline constexpr std::size_t kMaxBody = kHeaderSize + kMaxPayload + kCrcSize;
/// The longest frame on the wire, delimiter included [bytes].
inline constexpr std::size_t kMaxFrame = cobs_max_encoded_size(kMaxBody) + 1U;

/// The size on the wire of a frame with a payload of n bytes, delimiter included.
[[nodiscard]] constexpr std::size_t frame_size(std::size_t payload_bytes) {
  return cobs_max_encoded_size(kHeaderSize + payload_bytes + kCrcSize) + 1U;
}

/// A decoded frame: its header and a view of its payload (valid until the
/// deframer takes its next byte).
struct FrameView {
  std::uint8_t version = 0;
  std::uint8_t message_id = 0;
  std::uint16_t sequence = 0;
  std::span<const std::uint8_t> payload{};
};

using FrameBuffer = std::array<std::uint8_t, kMaxFrame>;

/// Encodes message `m` (its fields() in order) with `sequence` into `out`.
/// Returns the bytes to send (delimiter included), 0 if M's payload does not fit.
template <class M>
[[nodiscard]] constexpr std::size_t encode_frame(const M& m, std::uint16_t sequence, FrameBuffer& out) {
  std::array<std::uint8_t, kMaxBody> body{};
  body[0] = kProtocolVersion;
  body[1] = static_cast<std::uint8_t>(M::kId);
  body[2] = static_cast<std::uint8_t>(sequence & 0xFFU);
  body[3] = static_cast<std::uint8_t>(sequence >> 8U);
  Writer w(std::span<std::uint8_t>(body).subspan(kHeaderSize, kMaxPayload));
  M::fields(m, w);
  if (!w.ok()) return 0;
  const std::size_t n = kHeaderSize + w.size();
  const std::uint16_t crc = crc16_ccitt(std::span<const std::uint8_t>(body.data(), n));
  body[n] = static_cast<std::uint8_t>(crc & 0xFFU);
  body[n + 1] = static_cast<std::uint8_t>(crc >> 8U);
  const std::size_t k = cobs_encode(std::span<const std::uint8_t>(body.data(), n + kCrcSize), out);
  if (k == 0 || k >= out.size()) return 0;
  out[k] = 0;
  return k + 1;
}

/// Decodes a frame's payload into m. True only if the id is M's and the
/// payload is exactly a valid M (every length, count and bool in range).
template <class M>
[[nodiscard]] constexpr bool decode_payload(const FrameView& f, M& m) {
  if (f.message_id != static_cast<std::uint8_t>(M::kId)) return false;
  Reader r(f.payload);
  M::fields(m, r);
  return r.complete();
}

enum class DeframeStatus : std::uint8_t {
  kNone = 0,       ///< no frame ended with this byte
  kFrame,          ///< a good frame: frame() (its version may still be another's)
  kCobsError,      ///< the bytes before the delimiter are not valid COBS
  kTooShort,       ///< fewer bytes than a header and a CRC (a truncated frame)
  kCrcError,       ///< the CRC does not match: corrupted
  kOversized,      ///< more bytes than the longest frame before a delimiter: discarded
};

class Deframer {
 public:
  /// Takes one received byte. kFrame: frame() holds a frame with a good CRC.
  constexpr DeframeStatus push(std::uint8_t byte) {
    if (byte != 0U) {
      if (encoded_size_ < encoded_.size()) {
        encoded_[encoded_size_++] = byte;
      } else {
        overflow_ = true;  // keep discarding until the delimiter
      }
      return DeframeStatus::kNone;
    }
    const std::size_t n = encoded_size_;
    const bool overflow = overflow_;
    encoded_size_ = 0;
    overflow_ = false;
    if (overflow) return DeframeStatus::kOversized;
    if (n == 0) return DeframeStatus::kNone;  // an empty frame: resynchronisation
    const CobsDecoded d = cobs_decode(std::span<const std::uint8_t>(encoded_.data(), n), body_);
    if (!d.ok) return DeframeStatus::kCobsError;
    if (d.size > kMaxBody) return DeframeStatus::kOversized;
    if (d.size < kHeaderSize + kCrcSize) return DeframeStatus::kTooShort;
    const std::size_t covered = d.size - kCrcSize;
    const std::uint16_t crc = crc16_ccitt(std::span<const std::uint8_t>(body_.data(), covered));
    const auto got = static_cast<std::uint16_t>(body_[covered] | (body_[covered + 1] << 8U));
    if (crc != got) return DeframeStatus::kCrcError;
    frame_.version = body_[0];
    frame_.message_id = body_[1];
    frame_.sequence = static_cast<std::uint16_t>(body_[2] | (body_[3] << 8U));
    frame_.payload = std::span<const std::uint8_t>(body_.data() + kHeaderSize, covered - kHeaderSize);
    return DeframeStatus::kFrame;
  }

  [[nodiscard]] constexpr const FrameView& frame() const { return frame_; }

 private:
  // The longest valid frame's COBS bytes; one more non-zero byte is an overflow.
  std::array<std::uint8_t, kMaxFrame - 1U> encoded_{};
  std::array<std::uint8_t, kMaxBody + 2U> body_{};  // room to see that a body is too long
  std::size_t encoded_size_ = 0;
  bool overflow_ = false;
  FrameView frame_{};
};

}  // namespace ballwheel::link
