#include "ballwheel/app/application.hpp"

#include <cmath>
#include <span>

namespace ballwheel::app {

namespace fw = ballwheel::firmware;
using link::CommandStatus;
using link::MessageId;
using link::NackReason;

namespace {

constexpr std::size_t kTelemetryFrameBytes = link::frame_size(link::max_payload_size<link::Telemetry>());
static_assert(kTelemetryFrameBytes == 60, "docs/link.md states the telemetry frame's size");
constexpr std::uint32_t kMaxReadsPerPoll = 4;

constexpr bool names_fit() {
  for (const fw::ParamRow<float>& row : fw::kParameterTable<float>) {
    if (std::string_view(row.name).size() > link::kMaxNameLength) return false;
    if (std::string_view(row.unit).size() > link::kMaxUnitLength) return false;
  }
  return true;
}
static_assert(names_fit(), "every parameter's name and unit fit ParamInfo");

static_assert(static_cast<int>(fw::ParamOrigin::kDefaults) == static_cast<int>(link::ParamSource::kDefaults) &&
              static_cast<int>(fw::ParamOrigin::kSlot0) == static_cast<int>(link::ParamSource::kSlot0) &&
              static_cast<int>(fw::ParamOrigin::kSlot1) == static_cast<int>(link::ParamSource::kSlot1));

constexpr std::uint8_t u8(MessageId id) { return static_cast<std::uint8_t>(id); }

/// Requests the tick applies and answers (in order, after those before them).
constexpr bool answered_by_tick(std::uint8_t id) {
  return id == u8(MessageId::kCommand) || id == u8(MessageId::kLogControl) || id == u8(MessageId::kParamSet) ||
         id == u8(MessageId::kParamSave) || id == u8(MessageId::kParamDefaults);
}
constexpr std::uint8_t u8(CommandStatus s) { return static_cast<std::uint8_t>(s); }
constexpr std::uint8_t u8(link::Command c) { return static_cast<std::uint8_t>(c); }

/// Whether sequence number s comes after last (modulo 2^16, within half the range).
constexpr bool newer(std::uint16_t s, std::uint16_t last) {
  const auto d = static_cast<std::uint16_t>(s - last);
  return d != 0U && d < 0x8000U;
}

NackReason reason_for(fw::ParamError e) {
  switch (e) {
    case fw::ParamError::kNone: break;
    case fw::ParamError::kNotFinite: return NackReason::kNotFinite;
    case fw::ParamError::kBelowMinimum: return NackReason::kBelowMinimum;
    case fw::ParamError::kAboveMaximum: return NackReason::kAboveMaximum;
    case fw::ParamError::kNotInteger: return NackReason::kNotInteger;
    case fw::ParamError::kNotASign: return NackReason::kNotASign;
    case fw::ParamError::kUnstableGains: return NackReason::kUnstableGains;
    case fw::ParamError::kUnstableStateFeedback: return NackReason::kUnstableStateFeedback;
    case fw::ParamError::kInfeasibleReference: return NackReason::kInfeasibleReference;
  }
  return NackReason::kBadValue;
}

const fw::ParamRow<float>* find(const link::ParamSelector& which) {
  if (which.id != 0U) return fw::find_parameter<float>(which.id);
  return fw::find_parameter<float>(which.name.view());
}

}  // namespace

fw::LoopConfig loop_config_for(const fw::LoopSettings<float>& s, const hal::BoardDescription& board,
                               ConfigAdjust adjust) {
  fw::LoopConfig cfg = fw::make_loop_config(s, board);
  if (adjust != nullptr) adjust(cfg);
  return cfg;
}

link::Telemetry to_wire(const fw::Telemetry& t, std::uint32_t tick_cycles) {
  link::Telemetry m{};
  m.tick = t.tick;
  m.mode = static_cast<std::uint8_t>(t.mode);
  m.fault = static_cast<std::uint8_t>(t.fault);
  m.arm = static_cast<std::uint8_t>(t.arm);
  m.law_flags = t.law_flags;
  m.encoder_count = t.encoder_count;
  m.adc_code = t.adc_code;
  m.theta1_rad = t.theta1_rad;
  m.theta2_rad = t.theta2_rad;
  m.theta1_dot_rad_s = t.theta1_dot_rad_s;
  m.theta2_dot_rad_s = t.theta2_dot_rad_s;
  m.normal_force_n = t.normal_force_n;
  m.normal_force_check_n = t.normal_force_check_n;
  m.law_v = t.law_v;
  m.commanded_v = t.commanded_v;
  m.dac_code = t.dac_code;
  m.skipped_periods = t.skipped_periods;
  m.tick_cycles = tick_cycles;
  return m;
}

Application::Application(fw::ControlLoop& loop, hal::SerialPort& port, fw::ParameterStore* store,
                         const hal::BoardDescription& board, const BootInfo& boot, const ImageInfo& image,
                         ConfigAdjust adjust)
    : loop_(loop),
      port_(port),
      store_(store),
      board_(board),
      boot_(boot),
      image_(image),
      adjust_(adjust),
      settings_(boot.parameters.settings) {
  tick_.store(loop.telemetry().tick, std::memory_order_relaxed);
  mode_.store(static_cast<std::uint8_t>(loop.mode()), std::memory_order_relaxed);
}

// ------------------------------------------------------------ tick interrupt

void Application::tick_begin() {
  for (std::uint32_t n = 0; n < kMaxRequestsPerTick; ++n) {
    TickRequest q{};
    if (!requests_.pop(q)) break;
    TickResult r{};
    r.kind = q.kind;
    r.command = q.command;
    r.status = u8(CommandStatus::kApplied);
    r.arg = q.arg;
    r.sequence = q.sequence;
    r.tick = loop_.telemetry().tick + 1U;  // the tick about to run
    bool hold = false;
    switch (q.kind) {
      case RequestKind::kCommand:
        switch (static_cast<link::Command>(q.command)) {
          case link::Command::kArm:
            if (save_lock_) {
              r.status = u8(CommandStatus::kRefusedSaving);
            } else {
              loop_.arm();
              hold = true;
            }
            break;
          case link::Command::kDisarm: loop_.disarm(); break;
          case link::Command::kResetFault: loop_.reset_fault(); break;
          case link::Command::kZeroWheel:
            if (!loop_.zero_wheel()) r.status = u8(CommandStatus::kRefusedBalancing);
            break;
          case link::Command::kStartExperiment:
            if (save_lock_) {
              r.status = u8(CommandStatus::kRefusedSaving);
            } else if (!loop_.zero_wheel()) {
              r.status = u8(CommandStatus::kRefusedBalancing);
            } else {
              loop_.arm();
              tick_decimation_ = q.arg == 0U ? std::uint16_t{1} : q.arg;
              tick_phase_ = 0;
              decimation_.store(tick_decimation_, std::memory_order_relaxed);
              hold = true;
            }
            break;
        }
        commands_applied_.store(commands_applied_.load(std::memory_order_relaxed) + 1U, std::memory_order_relaxed);
        break;
      case RequestKind::kLog:
        tick_decimation_ = q.arg;
        tick_phase_ = 0;
        decimation_.store(q.arg, std::memory_order_relaxed);
        break;
      case RequestKind::kReconfigure:
        if (!loop_.reconfigure(staged_)) r.status = u8(CommandStatus::kRefusedBalancing);
        break;
      case RequestKind::kSaveLock:
        if (loop_.mode() == fw::Mode::kBalancing) {
          r.status = u8(CommandStatus::kRefusedBalancing);
        } else {
          save_lock_ = true;
        }
        break;
      case RequestKind::kSaveUnlock: save_lock_ = false; break;
    }
    if (hold) {  // the batch ends here: the ack carries this tick's arm result
      held_ = r;
      holding_ = true;
      break;
    }
    // Never full: thread mode keeps requests in flight below the results' capacity.
    (void)results_.push(r);
  }
}

void Application::release_held() {
  if (!holding_) return;
  held_.arm = static_cast<std::uint8_t>(loop_.telemetry().arm);
  (void)results_.push(held_);
  holding_ = false;
}

void Application::apply_requests() {
  // tick_begin() stops at an arm; what follows it waits for the next call.
  tick_begin();
  release_held();
  loop_replaced();
}

void Application::loop_replaced() {
  const fw::Telemetry& t = loop_.telemetry();
  mode_.store(static_cast<std::uint8_t>(t.mode), std::memory_order_relaxed);
  tick_.store(t.tick, std::memory_order_relaxed);
}

void Application::tick_end(std::uint32_t tick_cycles) {
  const fw::Telemetry& t = loop_.telemetry();
  release_held();
  mode_.store(static_cast<std::uint8_t>(t.mode), std::memory_order_relaxed);
  tick_.store(t.tick, std::memory_order_relaxed);
  if (tick_decimation_ == 0U) return;
  if (tick_phase_ == 0U) {
    Sample s{};
    s.telemetry = t;
    s.tick_cycles = tick_cycles;
    if (!telemetry_.push(s)) {
      telemetry_dropped_.store(telemetry_dropped_.load(std::memory_order_relaxed) + 1U, std::memory_order_relaxed);
    }
  }
  if (++tick_phase_ >= tick_decimation_) tick_phase_ = 0;
}

// ------------------------------------------------------------- thread mode

void Application::announce() { hello_queued_ = true; }

link::Counters Application::counters() const {
  link::Counters c = counters_;
  c.rx_overruns = port_.rx_overruns();
  c.commands_applied = commands_applied_.load(std::memory_order_relaxed);
  c.telemetry_dropped = telemetry_dropped_.load(std::memory_order_relaxed);
  c.tick_isr_max_cycles = tick_isr_max_.load(std::memory_order_relaxed);
  c.uart_isr_max_cycles = port_.interrupt_max_cycles();
  return c;
}

bool Application::send_reply() {
  if (reply_size_ == 0) return true;
  if (port_.write_space() < reply_size_) return false;
  (void)port_.write(std::span<const std::uint8_t>(reply_.data(), reply_size_));
  ++counters_.tx_frames;
  reply_size_ = 0;
  return true;
}

template <class M>
void Application::reply(const M& m) {
  reply_size_ = link::encode_frame(m, tx_sequence_, reply_);
  if (reply_size_ != 0) ++tx_sequence_;
}

void Application::nack(const link::FrameView& f, NackReason reason, std::uint16_t param_id, link::BoundKind kind,
                       float bound) {
  link::Nack n{};
  n.request_sequence = f.sequence;
  n.request_id = f.message_id;
  n.reason = static_cast<std::uint8_t>(reason);
  n.param_id = param_id;
  n.bound_kind = static_cast<std::uint8_t>(kind);
  n.bound = bound;
  ++counters_.nacks;
  reply(n);
}

void Application::param_nack(const link::FrameView& f, const fw::ParamCheck<float>& c) {
  const link::BoundKind kind = c.error == fw::ParamError::kBelowMinimum   ? link::BoundKind::kMinimum
                               : c.error == fw::ParamError::kAboveMaximum ? link::BoundKind::kMaximum
                                                                          : link::BoundKind::kNone;
  nack(f, reason_for(c.error), c.id, kind, c.bound);
}

void Application::poll() {
  if (!send_reply()) return;
  TickResult r{};
  while (results_.pop(r)) {
    --in_flight_;
    handle_result(r);
    if (!send_reply()) return;
  }
  if (hello_queued_) {
    hello_queued_ = false;
    reply(hello());
    if (!send_reply()) return;
  }
  Sample s{};
  while (port_.write_space() >= kTelemetryFrameBytes && telemetry_.pop(s)) {
    const std::size_t n = link::encode_frame(to_wire(s.telemetry, s.tick_cycles), tx_sequence_++, frame_);
    (void)port_.write(std::span<const std::uint8_t>(frame_.data(), n));
    ++counters_.tx_frames;
  }
  while (listing_) {
    if (list_index_ < fw::kParamCount) {
      reply(info(list_index_++));
    } else {
      link::ParamListEnd end{};
      end.request_sequence = list_sequence_;
      end.count = static_cast<std::uint16_t>(fw::kParamCount);
      end.param_set_hash = fw::parameter_set_hash(settings_);
      reply(end);
      listing_ = false;
    }
    if (!send_reply()) return;
  }
  std::uint32_t reads = 0;
  for (;;) {
    if (frame_waiting_) {
      if (!handle(deframer_.frame())) return;  // retried at the next poll
      frame_waiting_ = false;
      if (!send_reply() || listing_) return;
    }
    if (rx_pos_ == rx_size_) {
      if (reads++ == kMaxReadsPerPoll) return;
      rx_size_ = port_.read(rx_);
      rx_pos_ = 0;
      counters_.rx_bytes += static_cast<std::uint32_t>(rx_size_);
      if (rx_size_ == 0) return;
    }
    const link::DeframeStatus status = deframer_.push(rx_[rx_pos_++]);
    switch (status) {
      case link::DeframeStatus::kNone: break;
      case link::DeframeStatus::kFrame: frame_waiting_ = true; break;
      case link::DeframeStatus::kCobsError: ++counters_.cobs_errors; break;
      case link::DeframeStatus::kTooShort: ++counters_.too_short; break;
      case link::DeframeStatus::kCrcError: ++counters_.crc_errors; break;
      case link::DeframeStatus::kOversized: ++counters_.oversized; break;
    }
    if (extension_ != nullptr && (status == link::DeframeStatus::kCobsError ||
                                  status == link::DeframeStatus::kTooShort ||
                                  status == link::DeframeStatus::kCrcError ||
                                  status == link::DeframeStatus::kOversized)) {
      extension_->corrupt_frame();
    }
  }
}

bool Application::handle(const link::FrameView& f) {
  if (f.version != link::kProtocolVersion) {
    ++counters_.wrong_version;
    nack(f, NackReason::kWrongVersion);
    return true;
  }
  const bool hello_request = f.message_id == u8(MessageId::kHelloRequest);
  if (!hello_request && have_rx_sequence_ && !newer(f.sequence, last_rx_sequence_)) {
    ++counters_.replayed;
    nack(f, NackReason::kReplayed);
    return true;
  }
  bool taken = true;
  const bool pil = f.message_id >= 0x20U && f.message_id <= 0x2FU;  // the processor-in-the-loop ids
  // Answers come in the order of their requests: one answered here waits
  // while the tick has not yet answered the requests before it.
  if (!pil && in_flight_ != 0U && !answered_by_tick(f.message_id)) return false;
  if (pil && extension_ != nullptr) {
    taken = extension_->handle(f);
  } else {
    switch (static_cast<MessageId>(f.message_id)) {
      case MessageId::kHelloRequest: {
        link::HelloRequest m{};
        if (link::decode_payload(f, m)) {
          reply(hello());
        } else {
          ++counters_.malformed;
          nack(f, NackReason::kMalformed);
        }
        break;
      }
      case MessageId::kCommand: taken = handle_command(f); break;
      case MessageId::kLogControl: taken = handle_log(f); break;
      case MessageId::kCountersRequest: {
        link::CountersRequest m{};
        if (link::decode_payload(f, m)) {
          reply(counters());
        } else {
          ++counters_.malformed;
          nack(f, NackReason::kMalformed);
        }
        break;
      }
      case MessageId::kParamList: {
        link::ParamListRequest m{};
        if (link::decode_payload(f, m)) {
          listing_ = true;
          list_index_ = 0;
          list_sequence_ = f.sequence;
        } else {
          ++counters_.malformed;
          nack(f, NackReason::kMalformed);
        }
        break;
      }
      case MessageId::kParamGet: handle_get(f); break;
      case MessageId::kParamSet: taken = handle_set(f); break;
      case MessageId::kParamSave: taken = handle_save(f); break;
      case MessageId::kParamDefaults: taken = handle_defaults(f); break;
      default:
        ++counters_.unknown_message;
        nack(f, NackReason::kUnknownMessage);
        break;
    }
  }
  if (!taken) return false;
  ++counters_.frames_ok;
  if (!hello_request) {
    have_rx_sequence_ = true;
    last_rx_sequence_ = f.sequence;
  }
  return true;
}

bool Application::push_request(const TickRequest& r) {
  if (tick_busy() || !requests_.push(r)) return false;
  ++in_flight_;
  return true;
}

bool Application::handle_command(const link::FrameView& f) {
  link::CommandRequest c{};
  if (!link::decode_payload(f, c)) {
    ++counters_.malformed;
    nack(f, NackReason::kMalformed);
    return true;
  }
  if (c.command < 1U || c.command > link::kCommandCount) {
    nack(f, NackReason::kUnknownCommand);
    return true;
  }
  if (c.command == u8(link::Command::kStartExperiment) && c.arg > link::kMaxDecimation) {
    nack(f, NackReason::kBadValue, 0, link::BoundKind::kMaximum, static_cast<float>(link::kMaxDecimation));
    return true;
  }
  TickRequest q{};
  q.kind = RequestKind::kCommand;
  q.command = c.command;
  q.arg = c.arg;
  q.sequence = f.sequence;
  if (!push_request(q)) return false;
  ++counters_.commands_received;
  return true;
}

bool Application::handle_log(const link::FrameView& f) {
  link::LogControl c{};
  if (!link::decode_payload(f, c)) {
    ++counters_.malformed;
    nack(f, NackReason::kMalformed);
    return true;
  }
  if (c.decimation > link::kMaxDecimation) {
    nack(f, NackReason::kBadValue, 0, link::BoundKind::kMaximum, static_cast<float>(link::kMaxDecimation));
    return true;
  }
  TickRequest q{};
  q.kind = RequestKind::kLog;
  q.arg = c.decimation;
  q.sequence = f.sequence;
  return push_request(q);
}

link::ParamInfo Application::info(std::size_t index) const {
  const auto& table = fw::kParameterTable<float>;
  const fw::ParamRow<float>& row = table[index];
  link::ParamInfo m{};
  m.request_sequence = list_sequence_;
  m.index = static_cast<std::uint16_t>(index);
  m.count = static_cast<std::uint16_t>(fw::kParamCount);
  m.id = row.id;
  m.type = static_cast<std::uint8_t>(row.type);
  m.value = row.get(settings_);
  m.minimum = row.minimum;
  m.maximum = row.maximum;
  m.default_value = row.default_value();
  m.name.assign(row.name);
  m.unit.assign(row.unit);
  return m;
}

void Application::handle_get(const link::FrameView& f) {
  link::ParamGetRequest g{};
  if (!link::decode_payload(f, g)) {
    ++counters_.malformed;
    nack(f, NackReason::kMalformed);
    return;
  }
  const fw::ParamRow<float>* row = find(g.which);
  if (row == nullptr) {
    nack(f, NackReason::kUnknownParameter, g.which.id);
    return;
  }
  const auto& table = fw::kParameterTable<float>;
  link::ParamInfo m = info(static_cast<std::size_t>(row - table.data()));
  m.request_sequence = f.sequence;
  reply(m);
}

bool Application::stage(const fw::LoopSettings<float>& candidate, const link::FrameView& f, std::uint8_t count) {
  if (tick_busy()) return false;
  staged_ = fw::prepare(loop_config_for(candidate, board_, adjust_));
  TickRequest q{};
  q.kind = RequestKind::kReconfigure;
  q.sequence = f.sequence;
  if (!push_request(q)) return false;
  candidate_ = candidate;
  candidate_count_ = count;
  pending_ = Pending::kReconfigure;
  pending_sequence_ = f.sequence;
  pending_request_id_ = f.message_id;
  return true;
}

bool Application::handle_set(const link::FrameView& f) {
  if (pending_ != Pending::kNone || tick_busy()) return false;  // one change at a time
  link::ParamSetRequest m{};
  if (!link::decode_payload(f, m) || m.values.size == 0U) {
    ++counters_.malformed;
    nack(f, NackReason::kMalformed);
    return true;
  }
  if (mode_.load(std::memory_order_relaxed) == static_cast<std::uint8_t>(fw::Mode::kBalancing)) {
    nack(f, NackReason::kRefusedBalancing);
    return true;
  }
  fw::LoopSettings<float> candidate = settings_;
  for (std::size_t i = 0; i < m.values.size; ++i) {
    const link::ParamAssignment& a = m.values.items[i];
    const fw::ParamRow<float>* row = find(a.which);
    if (row == nullptr) {
      nack(f, NackReason::kUnknownParameter, a.which.id);
      return true;
    }
    const fw::ParamCheck<float> c = fw::check_value(*row, a.value);
    if (!c.ok()) {
      param_nack(f, c);
      return true;
    }
    row->set(candidate, a.value);
  }
  const fw::ParamCheck<float> c = fw::validate(candidate);
  if (!c.ok()) {
    param_nack(f, c);
    return true;
  }
  return stage(candidate, f, m.values.size);
}

bool Application::handle_defaults(const link::FrameView& f) {
  if (pending_ != Pending::kNone || tick_busy()) return false;
  link::ParamDefaultsRequest m{};
  if (!link::decode_payload(f, m)) {
    ++counters_.malformed;
    nack(f, NackReason::kMalformed);
    return true;
  }
  if (mode_.load(std::memory_order_relaxed) == static_cast<std::uint8_t>(fw::Mode::kBalancing)) {
    nack(f, NackReason::kRefusedBalancing);
    return true;
  }
  return stage(fw::LoopSettings<float>{}, f, static_cast<std::uint8_t>(fw::kParamCount));
}

bool Application::handle_save(const link::FrameView& f) {
  if (pending_ != Pending::kNone || tick_busy()) return false;
  link::ParamSaveRequest m{};
  if (!link::decode_payload(f, m)) {
    ++counters_.malformed;
    nack(f, NackReason::kMalformed);
    return true;
  }
  if (store_ == nullptr) {
    nack(f, NackReason::kFlashError);
    return true;
  }
  if (mode_.load(std::memory_order_relaxed) == static_cast<std::uint8_t>(fw::Mode::kBalancing)) {
    nack(f, NackReason::kRefusedBalancing);
    return true;
  }
  // The tick decides, in order with the commands before it, whether the loop
  // is idle, and then refuses arming until the save has ended.
  TickRequest q{};
  q.kind = RequestKind::kSaveLock;
  q.sequence = f.sequence;
  if (!push_request(q)) return false;
  pending_ = Pending::kSaveLock;
  pending_sequence_ = f.sequence;
  pending_request_id_ = f.message_id;
  return true;
}

void Application::handle_result(const TickResult& r) {
  link::FrameView request{};
  request.version = link::kProtocolVersion;
  request.sequence = r.sequence;
  switch (r.kind) {
    case RequestKind::kCommand: {
      link::CommandAck a{};
      a.request_sequence = r.sequence;
      a.command = r.command;
      a.status = r.status;
      a.tick = r.tick;
      a.arm = r.arm;
      reply(a);
      break;
    }
    case RequestKind::kLog: {
      link::LogAck a{};
      a.request_sequence = r.sequence;
      a.decimation = r.arg;
      a.tick = r.tick;
      reply(a);
      break;
    }
    case RequestKind::kReconfigure: {
      pending_ = Pending::kNone;
      request.message_id = pending_request_id_;
      if (r.status != u8(CommandStatus::kApplied)) {
        nack(request, NackReason::kRefusedBalancing);
        break;
      }
      settings_ = candidate_;
      link::ParamSetAck a{};
      a.request_sequence = r.sequence;
      a.count = candidate_count_;
      a.tick = r.tick;
      a.param_set_hash = fw::parameter_set_hash(settings_);
      reply(a);
      break;
    }
    case RequestKind::kSaveLock: {
      pending_ = Pending::kNone;
      request.message_id = pending_request_id_;
      if (r.status != u8(CommandStatus::kApplied)) {
        nack(request, NackReason::kRefusedBalancing);
        break;
      }
      const fw::SaveResult saved = store_->save(settings_);
      TickRequest unlock{};
      unlock.kind = RequestKind::kSaveUnlock;
      (void)push_request(unlock);  // room: the lock's result was just taken
      if (!saved.ok) {
        nack(request, NackReason::kFlashError);
        break;
      }
      boot_.parameters.origin = saved.slot == 0U ? fw::ParamOrigin::kSlot0 : fw::ParamOrigin::kSlot1;
      boot_.parameters.generation = saved.generation;
      boot_.parameters.settings = settings_;
      link::ParamSaveAck a{};
      a.request_sequence = r.sequence;
      a.slot = saved.slot;
      a.generation = saved.generation;
      a.param_set_hash = fw::parameter_set_hash(settings_);
      reply(a);
      break;
    }
    case RequestKind::kSaveUnlock: break;
  }
}

link::Hello Application::hello() const {
  link::Hello h{};
  h.image_name.assign(image_.image_name);
  h.git_hash.assign(image_.git_hash);
  h.build_type.assign(image_.build_type);
  h.reset_cause.assign(boot_.reset_cause);
  h.tick_period_us = static_cast<std::uint32_t>(std::lround(board_.tick_period_s * 1e6F));
  h.uptime_ticks = tick_.load(std::memory_order_relaxed);
  h.next_rx_sequence = have_rx_sequence_ ? static_cast<std::uint16_t>(last_rx_sequence_ + 1U) : std::uint16_t{0};
  h.param_count = static_cast<std::uint16_t>(fw::kParamCount);
  h.param_set_hash = fw::parameter_set_hash(settings_);
  h.param_source = static_cast<std::uint8_t>(boot_.parameters.origin);
  h.param_generation = boot_.parameters.generation;
  h.param_load_detail = static_cast<std::uint8_t>(boot_.parameters.detail);
  h.log_decimation = decimation_.load(std::memory_order_relaxed);
  h.last_fault = boot_.last_fault;
  h.clock_source = static_cast<std::uint8_t>(boot_.board.clock_source);
  h.core_clock_hz = boot_.board.core_clock_hz;
  h.tick_rate_millihz = boot_.board.tick_rate_millihz;
  h.uart_baud = boot_.board.uart_baud;
  h.board_flags = boot_.board.flags;
  return h;
}

}  // namespace ballwheel::app
