#pragma once
// Processor in the loop, the host's side (docs/pil.md): a RemoteLoop over a
// byte stream to the board image (QEMU's serial chardev over TCP, or a
// board's USART through a serial port). Each tick one PilSensor goes out and
// the PilActuator of that tick comes back; every wait has a time-out.
//
// Every answer is matched to its request (its request_sequence; a
// PilActuator by its sensor tick): a late answer to an earlier request is
// skipped, never taken for the one awaited. A Hello with the board's first
// sequence number while a run waits means the board reset: an error, not a
// frame to skip.
//
// Host only; throws std::runtime_error (PilError) on a time-out, a Nack, a
// closed stream, a board reset or an answer out of sequence, with a message
// that names it.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel/sim/tick_endpoint.hpp"

namespace ballwheel::sim {

class PilError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A control loop that runs elsewhere (processor in the loop): the host's
/// simulated sensors go out as one PilSensor per tick and the loop's
/// PilActuator comes back. Implementations own the transport and its
/// time-outs; each call returns or throws (PilError).
class RemoteLoop {
 public:
  RemoteLoop() = default;
  RemoteLoop(const RemoteLoop&) = delete;
  RemoteLoop& operator=(const RemoteLoop&) = delete;
  virtual ~RemoteLoop() = default;
  /// Before the first tick: a new session (the board builds its loop anew),
  /// with the wheel's reference and the arm request the local loop gets
  /// before its first tick.
  virtual void start(const link::PilStart& start) = 0;
  /// One tick: the sensors of tick s.tick out, the loop's answer back.
  virtual link::PilActuator exchange(const link::PilSensor& s) = 0;
};

/// A byte stream to the board (the transports: TCP, a serial port, or an
/// in-process board in the tests).
class ByteStream {
 public:
  ByteStream() = default;
  ByteStream(const ByteStream&) = delete;
  ByteStream& operator=(const ByteStream&) = delete;
  virtual ~ByteStream() = default;
  /// Sends all of bytes (may block until the OS took them). Throws on failure.
  virtual void write(std::span<const std::uint8_t> bytes) = 0;
  /// Up to out.size() received bytes, waiting at most `timeout` for the first;
  /// 0 on time-out. Throws when the stream is closed or fails.
  virtual std::size_t read(std::span<std::uint8_t> out, std::chrono::milliseconds timeout) = 0;
};

struct PilOptions {
  link::PilClock clock = link::PilClock::kLockstep;
  /// The board's link time-out [board periods]: kLinkTimeout after this many
  /// without a sensor frame. Lockstep default 500 (0.5 s of the board's
  /// clock: a loaded host may pause); docs/pil.md.
  std::uint16_t timeout_ticks = 500;
  /// The host's wait for one answer [ms] before it gives up (the board's
  /// time-out is the board's; this one is the host's).
  std::chrono::milliseconds answer_timeout{2000};
};

/// What the host counted over a run.
struct PilStats {
  std::uint64_t ticks = 0;
  std::uint64_t bytes_sent = 0;
  std::uint64_t bytes_received = 0;
  std::uint64_t frames_skipped = 0;  ///< board frames that were not the awaited answer (telemetry, ...)
  std::uint16_t late_frames = 0;     ///< the board's count (real-time clock)
  std::uint64_t board_timeouts = 0;  ///< ticks the board ran on its own (its link time-out, kPilUnsolicited)
  /// Ticks after the board's link time-out had ended its session: each got
  /// the board's last answer (0 V, amplifier off, link_timeout) again.
  std::uint64_t ticks_after_timeout = 0;
  double wait_s = 0.0;               ///< wall time spent waiting for answers
  /// The board's own cost figures from its answers (0 where it does not
  /// measure them) [its core cycles]: the tick interrupt's per answered tick
  /// (telemetry.tick_cycles), and thread mode's frame work (frame_cycles).
  std::uint64_t tick_cycles_sum = 0;
  std::uint32_t tick_cycles_max = 0;
  std::uint64_t tick_cycles_count = 0;
  std::uint64_t frame_cycles_sum = 0;
  std::uint32_t frame_cycles_max = 0;
  std::uint64_t frame_cycles_count = 0;
};

class PilClient final : public RemoteLoop {
 public:
  PilClient(ByteStream& stream, const PilOptions& options);

  /// HelloRequest -> Hello (the board's sequence number is taken from it).
  link::Hello hello();
  /// Sets every parameter of the table to s's value (ParamSet, four at a
  /// time in table order; K1..K4 together), then reads each back (ParamGet)
  /// and throws PilError naming the first that differs bit for bit.
  void set_parameters(const firmware::LoopSettings<float>& s);

  // RemoteLoop
  void start(const link::PilStart& start) override;
  /// One tick. After the board's link time-out ended the session (its
  /// unsolicited answer, then Nack kNoSession), the board's outputs stay at
  /// that answer's (0 V, amplifier off, link_timeout latched): it is returned
  /// for this tick and the next (stats().ticks_after_timeout).
  link::PilActuator exchange(const link::PilSensor& s) override;
  /// Ends the session (PilStop) once every answer is in; the board's ack.
  link::PilStopAck stop();

  /// Waits up to `timeout` for a tick the board ran on its own (its link
  /// time-out, kPilUnsolicited) while the host sends nothing; nullopt if none came.
  std::optional<link::PilActuator> await_unsolicited(std::chrono::milliseconds timeout);

  [[nodiscard]] const PilStats& stats() const { return stats_; }
  [[nodiscard]] const PilOptions& options() const { return options_; }

 private:
  template <class M>
  void send(const M& m);
  /// The next frame from the board, or nullopt after `timeout`.
  std::optional<link::FrameView> next_frame(std::chrono::milliseconds timeout);
  /// Waits for a message of type M (skipping others; a Nack to `sequence` throws).
  template <class M>
  M await(std::uint16_t sequence, const char* what);

  ByteStream& stream_;
  PilOptions options_;
  PilStats stats_{};
  std::uint16_t tx_sequence_ = 1;
  link::Deframer deframer_{};
  std::vector<std::uint8_t> rx_;
  std::size_t rx_pos_ = 0;
  link::FrameBuffer frame_{};
  std::vector<std::uint8_t> payload_;  ///< the latest frame's payload (next_frame's view points here)
  bool seen_hello_ = false;            ///< a Hello arrived: a later one with sequence 0 is a reset
  std::optional<link::PilActuator> timed_out_;  ///< the board's unsolicited answer at its link time-out
  bool session_over_ = false;          ///< the board ended the session at that time-out
};

}  // namespace ballwheel::sim
