// Processor in the loop under QEMU (docs/pil.md): the cross-compiled PIL
// image (the target.build fixture's) runs -M netduinoplus2 and closes the loop
// with the host's SUNDIALS plant, over either byte transport
// (BALLWHEEL_PIL_TRANSPORT): semihost (ballwheel_stm32f4_pil_semihost.elf,
// semihosting file I/O, --loop qemu's default) or usart
// (ballwheel_stm32f4_pil.elf, the flashable image, over QEMU's serial0).
// ctest runs every case over both. The expectation is the same scenario in
// SIL (the loop's very sources compiled for the host), tick by tick:
//   - the paper experiment, 2 s: the DAC code at every tick identical; the
//     telemetry identical except the law's voltage, within 4 ulp (newlib's
//     sinf/cosf on the board against glibc's on the host; docs/pil.md);
//   - Fig. 10 (0.8 rad): normal_force_low at the same tick;
//   - an injected encoder jump: encoder_jump at the same tick;
//   - link faults: a host that goes silent gets link_timeout (14) after the
//     stated ticks, a corrupt frame link_corrupt (15) at the next tick, both
//     with 0 V and the amplifier off.
// No test can hang: every wait on the board has a time-out (PilOptions), and
// QemuBoard kills QEMU whatever happens; ctest's TIMEOUT bounds the rest.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <utility>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "ballwheel/hal/host/simulated_peripherals.hpp"
#include "ballwheel/link/frame.hpp"
#include "ballwheel/sim/pil.hpp"
#include "ballwheel/sim/pil_run.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"

namespace {

using namespace ballwheel;

const std::string kScenarioDir = BALLWHEEL_SCENARIO_DIR;

sim::QemuTransport transport() {
  const char* e = std::getenv("BALLWHEEL_PIL_TRANSPORT");
  return e != nullptr && std::string(e) == "usart" ? sim::QemuTransport::kUsart : sim::QemuTransport::kSemihost;
}
std::string image() {
  const char* e = std::getenv("BALLWHEEL_PIL_IMAGE");
  return e != nullptr ? std::string(e) : sim::default_pil_image(transport());
}
/// The name the image gives in its Hello.
std::string image_name() {
  return transport() == sim::QemuTransport::kUsart ? "ballwheel_stm32f4_pil" : "ballwheel_stm32f4_pil_semihost";
}
std::string qemu() {
  const char* e = std::getenv("BALLWHEEL_QEMU");
  return e != nullptr ? std::string(e) : std::string("qemu-system-arm");
}

sim::Scenario scenario(const std::string& file, const std::vector<std::string>& sets) {
  return sim::load_scenario(kScenarioDir + "/" + file, sets);
}

sim::RunResult run_qemu(const sim::Scenario& s) {
  sim::LoopRunOptions o{};
  o.where = sim::LoopWhere::kQemu;
  o.image = image();
  o.qemu_transport = transport();
  o.qemu = qemu();
  return sim::simulate_with_loop(s, o);
}

/// The distance of two floats in units in the last place (same sign).
std::int64_t ulps(float a, float b) {
  if (a == b) return 0;
  if (std::signbit(a) != std::signbit(b)) return 1 << 30;
  return std::llabs(static_cast<std::int64_t>(std::bit_cast<std::int32_t>(a)) -
                    static_cast<std::int64_t>(std::bit_cast<std::int32_t>(b)));
}

/// The law's voltage may differ by this many ulp (docs/pil.md: libm's sinf/cosf).
constexpr std::int64_t kLawUlps = 4;

/// The board's rows against SIL's, tick by tick (the file's header says
/// what must be equal and what may differ by kLawUlps); returns the ticks at
/// which the law's voltage differs and the largest difference [ulp].
std::pair<std::size_t, std::int64_t> expect_like_sil(const sim::RunResult& sil, const sim::RunResult& pil) {
  std::size_t law_differs = 0;
  std::int64_t worst = 0;
  EXPECT_EQ(pil.rows.size(), sil.rows.size());
  for (std::size_t i = 0; i < sil.rows.size() && i < pil.rows.size(); ++i) {
    const sim::Row& a = sil.rows[i];
    const sim::Row& b = pil.rows[i];
    EXPECT_EQ(a.dac_code, b.dac_code) << "tick " << a.tick;
    EXPECT_EQ(a.amplifier_on, b.amplifier_on) << "tick " << a.tick;
    EXPECT_EQ(a.mode, b.mode) << "tick " << a.tick;
    EXPECT_EQ(a.fault, b.fault) << "tick " << a.tick;
    EXPECT_EQ(a.law_flags, b.law_flags) << "tick " << a.tick;
    EXPECT_EQ(a.encoder_count, b.encoder_count) << "tick " << a.tick;
    EXPECT_EQ(a.adc_code, b.adc_code) << "tick " << a.tick;
    // The measurement, the estimates and N: the same float operations on both.
    EXPECT_EQ(std::bit_cast<std::uint32_t>(a.meas_theta1_rad), std::bit_cast<std::uint32_t>(b.meas_theta1_rad)) << a.tick;
    EXPECT_EQ(std::bit_cast<std::uint32_t>(a.meas_theta2_rad), std::bit_cast<std::uint32_t>(b.meas_theta2_rad)) << a.tick;
    EXPECT_EQ(std::bit_cast<std::uint32_t>(a.est_theta1_dot_rad_s), std::bit_cast<std::uint32_t>(b.est_theta1_dot_rad_s))
        << a.tick;
    EXPECT_EQ(std::bit_cast<std::uint32_t>(a.est_theta2_dot_rad_s), std::bit_cast<std::uint32_t>(b.est_theta2_dot_rad_s))
        << a.tick;
    EXPECT_LE(ulps(a.est_normal_force_n, b.est_normal_force_n), kLawUlps) << a.tick;  // cosf
    const std::int64_t d = ulps(static_cast<float>(a.law_v), static_cast<float>(b.law_v));
    EXPECT_LE(d, kLawUlps) << "tick " << a.tick << ": law " << a.law_v << " V against " << b.law_v << " V";
    EXPECT_LE(ulps(a.commanded_v, b.commanded_v), kLawUlps) << a.tick;
    if (d != 0) ++law_differs;
    worst = std::max(worst, d);
    if (::testing::Test::HasFailure()) break;  // the first tick that differs is the one to read
  }
  return {law_differs, worst};
}

TEST(PilQemu, PaperExperimentDacCodeEqualsSilAtEveryTickOf2s) {
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=2"});
  const sim::RunResult sil = sim::simulate(s);
  const sim::RunResult pil = run_qemu(s);
  EXPECT_EQ(pil.loop.where, "qemu");
  EXPECT_EQ(pil.loop.board_image, image_name());
  ASSERT_EQ(sil.rows.size(), 2001U);
  ASSERT_EQ(pil.rows.size(), sil.rows.size());
  EXPECT_EQ(pil.arm, firmware::ArmResult::kArmed);
  const auto [law_differs, worst] = expect_like_sil(sil, pil);
  // Recorded for docs/pil.md (the bound is asserted above).
  std::printf("%s: law_V differs at %zu of %zu ticks, at most %lld ulp; real-time factor %.3f\n",
              sim::to_string(transport()), law_differs, sil.rows.size(), static_cast<long long>(worst),
              static_cast<double>(pil.loop.ticks) * 1e-3 / pil.loop.wall_s);
}

TEST(PilQemu, Fig10NormalForceTripsAtTheSameTickAsSil) {
  const sim::Scenario s = scenario("fig10_ball_leaves.toml", {"run.mode=firmware"});
  const sim::RunResult sil = sim::simulate(s);
  const sim::RunResult pil = run_qemu(s);
  ASSERT_TRUE(sil.fault);
  ASSERT_TRUE(pil.fault);
  EXPECT_EQ(sil.fault->reason, firmware::FaultReason::kNormalForceLow);
  EXPECT_EQ(pil.fault->reason, sil.fault->reason);
  EXPECT_EQ(pil.fault->tick, sil.fault->tick);
}

TEST(PilQemu, InjectedEncoderJumpTripsAtTheSameTickAsSil) {
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=0.9", "faults.encoder_jump_time_s=0.8",
                                                             "faults.encoder_jump_counts=600"});
  const sim::RunResult sil = sim::simulate(s);
  const sim::RunResult pil = run_qemu(s);
  ASSERT_TRUE(sil.fault);
  ASSERT_TRUE(pil.fault);
  EXPECT_EQ(sil.fault->reason, firmware::FaultReason::kEncoderJump);
  EXPECT_EQ(pil.fault->reason, sil.fault->reason);
  EXPECT_EQ(pil.fault->tick, sil.fault->tick);
  EXPECT_EQ(pil.fault->tick, 800U);
}

// The board's own cost per PIL tick, counted in instructions under QEMU
// -icount (shift 3: the image's SysTick counts 0.168 * 8 per instruction,
// as in target_test.py's `cost`). Limits, not wall clock:
//   the tick interrupt (LinkPeripherals::load, ControlLoop::tick, the answer
//     built): the board image's own tick limit, 1.3 x 884 instructions
//     (target.tick_cost, issue 14);
//   thread mode's frame work per exchange (sensor frame in, answer out, the
//     tick taken out): 1.3 x the 5340 instructions measured at most when this
//     test was written (5471 after issue 13's merge; docs/performance.md),
//     4 % of the 1 ms period at 168 MHz.
TEST(PilQemu, TickAndFrameCostInInstructionsUnderIcount) {
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=2"});
  sim::LoopRunOptions o{};
  o.where = sim::LoopWhere::kQemu;
  o.image = image();
  o.qemu_transport = transport();
  o.qemu = qemu();
  o.qemu_icount_shift = 3;
  const sim::RunResult r = sim::simulate_with_loop(s, o);
  ASSERT_EQ(r.rows.size(), 2001U);
  EXPECT_EQ(r.arm, firmware::ArmResult::kArmed);
  const double per_insn = 0.168 * 8.0;
  ASSERT_GT(r.loop.board_tick_cycles_max, 0U) << "the image reported no tick cost";
  ASSERT_GT(r.loop.board_frame_cycles_max, 0U) << "the image reported no frame cost";
  const double tick_max = r.loop.board_tick_cycles_max / per_insn;
  const double frame_max = r.loop.board_frame_cycles_max / per_insn;
  std::printf("%s: tick interrupt %.0f instructions on average, %.0f at most; frame work %.0f on average, %.0f at most\n",
              sim::to_string(transport()), r.loop.board_tick_cycles_mean / per_insn, tick_max,
              r.loop.board_frame_cycles_mean / per_insn, frame_max);
  EXPECT_LE(tick_max, 1.3 * 884.0);
  EXPECT_LE(frame_max, 1.3 * 5340.0);
}

// The semihosting transport's files: in a directory of their own under
// $TMPDIR, named in the summary's port, and gone after the run, QEMU killed;
// a TMPDIR QEMU's options cannot carry is refused before anything is made.
TEST(PilQemu, SemihostingFilesLiveInADirectoryOfTheirOwnAndAreRemoved) {
  if (transport() != sim::QemuTransport::kSemihost) GTEST_SKIP() << "semihosting only";
  namespace fs = std::filesystem;
  const fs::path tmp = fs::temp_directory_path() / ("ballwheel_pil_files_" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  const fs::path mine = tmp / "someone_elses.txt";
  std::ofstream(mine) << "keep";
  ASSERT_EQ(::setenv("TMPDIR", tmp.c_str(), 1), 0);
  const sim::RunResult r = run_qemu(scenario("paper_experiment.toml", {"run.duration_s=0.2"}));
  EXPECT_EQ(r.rows.size(), 201U);
  EXPECT_EQ(r.loop.port.rfind("semihosting:" + (tmp / "ballwheel-pil-").string(), 0), 0U) << r.loop.port;
  std::vector<fs::path> left;
  for (const fs::directory_entry& e : fs::directory_iterator(tmp)) left.push_back(e.path());
  EXPECT_EQ(left, std::vector<fs::path>{mine}) << "only what was there before the run";
  const fs::path spaced = tmp / "a b";
  fs::create_directories(spaced);
  ASSERT_EQ(::setenv("TMPDIR", spaced.c_str(), 1), 0);
  try {
    (void)run_qemu(scenario("paper_experiment.toml", {"run.duration_s=0.01"}));
    ADD_FAILURE() << "a TMPDIR with a space was taken";
  } catch (const sim::PilError& e) {
    EXPECT_NE(std::string(e.what()).find("TMPDIR"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(spaced));
  (void)::unsetenv("TMPDIR");
  fs::remove_all(tmp);
}

/// A session balancing the paper's start on the board; returns the client.
struct Session {
  /// timeout_ticks: the board's link time-out [its periods]. Under QEMU 7.2 a
  /// period is the programmed 1 ms plus the virtual time at which TIM2 was
  /// configured (docs/emulator.md), so the board's clock, not the host's,
  /// says when the link timed out; a few periods for the silent-host test,
  /// the default (500) where a time-out would only be a loaded machine's.
  explicit Session(std::uint16_t timeout_ticks) : client{board.stream(), options_for(timeout_ticks)} {}
  sim::QemuBoard board{qemu(), image(), std::chrono::milliseconds(10000), transport()};
  sim::PilClient client;
  static sim::PilOptions options_for(std::uint16_t timeout_ticks) {
    sim::PilOptions o{};
    o.timeout_ticks = timeout_ticks;
    return o;
  }
};

/// Sensors for a ball at rest at the top, the wheel still (armable).
link::PilSensor at_rest(std::uint32_t k) {
  link::PilSensor s{};
  s.tick = k;
  s.period_count = static_cast<std::uint16_t>(k + 1U);
  s.encoder_count = 0;
  s.adc_code = hal::host::SimulatedPeripherals::adc_code_for(hal::kBoard, 0.0);
  return s;
}

/// One run as `ballwheel-sim run --loop pil` makes it on a running board: a
/// new host (client): Hello, the parameters sent and read back, the session,
/// its stop.
sim::RunResult run_on(sim::ByteStream& stream, const sim::Scenario& s, link::PilStopAck& ack) {
  sim::PilClient client(stream, sim::PilOptions{});
  (void)client.hello();
  client.set_parameters(sim::board_settings(s));
  sim::RunResult r = sim::simulate(s, {}, &client);
  ack = client.stop();
  return r;
}

TEST(PilQemu, ThreeRunsInARowAgainstOneRunningImageEachAgreeWithSil) {
  // The image keeps running between the runs, as a board does between two
  // `ballwheel-sim run --loop pil`: each run gets a new session, and the
  // parameters (only served between sessions) are taken each time.
  const sim::Scenario s = scenario("paper_experiment.toml", {"run.duration_s=0.5"});
  const sim::RunResult sil = sim::simulate(s);
  sim::QemuBoard board{qemu(), image(), std::chrono::milliseconds(10000), transport()};
  for (int run = 0; run < 3; ++run) {
    SCOPED_TRACE(run);
    link::PilStopAck ack{};
    const sim::RunResult pil = run_on(board.stream(), s, ack);
    (void)expect_like_sil(sil, pil);
    EXPECT_EQ(pil.arm, firmware::ArmResult::kArmed);
    EXPECT_EQ(ack.ended, static_cast<std::uint8_t>(link::PilEnd::kStopped));
    EXPECT_EQ(ack.ticks, sil.rows.size());
    if (HasFailure()) break;
  }
}

TEST(PilQemu, ASilentHostGetsLinkTimeoutWithinTheStatedTicks) {
  // A time-out of 5 board periods: QEMU's period is the wall time the image
  // took to configure its timer (docs/pil.md), tens of milliseconds, so a
  // loaded host can pause that long between two frames before it falls
  // silent on purpose. The board then times out early, and says so (its
  // unsolicited tick): the session is started again (at most five times).
  Session t(5);
  (void)t.client.hello();
  t.client.set_parameters(firmware::LoopSettings<float>{});
  link::PilStart start{};
  start.flags = link::kPilArm;
  link::PilActuator a{};
  int attempts = 0;
  std::uint64_t early = 0;  // time-outs before the silence, each the host's own pause
  for (;;) {
    ASSERT_LT(attempts++, 5) << "the board timed out before the silence in five sessions";
    t.client.start(start);
    for (std::uint32_t k = 0; k < 10; ++k) a = t.client.exchange(at_rest(k));
    if (t.client.stats().board_timeouts == early) break;
    early = t.client.stats().board_timeouts;
    (void)t.client.stop();
  }
  ASSERT_EQ(a.telemetry.mode, static_cast<std::uint8_t>(firmware::Mode::kBalancing));
  ASSERT_TRUE(a.amplifier_enabled);
  // Silence: the board runs one tick on its own after 5 of its periods, 0 V and the reason latched.
  const std::optional<link::PilActuator> own = t.client.await_unsolicited(std::chrono::milliseconds(20000));
  ASSERT_TRUE(own) << "the board did not report its link time-out within 20 s";
  EXPECT_EQ(own->telemetry.fault, static_cast<std::uint8_t>(firmware::FaultReason::kLinkTimeout));
  EXPECT_FALSE(own->amplifier_enabled);
  EXPECT_EQ(own->dac_code, hal::kBoard.dac_code_for_voltage(0.0F));
  EXPECT_EQ(own->sensor_tick, 9U);  // it ran on the last frame it had
  // The time-out ended the session: the host's next frame is refused
  // (kNoSession), and the tick keeps the board's last outputs.
  const std::uint64_t kept = t.client.stats().ticks_after_timeout;  // the early sessions' ticks
  a = t.client.exchange(at_rest(10));
  EXPECT_EQ(t.client.stats().board_timeouts, early + 1U);
  EXPECT_EQ(t.client.stats().ticks_after_timeout, kept + 1U);
  EXPECT_EQ(a.telemetry.fault, static_cast<std::uint8_t>(firmware::FaultReason::kLinkTimeout));
  EXPECT_EQ(a.telemetry.mode, static_cast<std::uint8_t>(firmware::Mode::kFault));
  EXPECT_FALSE(a.amplifier_enabled);
  EXPECT_EQ(a.dac_code, hal::kBoard.dac_code_for_voltage(0.0F));
  const link::PilStopAck ack = t.client.stop();
  EXPECT_EQ(ack.ended, static_cast<std::uint8_t>(link::PilEnd::kTimedOut));
  EXPECT_EQ(ack.ticks, 11U);  // ten frames and the board's own tick
  // The board serves requests again, and a new session (a new host, the
  // default time-out) balances.
  sim::PilClient next(t.board.stream(), sim::PilOptions{});
  (void)next.hello();
  firmware::LoopSettings<float> st{};
  st.saturation_v = 15.0F;
  next.set_parameters(st);
  next.start(start);
  for (std::uint32_t k = 0; k < 20; ++k) a = next.exchange(at_rest(k));
  EXPECT_EQ(a.telemetry.mode, static_cast<std::uint8_t>(firmware::Mode::kBalancing));
  EXPECT_EQ(a.telemetry.fault, static_cast<std::uint8_t>(firmware::FaultReason::kNone));
}

TEST(PilQemu, ACorruptFrameGivesLinkCorruptAtTheNextTick) {
  Session t(sim::PilOptions{}.timeout_ticks);
  (void)t.client.hello();
  t.client.set_parameters(firmware::LoopSettings<float>{});
  link::PilStart start{};
  start.flags = link::kPilArm;
  t.client.start(start);
  link::PilActuator a{};
  for (std::uint32_t k = 0; k < 30; ++k) a = t.client.exchange(at_rest(k));
  ASSERT_EQ(a.telemetry.mode, static_cast<std::uint8_t>(firmware::Mode::kBalancing));
  link::FrameBuffer f{};
  const std::size_t n = link::encode_frame(at_rest(30), 0x7000, f);
  f[6] ^= 0x5AU;  // a flipped byte: the CRC fails
  t.board.stream().write(std::span<const std::uint8_t>(f.data(), n));
  a = t.client.exchange(at_rest(30));
  EXPECT_EQ(a.telemetry.fault, static_cast<std::uint8_t>(firmware::FaultReason::kLinkCorrupt));
  EXPECT_FALSE(a.amplifier_enabled);
  EXPECT_EQ(a.dac_code, hal::kBoard.dac_code_for_voltage(0.0F));
}

}  // namespace
