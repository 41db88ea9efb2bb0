#include "ballwheel/pil/pil_server.hpp"

#include "ballwheel/firmware/parameters.hpp"

namespace ballwheel::pil {

namespace fw = ballwheel::firmware;

namespace {

/// The frame's payload as M; false (and the frame counted and refused as
/// malformed) if it is not exactly an M.
template <class M>
bool decode_or_refuse(app::Application& app, const link::FrameView& f, M& m) {
  if (link::decode_payload(f, m)) return true;
  app.count_malformed();
  app.refuse(f, link::NackReason::kMalformed);
  return false;
}

}  // namespace

void LinkPeripherals::load(const link::PilSensor& s, std::uint16_t period_count) {
  in_ = s;
  period_count_ = period_count;
  period_reads_ = 0;
  index_pending_ = (s.flags & link::kPilIndexEdge) != 0U;
  dac_code_ = 0;
  enabled_ = false;
  completed_ = false;
}

bool LinkPeripherals::encoder_index(std::uint16_t& count) {
  if (!index_pending_) return false;
  index_pending_ = false;
  count = in_.index_count;
  return true;
}

std::uint16_t LinkPeripherals::tick_period_count() {
  const bool late = (in_.flags & link::kPilOverrun) != 0U && period_reads_ > 0U;
  if (period_reads_ < 0xFFU) ++period_reads_;
  return late ? static_cast<std::uint16_t>(period_count_ + 1U) : period_count_;
}

PilServer::PilServer(std::optional<fw::ControlLoop>& loop, LinkPeripherals& hw, app::Application& app)
    : loop_(loop), hw_(hw), app_(app) {}

// ------------------------------------------------------------- thread mode

bool PilServer::in_session() const {
  // start_pending_ first: apply_start() stores running_ before it clears
  // start_pending_, and the tick runs to its end before thread mode goes on,
  // so a false here means the start was applied (or never asked for).
  if (start_requested_ || start_pending_.load(std::memory_order_acquire)) return true;
  return open_ && running_.load(std::memory_order_acquire) == session_;
}

bool PilServer::take_tick_request() {
  if (tick_requested_.exchange(false, std::memory_order_acq_rel)) return true;
  if (start_pending_.load(std::memory_order_acquire) || stop_pending_.load(std::memory_order_acquire)) return true;
  // Lockstep frames: one tick per entry, so the next entry for those still waiting.
  if (lockstep_ && !sensors_.empty() && in_session()) return true;
  // No tick is due (between sessions, or a lockstep host that sends no
  // frame): the requests are applied now, not at a timer period.
  return app_.requests_waiting() && (!in_session() || lockstep_);
}

bool PilServer::idle() const {
  // take_tick_request()'s conditions, without taking the request.
  if (tick_requested_.load(std::memory_order_acquire) || start_pending_.load(std::memory_order_acquire) ||
      stop_pending_.load(std::memory_order_acquire)) {
    return false;
  }
  if (lockstep_ && !sensors_.empty() && in_session()) return false;
  if (app_.requests_waiting() && (!in_session() || lockstep_)) return false;
  // poll()'s.
  return !start_requested_ && !ack_pending_ && !have_answer_ && answers_.empty() && !stop_ack_pending_;
}

bool PilServer::handle(const link::FrameView& f) {
  switch (static_cast<link::MessageId>(f.message_id)) {
    case link::MessageId::kPilSensor: return handle_sensor(f);
    case link::MessageId::kPilStart: return handle_start(f);
    case link::MessageId::kPilStop: return handle_stop(f);
    default: break;
  }
  app_.refuse(f, link::NackReason::kUnknownMessage);
  return true;
}

bool PilServer::handle_sensor(const link::FrameView& f) {
  link::PilSensor s{};
  if (!decode_or_refuse(app_, f, s)) {
    if (in_session()) corrupt_.store(true, std::memory_order_release);  // a lost frame of the session
    return true;
  }
  if (!in_session()) {
    app_.refuse(f, link::NackReason::kNoSession);  // PilStart first (again, after a stop or the time-out)
    return true;
  }
  if (!sensors_.push(Queued{s, session_})) return false;  // the tick is behind: the bytes wait in the port
  ++frames_in_;
  if (lockstep_) tick_requested_.store(true, std::memory_order_release);
  return true;
}

bool PilServer::handle_start(const link::FrameView& f) {
  link::PilStart m{};
  if (!decode_or_refuse(app_, f, m)) return true;
  if (m.clock > static_cast<std::uint8_t>(link::PilClock::kRealTime) || m.timeout_ticks == 0U ||
      m.timeout_ticks > link::kMaxPilTimeoutTicks || (m.flags & ~0x03U) != 0U) {
    app_.refuse(f, link::NackReason::kBadValue);
    return true;
  }
  if (balancing_.load(std::memory_order_relaxed)) {
    app_.refuse(f, link::NackReason::kRefusedBalancing);
    return true;
  }
  // The previous start, stop and answers first; a parameter change the
  // application has in progress too (the new loop is built from its result).
  if (start_requested_ || start_pending_.load(std::memory_order_acquire) ||
      stop_pending_.load(std::memory_order_acquire) || ack_pending_ || stop_ack_pending_ || have_answer_ ||
      !answers_.empty() || app_.requests_in_flight()) {
    return false;
  }
  if (running_.load(std::memory_order_acquire) != 0U) {
    // A session still runs (not balancing): it ends first, without an ack.
    open_ = false;
    stop_pending_.store(true, std::memory_order_release);
    return false;
  }
  // No session runs and no start is pending: the tick does not read these.
  // poll() prepares the new loop and the hash (handle() makes no call that
  // could reach an indirect one: the image's stack bound stays computable).
  start_ = m;
  session_ = static_cast<std::uint8_t>(session_ == 0xFFU ? 1U : session_ + 1U);
  start_session_ = session_;
  lockstep_ = m.clock == static_cast<std::uint8_t>(link::PilClock::kLockstep);
  ack_.request_sequence = f.sequence;
  ack_.clock = m.clock;
  ack_.timeout_ticks = m.timeout_ticks;
  ack_pending_ = true;  // poll() adds the hash of the parameters the new loop runs with
  corrupt_.store(false, std::memory_order_relaxed);
  open_ = true;
  // Its sensor frames may follow at once (queued with its number); poll()
  // publishes the start, and the tick applies it before the first of them.
  start_requested_ = true;
  return true;
}

bool PilServer::handle_stop(const link::FrameView& f) {
  link::PilStop m{};
  if (!decode_or_refuse(app_, f, m)) return true;
  if (start_requested_ || start_pending_.load(std::memory_order_acquire) ||
      stop_pending_.load(std::memory_order_acquire) || stop_ack_pending_) {
    return false;
  }
  stop_ack_ = link::PilStopAck{};
  stop_ack_.request_sequence = f.sequence;
  stop_ack_pending_ = true;
  const bool ended_before = session_ == 0U || reported_ == session_;  // none, or its end already acknowledged
  reported_ = session_;
  stop_from_tick_ = in_session();
  open_ = false;
  if (stop_from_tick_) {
    stop_pending_.store(true, std::memory_order_release);  // the tick ends it, after the frames before this one
  } else if (ended_before) {
    stop_ack_.ended = static_cast<std::uint8_t>(link::PilEnd::kNoSession);
  } else {
    stop_ack_.ended = last_end_.load(std::memory_order_acquire);  // its time-out ended it
    stop_ack_.ticks = session_ticks_.load(std::memory_order_relaxed);
  }
  return true;
}

void PilServer::corrupt_frame() {
  if (in_session()) corrupt_.store(true, std::memory_order_release);
}

void PilServer::poll() {
  if (start_requested_) {
    // The new session's loop, prepared here (the filter design, ~1 KB of
    // stack) so that the tick only copies it in.
    prepared_ = fw::prepare(app_.loop_config());
    ack_.param_set_hash = fw::parameter_set_hash(app_.settings());
    start_requested_ = false;
    start_pending_.store(true, std::memory_order_release);
  }
  if (ack_pending_) {
    if (!app_.send(ack_)) return;
    ack_pending_ = false;
  }
  // Seen before the answers are drained: the tick queued every answer of the
  // session before it cleared stop_pending_, so the ack goes out after them.
  const bool stop_applied = stop_ack_pending_ && !stop_pending_.load(std::memory_order_acquire);
  for (;;) {
    if (!have_answer_ && !answers_.pop(answer_)) break;
    have_answer_ = true;
    if (!app_.send(answer_)) return;  // the rest when the port has room
    have_answer_ = false;
    ++answers_out_;
  }
  if (stop_applied) {
    if (stop_from_tick_) {
      // kStopped, or kTimedOut if the time-out came first.
      stop_ack_.ended = last_end_.load(std::memory_order_acquire);
      stop_ack_.ticks = session_ticks_.load(std::memory_order_relaxed);
      stop_from_tick_ = false;
    }
    if (!app_.send(stop_ack_)) return;
    stop_ack_pending_ = false;
  }
}

// ----------------------------------------------------------- tick interrupt

bool PilServer::pop_current(link::PilSensor& s) {
  const std::uint8_t current = running_.load(std::memory_order_relaxed);
  Queued q{};
  while (sensors_.pop(q)) {
    if (q.session == current) {
      s = q.sensor;
      return true;
    }
    stale_.fetch_add(1U, std::memory_order_relaxed);  // a frame of an ended session: never run
  }
  return false;
}

void PilServer::apply_start() {
  // The loop anew from the configuration thread mode prepared (tick 0,
  // estimators empty, idle): a copy, no filter design here.
  loop_.emplace(hw_, prepared_);
  const link::PilStart& m = start_;
  if ((m.flags & link::kPilWheelReference) != 0U) {
    (void)loop_->set_wheel_reference(m.reference_count, m.reference_theta2_rad);
  }
  if ((m.flags & link::kPilArm) != 0U) loop_->arm();
  clock_ = static_cast<link::PilClock>(m.clock);
  timeout_ticks_ = m.timeout_ticks;
  silent_periods_ = 0;
  have_frame_ = false;
  latest_ = link::PilSensor{};
  expected_tick_ = 0;
  late_.store(0, std::memory_order_relaxed);
  session_ticks_.store(0, std::memory_order_relaxed);
  balancing_.store(false, std::memory_order_relaxed);
  app_.loop_replaced();
  running_.store(start_session_, std::memory_order_release);  // before start_pending_ (in_session())
  start_pending_.store(false, std::memory_order_release);
}

void PilServer::end_session(link::PilEnd how) {
  // Its frames not yet ticked (real time; lockstep after a time-out) go with
  // it: no other session's can be queued while this one runs.
  link::PilSensor dropped{};
  while (pop_current(dropped)) stale_.fetch_add(1U, std::memory_order_relaxed);
  // Idle again, as a start leaves the loop, so that the application serves
  // parameter changes between sessions.
  loop_.emplace(hw_, prepared_);
  balancing_.store(false, std::memory_order_relaxed);
  app_.loop_replaced();
  last_end_.store(static_cast<std::uint8_t>(how), std::memory_order_relaxed);
  running_.store(0, std::memory_order_release);
}

void PilServer::run_tick(const link::PilSensor& s, bool new_frame, bool unsolicited) {
  app_.tick_begin();
  const std::uint32_t entry = cycles_.now != nullptr ? cycles_.now() : 0U;
  if (new_frame) {
    if (s.tick != expected_tick_) loop_->report_fault(fw::FaultReason::kLinkCorrupt);  // lost or repeated
    expected_tick_ = s.tick + 1U;
  }
  if (corrupt_.exchange(false, std::memory_order_acq_rel)) loop_->report_fault(fw::FaultReason::kLinkCorrupt);
  if (unsolicited) loop_->report_fault(fw::FaultReason::kLinkTimeout);
  const std::uint16_t period = clock_ == link::PilClock::kRealTime ? board_periods_ : s.period_count;
  hw_.load(s, period);
  loop_->tick();
  app_.tick_end(0U);
  const fw::Telemetry& t = loop_->telemetry();
  balancing_.store(t.mode == fw::Mode::kBalancing, std::memory_order_relaxed);
  link::PilActuator a{};
  a.dac_code = hw_.dac_code();
  a.amplifier_enabled = hw_.amplifier_enabled();
  a.sensor_tick = s.tick;
  a.flags = static_cast<std::uint8_t>((hw_.completed() ? link::kPilTickCompleted : 0U) |
                                      (unsolicited ? link::kPilUnsolicited : 0U));
  const std::uint32_t late = late_.load(std::memory_order_relaxed);
  a.late_frames = late > 0xFFFFU ? std::uint16_t{0xFFFF} : static_cast<std::uint16_t>(late);
  a.frame_cycles = frame_cycles_.load(std::memory_order_relaxed);
  const std::uint32_t spent = cycles_.since != nullptr ? cycles_.since(entry) : 0U;
  a.telemetry = app::to_wire(t, spent);
  tick_cycles_total_.store(tick_cycles_total_.load(std::memory_order_relaxed) + spent, std::memory_order_relaxed);
  if (!answers_.push(a)) dropped_.fetch_add(1U, std::memory_order_relaxed);
  ticks_.fetch_add(1U, std::memory_order_relaxed);
  session_ticks_.store(session_ticks_.load(std::memory_order_relaxed) + 1U, std::memory_order_relaxed);
}

void PilServer::run_pending() {
  if (start_pending_.load(std::memory_order_acquire)) apply_start();
  const bool running = running_.load(std::memory_order_relaxed) != 0U;
  if (running && clock_ == link::PilClock::kLockstep) {
    link::PilSensor s{};
    if (pop_current(s)) {
      silent_periods_ = 0;
      have_frame_ = true;
      latest_ = s;
      run_tick(s, true, false);  // more waiting: take_tick_request() says so
      return;
    }
  }
  if (running && stop_pending_.load(std::memory_order_acquire)) {
    // Lockstep: every frame before the stop has run (none left above). Real
    // time: the frames not yet ticked are dropped with the session.
    end_session(link::PilEnd::kStopped);
  }
  // (A stop that finds no session: its time-out ended it meanwhile.)
  stop_pending_.store(false, std::memory_order_release);
  // No tick of the loop in this entry: the application's requests now.
  if (running_.load(std::memory_order_relaxed) == 0U || clock_ == link::PilClock::kLockstep) app_.apply_requests();
}

void PilServer::timer_period() {
  board_periods_ = static_cast<std::uint16_t>(board_periods_ + 1U);
  if (start_pending_.load(std::memory_order_acquire)) apply_start();
  if (running_.load(std::memory_order_relaxed) == 0U) return;
  if (clock_ == link::PilClock::kRealTime) {
    // The latest frame wins; the ones before it were late for their ticks.
    bool fresh = false;
    link::PilSensor s{};
    while (pop_current(s)) {
      if (fresh) late_.fetch_add(1U, std::memory_order_relaxed);
      if (s.tick != expected_tick_) loop_->report_fault(fw::FaultReason::kLinkCorrupt);
      expected_tick_ = s.tick + 1U;
      latest_ = s;
      fresh = true;
    }
    if (fresh) {
      have_frame_ = true;
      silent_periods_ = 0;
    } else if (have_frame_) {
      late_.fetch_add(1U, std::memory_order_relaxed);  // this tick runs on the previous frame
    }
    if (have_frame_) {
      ++silent_periods_;
      const bool timeout = silent_periods_ > timeout_ticks_;
      run_tick(latest_, false, timeout);
      if (timeout) end_session(link::PilEnd::kTimedOut);
    }
    return;
  }
  // Lockstep: the time-out only (counted from the session's start: a host
  // that never sends times out too); the ticks come with the frames.
  if (++silent_periods_ > timeout_ticks_) {
    run_tick(latest_, false, true);  // 0 V written and reported now, not at the next frame
    end_session(link::PilEnd::kTimedOut);
  }
}

}  // namespace ballwheel::pil
