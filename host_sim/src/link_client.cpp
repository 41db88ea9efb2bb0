#include "ballwheel/sim/link_client.hpp"

#include <algorithm>
#include <array>
#include <sstream>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/sim/rig/rig_messages.hpp"

namespace ballwheel::sim {

namespace {

using link::MessageId;

/// A Telemetry frame, field by field: exactly its layout, and the
/// enumerations values this host knows.
bool decode_telemetry(const link::FrameView& f, link::Telemetry& t) {
  return link::decode_payload(f, t) && t.mode <= static_cast<std::uint8_t>(firmware::Mode::kFault) &&
         t.arm <= static_cast<std::uint8_t>(firmware::ArmResult::kRefusedClock);
}

/// Whether the payload is exactly a valid message of its (board -> host) id;
/// nullopt: an id the board does not send.
std::optional<bool> payload_valid(const link::FrameView& f) {
  const auto ok = [&f](auto m) { return link::decode_payload(f, m); };
  switch (static_cast<MessageId>(f.message_id)) {
    case MessageId::kHello: return ok(link::Hello{});
    case MessageId::kCommandAck: return ok(link::CommandAck{});
    case MessageId::kTelemetry: {
      link::Telemetry t{};
      return decode_telemetry(f, t);
    }
    case MessageId::kCounters: return ok(link::Counters{});
    case MessageId::kNack: return ok(link::Nack{});
    case MessageId::kLogAck: return ok(link::LogAck{});
    case MessageId::kParamInfo: return ok(link::ParamInfo{});
    case MessageId::kParamSetAck: return ok(link::ParamSetAck{});
    case MessageId::kParamSaveAck: return ok(link::ParamSaveAck{});
    case MessageId::kParamListEnd: return ok(link::ParamListEnd{});
    case MessageId::kRigActionAck: return ok(rig::RigActionAck{});  // the virtual rig's
    default: return std::nullopt;
  }
}

/// The request sequence an answer echoes (its first field, u16 LE), if it has one.
std::optional<std::uint16_t> echoed_sequence(std::uint8_t id, const std::vector<std::uint8_t>& payload) {
  switch (static_cast<MessageId>(id)) {
    case MessageId::kCommandAck:
    case MessageId::kNack:
    case MessageId::kLogAck:
    case MessageId::kParamInfo:
    case MessageId::kParamSetAck:
    case MessageId::kParamSaveAck:
    case MessageId::kParamListEnd:
    case MessageId::kRigActionAck:
      if (payload.size() < 2) return std::nullopt;
      return static_cast<std::uint16_t>(payload[0] | (payload[1] << 8U));
    default: return std::nullopt;
  }
}

const char* nack_reason_text(std::uint8_t reason) {
  switch (static_cast<link::NackReason>(reason)) {
    case link::NackReason::kUnknownMessage: return "unknown message";
    case link::NackReason::kMalformed: return "malformed request";
    case link::NackReason::kWrongVersion: return "wrong protocol version";
    case link::NackReason::kReplayed: return "replayed (sequence number not newer)";
    case link::NackReason::kUnknownCommand: return "unknown command";
    case link::NackReason::kUnknownParameter: return "unknown parameter";
    case link::NackReason::kBelowMinimum: return "below the minimum";
    case link::NackReason::kAboveMaximum: return "above the maximum";
    case link::NackReason::kNotFinite: return "not a finite number";
    case link::NackReason::kNotInteger: return "not a whole number";
    case link::NackReason::kNotASign: return "not -1 or +1";
    case link::NackReason::kUnstableGains: return "unstable gains (K1..K4 fail Routh-Hurwitz)";
    case link::NackReason::kRefusedBalancing: return "refused while balancing (disarm first)";
    case link::NackReason::kFlashError: return "flash error (the previous slot is intact)";
    case link::NackReason::kBadValue: return "bad value";
    case link::NackReason::kUnstableStateFeedback:
      return "unstable state feedback (controller.lqr.k_* do not stabilize the board's model)";
    case link::NackReason::kInfeasibleReference:
      return "infeasible reference (it would exceed the limit given as the bound)";
    case link::NackReason::kNoSession: return "no processor-in-the-loop session (PilStart first)";
  }
  return "unknown reason";
}

}  // namespace

std::string HostLinkCounters::line() const {
  std::ostringstream o;
  o << "bad frames from the board: " << bad_frames();
  const std::array<std::pair<const char*, std::uint64_t>, 8> kinds{{{"corrupted (CRC)", crc_errors},
                                                                    {"truncated", too_short},
                                                                    {"not COBS", cobs_errors},
                                                                    {"oversized", oversized},
                                                                    {"wrong version", wrong_version},
                                                                    {"unknown id", unknown_message},
                                                                    {"malformed", malformed},
                                                                    {"replayed", replayed}}};
  bool first = true;
  for (const auto& [name, n] : kinds) {
    if (n == 0) continue;
    o << (first ? " (" : ", ") << n << ' ' << name;
    first = false;
  }
  if (!first) o << ')';
  o << "; frames lost on the way: " << lost_frames;
  return o.str();
}

LinkClient::LinkClient(Transport& transport, std::chrono::milliseconds reply_timeout)
    : transport_(transport), reply_timeout_(reply_timeout) {}

void LinkClient::write_bytes(std::span<const std::uint8_t> bytes) { transport_.write(bytes, reply_timeout_); }

link::Hello LinkClient::connect() {
  // Bytes sent before the image has enabled USART1 are lost (a board just
  // reset, QEMU during the clock set-up): ask again every 250 ms until a Hello
  // comes (the unsolicited one of a boot counts) or the time-out passes.
  // HelloRequest changes nothing on the board, so a repeat is harmless.
  const auto hello_id = static_cast<std::uint8_t>(MessageId::kHello);
  const auto deadline = std::chrono::steady_clock::now() + reply_timeout_;
  const auto have_hello = [&] {
    return std::any_of(answers_.begin(), answers_.end(), [&](const Received& r) { return r.id == hello_id; });
  };
  while (!have_hello()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) break;
    const std::array<std::uint8_t, 1> sync{0};
    write_bytes(sync);
    (void)send(link::HelloRequest{});
    const auto round_end = std::min(deadline, now + std::chrono::milliseconds(250));
    while (!have_hello() && std::chrono::steady_clock::now() < round_end) {
      pump(std::chrono::duration_cast<std::chrono::milliseconds>(round_end - std::chrono::steady_clock::now()) +
           std::chrono::milliseconds(1));
    }
  }
  if (!have_hello()) {
    throw LinkError(transport_.name() + ": no answer within " + std::to_string(reply_timeout_.count()) +
                    " ms (is the board powered, at this baud, running this protocol?); " + counters_.line() + "; " +
                    std::to_string(counters_.rx_bytes) + " bytes received");
  }
  const link::Hello h = await_hello();
  next_sequence_ = h.next_rx_sequence;
  return h;
}

void LinkClient::take(const link::FrameView& f) {
  if (f.version != link::kProtocolVersion) {
    ++counters_.wrong_version;
    return;
  }
  link::Telemetry telemetry{};
  const bool is_telemetry = f.message_id == static_cast<std::uint8_t>(MessageId::kTelemetry);
  const std::optional<bool> valid = is_telemetry ? std::optional<bool>(decode_telemetry(f, telemetry)) : payload_valid(f);
  if (!valid) {
    ++counters_.unknown_message;
    return;
  }
  if (!*valid) {
    ++counters_.malformed;
    return;
  }
  const bool hello = f.message_id == static_cast<std::uint8_t>(MessageId::kHello);
  if (have_rx_sequence_ && !hello) {
    const auto ahead = static_cast<std::uint16_t>(f.sequence - last_rx_sequence_);
    if (ahead == 0 || ahead >= 0x8000U) {  // not newer (modulo 2^16, within half the range)
      ++counters_.replayed;
      return;
    }
    counters_.lost_frames += ahead - 1U;
  }
  have_rx_sequence_ = true;
  last_rx_sequence_ = f.sequence;
  ++counters_.frames_ok;
  if (is_telemetry) {
    if (telemetry_) telemetry_(telemetry, f.sequence);
    return;
  }
  constexpr std::size_t kMaxKept = 4096;  // answers nobody awaits are not kept for ever
  if (answers_.size() >= kMaxKept) {
    answers_.pop_front();
    ++counters_.unmatched;
  }
  answers_.push_back({f.message_id, f.sequence, {f.payload.begin(), f.payload.end()}});
}

void LinkClient::pump(std::chrono::milliseconds timeout) {
  std::array<std::uint8_t, 4096> buf{};
  const std::size_t n = transport_.read(buf, timeout);
  counters_.rx_bytes += n;
  for (std::size_t i = 0; i < n; ++i) {
    const link::DeframeStatus st = deframer_.push(buf[i]);
    if (st == link::DeframeStatus::kNone) continue;
    if (!in_step_) {
      // The first frame's end. A port opened (or a socket joined) while the
      // board was sending starts inside a frame: what came before the first
      // delimiter is that frame's tail, discarded without calling it an error.
      in_step_ = true;
      if (st != link::DeframeStatus::kFrame) {
        ++counters_.joined_mid_frame;
        continue;
      }
    }
    switch (st) {
      case link::DeframeStatus::kNone: break;
      case link::DeframeStatus::kFrame: take(deframer_.frame()); break;
      case link::DeframeStatus::kCobsError: ++counters_.cobs_errors; break;
      case link::DeframeStatus::kTooShort: ++counters_.too_short; break;
      case link::DeframeStatus::kCrcError: ++counters_.crc_errors; break;
      case link::DeframeStatus::kOversized: ++counters_.oversized; break;
    }
  }
}

LinkClient::Received LinkClient::await_frame(std::uint16_t request_sequence, std::uint8_t id,
                                             std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  const auto nack = static_cast<std::uint8_t>(MessageId::kNack);
  for (;;) {
    for (auto it = answers_.begin(); it != answers_.end(); ++it) {
      if (it->id != id && it->id != nack) continue;
      if (echoed_sequence(it->id, it->payload) != request_sequence) continue;
      Received r = std::move(*it);
      answers_.erase(it);
      return r;
    }
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) {
      throw LinkError(transport_.name() + ": no answer to request " + std::to_string(request_sequence) + " within " +
                      std::to_string(timeout.count()) + " ms (is the board running this protocol?); " +
                      counters_.line());
    }
    pump(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now) + std::chrono::milliseconds(1));
  }
}

LinkClient::Received LinkClient::await_id(std::uint8_t id) {
  const auto deadline = std::chrono::steady_clock::now() + reply_timeout_;
  for (;;) {
    for (auto it = answers_.begin(); it != answers_.end(); ++it) {
      if (it->id != id) continue;
      Received r = std::move(*it);
      answers_.erase(it);
      return r;
    }
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) {
      throw LinkError(transport_.name() + ": no answer within " + std::to_string(reply_timeout_.count()) +
                      " ms (is the board powered, at this baud, running this protocol?); " + counters_.line() +
                      "; " + std::to_string(counters_.rx_bytes) + " bytes received");
    }
    pump(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now) + std::chrono::milliseconds(1));
  }
}

link::Hello LinkClient::await_hello() {
  // An unsolicited Hello (the board's boot) may be waiting: the newest one wins.
  for (;;) {
    const Received r = await_id(static_cast<std::uint8_t>(MessageId::kHello));
    bool newer = false;
    for (const Received& a : answers_) newer = newer || a.id == r.id;
    if (!newer) return decode<link::Hello>(r);
  }
}

std::vector<link::ParamInfo> LinkClient::list_parameters(link::ParamListEnd* end) {
  const std::uint16_t seq = send(link::ParamListRequest{});
  std::vector<link::ParamInfo> rows;
  for (;;) {
    const Received f = [&] {
      // Each row and the end echo seq; take whichever comes first.
      const auto deadline = std::chrono::steady_clock::now() + reply_timeout_;
      for (;;) {
        for (auto it = answers_.begin(); it != answers_.end(); ++it) {
          const bool ours = (it->id == static_cast<std::uint8_t>(MessageId::kParamInfo) ||
                             it->id == static_cast<std::uint8_t>(MessageId::kParamListEnd) ||
                             it->id == static_cast<std::uint8_t>(MessageId::kNack)) &&
                            echoed_sequence(it->id, it->payload) == seq;
          if (!ours) continue;
          Received r = std::move(*it);
          answers_.erase(it);
          return r;
        }
        const auto now = std::chrono::steady_clock::now();
        if (now >= deadline) {
          throw LinkError(transport_.name() + ": the parameter list stopped after " + std::to_string(rows.size()) +
                          " rows (no answer within " + std::to_string(reply_timeout_.count()) + " ms)");
        }
        pump(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now) + std::chrono::milliseconds(1));
      }
    }();
    if (f.id == static_cast<std::uint8_t>(MessageId::kNack)) {
      throw LinkError(transport_.name() + ": the board refused the parameter list: " + nack_text(decode<link::Nack>(f)));
    }
    if (f.id == static_cast<std::uint8_t>(MessageId::kParamListEnd)) {
      const auto e = decode<link::ParamListEnd>(f);
      if (e.count != rows.size()) {
        throw LinkError(transport_.name() + ": the parameter list ended after " + std::to_string(rows.size()) +
                        " rows but says " + std::to_string(e.count));
      }
      if (end != nullptr) *end = e;
      return rows;
    }
    const auto info = decode<link::ParamInfo>(f);
    constexpr std::uint16_t kMaxRows = 1000;  // 22x this table; a list longer than this is not a parameter table
    if (info.count > kMaxRows) {
      throw LinkError(transport_.name() + ": the board's parameter row " + std::to_string(info.index) + " says the list has " +
                      std::to_string(info.count) + " rows, more than the " + std::to_string(kMaxRows) +
                      " a list may have: the board breaks the protocol");
    }
    if (!rows.empty() && info.count != rows.front().count) {
      throw LinkError(transport_.name() + ": the board's parameter row " + std::to_string(info.index) + " says the list has " +
                      std::to_string(info.count) + " rows, row 0 said " + std::to_string(rows.front().count) +
                      ": the board breaks the protocol");
    }
    if (info.index != rows.size() || info.index >= info.count) {
      throw LinkError(transport_.name() + ": parameter row " + std::to_string(info.index) + " of " +
                      std::to_string(info.count) + " arrived where row " + std::to_string(rows.size()) +
                      " was due: the board breaks the protocol");
    }
    rows.push_back(info);
  }
}

link::Counters LinkClient::board_counters() {
  (void)send(link::CountersRequest{});
  return decode<link::Counters>(await_id(static_cast<std::uint8_t>(MessageId::kCounters)));
}

std::string nack_text(const link::Nack& n) {
  std::ostringstream o;
  o << nack_reason_text(n.reason) << " (reason " << static_cast<int>(n.reason) << ")";
  if (n.param_id != 0) {
    const auto* row = firmware::find_parameter<float>(n.param_id);
    o << ", parameter " << (row != nullptr ? std::string(row->name) : "id " + std::to_string(n.param_id));
  }
  const auto kind = static_cast<link::BoundKind>(n.bound_kind);
  if (kind == link::BoundKind::kMinimum || kind == link::BoundKind::kMaximum) {
    o << ", " << (kind == link::BoundKind::kMinimum ? "minimum " : "maximum ") << n.bound;
  }
  return o.str();
}

const char* command_name(link::Command c) {
  switch (c) {
    case link::Command::kArm: return "arm";
    case link::Command::kDisarm: return "disarm";
    case link::Command::kResetFault: return "reset";
    case link::Command::kZeroWheel: return "zero";
    case link::Command::kStartExperiment: return "start";
  }
  return "?";
}

const char* command_status_text(std::uint8_t status) {
  switch (static_cast<link::CommandStatus>(status)) {
    case link::CommandStatus::kApplied: return "applied";
    case link::CommandStatus::kRefusedBalancing: return "refused while balancing";
    case link::CommandStatus::kRefusedSaving: return "refused while the parameters are being saved";
  }
  return "unknown status";
}

const char* param_source_text(std::uint8_t source) {
  switch (static_cast<link::ParamSource>(source)) {
    case link::ParamSource::kDefaults: return "defaults";
    case link::ParamSource::kSlot0: return "flash slot 0";
    case link::ParamSource::kSlot1: return "flash slot 1";
  }
  return "unknown";
}

/// "arm: applied at tick 1234, armed": true when the command did what it says.
bool describe(const link::CommandAck& ack, std::ostream& os) {
  const auto c = static_cast<link::Command>(ack.command);
  os << command_name(c) << ": " << command_status_text(ack.status) << " at tick " << ack.tick;
  bool ok = ack.status == static_cast<std::uint8_t>(link::CommandStatus::kApplied);
  if (c == link::Command::kArm || c == link::Command::kStartExperiment) {
    const auto arm = static_cast<firmware::ArmResult>(ack.arm);
    os << ", arm " << (ack.arm <= static_cast<std::uint8_t>(firmware::ArmResult::kRefusedClock) ? firmware::to_string(arm) : "unknown");
    switch (arm) {
      case firmware::ArmResult::kRefusedFault: os << " (a fault is latched: reset first)"; break;
      case firmware::ArmResult::kRefusedTheta1: os << " (|theta1| outside the arming window, controller.arm_max_abs_theta1_rad)"; break;
      case firmware::ArmResult::kRefusedRate: os << " (|theta1_dot| outside the arming window, controller.arm_max_abs_theta1_dot_rad_s)"; break;
      case firmware::ArmResult::kRefusedSupplyLow: os << " (the supply is below 2.8 V: the PVD's output is set)"; break;
      case firmware::ArmResult::kRefusedClock: os << " (not on the planned clock: see `hello`)"; break;
      default: break;
    }
    ok = ok && arm == firmware::ArmResult::kArmed;
  }
  return ok;
}

/// The answer to command request `seq`, checked: an acknowledgement that
/// names another command, or a status or arm result this protocol does not
/// have, is the board breaking the protocol (a LinkError: exit 1), never
/// printed as if it answered.
Answer<link::CommandAck> command_answer(LinkClient& c, std::uint16_t seq, link::Command cmd) {
  Answer<link::CommandAck> a = c.await<link::CommandAck>(seq);
  const auto* ack = std::get_if<link::CommandAck>(&a);
  if (ack == nullptr) return a;
  std::string wrong;
  if (ack->command != static_cast<std::uint8_t>(cmd)) {
    wrong = "acknowledges command " + std::to_string(ack->command) +
            (ack->command >= 1 && ack->command <= link::kCommandCount
                 ? std::string(" (") + command_name(static_cast<link::Command>(ack->command)) + ")"
                 : std::string());
  } else if (ack->status > static_cast<std::uint8_t>(link::CommandStatus::kRefusedSaving)) {
    wrong = "has status " + std::to_string(ack->status) + ", which this protocol does not have";
  } else if (ack->arm > static_cast<std::uint8_t>(firmware::ArmResult::kRefusedClock)) {
    wrong = "has arm result " + std::to_string(ack->arm) + ", which this protocol does not have";
  }
  if (!wrong.empty()) {
    throw LinkError(c.transport().name() + ": the answer to request " + std::to_string(seq) + " (" +
                                    command_name(cmd) + ") " + wrong + ": the board breaks the protocol");
  }
  return a;
}


}  // namespace ballwheel::sim
