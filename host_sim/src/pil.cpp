#include "ballwheel/sim/pil.hpp"

#include <algorithm>
#include <bit>
#include <cstring>
#include <type_traits>

namespace ballwheel::sim {

namespace fw = ballwheel::firmware;

namespace {

using Clock = std::chrono::steady_clock;

std::string nack_text(const link::Nack& n) {
  return "Nack reason " + std::to_string(n.reason) + " (request id " + std::to_string(n.request_id) +
         ", parameter " + std::to_string(n.param_id) + ", bound " + std::to_string(n.bound) + ")";
}

}  // namespace

PilClient::PilClient(ByteStream& stream, const PilOptions& options)
    : stream_(stream), options_(options), rx_(512) {
  rx_.resize(0);
}

template <class M>
void PilClient::send(const M& m) {
  const std::size_t n = link::encode_frame(m, tx_sequence_++, frame_);
  if (n == 0) throw PilError("PIL: a message does not fit a frame");
  stream_.write(std::span<const std::uint8_t>(frame_.data(), n));
  stats_.bytes_sent += n;
}

std::optional<link::FrameView> PilClient::next_frame(std::chrono::milliseconds timeout) {
  const Clock::time_point deadline = Clock::now() + timeout;
  for (;;) {
    while (rx_pos_ < rx_.size()) {
      if (deframer_.push(rx_[rx_pos_++]) == link::DeframeStatus::kFrame) {
        const link::FrameView& f = deframer_.frame();
        payload_.assign(f.payload.begin(), f.payload.end());
        link::FrameView v = f;
        v.payload = std::span<const std::uint8_t>(payload_.data(), payload_.size());
        return v;
      }
    }
    const Clock::time_point now = Clock::now();
    if (now >= deadline) return std::nullopt;
    rx_.resize(4096);
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now) +
                      std::chrono::milliseconds(1);
    const std::size_t n = stream_.read(std::span<std::uint8_t>(rx_.data(), rx_.size()), left);
    rx_.resize(n);
    rx_pos_ = 0;
    stats_.bytes_received += n;
  }
}

namespace {

/// Whether n is the board's Nack kNoSession to `sequence` (a sensor frame
/// after its session ended).
bool no_session_nack(const link::Nack& n, std::uint16_t sequence) {
  return n.request_sequence == sequence && n.reason == static_cast<std::uint8_t>(link::NackReason::kNoSession);
}

}  // namespace

template <class M>
M PilClient::await(std::uint16_t sequence, const char* what) {
  const Clock::time_point t0 = Clock::now();
  const Clock::time_point deadline = t0 + options_.answer_timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    const std::optional<link::FrameView> f =
        left.count() > 0 ? next_frame(left) : std::optional<link::FrameView>{};
    if (!f) {
      throw PilError(std::string("PIL: no ") + what + " from the board within " +
                     std::to_string(options_.answer_timeout.count()) + " ms");
    }
    if (f->version != link::kProtocolVersion) {
      throw PilError("PIL: the board speaks protocol version " + std::to_string(f->version) + ", this tool " +
                     std::to_string(link::kProtocolVersion));
    }
    const bool hello = f->message_id == static_cast<std::uint8_t>(link::MessageId::kHello);
    if (hello && f->sequence == 0U && seen_hello_) {
      // A board announces itself with its first frame at boot only.
      throw PilError(std::string("PIL: the board reset (its boot Hello came while waiting for the ") + what + ")");
    }
    if (hello) seen_hello_ = true;
    if (f->message_id == static_cast<std::uint8_t>(link::MessageId::kNack)) {
      link::Nack n{};
      if (link::decode_payload(*f, n) && n.request_sequence == sequence) {
        if constexpr (std::is_same_v<M, link::PilActuator>) {
          if (no_session_nack(n, sequence) && timed_out_) {
            session_over_ = true;
            return *timed_out_;  // the caller repeats the board's last answer
          }
        }
        throw PilError(std::string("PIL: the board refused the ") + what + ": " + nack_text(n));
      }
      ++stats_.frames_skipped;
      continue;
    }
    if (f->message_id == static_cast<std::uint8_t>(M::kId)) {
      M m{};
      if (!link::decode_payload(*f, m)) throw PilError(std::string("PIL: a malformed ") + what);
      if constexpr (requires { m.request_sequence; }) {
        if (m.request_sequence != sequence) {  // a late answer to an earlier request
          ++stats_.frames_skipped;
          continue;
        }
      }
      stats_.wait_s += std::chrono::duration<double>(Clock::now() - t0).count();
      return m;
    }
    ++stats_.frames_skipped;  // telemetry, a Hello asked for earlier, ...
  }
}

link::Hello PilClient::hello() {
  const std::uint16_t seq = tx_sequence_;
  send(link::HelloRequest{});
  const link::Hello h = await<link::Hello>(seq, "Hello");
  tx_sequence_ = h.next_rx_sequence;
  return h;
}

void PilClient::set_parameters(const fw::LoopSettings<float>& s) {
  const auto& table = fw::kParameterTable<float>;
  for (std::size_t i = 0; i < table.size(); i += 4) {
    link::ParamSetRequest req{};
    for (std::size_t j = i; j < table.size() && j < i + 4; ++j) {
      link::ParamAssignment a{};
      a.which.id = table[j].id;
      a.value = table[j].get(s);
      (void)req.values.push_back(a);
    }
    const std::uint16_t seq = tx_sequence_;
    send(req);
    (void)await<link::ParamSetAck>(seq, "parameter change");
  }
  for (const fw::ParamRow<float>& row : table) {
    link::ParamGetRequest req{};
    req.which.id = row.id;
    const std::uint16_t seq = tx_sequence_;
    send(req);
    const link::ParamInfo info = await<link::ParamInfo>(seq, "parameter read-back");
    const float want = row.get(s);
    if (info.id != row.id || std::bit_cast<std::uint32_t>(info.value) != std::bit_cast<std::uint32_t>(want)) {
      throw PilError(std::string("PIL: parameter ") + row.name + " reads back as " + std::to_string(info.value) +
                     ", sent " + std::to_string(want));
    }
  }
}

void PilClient::start(const link::PilStart& start) {
  link::PilStart m = start;
  m.clock = static_cast<std::uint8_t>(options_.clock);
  m.timeout_ticks = options_.timeout_ticks;
  session_over_ = false;
  timed_out_.reset();
  const std::uint16_t seq = tx_sequence_;
  send(m);
  const link::PilStartAck ack = await<link::PilStartAck>(seq, "PilStart acknowledgement");
  if (ack.clock != m.clock || ack.timeout_ticks != m.timeout_ticks) {
    throw PilError("PIL: the board acknowledged another session than asked for");
  }
}

link::PilActuator PilClient::exchange(const link::PilSensor& s) {
  if (session_over_) {
    // The board's time-out ended the session: its outputs stay at its last answer.
    link::PilActuator a = *timed_out_;
    a.sensor_tick = s.tick;
    ++stats_.ticks_after_timeout;
    return a;
  }
  const std::uint16_t seq = tx_sequence_;
  send(s);
  for (;;) {
    link::PilActuator a = await<link::PilActuator>(seq, "actuator frame");
    if (session_over_) {
      a.sensor_tick = s.tick;
      ++stats_.ticks_after_timeout;
      return a;
    }
    if (a.sensor_tick == s.tick && (a.flags & link::kPilUnsolicited) == 0U) {
      ++stats_.ticks;
      stats_.late_frames = a.late_frames;
      if (a.telemetry.tick_cycles != 0U) {
        stats_.tick_cycles_sum += a.telemetry.tick_cycles;
        stats_.tick_cycles_max = std::max(stats_.tick_cycles_max, a.telemetry.tick_cycles);
        ++stats_.tick_cycles_count;
      }
      if (a.frame_cycles != 0U) {
        stats_.frame_cycles_sum += a.frame_cycles;
        stats_.frame_cycles_max = std::max(stats_.frame_cycles_max, a.frame_cycles);
        ++stats_.frame_cycles_count;
      }
      return a;
    }
    if ((a.flags & link::kPilUnsolicited) != 0U) {
      // The board ran a tick on its own clock: its link time-out (0 V, the
      // fault latched), which ended the session. Counted; the answer to
      // this frame is its Nack kNoSession, and this tick gets these outputs.
      ++stats_.board_timeouts;
      a.flags = static_cast<std::uint8_t>(a.flags & ~link::kPilUnsolicited);
      timed_out_ = a;
      continue;
    }
    ++stats_.frames_skipped;  // an answer to an earlier tick (real-time clock)
  }
}

link::PilStopAck PilClient::stop() {
  const std::uint16_t seq = tx_sequence_;
  send(link::PilStop{});
  const link::PilStopAck ack = await<link::PilStopAck>(seq, "PilStop acknowledgement");
  session_over_ = false;
  timed_out_.reset();
  return ack;
}

std::optional<link::PilActuator> PilClient::await_unsolicited(std::chrono::milliseconds timeout) {
  const Clock::time_point deadline = Clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) return std::nullopt;
    const std::optional<link::FrameView> f = next_frame(left);
    if (!f) return std::nullopt;
    link::PilActuator a{};
    if (f->message_id == static_cast<std::uint8_t>(link::MessageId::kPilActuator) && link::decode_payload(*f, a) &&
        (a.flags & link::kPilUnsolicited) != 0U) {
      ++stats_.board_timeouts;
      timed_out_ = a;
      timed_out_->flags = static_cast<std::uint8_t>(a.flags & ~link::kPilUnsolicited);
      return a;
    }
    ++stats_.frames_skipped;
  }
}

}  // namespace ballwheel::sim
