// Processor in the loop on the host: the board's side (pil::PilServer, the
// application layer and a ControlLoop on pil::LinkPeripherals), reached over
// an in-process byte link, must give the local loop's DAC codes and telemetry
// tick by tick (both are the same x86 code: any difference is the protocol's),
// trip the same checks at the same tick, and latch its own reasons for link
// faults (14 link_timeout, 15 link_corrupt) with 0 V and the amplifier off.
#include <gtest/gtest.h>

#include <bit>

#include "ballwheel/hal/host/simulated_peripherals.hpp"
#include "ballwheel/link/frame.hpp"
#include "ballwheel/sim/in_process_board.hpp"
#include "ballwheel/sim/pil.hpp"
#include "ballwheel/sim/pil_run.hpp"
#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;
using simtest::kScenarioDir;

struct PilRun {
  sim::RunResult result;
  sim::PilStats stats;
};

/// The scenario with its loop on the in-process board, parameters sent and read back.
PilRun run_pil(const sim::Scenario& s, sim::RemoteLoop* wrap = nullptr, sim::InProcessBoard* board = nullptr) {
  sim::InProcessBoard own;
  sim::InProcessBoard& b = board != nullptr ? *board : own;
  sim::PilClient client(b, sim::PilOptions{});
  (void)client.hello();
  client.set_parameters(sim::board_settings(s));
  PilRun out;
  out.result = sim::simulate(s, {}, wrap != nullptr ? wrap : &client);
  out.stats = client.stats();
  return out;
}

sim::Scenario scenario(const std::string& file, const std::vector<std::string>& sets = {}) {
  return sim::load_scenario(kScenarioDir + "/" + file, sets);
}

/// Every tick row equal: the true state to the bit, the loop's outputs and telemetry.
void expect_same_rows(const sim::RunResult& sil, const sim::RunResult& pil) {
  ASSERT_EQ(sil.rows.size(), pil.rows.size());
  for (std::size_t i = 0; i < sil.rows.size(); ++i) {
    const sim::Row& a = sil.rows[i];
    const sim::Row& b = pil.rows[i];
    ASSERT_EQ(a.dac_code, b.dac_code) << "tick " << a.tick;
    ASSERT_EQ(a.amplifier_on, b.amplifier_on) << "tick " << a.tick;
    ASSERT_EQ(a.mode, b.mode) << "tick " << a.tick;
    ASSERT_EQ(a.fault, b.fault) << "tick " << a.tick;
    ASSERT_EQ(a.law_flags, b.law_flags) << "tick " << a.tick;
    ASSERT_EQ(std::bit_cast<std::uint32_t>(a.commanded_v), std::bit_cast<std::uint32_t>(b.commanded_v)) << a.tick;
    ASSERT_EQ(std::bit_cast<std::uint64_t>(a.law_v), std::bit_cast<std::uint64_t>(b.law_v)) << a.tick;
    ASSERT_EQ(std::bit_cast<std::uint32_t>(a.est_theta1_dot_rad_s), std::bit_cast<std::uint32_t>(b.est_theta1_dot_rad_s));
    ASSERT_EQ(std::bit_cast<std::uint32_t>(a.meas_theta2_rad), std::bit_cast<std::uint32_t>(b.meas_theta2_rad));
    for (std::size_t j = 0; j < 4; ++j) ASSERT_EQ(a.x[j], b.x[j]) << "tick " << a.tick;
  }
}

TEST(PilInProcess, PaperExperimentGivesTheLocalLoopsDacCodesTickByTick) {
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=3"});
  const sim::RunResult sil = sim::simulate(s);
  const PilRun pil = run_pil(s);
  ASSERT_GE(sil.rows.size(), 3000U);
  EXPECT_EQ(pil.result.arm, firmware::ArmResult::kArmed);
  EXPECT_FALSE(pil.result.fault);
  expect_same_rows(sil, pil.result);
  EXPECT_EQ(pil.stats.ticks, sil.rows.size());
  EXPECT_EQ(pil.result.completed_ticks, sil.completed_ticks);
}

TEST(PilInProcess, Fig10NormalForceTripsAtTheSameTick) {
  const sim::Scenario s = scenario("fig10_ball_leaves.toml", {"run.mode=firmware"});
  const sim::RunResult sil = sim::simulate(s);
  ASSERT_TRUE(sil.fault);
  ASSERT_EQ(sil.fault->reason, firmware::FaultReason::kNormalForceLow);
  const PilRun pil = run_pil(s);
  ASSERT_TRUE(pil.result.fault);
  EXPECT_EQ(pil.result.fault->reason, sil.fault->reason);
  EXPECT_EQ(pil.result.fault->tick, sil.fault->tick);
  expect_same_rows(sil, pil.result);
}

TEST(PilInProcess, InjectedSensorFaultsTripAtTheSameTick) {
  for (const std::vector<std::string>& sets :
       {std::vector<std::string>{"run.duration_s=1.5", "faults.encoder_jump_time_s=1.0", "faults.encoder_jump_counts=600"},
        std::vector<std::string>{"run.duration_s=1.5", "faults.adc_stuck_time_s=0.5"},
        std::vector<std::string>{"run.duration_s=1.5", "faults.adc_timeout_time_s=0.7"},
        std::vector<std::string>{"run.duration_s=1.5", "faults.overrun_time_s=0.9"}}) {
    const sim::Scenario s = scenario("paper_experiment.toml", sets);
    const sim::RunResult sil = sim::simulate(s);
    ASSERT_TRUE(sil.fault) << sets[1];
    const PilRun pil = run_pil(s);
    ASSERT_TRUE(pil.result.fault) << sets[1];
    EXPECT_EQ(pil.result.fault->reason, sil.fault->reason) << sets[1];
    EXPECT_EQ(pil.result.fault->tick, sil.fault->tick) << sets[1];
    expect_same_rows(sil, pil.result);
  }
}

/// A link that misbehaves once, at a given tick, between the client and the board.
class FaultyLink final : public sim::RemoteLoop {
 public:
  enum class Kind { kSilence, kCorruptFrame, kLostFrame };
  FaultyLink(sim::PilClient& client, sim::InProcessBoard& board, Kind kind, std::uint32_t at_tick,
             std::uint32_t silence_periods)
      : client_(client), board_(board), kind_(kind), at_(at_tick), silence_(silence_periods) {}
  void start(const link::PilStart& m) override { client_.start(m); }
  link::PilActuator exchange(const link::PilSensor& s) override {
    link::PilSensor out = s;
    if (s.tick == at_) {
      switch (kind_) {
        case Kind::kSilence: board_.advance_periods(silence_); break;
        case Kind::kCorruptFrame: {
          // A frame whose CRC is wrong (one payload byte flipped after encoding).
          link::FrameBuffer f{};
          const std::size_t n = link::encode_frame(s, 0x7000, f);
          f[6] ^= 0x5AU;
          board_.inject_bytes(std::span<const std::uint8_t>(f.data(), n));
          break;
        }
        case Kind::kLostFrame: break;
      }
    }
    if (kind_ == Kind::kLostFrame && s.tick >= at_) out.tick = s.tick + 1U;  // tick at_ never arrives
    return client_.exchange(out);
  }

 private:
  sim::PilClient& client_;
  sim::InProcessBoard& board_;
  Kind kind_;
  std::uint32_t at_;
  std::uint32_t silence_;
};

/// The loop balances, the link fails at tick 800: the board's own reason, 0 V, amplifier off.
void expect_link_fault(FaultyLink::Kind kind, std::uint32_t silence, firmware::FaultReason reason) {
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=1.2"});
  sim::InProcessBoard board;
  sim::PilOptions o{};
  sim::PilClient client(board, o);
  (void)client.hello();
  client.set_parameters(sim::board_settings(s));
  FaultyLink link(client, board, kind, 800, silence);
  const sim::RunResult r = sim::simulate(s, {}, &link);
  ASSERT_TRUE(r.fault);
  EXPECT_EQ(r.fault->reason, reason);
  EXPECT_EQ(r.fault->tick, 800U);  // the tick the fault came before: the loop's first tick after it
  const sim::Row& row = r.rows[800];
  EXPECT_FALSE(row.amplifier_on);
  EXPECT_EQ(row.u_v, 0.0);
  EXPECT_EQ(row.dac_code, hal::kBoard.dac_code_for_voltage(0.0F));
  EXPECT_EQ(row.mode, static_cast<std::uint8_t>(firmware::Mode::kFault));
  EXPECT_EQ(r.rows[799].mode, static_cast<std::uint8_t>(firmware::Mode::kBalancing));
  EXPECT_GT(r.rows.size(), 800U);
  if (kind == FaultyLink::Kind::kSilence) {
    EXPECT_EQ(client.stats().board_timeouts, 1U);
  }
}

TEST(PilInProcess, SilenceLongerThanTheTimeoutLatchesLinkTimeout) {
  expect_link_fault(FaultyLink::Kind::kSilence, sim::PilOptions{}.timeout_ticks + 1U,
                    firmware::FaultReason::kLinkTimeout);
}

TEST(PilInProcess, SilenceUpToTheTimeoutIsNoFault) {
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=1.2"});
  sim::InProcessBoard board;
  sim::PilClient client(board, sim::PilOptions{});
  (void)client.hello();
  client.set_parameters(sim::board_settings(s));
  FaultyLink link(client, board, FaultyLink::Kind::kSilence, 800, sim::PilOptions{}.timeout_ticks);
  const sim::RunResult r = sim::simulate(s, {}, &link);
  EXPECT_FALSE(r.fault);
  EXPECT_EQ(r.rows.size(), 1201U);  // balanced to the end
  EXPECT_EQ(client.stats().board_timeouts, 0U);
}

TEST(PilInProcess, ACorruptFrameLatchesLinkCorrupt) {
  expect_link_fault(FaultyLink::Kind::kCorruptFrame, 0, firmware::FaultReason::kLinkCorrupt);
}

TEST(PilInProcess, ALostFrameLatchesLinkCorrupt) {
  expect_link_fault(FaultyLink::Kind::kLostFrame, 0, firmware::FaultReason::kLinkCorrupt);
}

/// Real-time clock: the board's timer runs the tick on the latest frame. One
/// board period per frame gives the lockstep's rows; periods without a frame are late.
class LateLink final : public sim::RemoteLoop {
 public:
  LateLink(sim::PilClient& client, sim::InProcessBoard& board, std::uint32_t at_tick, std::uint32_t periods)
      : client_(client), board_(board), at_(at_tick), periods_(periods) {}
  void start(const link::PilStart& m) override { client_.start(m); }
  link::PilActuator exchange(const link::PilSensor& s) override {
    if (s.tick == at_) board_.advance_periods(periods_);  // the board's clock runs on without a frame
    return client_.exchange(s);
  }

 private:
  sim::PilClient& client_;
  sim::InProcessBoard& board_;
  std::uint32_t at_;
  std::uint32_t periods_;
};

TEST(PilInProcess, RealTimeClockOnePeriodPerFrameGivesTheLocalLoopsRows) {
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=1"});
  const sim::RunResult sil = sim::simulate(s);
  sim::InProcessBoard board;
  sim::PilOptions o{};
  o.clock = link::PilClock::kRealTime;
  sim::PilClient client(board, o);
  (void)client.hello();
  client.set_parameters(sim::board_settings(s));
  const sim::RunResult pil = sim::simulate(s, {}, &client);
  expect_same_rows(sil, pil);
  EXPECT_EQ(client.stats().late_frames, 0U);
}

TEST(PilInProcess, RealTimeClockCountsTicksThatFoundNoNewFrame) {
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=0.6"});
  sim::InProcessBoard board;
  sim::PilOptions o{};
  o.clock = link::PilClock::kRealTime;
  sim::PilClient client(board, o);
  (void)client.hello();
  client.set_parameters(sim::board_settings(s));
  LateLink late(client, board, 300, 3);
  const sim::RunResult pil = sim::simulate(s, {}, &late);
  EXPECT_EQ(pil.rows.size(), 601U);
  EXPECT_EQ(client.stats().late_frames, 3U);  // three board ticks ran on frame 299
  EXPECT_EQ(client.stats().board_timeouts, 0U);
}

TEST(PilInProcess, ParametersAreReadBackAndABadOneIsRefusedByName) {
  sim::InProcessBoard board;
  sim::PilClient client(board, sim::PilOptions{});
  (void)client.hello();
  firmware::LoopSettings<float> st{};
  st.saturation_v = 12.5F;
  client.set_parameters(st);  // read back bit for bit, or it throws
  st.saturation_v = 1e9F;     // beyond the table's maximum
  try {
    client.set_parameters(st);
    FAIL() << "an out-of-range saturation was accepted";
  } catch (const sim::PilError& e) {
    EXPECT_NE(std::string(e.what()).find("refused"), std::string::npos) << e.what();
  }
}

TEST(PilInProcess, NoSensorFrameWithoutASession) {
  sim::InProcessBoard board;
  sim::PilClient client(board, sim::PilOptions{});
  (void)client.hello();
  link::PilSensor s{};
  EXPECT_THROW((void)client.exchange(s), sim::PilError);
  EXPECT_EQ(board.ticks_run(), 0U);
}

// ---------------------------------------------------------------------------
// Sessions: their end, what the board serves between them

/// One run as `ballwheel-sim run --loop pil` does it: a new host (client) on
/// the running board: Hello, the parameters, the session, its stop.
sim::RunResult run_on(sim::InProcessBoard& board, const sim::Scenario& s, link::PilStopAck* ack = nullptr) {
  sim::PilClient client(board, sim::PilOptions{});
  (void)client.hello();
  client.set_parameters(sim::board_settings(s));
  sim::RunResult r = sim::simulate(s, {}, &client);
  const link::PilStopAck a = client.stop();
  if (ack != nullptr) *ack = a;
  return r;
}

TEST(PilSessions, ThreeRunsInARowOnOneBoardEachGiveTheLocalLoopsRows) {
  // The board keeps running between the runs; each run is a new host, a new
  // session. Each must give the local loop's rows as the first does.
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=0.4"});
  const sim::RunResult sil = sim::simulate(s);
  sim::InProcessBoard board;
  for (int run = 0; run < 3; ++run) {
    SCOPED_TRACE(run);
    link::PilStopAck ack{};
    const sim::RunResult pil = run_on(board, s, &ack);
    expect_same_rows(sil, pil);
    EXPECT_EQ(ack.ended, static_cast<std::uint8_t>(link::PilEnd::kStopped));
    EXPECT_EQ(ack.ticks, sil.rows.size());
  }
  EXPECT_EQ(board.ticks_run(), 3 * sil.rows.size());
}

TEST(PilSessions, RequestsBetweenSessionsAreAnsweredWithoutWaitingForATimerPeriod) {
  // After a session (it ended balancing), a parameter change is applied at
  // once: no period of the board's timer passes before its ack.
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=0.2"});
  sim::InProcessBoard board;
  (void)run_on(board, s);
  ASSERT_EQ(board.telemetry().mode, firmware::Mode::kIdle) << "the stop leaves the loop idle";
  sim::PilClient client(board, sim::PilOptions{});
  (void)client.hello();
  const std::uint64_t periods = board.periods();
  firmware::LoopSettings<float> st = sim::board_settings(s);
  st.saturation_v = 12.5F;
  client.set_parameters(st);  // twelve changes, each acknowledged, then read back
  EXPECT_EQ(board.periods(), periods);
}

TEST(PilSessions, TheTimeOutEndsTheSessionTheBoardServesRequestsAndTheNextRunIsClean) {
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=0.3"});
  const sim::RunResult sil = sim::simulate(s);
  sim::InProcessBoard board;
  {
    sim::PilClient client(board, sim::PilOptions{});
    (void)client.hello();
    client.set_parameters(sim::board_settings(s));
    link::PilStart start{};
    start.flags = link::kPilArm;
    client.start(start);
    for (std::uint32_t k = 0; k < 10; ++k) {
      link::PilSensor f{};
      f.tick = k;
      f.period_count = static_cast<std::uint16_t>(k + 1U);
      f.adc_code = hal::host::SimulatedPeripherals::adc_code_for(hal::kBoard, 0.0);
      (void)client.exchange(f);
    }
    board.advance_periods(sim::PilOptions{}.timeout_ticks + 1U);  // the host falls silent
    const std::optional<link::PilActuator> own = client.await_unsolicited(std::chrono::milliseconds(100));
    ASSERT_TRUE(own);
    EXPECT_EQ(own->telemetry.fault, static_cast<std::uint8_t>(firmware::FaultReason::kLinkTimeout));
    // The session is over: the next sensor frame is refused with its reason.
    sim::PilClient late(board, sim::PilOptions{});
    (void)late.hello();
    link::PilSensor f{};
    f.tick = 10;
    try {
      (void)late.exchange(f);
      ADD_FAILURE() << "a sensor frame after the time-out was taken";
    } catch (const sim::PilError& e) {
      EXPECT_NE(std::string(e.what()).find("reason 18"), std::string::npos) << e.what();
    }
    (void)client.hello();  // on from the sequence number the other host left
    const link::PilStopAck ack = client.stop();
    EXPECT_EQ(ack.ended, static_cast<std::uint8_t>(link::PilEnd::kTimedOut));
    EXPECT_EQ(ack.ticks, 11U);  // ten frames and the board's own tick
  }
  const sim::RunResult pil = run_on(board, s);
  expect_same_rows(sil, pil);
}

TEST(PilSessions, AStopDropsRealTimeFramesNotYetTickedAndTheNextSessionNeverRunsThem) {
  // Real-time frames wait for the board's timer; a stop before it ends the
  // session with them queued: they are dropped, not run as the next
  // session's first ticks (which would be out of sequence: link_corrupt).
  sim::InProcessBoard board;
  sim::PilOptions o{};
  o.clock = link::PilClock::kRealTime;
  sim::PilClient client(board, o);
  (void)client.hello();
  client.start(link::PilStart{});
  link::FrameBuffer buf{};
  std::vector<std::uint8_t> burst;
  for (std::uint32_t k = 0; k < 3; ++k) {
    link::PilSensor f{};
    f.tick = 100 + k;
    const std::size_t n = link::encode_frame(f, static_cast<std::uint16_t>(0x100 + k), buf);
    burst.insert(burst.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
  }
  board.write(burst);  // no period passes: they stay queued
  sim::PilClient host(board, sim::PilOptions{});  // lockstep
  (void)host.hello();
  const link::PilStopAck ack = host.stop();
  EXPECT_EQ(ack.ended, static_cast<std::uint8_t>(link::PilEnd::kStopped));
  EXPECT_EQ(ack.ticks, 0U);
  EXPECT_EQ(board.stale_frames(), 3U);
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=0.2"});
  const sim::RunResult pil = run_on(board, s);
  EXPECT_FALSE(pil.fault) << "the next session ran a stale frame";
  expect_same_rows(sim::simulate(s), pil);
}

TEST(PilSessions, AStopWithoutASessionIsAnsweredAndSaysSo) {
  sim::InProcessBoard board;
  sim::PilClient client(board, sim::PilOptions{});
  (void)client.hello();
  const link::PilStopAck ack = client.stop();
  EXPECT_EQ(ack.ended, static_cast<std::uint8_t>(link::PilEnd::kNoSession));
  EXPECT_EQ(ack.ticks, 0U);
}

/// A byte stream that delivers an extra frame once, after `after` frames from the board.
class InjectingStream final : public sim::ByteStream {
 public:
  InjectingStream(sim::InProcessBoard& board, std::vector<std::uint8_t> frame, std::size_t after)
      : board_(board), frame_(std::move(frame)), after_(after) {}
  void write(std::span<const std::uint8_t> bytes) override { board_.write(bytes); }
  std::size_t read(std::span<std::uint8_t> out, std::chrono::milliseconds timeout) override {
    if (!pending_.empty()) return take(out);
    const std::size_t n = board_.read(out, timeout);
    for (std::size_t i = 0; i < n; ++i) {
      if (out[i] == 0U && ++frames_ == after_) {
        // The frame goes in after this delimiter; what came after it waits.
        pending_.assign(frame_.begin(), frame_.end());
        pending_.insert(pending_.end(), out.begin() + static_cast<std::ptrdiff_t>(i + 1),
                        out.begin() + static_cast<std::ptrdiff_t>(n));
        return i + 1;
      }
    }
    return n;
  }

 private:
  std::size_t take(std::span<std::uint8_t> out) {
    const std::size_t n = std::min(out.size(), pending_.size());
    std::copy_n(pending_.begin(), n, out.begin());
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
    return n;
  }
  sim::InProcessBoard& board_;
  std::vector<std::uint8_t> frame_;
  std::size_t after_;
  std::size_t frames_ = 0;
  std::vector<std::uint8_t> pending_;
};

template <class M>
std::vector<std::uint8_t> frame_of(const M& m, std::uint16_t sequence) {
  link::FrameBuffer buf{};
  const std::size_t n = link::encode_frame(m, sequence, buf);
  return {buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n)};
}

TEST(PilSessions, AHelloDuringARunIsReportedAsTheBoardsReset) {
  // A board announces itself only at boot, with its first sequence number: one
  // in the middle of a run is a reset (a fault, the watchdog), never skipped.
  sim::InProcessBoard board;
  link::Hello boot{};
  InjectingStream stream(board, frame_of(boot, 0), 30);  // among the parameters' answers
  sim::PilClient client(stream, sim::PilOptions{});
  (void)client.hello();
  try {
    client.set_parameters(firmware::LoopSettings<float>{});
    ADD_FAILURE() << "a boot Hello in the middle went unnoticed";
  } catch (const sim::PilError& e) {
    EXPECT_NE(std::string(e.what()).find("the board reset"), std::string::npos) << e.what();
  }
}

TEST(PilSessions, AnAnswerToAnotherRequestIsNotTakenForTheAwaitedOne) {
  // A late ParamSetAck to an earlier request (e.g. one a host gave up on) is
  // skipped: the awaited ack is the one that echoes the request's sequence.
  sim::InProcessBoard board;
  link::ParamSetAck stale{};
  stale.request_sequence = 0x7777;
  stale.count = 4;
  InjectingStream stream(board, frame_of(stale, 0x6000), 1);  // after Hello, before the first ack
  sim::PilClient client(stream, sim::PilOptions{});
  (void)client.hello();
  client.set_parameters(firmware::LoopSettings<float>{});
  EXPECT_GE(client.stats().frames_skipped, 1U);
}

}  // namespace
