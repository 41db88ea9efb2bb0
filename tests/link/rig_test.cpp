// The virtual rig (ballwheel-sim rig, docs/dashboard.md): its own actions over
// the link (the hand, a tap, an injected fault), that a board refuses them,
// and how closely it agrees with `ballwheel-sim run` on the same scenario.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel/sim/in_process_board.hpp"
#include "ballwheel/sim/link_client.hpp"
#include "ballwheel/sim/link_transport.hpp"
#include "ballwheel/sim/rig/rig_messages.hpp"
#include "ballwheel_test/link_rig.hpp"
#include "ballwheel_test/process.hpp"
#include "ballwheel_test/virtual_rig.hpp"

namespace {

namespace fs = std::filesystem;
namespace fw = ballwheel::firmware;
namespace link = ballwheel::link;
namespace rig = ballwheel::sim::rig;
using ballwheel::sim::Answer;
using ballwheel::sim::LinkClient;
using ballwheel::test::run_process;
using ballwheel::test::VirtualRig;
using std::chrono::milliseconds;

const std::string kSim = BALLWHEEL_SIM_EXE;
const std::string kTool = BALLWHEEL_LINK_EXE;
const std::string kScenarios = BALLWHEEL_SCENARIO_DIR;

rig::RigAction action(rig::Action a, float value = 0.0F, std::uint8_t index = 0) {
  rig::RigAction m{};
  m.action = static_cast<std::uint8_t>(a);
  m.value = value;
  m.index = index;
  return m;
}

// ---------------------------------------------------------------- a board says no

// The rig's actions exist only on the rig: the board's application layer (no
// extension: the flashable image) and the PIL image's (with the PIL server)
// both answer Nack kUnknownMessage, and nothing changes.
TEST(RigChannel, TheBoardsApplicationRefusesRigActions) {
  ballwheel::test::Board board;
  ballwheel::test::Host host(board.port);
  const std::uint16_t seq = host.send(action(rig::Action::kTap, 0.3F));
  board.run(3);
  bool nacked = false;
  for (const auto& f : host.receive()) {
    if (!f.is(link::MessageId::kNack)) continue;
    const auto n = f.as<link::Nack>();
    ASSERT_TRUE(n);
    EXPECT_EQ(n->request_sequence, seq);
    EXPECT_EQ(n->reason, static_cast<std::uint8_t>(link::NackReason::kUnknownMessage));
    nacked = true;
  }
  EXPECT_TRUE(nacked);
  EXPECT_EQ(board.loop.mode(), fw::Mode::kIdle);
}

TEST(RigChannel, ThePilImageRefusesRigActions) {
  ballwheel::sim::InProcessBoard board;
  link::FrameBuffer buf{};
  const std::size_t n = link::encode_frame(action(rig::Action::kInjectFault, 0.0F, 1), 7, buf);
  board.write(std::span<const std::uint8_t>(buf.data(), n));
  std::array<std::uint8_t, 512> out{};
  const std::size_t got = board.read(out, milliseconds(10));
  link::Deframer d;
  bool nacked = false;
  for (std::size_t i = 0; i < got; ++i) {
    if (d.push(out[i]) != link::DeframeStatus::kFrame) continue;
    link::Nack nack{};
    if (d.frame().message_id == static_cast<std::uint8_t>(link::MessageId::kNack) && link::decode_payload(d.frame(), nack)) {
      EXPECT_EQ(nack.reason, static_cast<std::uint8_t>(link::NackReason::kUnknownMessage));
      EXPECT_EQ(nack.request_sequence, 7);
      nacked = true;
    }
  }
  EXPECT_TRUE(nacked);
}

// ---------------------------------------------------------------- the rig's hand

/// A client of the rig with every tick's telemetry kept.
struct RigSession {
  explicit RigSession(const std::string& port)
      : transport(ballwheel::sim::open_transport(port, 0, milliseconds(3000))), client(*transport, milliseconds(3000)) {
    client.on_telemetry([this](const link::Telemetry& t, std::uint16_t) { samples.push_back(t); });
    (void)client.connect();
    link::LogControl lc{};
    lc.decimation = 1;
    EXPECT_TRUE(std::holds_alternative<link::LogAck>(client.request<link::LogAck>(lc)));
  }
  rig::RigActionAck act(const rig::RigAction& a) {
    const Answer<rig::RigActionAck> r = client.request<rig::RigActionAck>(a);
    EXPECT_TRUE(std::holds_alternative<rig::RigActionAck>(r));
    return std::holds_alternative<rig::RigActionAck>(r) ? std::get<rig::RigActionAck>(r) : rig::RigActionAck{};
  }
  link::CommandAck command(link::Command c) {
    const Answer<link::CommandAck> r = client.request<link::CommandAck>(ballwheel::test::command(c, c == link::Command::kStartExperiment ? 1 : 0));
    EXPECT_TRUE(std::holds_alternative<link::CommandAck>(r));
    return std::holds_alternative<link::CommandAck>(r) ? std::get<link::CommandAck>(r) : link::CommandAck{};
  }
  /// Telemetry for `ms` of the host's time.
  void wait(int ms) {
    const auto end = std::chrono::steady_clock::now() + milliseconds(ms);
    while (std::chrono::steady_clock::now() < end) client.pump(milliseconds(10));
  }
  std::unique_ptr<ballwheel::sim::Transport> transport;
  LinkClient client;
  std::vector<link::Telemetry> samples;
};

std::vector<std::string> noisy(double theta1) {
  return {"--set", "sensors.ball_noise_std_rad=5e-4", "--set", "sensors.seed=7", "--set",
          "initial.theta1_rad=" + std::to_string(theta1)};
}

// The hand holds the ball until the loop balances: a tap is refused then; a
// ball placed outside the arming window makes the arm fail with the loop's
// reason; placed back inside, the loop balances; a tap of 0.3 rad/s (the
// paper's at 7.6 s, Fig. 6) moves the ball by about 0.3 / 14 rad (the
// closed loop's fastest pole pair -1 +- 14j), and the loop brings it back.
TEST(VirtualRigHand, HoldsPlacesTapsAndTheLoopRecovers) {
  VirtualRig r(kSim, noisy(0.05));
  ASSERT_FALSE(r.port().empty());
  RigSession s(r.port());

  rig::RigActionAck a = s.act(action(rig::Action::kTap, 0.3F));
  EXPECT_EQ(a.status, static_cast<std::uint8_t>(rig::ActionStatus::kRefused)) << a.detail.view();
  EXPECT_TRUE(a.held);
  EXPECT_NE(a.detail.view().find("holds the ball"), std::string_view::npos) << a.detail.view();

  a = s.act(action(rig::Action::kPlace, 0.3F));
  EXPECT_EQ(a.status, static_cast<std::uint8_t>(rig::ActionStatus::kDone)) << a.detail.view();
  s.wait(50);
  EXPECT_EQ(s.command(link::Command::kArm).arm, static_cast<std::uint8_t>(fw::ArmResult::kRefusedTheta1));
  s.wait(200);  // held: it stays where it was put
  ASSERT_FALSE(s.samples.empty());
  EXPECT_NEAR(s.samples.back().theta1_rad, 0.3, 3e-3);

  (void)s.act(action(rig::Action::kPlace, 0.0F));
  s.wait(50);
  const link::CommandAck start = s.command(link::Command::kStartExperiment);
  EXPECT_EQ(start.arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
  s.wait(1500);
  ASSERT_EQ(s.samples.back().mode, static_cast<std::uint8_t>(fw::Mode::kBalancing));
  const std::size_t before = s.samples.size();
  a = s.act(action(rig::Action::kTap, 0.3F));
  EXPECT_EQ(a.status, static_cast<std::uint8_t>(rig::ActionStatus::kDone)) << a.detail.view();
  EXPECT_FALSE(a.held);
  s.wait(5000);
  double peak = 0.0;
  for (std::size_t i = before; i < s.samples.size(); ++i) peak = std::max(peak, std::abs(double{s.samples[i].theta1_rad}));
  EXPECT_GT(peak, 0.3 / 14.0 * 0.5) << "the tap did not move the ball";
  EXPECT_LT(peak, 0.3 / 14.0 * 3.0);
  EXPECT_EQ(s.samples.back().mode, static_cast<std::uint8_t>(fw::Mode::kBalancing));
  EXPECT_LT(std::abs(s.samples.back().theta1_rad), 3e-3) << "the loop did not bring the ball back";
  for (std::size_t i = 1; i < s.samples.size(); ++i) ASSERT_EQ(s.samples[i].tick, s.samples[i - 1].tick + 1) << i;
}

// A fault injected now (the scenario's faults.adc_rail_*: the ADC reads
// 4095, an open sensor) latches the loop's ball_sensor_rail at the next tick;
// the motor is off and the hand holds the ball again; cleared and reset, the
// loop is idle.
TEST(VirtualRigHand, AnInjectedFaultLatchesAndTheHandHoldsTheBall) {
  VirtualRig r(kSim, noisy(0.02));
  ASSERT_FALSE(r.port().empty());
  RigSession s(r.port());
  EXPECT_EQ(s.command(link::Command::kStartExperiment).arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
  s.wait(300);
  const rig::RigActionAck a = s.act(action(rig::Action::kInjectFault, 0.0F, rig::fault_index("adc_rail")));
  EXPECT_EQ(a.status, static_cast<std::uint8_t>(rig::ActionStatus::kDone)) << a.detail.view();
  s.wait(100);
  const auto fault = std::find_if(s.samples.begin(), s.samples.end(), [](const link::Telemetry& t) { return t.mode == 2; });
  ASSERT_NE(fault, s.samples.end());
  EXPECT_EQ(fault->fault, static_cast<std::uint8_t>(fw::FaultReason::kBallSensorRail));
  EXPECT_LE(fault->tick, a.tick + 2U);
  EXPECT_EQ(fault->commanded_v, 0.0F);
  EXPECT_TRUE(s.act(action(rig::Action::kStatus)).held);
  EXPECT_EQ(s.act(action(rig::Action::kClearFaults)).status, static_cast<std::uint8_t>(rig::ActionStatus::kDone));
  (void)s.command(link::Command::kResetFault);
  s.wait(100);
  EXPECT_EQ(s.samples.back().mode, static_cast<std::uint8_t>(fw::Mode::kIdle));
  EXPECT_EQ(s.samples.back().fault, 0);
}

// ---------------------------------------------------------------- rig vs run

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  std::size_t col(const std::string& n) const {
    const auto it = std::find(header.begin(), header.end(), n);
    EXPECT_NE(it, header.end()) << n;
    return static_cast<std::size_t>(it - header.begin());
  }
};

Csv read_csv(const fs::path& p) {
  Csv c;
  std::ifstream f(p);
  std::string line;
  const auto split = [](const std::string& s) {
    std::vector<std::string> out;
    std::stringstream in(s);
    std::string cell;
    while (std::getline(in, cell, ',')) out.push_back(cell);
    return out;
  };
  if (!std::getline(f, line)) return c;
  c.header = split(line);
  while (std::getline(f, line)) {
    std::vector<double> row;
    for (const std::string& cell : split(line)) row.push_back(std::stod(cell));
    c.rows.push_back(row);
  }
  return c;
}

// The same scenario (the paper's experiment from theta2(0) = 0, where the
// start command zeroes the wheel, as run's zeroed origin does; 3 s, before
// its tap) on the rig, recorded with `ballwheel-link record --start`, and
// simulated with `ballwheel-sim run`: the same plant, integrator and loop, so
// the same trajectory tick by tick, up to what differs on the rig: the hand
// releases the ball where its tremor has it (within 6e-4 rad of theta1(0)),
// the loop ran idle ticks before the start (its estimators saw the held
// ball), and the ball moves freely for the period between the start's sample
// and the tick that arms (a few micro-radians). Figures: docs/dashboard.md.
TEST(VirtualRigVsRun, ThePaperExperimentAgreesTickByTick) {
  const std::string scenario = kScenarios + "/paper_experiment.toml";
  const fs::path work = fs::temp_directory_path() / ("ballwheel_rig_vs_run_" + std::to_string(::getpid()));
  fs::remove_all(work);
  fs::create_directories(work);
  const ballwheel::test::ProcessResult sim =
      run_process({kSim, "run", scenario, "--set", "initial.theta2_rad=0", "--set", "run.duration_s=3", "--out",
                   (work / "run").string(), "--no-plots", "--quiet"});
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  {
    VirtualRig r(kSim, {scenario, "--set", "initial.theta2_rad=0"});
    ASSERT_FALSE(r.port().empty());
    const ballwheel::test::ProcessResult rec =
        run_process({kTool, "record", "--port", r.port(), "--start", "--duration", "3", "--out", (work / "rig").string(),
                     "--no-plots", "--quiet"},
                    milliseconds(30000));
    ASSERT_EQ(rec.exit_code, 0) << rec.err;
  }
  const Csv a = read_csv(work / "run" / "trajectory.csv");
  const Csv b = read_csv(work / "rig" / "trajectory.csv");
  ASSERT_GE(a.rows.size(), 3000U);
  ASSERT_EQ(b.rows.size(), 3000U);
  // Largest differences of what the loop measured, estimated and commanded.
  const std::array<const char*, 4> kState{"meas_theta1_rad", "est_theta1dot_rad_s", "meas_theta2_rad", "est_theta2dot_rad_s"};
  std::array<double, 4> d{};
  double d_u = 0.0, peak_theta2 = 0.0;
  for (std::size_t i = 0; i < 3000; ++i) {
    for (std::size_t j = 0; j < 4; ++j) d[j] = std::max(d[j], std::abs(a.rows[i][a.col(kState[j])] - b.rows[i][b.col(kState[j])]));
    d_u = std::max(d_u, std::abs(a.rows[i][a.col("cmd_V")] - b.rows[i][b.col("cmd_V")]));
    peak_theta2 = std::max(peak_theta2, std::abs(a.rows[i][a.col("meas_theta2_rad")]));
  }
  // The law's gains at the top (its linearization, by central differences of (37)).
  const auto law = fw::make_law_config(fw::LoopSettings<double>{});
  double u_bound = 0.0;
  for (std::size_t j = 0; j < 4; ++j) {
    ballwheel::model::State<double> plus{}, minus{};
    plus[j] = 1e-6;
    minus[j] = -1e-6;
    const double gain = (ballwheel::control::evaluate(law, plus).unsaturated_v - ballwheel::control::evaluate(law, minus).unsaturated_v) / 2e-6;
    u_bound += std::abs(gain) * d[j];
  }
  std::printf("rig vs run over 3 s: max |d theta1| %.3g rad, |d theta1_dot| %.3g rad/s, |d theta2| %.3g rad (run's peak "
              "|theta2| %.3g), |d theta2_dot| %.3g rad/s, |d u| %.3g V (the law's gains times those: %.3g V)\n",
              d[0], d[1], d[2], peak_theta2, d[3], d_u, u_bound);
  // The rig starts from theta1(0) + e, e the hand's tremor (6e-4 rad) plus
  // one ADC step (5e-4 rad): theta1 differs by at most that, and the closed
  // loop, linear near the top, answers e with e / |theta1(0)| of the run's
  // excursions (theta1(0) = -0.08 rad); 1.5x for the nonlinearity and the
  // encoder's step (7.9e-4 rad). The voltage differs by the law's gains
  // times the differences of what it was given (1.5x for the same reasons).
  const double e = 6e-4 + 5e-4;
  EXPECT_LE(d[0], e);
  EXPECT_LE(d[2], 1.5 * e / 0.08 * peak_theta2 + 7.9e-4);
  EXPECT_LE(d_u, 1.5 * u_bound);
  fs::remove_all(work);
}

}  // namespace
