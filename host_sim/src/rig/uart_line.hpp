#pragma once
// The board's USART1 as the virtual rig sees it: a hal::SerialPort whose
// transmit side is a bounded buffer drained at the line's rate (921600 baud
// 8N1: 92 bytes per 1 ms tick), as the board's interrupt-driven driver is,
// and whose receive side takes what the host sent. The rig moves the bytes
// between this and its TCP socket.
//
// Fault injection (ballwheel-sim rig --bad-frames, for the host tools'
// bad-frame handling): after the first
// `skip` frames, every `every`-th frame on the wire is followed by one bad
// frame, in turn: a corrupted copy of it (one payload bit flipped, so its
// CRC-16 fails), a truncated frame (3 bytes: shorter than a header and a
// CRC), a copy with another protocol version (a good CRC), and a verbatim
// copy (a replay: its sequence number is not newer), until `count` of each
// kind went out. Real frames are never touched: only frames are added.
//
// Host only, single-threaded.
#include <array>
#include <cstdint>
#include <deque>
#include <span>
#include <vector>

#include "ballwheel/hal/serial_port.hpp"
#include "ballwheel/link/cobs.hpp"
#include "ballwheel/link/crc.hpp"
#include "ballwheel/link/frame.hpp"

namespace ballwheel::sim::rig {

struct BadFrameInjection {
  unsigned count = 0;   ///< of each of the four kinds; 0: off
  unsigned skip = 20;   ///< frames before the first
  unsigned every = 10;  ///< one bad frame after every this many frames
};

class UartLink final : public hal::SerialPort {
 public:
  static constexpr std::size_t kTxCapacity = 1024;  ///< the board's transmit ring [bytes]

  explicit UartLink(BadFrameInjection inject = {}) : inject_(inject) {}

  // ---- the application's side (hal::SerialPort) ----
  std::size_t read(std::span<std::uint8_t> out) override {
    std::size_t n = 0;
    while (n < out.size() && !rx_.empty()) {
      out[n++] = rx_.front();
      rx_.pop_front();
    }
    return n;
  }
  std::size_t write(std::span<const std::uint8_t> bytes) override {
    std::size_t n = 0;
    for (const std::uint8_t b : bytes) {
      if (queued_ >= kTxCapacity) break;
      push(b);
      ++n;
    }
    return n;
  }
  [[nodiscard]] std::size_t write_space() const override { return queued_ >= kTxCapacity ? 0 : kTxCapacity - queued_; }
  [[nodiscard]] std::uint32_t rx_overruns() const override { return 0; }

  // ---- the line's side ----
  /// Bytes the host sent.
  void received(std::span<const std::uint8_t> bytes) { rx_.insert(rx_.end(), bytes.begin(), bytes.end()); }
  /// Up to max bytes that went out on the line in this period (oldest first).
  std::vector<std::uint8_t> transmit(std::size_t max) {
    std::vector<std::uint8_t> out;
    while (out.size() < max && !tx_.empty()) {
      out.push_back(tx_.front().byte);
      if (!tx_.front().injected) --queued_;
      tx_.pop_front();
    }
    return out;
  }
  /// Nothing connected: what was queued is gone (the line had no listener).
  void drop_tx() {
    tx_.clear();
    queued_ = 0;
    current_.clear();
  }
  [[nodiscard]] unsigned injected() const { return injected_; }

 private:
  struct TxByte {
    std::uint8_t byte;
    bool injected;
  };
  void push(std::uint8_t b) {
    tx_.push_back({b, false});
    ++queued_;
    if (b != 0) {
      current_.push_back(b);
      return;
    }
    ++frames_;
    if (inject_.count > 0 && frames_ > inject_.skip && (frames_ - inject_.skip) % inject_.every == 0 &&
        injected_ < 4 * inject_.count && !current_.empty()) {
      inject(current_, injected_ % 4);
      ++injected_;
    }
    current_.clear();
  }
  void add(std::span<const std::uint8_t> bytes) {
    for (const std::uint8_t b : bytes) tx_.push_back({b, true});
  }
  void add_body(std::span<const std::uint8_t> body) {
    std::array<std::uint8_t, link::kMaxFrame> enc{};
    const std::size_t n = link::cobs_encode(body, enc);
    add(std::span<const std::uint8_t>(enc.data(), n));
    const std::array<std::uint8_t, 1> zero{0};
    add(zero);
  }
  void inject(const std::vector<std::uint8_t>& encoded, unsigned kind) {
    std::array<std::uint8_t, link::kMaxBody + 2> body{};
    const link::CobsDecoded d = link::cobs_decode(encoded, body);
    if (!d.ok || d.size < link::kHeaderSize + link::kCrcSize + 1) return;
    std::span<std::uint8_t> b(body.data(), d.size);
    switch (kind) {
      case 0:  // corrupted: one payload bit flipped, the CRC left as it was
        b[link::kHeaderSize] ^= 0x10U;
        add_body(b);
        break;
      case 1:  // truncated
        add_body(b.first(3));
        break;
      case 2: {  // another protocol version, with a good CRC
        b[0] = static_cast<std::uint8_t>(link::kProtocolVersion + 1U);
        const std::size_t covered = d.size - link::kCrcSize;
        const std::uint16_t crc = link::crc16_ccitt(std::span<const std::uint8_t>(b.data(), covered));
        b[covered] = static_cast<std::uint8_t>(crc & 0xFFU);
        b[covered + 1] = static_cast<std::uint8_t>(crc >> 8U);
        add_body(b);
        break;
      }
      default: {  // replayed: the same frame again
        add(encoded);
        const std::array<std::uint8_t, 1> zero{0};
        add(zero);
        break;
      }
    }
  }

  BadFrameInjection inject_;
  std::deque<std::uint8_t> rx_;
  std::deque<TxByte> tx_;
  std::size_t queued_ = 0;  ///< the application's bytes in tx_
  std::vector<std::uint8_t> current_;
  unsigned frames_ = 0;
  unsigned injected_ = 0;
};

}  // namespace ballwheel::sim::rig
