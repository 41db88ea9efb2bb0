#pragma once
// The host's end of the link (docs/link.md): frames requests, deframes and
// checks what the board sends, matches answers to requests, and hands
// telemetry to a callback as it arrives.
//
// Everything from the board is untrusted input. A frame is acted on only if
// its COBS, length and CRC are good, its version is this protocol's, its id
// is one the board sends, its payload is exactly that message (every length,
// count and bool in range), and its sequence number is newer than the last
// one taken (so a replayed frame is refused). Everything else is counted in
// HostLinkCounters, by kind, and reported in one line; nothing crashes.
// Gaps in the board's sequence numbers are frames lost on the way (counted).
// A Hello starts the board's numbering afresh (the board rebooted). The bytes
// before the first delimiter may be the tail of a frame the board was sending
// when the port was opened: that one is discarded and counted apart
// (joined_mid_frame), not as a bad frame.
//
// Every wait has a time-out (LinkError when it passes): a silent board never
// hangs the tool.
//
// Host only. Not thread-safe.

#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <iosfwd>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel/sim/link_transport.hpp"

namespace ballwheel::sim {

/// What the host counted on the frames it received.
struct HostLinkCounters {
  std::uint64_t rx_bytes = 0;
  std::uint64_t frames_ok = 0;        ///< taken (good in every respect)
  std::uint64_t cobs_errors = 0;      ///< not COBS
  std::uint64_t too_short = 0;        ///< truncated
  std::uint64_t crc_errors = 0;       ///< corrupted
  std::uint64_t oversized = 0;
  std::uint64_t wrong_version = 0;
  std::uint64_t unknown_message = 0;  ///< an id the board does not send
  std::uint64_t malformed = 0;        ///< good frame, payload not its message
  std::uint64_t replayed = 0;         ///< sequence not newer than the last taken
  std::uint64_t lost_frames = 0;      ///< gaps in the board's sequence numbers
  std::uint64_t unmatched = 0;        ///< answers to no request of ours (ignored)
  std::uint64_t joined_mid_frame = 0; ///< 1 when the first bytes were the tail of a frame (joined mid-stream: not an error)

  /// Frames discarded (every kind above but lost_frames, unmatched and joined_mid_frame).
  [[nodiscard]] std::uint64_t bad_frames() const {
    return cobs_errors + too_short + crc_errors + oversized + wrong_version + unknown_message + malformed + replayed;
  }
  /// "bad frames from the board: 0" or "bad frames from the board: 3 (1 corrupted, 2 truncated)", one line.
  [[nodiscard]] std::string line() const;
};

/// A request's answer: the expected message or the board's Nack.
template <class R>
using Answer = std::variant<R, link::Nack>;

class LinkClient {
 public:
  using TelemetryHandler = std::function<void(const link::Telemetry& t, std::uint16_t sequence)>;

  /// reply_timeout: how long any answer may take.
  LinkClient(Transport& transport, std::chrono::milliseconds reply_timeout);

  /// Puts the board's deframer in step (a lone 0x00), asks for Hello (again
  /// every 250 ms: a board that is still starting loses what it is sent) and
  /// continues from the sequence number it names. Throws LinkError if no
  /// Hello comes within the time-out.
  link::Hello connect();

  /// Sends m with the next sequence number; returns that number.
  template <class M>
  std::uint16_t send(const M& m) {
    link::FrameBuffer buf{};
    const std::uint16_t seq = next_sequence_++;
    const std::size_t n = link::encode_frame(m, seq, buf);
    write_bytes(std::span<const std::uint8_t>(buf.data(), n));
    return seq;
  }
  /// Raw bytes (for tests of the board's handling of bad input).
  void write_bytes(std::span<const std::uint8_t> bytes);

  /// Waits for the answer of type R (or a Nack) to request `sequence`, at
  /// most the reply time-out plus `extra` (a request the board takes longer
  /// over: ParamSave, link::kParamSaveMaxMs).
  template <class R>
  Answer<R> await(std::uint16_t sequence, std::chrono::milliseconds extra = std::chrono::milliseconds(0)) {
    const Received f = await_frame(sequence, static_cast<std::uint8_t>(R::kId), reply_timeout_ + extra);
    if (f.id == static_cast<std::uint8_t>(link::MessageId::kNack)) return decode<link::Nack>(f);
    return decode<R>(f);
  }
  /// send(m), then await<R>.
  template <class R, class M>
  Answer<R> request(const M& m) {
    return await<R>(send(m));
  }
  /// The next Hello (asked for with `sequence`, which Hello does not echo).
  link::Hello await_hello();
  /// The parameter list: every ParamInfo, in order, until ParamListEnd.
  std::vector<link::ParamInfo> list_parameters(link::ParamListEnd* end = nullptr);
  link::Counters board_counters();

  /// Reads what has arrived (waiting at most `timeout` for the first byte)
  /// and handles it: telemetry to the handler, answers kept for await().
  void pump(std::chrono::milliseconds timeout);

  void on_telemetry(TelemetryHandler h) { telemetry_ = std::move(h); }
  [[nodiscard]] const HostLinkCounters& counters() const { return counters_; }
  [[nodiscard]] Transport& transport() { return transport_; }
  [[nodiscard]] std::chrono::milliseconds reply_timeout() const { return reply_timeout_; }

 private:
  struct Received {
    std::uint8_t id = 0;
    std::uint16_t sequence = 0;
    std::vector<std::uint8_t> payload;
  };
  template <class M>
  static M decode(const Received& f) {
    M m{};
    const link::FrameView v{link::kProtocolVersion, f.id, f.sequence, f.payload};
    (void)link::decode_payload(v, m);  // checked when it arrived
    return m;
  }
  void take(const link::FrameView& f);
  Received await_frame(std::uint16_t request_sequence, std::uint8_t id, std::chrono::milliseconds timeout);
  Received await_id(std::uint8_t id);

  Transport& transport_;
  std::chrono::milliseconds reply_timeout_;
  link::Deframer deframer_{};
  std::deque<Received> answers_;
  TelemetryHandler telemetry_;
  HostLinkCounters counters_{};
  std::uint16_t next_sequence_ = 1;
  bool have_rx_sequence_ = false;
  bool in_step_ = false;  ///< a delimiter has been seen: frames from here on are whole
  std::uint16_t last_rx_sequence_ = 0;
};

/// One-line texts of the link's enumerations, for messages.
[[nodiscard]] std::string nack_text(const link::Nack& n);
[[nodiscard]] const char* command_name(link::Command c);
[[nodiscard]] const char* command_status_text(std::uint8_t status);
[[nodiscard]] const char* param_source_text(std::uint8_t source);
/// "arm: applied at tick 1234, arm armed" on os: true when the command did what it says
/// (applied, and an arm or start armed the loop).
bool describe(const link::CommandAck& ack, std::ostream& os);
/// Awaits the answer to command request `seq` (a `cmd`) and checks it: an
/// acknowledgement that names another command, or a status or arm result this
/// protocol does not have, throws LinkError (the board breaks the protocol).
[[nodiscard]] Answer<link::CommandAck> command_answer(LinkClient& c, std::uint16_t seq, link::Command cmd);

}  // namespace ballwheel::sim
