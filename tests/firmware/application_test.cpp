// The board's application layer (firmware/app) on the host, against a fake
// byte link: Hello says what the board is and where its parameters came from;
// every command of a burst is applied in order and acknowledged; parameters
// are listed, got, set, saved, reloaded at the next boot (through the
// simulated flash) and refused with the reason and the bound; a changed
// parameter changes what the loop does; telemetry follows the log decimation,
// and every telemetry field equals a value computed here independently (the
// paper's (16) and (37), the rig's conversions written out, a double-precision
// filter); bad frames are counted and never acted on.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel_test/link_rig.hpp"

namespace {

namespace fw = ballwheel::firmware;
namespace link = ballwheel::link;
using ballwheel::test::Board;
using ballwheel::test::command;
using ballwheel::test::Host;
using ballwheel::test::Received;
using ballwheel::test::set_by_name;
using link::Command;
using link::MessageId;
using link::NackReason;

template <class M>
std::vector<M> all_of(const std::vector<Received>& frames) {
  std::vector<M> out;
  for (const Received& r : frames) {
    if (r.is(M::kId)) {
      const auto m = r.template as<M>();
      EXPECT_TRUE(m.has_value()) << "a malformed frame of id " << static_cast<int>(r.id);
      if (m) out.push_back(*m);
    }
  }
  return out;
}

/// Runs the board until the host has frames of kind M (at most `ticks` periods).
template <class M>
std::vector<M> run_until(Board& b, Host& h, std::vector<Received>& got, std::size_t count = 1, int ticks = 200) {
  for (int i = 0; i < ticks; ++i) {
    b.run(1);
    for (Received& r : h.receive()) got.push_back(std::move(r));
    if (all_of<M>(got).size() >= count) break;
  }
  return all_of<M>(got);
}

/// The ADC code of a ball angle on the rig of docs/hardware.md, written out:
/// 1.50 V + 0.1507 x 9.2 V/rad x theta1 into 12 bits of 3.0 V.
std::uint16_t adc_code_for(double theta1_rad) {
  return static_cast<std::uint16_t>(std::lround((1.5 + 0.1507 * 9.2 * theta1_rad) * 4096.0 / 3.0));
}
double theta1_of(std::uint16_t code) { return (code * 3.0 / 4096.0 - 1.5) / (0.1507 * 9.2); }

TEST(Application, HelloSaysWhatTheBoardIsAndWhereItsParametersCameFrom) {
  Board b;
  Host h(b.port);
  b.application.announce();
  b.run(3);
  std::vector<Received> got = h.receive();
  std::vector<link::Hello> hello = all_of<link::Hello>(got);
  ASSERT_EQ(hello.size(), 1U);
  const link::Hello& m = hello[0];
  EXPECT_EQ(m.protocol_version, link::kProtocolVersion);
  EXPECT_EQ(m.image_name.view(), "test_image");
  EXPECT_EQ(m.git_hash.view(), "0123456789abcdef");
  EXPECT_EQ(m.build_type.view(), "Release");
  EXPECT_EQ(m.reset_cause.view(), "power_on");
  EXPECT_EQ(m.tick_period_us, 1000U);  // 1 kHz
  EXPECT_EQ(m.param_count, fw::kParamCount);
  EXPECT_EQ(m.param_set_hash, fw::parameter_set_hash(fw::LoopSettings<float>{}));
  EXPECT_EQ(m.param_source, static_cast<std::uint8_t>(link::ParamSource::kDefaults));
  EXPECT_EQ(m.param_load_detail, static_cast<std::uint8_t>(fw::LoadDetail::kNoValidSlot));
  EXPECT_EQ(m.next_rx_sequence, 0U);
  EXPECT_EQ(m.log_decimation, 0U);  // telemetry off until asked for
  EXPECT_FALSE(m.last_fault.valid);
  // Asked for, the same, now with the uptime.
  h.send(link::HelloRequest{});
  got.clear();
  hello = run_until<link::Hello>(b, h, got);
  ASSERT_EQ(hello.size(), 1U);
  EXPECT_GE(hello[0].uptime_ticks, 3U);
  EXPECT_EQ(all_of<link::Telemetry>(got).size(), 0U);
}

TEST(Application, EveryCommandOfABurstIsAppliedInOrderAndAcknowledged) {
  Board b;
  Host h(b.port);
  b.hw.adc = adc_code_for(0.0);  // the ball at the top, at rest: armable
  b.run(30);                      // the rate estimates settle
  // 50 commands in one write, far faster than one per tick.
  const Command cycle[] = {Command::kZeroWheel, Command::kArm,       Command::kZeroWheel,
                           Command::kDisarm,    Command::kResetFault, Command::kStartExperiment,
                           Command::kDisarm};
  std::vector<Command> sent;
  std::vector<std::uint16_t> seqs;
  for (int i = 0; i < 50; ++i) {
    sent.push_back(cycle[i % 7]);
    seqs.push_back(h.send(command(sent.back())));
  }
  std::vector<Received> got;
  const std::vector<link::CommandAck> acks = run_until<link::CommandAck>(b, h, got, 50, 400);
  ASSERT_EQ(acks.size(), 50U);
  EXPECT_EQ(all_of<link::Nack>(got).size(), 0U);
  std::uint32_t last_tick = 0;
  for (std::size_t i = 0; i < 50; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(acks[i].request_sequence, seqs[i]);  // in the order sent
    EXPECT_EQ(acks[i].command, static_cast<std::uint8_t>(sent[i]));
    EXPECT_GE(acks[i].tick, last_tick);
    last_tick = acks[i].tick;
    const auto status = static_cast<link::CommandStatus>(acks[i].status);
    switch (sent[i]) {
      case Command::kArm:
        EXPECT_EQ(status, link::CommandStatus::kApplied);
        EXPECT_EQ(acks[i].arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
        break;
      case Command::kZeroWheel:
        // The first of each cycle comes while idle; the second right after the arm, while balancing.
        EXPECT_EQ(status, i % 7 == 0 ? link::CommandStatus::kApplied : link::CommandStatus::kRefusedBalancing);
        break;
      case Command::kStartExperiment:
        EXPECT_EQ(status, link::CommandStatus::kApplied);
        EXPECT_EQ(acks[i].arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
        break;
      default: EXPECT_EQ(status, link::CommandStatus::kApplied); break;
    }
  }
  // Each arm (and start) is decided in its own tick: the acks of an arm and of the command after it differ in tick.
  for (std::size_t i = 0; i + 1 < 50; ++i) {
    if (sent[i] == Command::kArm || sent[i] == Command::kStartExperiment) {
      EXPECT_LT(acks[i].tick, acks[i + 1].tick) << i;
    }
  }
  const link::Counters c = b.application.counters();
  EXPECT_EQ(c.commands_received, 50U);
  EXPECT_EQ(c.commands_applied, 50U);
  EXPECT_EQ(b.loop.mode(), fw::Mode::kIdle);  // the burst ends with a disarm
}

TEST(Application, AnArmOutsideTheWindowIsRefusedWithItsReason) {
  Board b;
  Host h(b.port);
  b.hw.adc = adc_code_for(0.3);  // 0.3 rad: outside the 0.15 rad window
  b.run(10);
  h.send(command(Command::kArm));
  std::vector<Received> got;
  const auto acks = run_until<link::CommandAck>(b, h, got);
  ASSERT_EQ(acks.size(), 1U);
  EXPECT_EQ(acks[0].arm, static_cast<std::uint8_t>(fw::ArmResult::kRefusedTheta1));
  EXPECT_EQ(b.loop.mode(), fw::Mode::kIdle);
}

/// The request, then the one answer of kind M.
template <class M, class R>
M ask(Board& b, Host& h, const R& request) {
  h.send(request);
  std::vector<Received> got;
  const std::vector<M> m = run_until<M>(b, h, got);
  EXPECT_EQ(m.size(), 1U) << "no answer of id " << static_cast<int>(M::kId);
  EXPECT_EQ(all_of<link::Nack>(got).size(), M::kId == MessageId::kNack ? 1U : 0U);
  return m.empty() ? M{} : m.front();
}

TEST(Application, AResetSentWhileBalancingIsAcknowledgedAndTheLoopKeepsBalancing) {
  // Reset clears a latched fault; sent while the ball is balanced (a second
  // operator, a script) it changes nothing: the motor is not dropped.
  Board b;
  Host h(b.port);
  b.hw.adc = adc_code_for(0.0);
  b.run(30);
  const link::CommandAck armed = ask<link::CommandAck>(b, h, command(Command::kArm));
  ASSERT_EQ(armed.arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
  ASSERT_EQ(b.loop.mode(), fw::Mode::kBalancing);
  const link::CommandAck reset = ask<link::CommandAck>(b, h, command(Command::kResetFault));
  EXPECT_EQ(reset.status, static_cast<std::uint8_t>(link::CommandStatus::kApplied));
  b.hw.adc = static_cast<std::uint16_t>(b.hw.adc + 1U);
  b.run(5);
  EXPECT_EQ(b.loop.mode(), fw::Mode::kBalancing);
  EXPECT_TRUE(b.hw.amplifier);
}

TEST(Application, ParametersAreListedWithTheirTableRows) {
  Board b;
  Host h(b.port);
  const std::uint16_t seq = h.send(link::ParamListRequest{});
  std::vector<Received> got;
  (void)run_until<link::ParamListEnd>(b, h, got);
  const std::vector<link::ParamInfo> rows = all_of<link::ParamInfo>(got);
  ASSERT_EQ(rows.size(), fw::kParamCount);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& row = fw::kParameterTable<float>[i];
    SCOPED_TRACE(row.name);
    EXPECT_EQ(rows[i].request_sequence, seq);
    EXPECT_EQ(rows[i].index, i);
    EXPECT_EQ(rows[i].count, fw::kParamCount);
    EXPECT_EQ(rows[i].id, row.id);
    EXPECT_EQ(rows[i].name.view(), row.name);
    EXPECT_EQ(rows[i].unit.view(), row.unit);
    EXPECT_EQ(rows[i].type, static_cast<std::uint8_t>(row.type));
    EXPECT_EQ(rows[i].minimum, row.minimum);
    EXPECT_EQ(rows[i].maximum, row.maximum);
    EXPECT_EQ(rows[i].default_value, row.default_value());
    EXPECT_EQ(rows[i].value, row.default_value());
  }
  const auto end = all_of<link::ParamListEnd>(got);
  ASSERT_EQ(end.size(), 1U);
  EXPECT_EQ(end[0].count, fw::kParamCount);
  EXPECT_EQ(end[0].param_set_hash, fw::parameter_set_hash(fw::LoopSettings<float>{}));
}

TEST(Application, ParametersAreSetGotSavedAndReloadedAtTheNextBoot) {
  auto flash = std::make_shared<ballwheel::hal::host::SimulatedFlash>(2, 1024);
  fw::LoopSettings<float> expected{};
  {
    Board b(flash);
    Host h(b.port);
    // By name, then by id.
    link::ParamSetAck a = ask<link::ParamSetAck>(b, h, set_by_name("controller.arm_max_abs_theta1_rad", 0.1F));
    EXPECT_EQ(a.count, 1U);
    expected.arm_max_abs_theta1_rad = 0.1F;
    EXPECT_EQ(a.param_set_hash, fw::parameter_set_hash(expected));
    link::ParamSetRequest by_id{};
    link::ParamAssignment x{};
    x.which.id = 6;  // controller.velocity_filter_cutoff_hz
    x.value = 30.0F;
    by_id.values.push_back(x);
    a = ask<link::ParamSetAck>(b, h, by_id);
    expected.velocity_filter_cutoff_hz = 30.0F;
    EXPECT_EQ(a.param_set_hash, fw::parameter_set_hash(expected));
    // K1..K4 together (each alone could leave the stable region).
    link::ParamSetRequest gains{};
    const float K[] = {900.0F, 600.0F, 180.0F, 8.0F};
    for (int i = 0; i < 4; ++i) {
      link::ParamAssignment k{};
      k.which.name.assign(std::string("controller.k") + std::to_string(i + 1));
      k.value = K[i];
      gains.values.push_back(k);
    }
    a = ask<link::ParamSetAck>(b, h, gains);
    EXPECT_EQ(a.count, 4U);
    expected.gains = {900.0F, 600.0F, 180.0F, 8.0F};
    // Got back by name and by id.
    link::ParamGetRequest g{};
    g.which.name.assign("controller.velocity_filter_cutoff_hz");
    link::ParamInfo info = ask<link::ParamInfo>(b, h, g);
    EXPECT_EQ(info.id, 6U);
    EXPECT_EQ(info.value, 30.0F);
    EXPECT_EQ(info.default_value, 50.0F);
    g = {};
    g.which.id = 3;
    info = ask<link::ParamInfo>(b, h, g);
    EXPECT_EQ(info.name.view(), "controller.k3");
    EXPECT_EQ(info.value, 180.0F);
    // The loop runs with them now.
    const fw::LoopConfig running = b.loop.config();
    EXPECT_EQ(running.arm_max_abs_theta1_rad, 0.1F);
    EXPECT_EQ(running.velocity_filter.cutoff_hz, 30.0F);
    EXPECT_EQ(running.law.gains[0], 900.0F);
    // Saved: slot 0, generation 1.
    const link::ParamSaveAck s = ask<link::ParamSaveAck>(b, h, link::ParamSaveRequest{});
    EXPECT_EQ(s.slot, 0U);
    EXPECT_EQ(s.generation, 1U);
    EXPECT_EQ(s.param_set_hash, fw::parameter_set_hash(expected));
  }
  // The next boot: the saved set, and Hello says it came from slot 0.
  Board b(flash);
  Host h(b.port);
  EXPECT_EQ(b.boot.origin, fw::ParamOrigin::kSlot0);
  EXPECT_EQ(b.application.settings().velocity_filter_cutoff_hz, 30.0F);
  EXPECT_EQ(b.loop.config().arm_max_abs_theta1_rad, 0.1F);
  const link::Hello hello = ask<link::Hello>(b, h, link::HelloRequest{});
  EXPECT_EQ(hello.param_source, static_cast<std::uint8_t>(link::ParamSource::kSlot0));
  EXPECT_EQ(hello.param_generation, 1U);
  EXPECT_EQ(hello.param_load_detail, static_cast<std::uint8_t>(fw::LoadDetail::kLoaded));
  EXPECT_EQ(hello.param_set_hash, fw::parameter_set_hash(expected));
  // Defaults again, in RAM: the hash is the defaults'.
  const link::ParamSetAck d = ask<link::ParamSetAck>(b, h, link::ParamDefaultsRequest{});
  EXPECT_EQ(d.count, fw::kParamCount);
  EXPECT_EQ(d.param_set_hash, fw::parameter_set_hash(fw::LoopSettings<float>{}));
}

TEST(Application, BadParametersAreRefusedWithTheReasonAndTheBound) {
  Board b;
  Host h(b.port);
  const std::uint32_t before = fw::parameter_set_hash(b.application.settings());

  link::Nack n = ask<link::Nack>(b, h, set_by_name("controller.velocity_filter_cutoff_hz", 600.0F));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kAboveMaximum));
  EXPECT_EQ(n.param_id, 6U);
  EXPECT_EQ(n.bound_kind, static_cast<std::uint8_t>(link::BoundKind::kMaximum));
  EXPECT_EQ(n.bound, 450.0F);
  EXPECT_EQ(n.request_id, static_cast<std::uint8_t>(MessageId::kParamSet));

  n = ask<link::Nack>(b, h, set_by_name("controller.model.motor_constant_n_m_per_a", 1e-8F));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kBelowMinimum));
  EXPECT_EQ(n.param_id, 28U);
  EXPECT_EQ(n.bound, 5e-3F);

  n = ask<link::Nack>(b, h, set_by_name("controller.no_such_thing", 1.0F));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kUnknownParameter));
  link::ParamGetRequest g{};
  g.which.id = 999;
  n = ask<link::Nack>(b, h, g);
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kUnknownParameter));
  EXPECT_EQ(n.param_id, 999U);

  n = ask<link::Nack>(b, h, set_by_name("controller.velocity_filter_order", 2.5F));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kNotInteger));
  n = ask<link::Nack>(b, h, set_by_name("controller.encoder_sign", 0.0F));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kNotASign));
  n = ask<link::Nack>(b, h, set_by_name("controller.saturation_v", NAN));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kNotFinite));
  n = ask<link::Nack>(b, h, set_by_name("controller.k1", 1e6F));  // with the others: unstable
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kUnstableGains));
  // A set of two where the second is bad changes neither.
  link::ParamSetRequest two = set_by_name("controller.saturation_v", 10.0F);
  two.values.push_back(set_by_name("controller.max_abs_theta1_rad", 2.0F).values.items[0]);
  n = ask<link::Nack>(b, h, two);
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kAboveMaximum));
  EXPECT_EQ(n.param_id, 12U);
  EXPECT_EQ(fw::parameter_set_hash(b.application.settings()), before);
  EXPECT_EQ(b.loop.config().law.saturation_v, 20.0F);

  // While balancing: refused, and nothing changes.
  b.hw.adc = adc_code_for(0.0);
  b.run(30);
  h.send(command(Command::kArm));
  std::vector<Received> got;
  (void)run_until<link::CommandAck>(b, h, got);
  ASSERT_EQ(b.loop.mode(), fw::Mode::kBalancing);
  n = ask<link::Nack>(b, h, set_by_name("controller.saturation_v", 10.0F));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kRefusedBalancing));
  n = ask<link::Nack>(b, h, link::ParamSaveRequest{});
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kRefusedBalancing));
  n = ask<link::Nack>(b, h, link::ParamDefaultsRequest{});
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kRefusedBalancing));
  EXPECT_EQ(b.loop.config().law.saturation_v, 20.0F);
  EXPECT_EQ(b.flash->erases(), 0U);  // nothing was written
}

// An arm queued just before a save: the tick applies the arm first, so the
// save, deciding after it, is refused; the flash is never touched while balancing.
TEST(Application, ASaveRightAfterAnArmIsRefusedNotWritten) {
  Board b;
  Host h(b.port);
  b.hw.adc = adc_code_for(0.0);
  b.run(30);
  h.send(command(Command::kArm));
  h.send(link::ParamSaveRequest{});
  std::vector<Received> got;
  (void)run_until<link::Nack>(b, h, got);
  const auto acks = all_of<link::CommandAck>(got);
  const auto nacks = all_of<link::Nack>(got);
  ASSERT_EQ(acks.size(), 1U);
  EXPECT_EQ(acks[0].arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
  ASSERT_EQ(nacks.size(), 1U);
  EXPECT_EQ(nacks[0].reason, static_cast<std::uint8_t>(NackReason::kRefusedBalancing));
  EXPECT_EQ(b.flash->erases(), 0U);
}

// The arming window set over the link decides what the loop does.
TEST(Application, AChangedParameterChangesWhatTheLoopDoes) {
  Board b;
  Host h(b.port);
  b.hw.adc = adc_code_for(0.1);  // inside the default 0.15 rad window
  b.run(30);
  (void)ask<link::ParamSetAck>(b, h, set_by_name("controller.arm_max_abs_theta1_rad", 0.05F));
  link::CommandAck a = ask<link::CommandAck>(b, h, command(Command::kArm));
  EXPECT_EQ(a.arm, static_cast<std::uint8_t>(fw::ArmResult::kRefusedTheta1));
  EXPECT_EQ(b.loop.mode(), fw::Mode::kIdle);
  (void)ask<link::ParamSetAck>(b, h, set_by_name("controller.arm_max_abs_theta1_rad", 0.15F));
  a = ask<link::CommandAck>(b, h, command(Command::kArm));
  EXPECT_EQ(a.arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
  EXPECT_EQ(b.loop.mode(), fw::Mode::kBalancing);
  // And the saturation: balancing at 0.1 rad the law asks for more than 2 V.
  h.send(command(Command::kDisarm));
  b.run(5);
  (void)ask<link::ParamSetAck>(b, h, set_by_name("controller.saturation_v", 2.0F));
  (void)ask<link::CommandAck>(b, h, command(Command::kArm));
  b.run(1);
  EXPECT_EQ(b.loop.telemetry().mode, fw::Mode::kBalancing);
  EXPECT_GT(std::fabs(b.loop.telemetry().law_v), 2.0F);
  EXPECT_EQ(std::fabs(b.loop.telemetry().commanded_v), 2.0F);
}

TEST(Application, TelemetryFollowsTheLogDecimation) {
  Board b;
  Host h(b.port);
  b.run(20);
  EXPECT_TRUE(all_of<link::Telemetry>(h.receive()).empty());  // off at boot
  link::LogControl lc{};
  lc.decimation = 10;
  h.send(lc);
  b.run(100);
  std::vector<Received> log = h.receive();
  const std::vector<link::LogAck> acked = all_of<link::LogAck>(log);
  ASSERT_EQ(acked.size(), 1U);
  const link::LogAck& ack = acked[0];
  EXPECT_EQ(ack.decimation, 10U);
  std::vector<link::Telemetry> t = all_of<link::Telemetry>(log);
  ASSERT_GE(t.size(), 10U);
  EXPECT_EQ(t[0].tick, ack.tick);  // the tick that applied it is logged
  for (std::size_t i = 1; i < t.size(); ++i) EXPECT_EQ(t[i].tick - t[i - 1].tick, 10U);
  lc.decimation = 0;
  (void)ask<link::LogAck>(b, h, lc);
  b.run(50);
  EXPECT_TRUE(all_of<link::Telemetry>(h.receive()).empty());
  lc.decimation = 1001;
  const link::Nack n = ask<link::Nack>(b, h, lc);
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kBadValue));
  EXPECT_EQ(n.bound, 1000.0F);
  // Start experiment: zero, arm and log at its decimation, in one tick.
  b.hw.adc = adc_code_for(0.0);
  b.hw.encoder = 1234;  // the wheel somewhere: zeroed by the start
  b.run(30);
  h.send(command(Command::kStartExperiment, 2));
  std::vector<Received> got;
  const auto acks = run_until<link::CommandAck>(b, h, got);
  ASSERT_EQ(acks.size(), 1U);
  EXPECT_EQ(acks[0].arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
  b.run(20);
  for (Received& r : h.receive()) got.push_back(std::move(r));
  t = all_of<link::Telemetry>(got);
  ASSERT_GE(t.size(), 5U);
  EXPECT_EQ(t[0].tick, acks[0].tick);
  EXPECT_EQ(t[0].mode, static_cast<std::uint8_t>(fw::Mode::kBalancing));
  EXPECT_EQ(t[0].theta2_rad, 0.0F);  // zeroed where the wheel was
  EXPECT_EQ(t[1].tick - t[0].tick, 2U);
}

TEST(Application, BoardFramesAreNumberedWithoutGaps) {
  Board b;
  Host h(b.port);
  link::LogControl lc{};
  lc.decimation = 1;
  h.send(lc);
  for (int i = 0; i < 10; ++i) h.send(command(Command::kZeroWheel));
  b.run(200);
  const std::vector<Received> got = h.receive();
  ASSERT_GE(got.size(), 200U);
  for (std::size_t i = 1; i < got.size(); ++i) {
    EXPECT_EQ(static_cast<std::uint16_t>(got[i].sequence - got[i - 1].sequence), 1U) << i;
  }
  EXPECT_EQ(b.application.counters().telemetry_dropped, 0U);
  EXPECT_EQ(b.application.counters().tx_frames, got.size());
}

TEST(Application, ASlowLinkDropsTelemetryAndCountsItButNoAnswer) {
  Board b;
  Host h(b.port);
  b.port.tx_capacity = 150;  // two telemetry frames; the host reads every 10 ticks
  link::LogControl lc{};
  lc.decimation = 1;
  h.send(lc);
  std::vector<std::uint16_t> seqs;
  for (int i = 0; i < 20; ++i) seqs.push_back(h.send(command(Command::kResetFault)));
  std::vector<Received> got;
  for (int i = 0; i < 100; ++i) {
    b.run(10);
    for (Received& r : h.receive()) got.push_back(std::move(r));
  }
  // Logging off, the link fast again: whatever is still queued goes out.
  lc.decimation = 0;
  h.send(lc);
  b.port.tx_capacity = 1U << 20;
  b.run(50);
  for (Received& r : h.receive()) got.push_back(std::move(r));
  const auto acks = all_of<link::CommandAck>(got);
  ASSERT_EQ(acks.size(), 20U);  // every answer arrives, in order
  for (std::size_t i = 0; i < 20; ++i) EXPECT_EQ(acks[i].request_sequence, seqs[i]);
  const auto logs = all_of<link::LogAck>(got);
  ASSERT_EQ(logs.size(), 2U);
  const link::Counters c = b.application.counters();
  const std::size_t telemetry = all_of<link::Telemetry>(got).size();
  EXPECT_GT(c.telemetry_dropped, 500U);  // 150 B per 10 ms is 25 % of what 1 kHz needs
  EXPECT_GT(telemetry, 100U);
  // Every tick logged (from the first LogAck's tick to the one before the
  // second's) is on the wire or counted as dropped: none is lost silently.
  EXPECT_EQ(telemetry + c.telemetry_dropped, logs[1].tick - logs[0].tick);
}

TEST(Application, BadFramesAreCountedAndNeverActedOn) {
  Board b;
  Host h(b.port);
  b.hw.adc = adc_code_for(0.0);
  b.run(30);
  const auto frame = [](const link::CommandRequest& m, std::uint16_t seq) {
    link::FrameBuffer buf{};
    const std::size_t n = link::encode_frame(m, seq, buf);
    return std::vector<std::uint8_t>(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
  };
  const link::CommandRequest arm = command(Command::kArm);
  // A good arm with sequence 100, then its replay.
  h.send_with(arm, 100);
  b.run(5);
  h.send_with(arm, 100);
  h.send_with(arm, 99);
  // Corrupt: one bit of the payload flipped (COBS keeps its structure: the CRC fails).
  std::vector<std::uint8_t> corrupt = frame(arm, 101);
  corrupt[5] ^= 0x01;
  h.send_raw(corrupt);
  // Truncated: the frame's tail lost (its delimiter kept).
  std::vector<std::uint8_t> truncated = frame(arm, 102);
  truncated.erase(truncated.end() - 4, truncated.end() - 1);
  h.send_raw(truncated);
  // Oversized: 400 bytes without a delimiter.
  h.send_raw(std::vector<std::uint8_t>(400, 0x33));
  h.send_raw(std::vector<std::uint8_t>{0x00});
  // Another protocol version (a good CRC), and an unknown message id.
  link::FrameBuffer buf{};
  {
    std::vector<std::uint8_t> body{static_cast<std::uint8_t>(link::kProtocolVersion + 1U), 0x02, 103, 0, 0x01, 0x00, 0x00};
    const std::uint16_t crc = link::crc16_ccitt(body);
    body.push_back(static_cast<std::uint8_t>(crc & 0xFF));
    body.push_back(static_cast<std::uint8_t>(crc >> 8));
    const std::size_t n = link::cobs_encode(body, buf);
    h.send_raw(std::span<const std::uint8_t>(buf.data(), n));
    h.send_raw(std::vector<std::uint8_t>{0x00});
    std::vector<std::uint8_t> unknown{link::kProtocolVersion, 0x3E, 104, 0};
    const std::uint16_t c2 = link::crc16_ccitt(unknown);
    unknown.push_back(static_cast<std::uint8_t>(c2 & 0xFF));
    unknown.push_back(static_cast<std::uint8_t>(c2 >> 8));
    const std::size_t m = link::cobs_encode(unknown, buf);
    h.send_raw(std::span<const std::uint8_t>(buf.data(), m));
    h.send_raw(std::vector<std::uint8_t>{0x00});
  }
  // A malformed payload: a command frame with one byte too many.
  {
    std::vector<std::uint8_t> body{link::kProtocolVersion, 0x02, 105, 0, 0x01, 0x00, 0x00, 0x00};
    const std::uint16_t crc = link::crc16_ccitt(body);
    body.push_back(static_cast<std::uint8_t>(crc & 0xFF));
    body.push_back(static_cast<std::uint8_t>(crc >> 8));
    const std::size_t n = link::cobs_encode(body, buf);
    h.send_raw(std::span<const std::uint8_t>(buf.data(), n));
    h.send_raw(std::vector<std::uint8_t>{0x00});
  }
  // An unknown command code.
  link::CommandRequest bad = arm;
  bad.command = 77;
  h.send_with(bad, 106);
  b.run(50);
  const std::vector<Received> got = h.receive();
  const link::Counters c = b.application.counters();
  EXPECT_EQ(c.replayed, 2U);
  EXPECT_EQ(c.crc_errors, 1U);   // the corrupt frame
  EXPECT_EQ(c.cobs_errors, 1U);  // the truncated one: its COBS block runs past the delimiter
  EXPECT_EQ(c.oversized, 1U);
  EXPECT_EQ(c.wrong_version, 1U);
  EXPECT_EQ(c.unknown_message, 1U);
  EXPECT_EQ(c.malformed, 1U);
  EXPECT_EQ(c.commands_received, 1U);  // only the first arm
  EXPECT_EQ(c.commands_applied, 1U);
  const auto acks = all_of<link::CommandAck>(got);
  ASSERT_EQ(acks.size(), 1U);
  const auto nacks = all_of<link::Nack>(got);
  ASSERT_EQ(nacks.size(), 6U);  // 2 replays, version, unknown id, malformed, unknown command
  EXPECT_EQ(nacks[0].reason, static_cast<std::uint8_t>(NackReason::kReplayed));
  EXPECT_EQ(nacks[1].reason, static_cast<std::uint8_t>(NackReason::kReplayed));
  EXPECT_EQ(nacks[2].reason, static_cast<std::uint8_t>(NackReason::kWrongVersion));
  EXPECT_EQ(nacks[3].reason, static_cast<std::uint8_t>(NackReason::kUnknownMessage));
  EXPECT_EQ(nacks[4].reason, static_cast<std::uint8_t>(NackReason::kMalformed));
  EXPECT_EQ(nacks[5].reason, static_cast<std::uint8_t>(NackReason::kUnknownCommand));
  // The counters over the link say the same.
  h.set_sequence(107);
  const link::Counters over = ask<link::Counters>(b, h, link::CountersRequest{});
  EXPECT_EQ(over.replayed, 2U);
  EXPECT_EQ(over.crc_errors, 1U);
  EXPECT_EQ(over.cobs_errors, 1U);
  EXPECT_EQ(over.nacks, 6U);
}

TEST(Application, HelloTellsTheHostWhereToContinueItsSequence) {
  Board b;
  Host h(b.port);
  h.send_with(command(Command::kResetFault), 500);
  b.run(5);
  (void)h.receive();
  // A host that starts again (sequence 1 would be a replay) asks Hello first.
  h.set_sequence(1);
  const link::Hello hello = ask<link::Hello>(b, h, link::HelloRequest{});
  EXPECT_EQ(hello.next_rx_sequence, 501U);
  h.set_sequence(hello.next_rx_sequence);
  const link::CommandAck a = ask<link::CommandAck>(b, h, command(Command::kResetFault));
  EXPECT_EQ(a.status, static_cast<std::uint8_t>(link::CommandStatus::kApplied));
}

// ---------------------------------------------------------------- telemetry

/// The coefficients of (19) as the paper defines them below it (Table 1), in double.
ballwheel::model::Coefficients<double> paper_coefficients() {
  const double Iw = 1.71e-3, rw = 0.075, mb = 0.042, rb = 0.011, Ra = 0.6558, Km = 0.0662, g = 9.81;
  const double D = 7 * Iw + 2 * rw * rw * mb;
  const double R = rb + rw;
  return {-2 * rw * Km * Km / (Ra * D * R), g * (5 * Iw + 2 * rw * rw * mb) / (D * R), 2 * rw * Km / (Ra * D * R),
          -7 * Km * Km / (Ra * D),          2 * g * rw * mb / D,                         7 * Km / (Ra * D)};
}

/// (37) with (42), in double, written out from the paper.
double law_37(const ballwheel::model::Coefficients<double>& k, const std::array<double, 4>& K, double x1, double x2,
              double x3, double x4) {
  const double m = k.b * k.r - k.c * k.q;
  const double xi1 = k.r * x1 - k.c * x3, xi2 = k.r * x2 - k.c * x4, xi3 = m * std::sin(x1), xi4 = m * x2 * std::cos(x1);
  const double v = -(K[0] * xi1 + K[1] * xi2 + K[2] * xi3 + K[3] * xi4);
  const double lf4h = -m * x2 * x2 * std::sin(x1) + m * (k.a * x4 + k.b * std::sin(x1)) * std::cos(x1);
  return (v - lf4h) / (k.c * m * std::cos(x1));
}

/// The velocity estimate of docs/velocity-estimation.md in double: the
/// backward difference through the bilinear 2nd-order Butterworth at 50 Hz
/// (direct form I here; the firmware's is transposed direct form II).
class ReferenceEstimator {
 public:
  double update(double angle) {
    if (!primed_) {
      primed_ = true;
      last_ = angle;
      return 0.0;
    }
    const double x = (angle - last_) / 1e-3;
    last_ = angle;
    const double K = std::tan(3.14159265358979323846 * 50.0 * 1e-3);
    const double norm = 1.0 / (1.0 + std::sqrt(2.0) * K + K * K);
    const double b0 = K * K * norm, b1 = 2 * b0, b2 = b0;
    const double a1 = 2 * (K * K - 1) * norm, a2 = (1 - std::sqrt(2.0) * K + K * K) * norm;
    const double y = b0 * x + b1 * x1_ + b2 * x2_ - a1 * y1_ - a2 * y2_;
    x2_ = x1_;
    x1_ = x;
    y2_ = y1_;
    y1_ = y;
    return y;
  }

 private:
  bool primed_ = false;
  double last_ = 0, x1_ = 0, x2_ = 0, y1_ = 0, y2_ = 0;
};

// Every field of every Telemetry frame against a value computed here from the
// fake HAL's codes and the paper's equations (not from the firmware): a wrong
// N (e.g. theta1_dot instead of its square in (16)), a swapped field, a wrong
// conversion or a wrong law fails it.
TEST(Application, EveryTelemetryFieldIsWhatThePaperAndTheRigSay) {
  Board b;
  Host h(b.port);
  b.hw.adc = adc_code_for(-0.1);  // the ball at rest at -0.1 rad, the wheel at the boot count 0
  const float lead_s = 0.004F;  // chosen here, so the check's N has an independent expectation
  (void)ask<link::ParamSetAck>(b, h, set_by_name("controller.normal_force_lead_s", lead_s));
  (void)ask<link::ParamSetAck>(b, h, set_by_name("controller.arm_max_abs_theta1_dot_rad_s", 20.0F));
  (void)ask<link::ParamSetAck>(b, h, set_by_name("controller.arm_max_abs_theta1_rad", 1.0F));
  link::LogControl lc{};
  lc.decimation = 1;
  (void)ask<link::LogAck>(b, h, lc);
  b.run(30);
  (void)h.receive();
  // The loop's estimators are at rest on the last sample: so are these.
  ReferenceEstimator ball, wheel;
  (void)ball.update(theta1_of(b.hw.adc));
  (void)wheel.update(0.0);

  // The script: the wheel turning 3 counts per tick, the ball rising 2 codes per
  // tick (1.06 rad/s), idle for 40 ticks (one tick with 2 skipped periods),
  // then armed: balancing (or faulting: whatever the loop does, each field
  // must match).
  const std::uint32_t tick0 = b.loop.telemetry().tick + 1U;
  std::vector<std::uint16_t> enc, adc, skipped;
  std::vector<std::uint32_t> cost;
  std::uint16_t e = b.hw.encoder;
  std::uint16_t a = b.hw.adc;
  for (int k = 0; k < 200; ++k) {
    e = static_cast<std::uint16_t>(e + 3U);
    a = static_cast<std::uint16_t>(a + 2U);
    b.hw.encoder = e;
    b.hw.adc = a;
    std::uint16_t skip = 0;
    if (k == 20) {
      b.hw.period = static_cast<std::uint16_t>(b.hw.period + 2U);  // two periods without a tick
      skip = 2;
    }
    if (k == 40) h.send(command(Command::kArm));
    b.application.poll();
    const std::uint32_t c = 1000U + 7U * static_cast<std::uint32_t>(k);
    b.tick(c);
    b.application.poll();
    enc.push_back(e);
    adc.push_back(a);
    skipped.push_back(skip);
    cost.push_back(c);
  }
  b.run(20);
  const std::vector<link::Telemetry> t = all_of<link::Telemetry>(h.receive());
  ASSERT_GE(t.size(), 200U);

  const auto k19 = paper_coefficients();
  const std::array<double, 4> K{2019.25, 808.5, 215.25, 6.0};
  const double mb = 0.042, g = 9.81, R = 0.075 + 0.011;
  double last_theta1_dot = 0.0;
  bool balanced = false;
  int checked = 0;
  for (std::size_t i = 0; i < 200; ++i) {
    const link::Telemetry& m = t[i];
    SCOPED_TRACE("tick " + std::to_string(m.tick));
    ASSERT_EQ(m.tick, tick0 + i);
    EXPECT_EQ(m.encoder_count, enc[i]);
    EXPECT_EQ(m.adc_code, adc[i]);
    EXPECT_EQ(m.skipped_periods, skipped[i]);
    EXPECT_EQ(m.tick_cycles, cost[i]);
    // Measured angles: the ADC conversion written out; the encoder's 8000 counts/rev from the boot count.
    const double theta1 = theta1_of(adc[i]);
    EXPECT_NEAR(m.theta1_rad, theta1, 2e-6);
    const double theta2 = enc[i] * 2.0 * 3.14159265358979323846 / 8000.0;
    EXPECT_NEAR(m.theta2_rad, theta2, 1e-5);
    // Estimated rates: the reference filter in double (the float estimate of a
    // float angle: within 1e-3 rad/s).
    const double theta1_dot = ball.update(theta1);
    const double theta2_dot = wheel.update(theta2);
    EXPECT_NEAR(m.theta1_dot_rad_s, theta1_dot, 1e-3 + 1e-4 * std::fabs(theta1_dot));
    EXPECT_NEAR(m.theta2_dot_rad_s, theta2_dot, 1e-3 + 1e-4 * std::fabs(theta2_dot));
    // (16) from the measured angle and the estimated rate, both as sent.
    const double w = m.theta1_dot_rad_s;
    EXPECT_NEAR(m.normal_force_n, mb * g * std::cos(m.theta1_rad) - mb * R * w * w, 2e-6);
    // The check's N: the rate led by lead x its change per tick.
    if (i > 0) {
      const double led = w + lead_s * (w - last_theta1_dot) / 1e-3;
      EXPECT_NEAR(m.normal_force_check_n, mb * g * std::cos(m.theta1_rad) - mb * R * led * led, 1e-5);
    }
    last_theta1_dot = w;
    // Mode and the law.
    const auto mode = static_cast<fw::Mode>(m.mode);
    if (mode == fw::Mode::kBalancing) {
      balanced = true;
      EXPECT_EQ(m.arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
      const double u = law_37(k19, K, m.theta1_rad, m.theta1_dot_rad_s, m.theta2_rad, m.theta2_dot_rad_s);
      EXPECT_NEAR(m.law_v, u, 1e-4 * std::fabs(u) + 1e-4);
      const double clipped = std::max(-20.0, std::min(20.0, static_cast<double>(m.law_v)));
      EXPECT_NEAR(m.commanded_v, clipped, 1e-6);
      EXPECT_EQ((m.law_flags & ballwheel::control::kLawSaturated) != 0, std::fabs(m.law_v) > 20.0F);
      ++checked;
    } else {
      EXPECT_EQ(m.law_v, 0.0F);
      EXPECT_EQ(m.commanded_v, 0.0F);
      if (i < 40) {
        EXPECT_EQ(mode, fw::Mode::kIdle);
        EXPECT_EQ(m.fault, 0U);  // idle: skipped periods are no fault
      }
    }
    // The DAC: 16 V/V around 1.50 V, 12 bits of 3.0 V, nearest code.
    const long code = std::lround((m.commanded_v / 16.0 + 1.5) * 4096.0 / 3.0);
    EXPECT_EQ(m.dac_code, static_cast<std::uint16_t>(std::max(0L, std::min(4095L, code))));
  }
  EXPECT_TRUE(balanced);
  EXPECT_GE(checked, 20);
}

TEST(Application, IdleIsFalseWhileAnyQueueHoldsWorkTheTickLeftAfterPoll) {
  // The main loop sleeps (WFI) only when idle(): each kind of work the tick
  // queues after poll() returned, and each received byte, keeps it awake.
  Board b;
  Host h(b.port);
  b.run(2);
  (void)h.receive();
  EXPECT_TRUE(b.application.idle(b.port.to_board.empty())) << "nothing to do";
  // A command: taken by poll(), applied by the tick, whose result waits.
  h.send(command(Command::kDisarm));
  b.application.poll();
  EXPECT_TRUE(b.application.idle(b.port.to_board.empty())) << "taken, nothing to send until the tick answers";
  b.tick();
  EXPECT_FALSE(b.application.idle(b.port.to_board.empty())) << "the tick's result waits for poll()";
  b.application.poll();
  EXPECT_TRUE(b.application.idle(b.port.to_board.empty()));
  ASSERT_EQ(all_of<link::CommandAck>(h.receive()).size(), 1U);
  // Telemetry queued by the tick.
  h.send(link::LogControl{1});
  b.application.poll();
  b.tick();  // applies the decimation
  b.application.poll();
  b.tick();  // queues this tick's telemetry
  EXPECT_FALSE(b.application.idle(b.port.to_board.empty())) << "the tick's telemetry waits for poll()";
  b.application.poll();
  EXPECT_TRUE(b.application.idle(b.port.to_board.empty()));
  // An unsolicited Hello.
  b.application.announce();
  EXPECT_FALSE(b.application.idle(b.port.to_board.empty()));
  b.application.poll();
  EXPECT_TRUE(b.application.idle(b.port.to_board.empty()));
}

TEST(Application, AnswersComeInTheOrderOfTheRequests) {
  // A parameter read after two commands waits for their acks: answered third.
  Board b;
  Host h(b.port);
  b.run(2);
  (void)h.receive();
  const std::uint16_t c1 = h.send(command(Command::kDisarm));
  const std::uint16_t c2 = h.send(command(Command::kResetFault));
  link::ParamGetRequest get{};
  get.which.id = 5;
  const std::uint16_t g = h.send(get);
  b.application.poll();
  // The read waits for the tick to answer the commands before it; so do bytes
  // behind it: the main loop may sleep until the tick's interrupt.
  EXPECT_TRUE(b.application.idle(false));
  std::vector<std::uint16_t> order;
  for (int i = 0; i < 5 && order.size() < 3; ++i) {
    b.run(1);
    for (const Received& r : h.receive()) {
      if (r.is(MessageId::kCommandAck)) order.push_back(r.as<link::CommandAck>()->request_sequence);
      if (r.is(MessageId::kParamInfo)) order.push_back(r.as<link::ParamInfo>()->request_sequence);
    }
  }
  EXPECT_EQ(order, (std::vector<std::uint16_t>{c1, c2, g}));
}

}  // namespace
