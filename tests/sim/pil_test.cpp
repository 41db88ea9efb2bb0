// Processor in the loop on the host: the board's side (pil::PilServer, the
// application layer and a ControlLoop on pil::LinkPeripherals), reached over
// an in-process byte link, must give the local loop's DAC codes and telemetry
// tick by tick (both are the same x86 code: any difference is the protocol's),
// trip the same checks at the same tick, and latch its own reasons for link
// faults (14 link_timeout, 15 link_corrupt) with 0 V and the amplifier off.
#include <gtest/gtest.h>

#include <bit>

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

}  // namespace
