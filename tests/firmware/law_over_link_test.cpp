// The law and the reference set over the link (issue 13), through the
// board's application layer (firmware/app) on a fake byte link: the law is
// selected while idle and the selection is refused while balancing (the loop
// keeps its law); an unstable LQR gain and an infeasible reference are
// refused with their reason, their parameter and the limit; a feasible
// reference set in one request reaches the loop.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "ballwheel/control/flat_reference.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel_test/link_rig.hpp"

namespace {

namespace fw = ballwheel::firmware;
namespace link = ballwheel::link;
namespace control = ballwheel::control;
using ballwheel::test::Board;
using ballwheel::test::command;
using ballwheel::test::Host;
using ballwheel::test::Received;
using ballwheel::test::set_by_name;
using link::Command;
using link::NackReason;

std::uint16_t adc_code_for(double theta1_rad) {
  return static_cast<std::uint16_t>(std::lround((1.5 + 0.1507 * 9.2 * theta1_rad) * 4096.0 / 3.0));
}

/// The request, then the board's one answer of kind M (run until it comes).
template <class M, class R>
M ask(Board& b, Host& h, const R& request) {
  h.send(request);
  for (int i = 0; i < 200; ++i) {
    b.run(1);
    for (const Received& r : h.receive()) {
      if (r.is(M::kId)) {
        const auto m = r.template as<M>();
        EXPECT_TRUE(m.has_value());
        return m.value_or(M{});
      }
      EXPECT_FALSE(r.is(link::MessageId::kNack)) << "an unexpected Nack";
    }
  }
  ADD_FAILURE() << "no answer of id " << static_cast<int>(M::kId);
  return M{};
}

link::ParamSetRequest set_all(const std::vector<std::pair<const char*, float>>& values) {
  link::ParamSetRequest r{};
  for (const auto& [name, v] : values) r.values.push_back(set_by_name(name, v).values.items[0]);
  return r;
}

TEST(LawOverTheLink, SelectedWhileIdleRefusedWhileBalancing) {
  Board b;
  Host h(b.port);
  b.hw.adc = adc_code_for(0.02);
  b.run(30);
  ASSERT_EQ(b.loop.config().law.kind, control::LawKind::kLinearizing);
  (void)ask<link::ParamSetAck>(b, h, set_by_name("controller.law", 2.0F));
  EXPECT_EQ(b.loop.config().law.kind, control::LawKind::kLqr);
  EXPECT_EQ(b.loop.config().law.state_gains[0], fw::LoopSettings<float>{}.lqr_gains[0]);
  const link::CommandAck armed = ask<link::CommandAck>(b, h, command(Command::kArm));
  ASSERT_EQ(armed.arm, static_cast<std::uint8_t>(fw::ArmResult::kArmed));
  ASSERT_EQ(b.loop.mode(), fw::Mode::kBalancing);
  // While balancing: refused, and the loop keeps its law.
  for (const float law : {0.0F, 1.0F}) {
    const link::Nack n = ask<link::Nack>(b, h, set_by_name("controller.law", law));
    EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kRefusedBalancing));
    EXPECT_EQ(b.loop.config().law.kind, control::LawKind::kLqr);
    EXPECT_EQ(b.application.settings().law, 2.0F);
  }
  EXPECT_EQ(b.loop.mode(), fw::Mode::kBalancing);
  // Disarmed: accepted.
  (void)ask<link::CommandAck>(b, h, command(Command::kDisarm));
  ASSERT_EQ(b.loop.mode(), fw::Mode::kIdle);
  (void)ask<link::ParamSetAck>(b, h, set_by_name("controller.law", 1.0F));
  EXPECT_EQ(b.loop.config().law.kind, control::LawKind::kPolePlacement);
  EXPECT_NEAR(b.loop.config().law.state_gains[0], 22.81F, 0.005F);  // the paper's poles on the Jacobian
  // Not a law: above the maximum (2), a fraction: not a whole number.
  link::Nack n = ask<link::Nack>(b, h, set_by_name("controller.law", 3.0F));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kAboveMaximum));
  EXPECT_EQ(n.param_id, 32U);
  EXPECT_EQ(n.bound, 2.0F);
  n = ask<link::Nack>(b, h, set_by_name("controller.law", 0.5F));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kNotInteger));
}

TEST(LawOverTheLink, AnUnstableLqrGainIsRefusedWhenItWouldBeUsed) {
  Board b;
  Host h(b.port);
  b.run(5);
  // -34 V/rad pushes the falling ball further: with law lqr it would not stabilize the board's model.
  const link::Nack n =
      ask<link::Nack>(b, h, set_all({{"controller.law", 2.0F}, {"controller.lqr.k_theta1", -34.0F}}));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kUnstableStateFeedback));
  EXPECT_EQ(n.param_id, 33U);
  EXPECT_EQ(b.loop.config().law.kind, control::LawKind::kLinearizing);  // all or none
  EXPECT_EQ(b.application.settings().lqr_gains[0], fw::LoopSettings<float>{}.lqr_gains[0]);
}

TEST(LawOverTheLink, AReferenceIsCheckedBeforeItReachesTheLoop) {
  Board b;
  Host h(b.port);
  b.run(5);
  // 1 rad in 0.3 s: 20.03 V nominally, over (1 - 0.2) x 20 V.
  const link::Nack n = ask<link::Nack>(b, h,
                                       set_all({{"reference.kind", 1.0F},
                                                {"reference.theta2_end_rad", 1.0F},
                                                {"reference.duration_s", 0.3F}}));
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kInfeasibleReference));
  EXPECT_EQ(n.param_id, 37U);
  EXPECT_NEAR(n.bound, 16.0F, 1e-5F);
  EXPECT_EQ(b.loop.config().reference.kind, control::ReferenceKind::kNone);
  // The same move in 2 s: 0.11 V. Accepted, and the loop has it.
  (void)ask<link::ParamSetAck>(b, h,
                               set_all({{"reference.kind", 1.0F},
                                        {"reference.theta2_end_rad", 1.0F},
                                        {"reference.duration_s", 2.0F}}));
  EXPECT_EQ(b.loop.config().reference.kind, control::ReferenceKind::kPointToPoint);
  EXPECT_EQ(b.loop.config().reference.theta2_end_rad, 1.0F);
  EXPECT_EQ(b.loop.config().reference.duration_s, 2.0F);
  // A later change that would make it infeasible (a lower saturation) is refused too.
  const link::Nack low = ask<link::Nack>(b, h, set_by_name("controller.saturation_v", 0.1F));
  EXPECT_EQ(low.reason, static_cast<std::uint8_t>(NackReason::kInfeasibleReference));
  EXPECT_EQ(b.loop.config().law.saturation_v, 20.0F);
}

// The board checks a reference's current against its amplifier's rating
// (controller.amplifier_current_limit_a, the paper's 2.75 A): one turn in 1 s
// needs 2.69 V, well inside the voltage, but 2.91 A nominally, over 0.8 x 2.75 A:
// refused with that bound; accepted once the rating is raised to 4 A.
TEST(LawOverTheLink, AReferenceNeedingMoreCurrentThanTheAmplifierGivesIsRefused) {
  Board b;
  Host h(b.port);
  b.run(5);
  const auto turn = set_all({{"reference.kind", 1.0F}, {"reference.theta2_end_rad", 6.2831853F},
                             {"reference.duration_s", 1.0F}});
  const link::Nack n = ask<link::Nack>(b, h, turn);
  EXPECT_EQ(n.reason, static_cast<std::uint8_t>(NackReason::kInfeasibleReference));
  EXPECT_EQ(n.param_id, 37U);
  EXPECT_NEAR(n.bound, 2.2F, 1e-5F);
  EXPECT_EQ(b.loop.config().reference.kind, control::ReferenceKind::kNone);
  (void)ask<link::ParamSetAck>(b, h, set_by_name("controller.amplifier_current_limit_a", 4.0F));
  (void)ask<link::ParamSetAck>(b, h, turn);
  EXPECT_EQ(b.loop.config().reference.kind, control::ReferenceKind::kPointToPoint);
}

}  // namespace
