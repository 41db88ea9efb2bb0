#include "ballwheel/pil/pil_server.hpp"

#include "ballwheel/firmware/parameters.hpp"

namespace ballwheel::pil {

namespace fw = ballwheel::firmware;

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

bool PilServer::take_tick_request() {
  // Lockstep only: with the real-time clock TIM2's update runs the tick.
  const bool lockstep = lockstep_.load(std::memory_order_acquire);
  return tick_requested_.exchange(false, std::memory_order_acq_rel) || (lockstep && !sensors_.empty());
}

bool PilServer::handle(const link::FrameView& f) {
  switch (static_cast<link::MessageId>(f.message_id)) {
    case link::MessageId::kPilSensor: {
      link::PilSensor s{};
      if (!link::decode_payload(f, s)) {
        app_.count_malformed();
        if (active_.load(std::memory_order_relaxed)) corrupt_.store(true, std::memory_order_release);
        app_.refuse(f, link::NackReason::kMalformed);
        return true;
      }
      if (!active_.load(std::memory_order_acquire) && !start_pending_.load(std::memory_order_acquire)) {
        app_.refuse(f, link::NackReason::kBadValue);  // no session: PilStart first
        return true;
      }
      if (!sensors_.push(s)) return false;  // the tick is behind: the bytes wait in the port
      ++frames_in_;
      // Lockstep (or a start not yet applied, which is lockstep until then): a tick for it.
      if (start_pending_.load(std::memory_order_acquire) ? start_.clock == static_cast<std::uint8_t>(link::PilClock::kLockstep)
                                                           : lockstep_.load(std::memory_order_acquire)) {
        tick_requested_.store(true, std::memory_order_release);
      }
      return true;
    }
    case link::MessageId::kPilStart: {
      link::PilStart m{};
      if (!link::decode_payload(f, m)) {
        app_.count_malformed();
        app_.refuse(f, link::NackReason::kMalformed);
        return true;
      }
      if (m.clock > static_cast<std::uint8_t>(link::PilClock::kRealTime) || m.timeout_ticks == 0U ||
          m.timeout_ticks > link::kMaxPilTimeoutTicks || (m.flags & ~0x03U) != 0U) {
        app_.refuse(f, link::NackReason::kBadValue);
        return true;
      }
      if (balancing_.load(std::memory_order_relaxed) || loop_->mode() == fw::Mode::kBalancing) {
        app_.refuse(f, link::NackReason::kRefusedBalancing);
        return true;
      }
      if (start_pending_.load(std::memory_order_acquire) || ack_pending_) return false;  // the previous one first
      ack_.request_sequence = f.sequence;
      ack_.clock = m.clock;
      ack_.timeout_ticks = m.timeout_ticks;
      ack_pending_ = true;  // poll() adds the parameters' hash and sends it
      // A new session: its sensor frames may follow at once; the tick
      // applies the start before the first of them.
      start_ = m;
      corrupt_.store(false, std::memory_order_relaxed);
      start_pending_.store(true, std::memory_order_release);
      return true;
    }
    default: break;
  }
  app_.refuse(f, link::NackReason::kUnknownMessage);
  return true;
}

void PilServer::corrupt_frame() {
  if (active_.load(std::memory_order_relaxed)) corrupt_.store(true, std::memory_order_release);
}

void PilServer::poll() {
  if (ack_pending_) {
    ack_.param_set_hash = fw::parameter_set_hash(app_.settings());
    if (!app_.send(ack_)) return;
    ack_pending_ = false;
  }
  for (;;) {
    if (!have_answer_ && !answers_.pop(answer_)) return;
    have_answer_ = true;
    if (!app_.send(answer_)) return;  // the rest when the port has room
    have_answer_ = false;
    ++answers_out_;
  }
}

void PilServer::apply_start() {
  // Tick context, while no tick of the loop runs: the loop anew from the
  // parameters in use, as at boot (tick 0, estimators empty, idle).
  const fw::LoopConfig cfg = loop_->config();
  loop_.emplace(hw_, cfg);
  const link::PilStart& m = start_;
  if ((m.flags & link::kPilWheelReference) != 0U) {
    (void)loop_->set_wheel_reference(m.reference_count, m.reference_theta2_rad);
  }
  if ((m.flags & link::kPilArm) != 0U) loop_->arm();
  clock_ = static_cast<link::PilClock>(m.clock);
  lockstep_.store(clock_ == link::PilClock::kLockstep, std::memory_order_release);
  timeout_ticks_ = m.timeout_ticks;
  silent_periods_ = 0;
  timed_out_ = false;
  have_frame_ = false;
  expected_tick_ = 0;
  frame_since_period_ = false;
  late_.store(0, std::memory_order_relaxed);
  start_pending_.store(false, std::memory_order_release);
  active_.store(true, std::memory_order_release);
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
}

void PilServer::run_pending() {
  if (start_pending_.load(std::memory_order_acquire)) apply_start();
  if (!active_.load(std::memory_order_relaxed) || clock_ != link::PilClock::kLockstep) return;
  link::PilSensor s{};
  if (!sensors_.pop(s)) return;
  silent_periods_ = 0;
  timed_out_ = false;
  have_frame_ = true;
  latest_ = s;
  run_tick(s, true, false);  // more waiting: take_tick_request() says so
}

void PilServer::timer_period() {
  board_periods_ = static_cast<std::uint16_t>(board_periods_ + 1U);
  if (start_pending_.load(std::memory_order_acquire)) apply_start();
  if (!active_.load(std::memory_order_relaxed)) {
    // No session: the application's queued requests (a parameter change, a
    // command) still reach the loop, whose tick does not run.
    app_.tick_begin();
    app_.tick_end(0U);
    return;
  }
  if (clock_ == link::PilClock::kRealTime) {
    // The latest frame wins; the ones before it were late for their ticks.
    bool fresh = false;
    link::PilSensor s{};
    while (sensors_.pop(s)) {
      if (fresh) late_.fetch_add(1U, std::memory_order_relaxed);
      if (s.tick != expected_tick_) loop_->report_fault(fw::FaultReason::kLinkCorrupt);
      expected_tick_ = s.tick + 1U;
      latest_ = s;
      fresh = true;
    }
    if (fresh) {
      have_frame_ = true;
      silent_periods_ = 0;
      timed_out_ = false;
    } else if (have_frame_) {
      late_.fetch_add(1U, std::memory_order_relaxed);  // this tick runs on the previous frame
    }
    if (have_frame_) {
      ++silent_periods_;
      const bool timeout = !timed_out_ && silent_periods_ > timeout_ticks_;
      if (timeout) timed_out_ = true;
      run_tick(latest_, false, timeout);
    }
    return;
  }
  // Lockstep: the time-out only (counted from the session's start: a host
  // that never sends times out too); the ticks come with the frames.
  if (++silent_periods_ > timeout_ticks_ && !timed_out_) {
    timed_out_ = true;
    run_tick(latest_, false, true);  // 0 V written and reported now, not at the next frame
  }
}

}  // namespace ballwheel::pil
