// The loop with each law (issue 13) against a scripted HAL:
//  - each law commands its own voltage from the same measurement (the paper's
//    (37), the linear u = -K_x x with K_x of the poles of K written out from
//    Table 1 and the formulas below (19), and LQR's gains);
//  - the law is changed only while not balancing (reconfigure() refuses it
//    while balancing and the output stays the old law's);
//  - every supervisor check still trips, for each law, with 0 V and the
//    amplifier off;
//  - the reference's clock starts at the arming tick: the setpoint the loop
//    tracks (Telemetry::ref_theta*) is the flat parametrisation of y_ref at
//    the time since arming, computed here in double.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "ballwheel/control/flat_reference.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel_test/fake_peripherals.hpp"

namespace {

namespace fw = ballwheel::firmware;
namespace control = ballwheel::control;
namespace model = ballwheel::model;
using ballwheel::test::FakePeripherals;
using fw::ControlLoop;
using fw::LoopSettings;
using fw::Mode;

/// The rig of docs/hardware.md written out: 1.50 V + 0.1507 x 9.2 V/rad x theta1 into 12 bits of 3.0 V.
std::uint16_t adc_code_for(double theta1_rad) {
  return static_cast<std::uint16_t>(std::lround((1.5 + 0.1507 * 9.2 * theta1_rad) * 4096.0 / 3.0));
}

/// The coefficients of (19) for Table 1, from the formulas below it.
struct Coeffs {
  double a, b, c, p, q, r;
};
Coeffs table1() {
  const double Iw = 1.71e-3, rw = 0.075, mb = 0.042, rb = 0.011, Ra = 0.6558, Km = 0.0662, g = 9.81;
  const double D = 7 * Iw + 2 * rw * rw * mb, R = rb + rw;
  return {-2 * rw * Km * Km / (Ra * D * R), g * (5 * Iw + 2 * rw * rw * mb) / (D * R), 2 * rw * Km / (Ra * D * R),
          -7 * Km * Km / (Ra * D),          2 * g * rw * mb / D,                        7 * Km / (Ra * D)};
}

LoopSettings<float> with_law(float law) {
  LoopSettings<float> s{};
  s.law = law;
  return s;
}

/// One armed tick with the ball at theta1 and the wheel at 0, at rest: the commanded voltage.
float first_command(const LoopSettings<float>& s, double theta1) {
  FakePeripherals hw;
  ControlLoop loop(hw, fw::make_loop_config(s));
  hw.adc = adc_code_for(theta1);
  loop.arm();
  loop.tick();
  EXPECT_EQ(loop.mode(), Mode::kBalancing);
  return loop.telemetry().commanded_v;
}

TEST(LoopLaws, EachLawCommandsItsOwnVoltageFromTheSameMeasurement) {
  const double theta1 = 0.08;
  const double th = (static_cast<double>(adc_code_for(theta1)) * 3.0 / 4096.0 - 1.5) / (0.1507 * 9.2);  // measured
  const Coeffs k = table1();
  const double m = k.b * k.r - k.c * k.q;
  const double K1 = 2019.25, K3 = 215.25;
  // (a): (37) at x = [th 0 0 0]: v = -(K1 r th + K3 m sin th), L_f^4 h = m b sin th cos th.
  const double ua = (-(K1 * k.r * th + K3 * m * std::sin(th)) - m * k.b * std::sin(th) * std::cos(th)) /
                    (k.c * m * std::cos(th));
  // (b): u = -K_x1 th, K_x1 = (K1 r + K3 m + m b) / (c m) (the Jacobian of (37) at 0).
  const double ub = -(K1 * k.r + K3 * m + m * k.b) / (k.c * m) * th;
  // (c): u = -k_theta1 th with the board's LQR gain.
  const double uc = -static_cast<double>(LoopSettings<float>{}.lqr_gains[0]) * th;
  EXPECT_NEAR(first_command(with_law(0), theta1), ua, 1e-4 * std::fabs(ua));
  EXPECT_NEAR(first_command(with_law(1), theta1), ub, 1e-4 * std::fabs(ub));
  EXPECT_NEAR(first_command(with_law(2), theta1), uc, 1e-4 * std::fabs(uc));
  // Near the top (a) and (b) nearly agree; LQR pushes harder (34 V/rad against 23).
  EXPECT_NEAR(ua, ub, 0.01 * std::fabs(ub));
  EXPECT_LT(uc, 1.4 * ub);
}

TEST(LoopLaws, TheLawChangesOnlyWhileNotBalancing) {
  FakePeripherals hw;
  ControlLoop loop(hw, fw::default_loop_config());
  hw.adc = adc_code_for(0.05);
  loop.arm();
  loop.tick();
  ASSERT_EQ(loop.mode(), Mode::kBalancing);
  const float paper = loop.telemetry().commanded_v;
  const fw::PreparedConfig lqr = fw::prepare(fw::make_loop_config(with_law(2)));
  EXPECT_FALSE(loop.reconfigure(lqr));
  EXPECT_EQ(loop.config().law.kind, control::LawKind::kLinearizing);
  loop.tick();
  EXPECT_NEAR(loop.telemetry().commanded_v, paper, 0.02F);  // still (37): the same ball, the same answer
  loop.disarm();
  loop.tick();
  ASSERT_EQ(loop.mode(), Mode::kIdle);
  EXPECT_TRUE(loop.reconfigure(lqr));
  EXPECT_EQ(loop.config().law.kind, control::LawKind::kLqr);
  loop.arm();
  loop.tick();
  ASSERT_EQ(loop.mode(), Mode::kBalancing);
  EXPECT_LT(loop.telemetry().commanded_v, 1.3F * paper);  // LQR's larger theta1 gain
}

// The supervisor is the loop's, not the law's: each check trips for each law.
TEST(LoopLaws, EverySupervisorCheckStaysForEachLaw) {
  for (const float law : {0.0F, 1.0F, 2.0F}) {
    SCOPED_TRACE(law);
    LoopSettings<float> s = with_law(law);
    s.arm_max_abs_theta1_rad = 1.0F;
    s.saturation_v = 5.0F;  // so that every law saturates at 0.3 rad
    const fw::LoopConfig cfg = fw::make_loop_config(s);
    const auto expect_fault = [&](auto script, fw::FaultReason reason, int within) {
      FakePeripherals hw;
      ControlLoop loop(hw, cfg);
      loop.arm();
      int k = 0;
      for (; k < within && loop.mode() != Mode::kFault; ++k) {
        script(hw, k);
        loop.tick();
      }
      EXPECT_EQ(loop.telemetry().fault, reason);
      EXPECT_EQ(hw.dac, 2048U);  // 0 V
      EXPECT_FALSE(hw.amplifier);
      return k;
    };
    // |theta1| beyond 0.9 rad (armed inside the widened window): that tick.
    EXPECT_EQ(expect_fault([](FakePeripherals& hw, int) { hw.adc = adc_code_for(0.95); },
                           fw::FaultReason::kTheta1OutOfRange, 5),
              1);
    // A jump of 50 codes between two ticks: that tick.
    EXPECT_EQ(expect_fault([](FakePeripherals& hw, int k) { hw.adc = static_cast<std::uint16_t>(k == 0 ? 2100 : 2150); },
                           fw::FaultReason::kBallSensorJump, 5),
              2);
    // Saturated for longer than 0.1 s: the 101st saturated tick. The ball held at 0.3 rad
    // (its code alternating by one, so that the frozen check does not trip first).
    EXPECT_EQ(expect_fault([](FakePeripherals& hw, int k) { hw.adc = static_cast<std::uint16_t>(adc_code_for(0.3) + k % 2); },
                           fw::FaultReason::kSaturationTooLong, 200),
              101);
  }
}

TEST(LoopReference, TheSetpointIsTheReferenceAtTheTimeSinceArming) {
  LoopSettings<float> s{};
  s.law = 2;
  s.reference_kind = 1;
  s.reference_start_s = 0.01F;
  s.reference_theta2_start_rad = 0.5F;
  s.reference_theta2_end_rad = 2.0F;
  s.reference_duration_s = 0.5F;
  s.amplifier_current_limit_a = 100.0F;  // a fast move (about 9 A nominally): the clock is the subject here
  ASSERT_TRUE(fw::validate(s).ok());
  FakePeripherals hw;
  ControlLoop loop(hw, fw::make_loop_config(s));
  for (int i = 0; i < 7; ++i) loop.tick();  // idle first: the reference's clock has not started
  EXPECT_EQ(loop.telemetry().ref_theta2_rad, 0.0F);
  control::ReferenceSpec<double> ref{};
  ref.kind = control::ReferenceKind::kPointToPoint;
  ref.start_s = 0.01;
  ref.theta2_start_rad = 0.5;
  ref.theta2_end_rad = 2.0;
  ref.duration_s = 0.5;
  const model::Coefficients<double> k = model::coefficients(model::table1<double>());
  const auto expect_at = [&](int n) {
    const control::Setpoint<double> sp = control::setpoint(k, control::flat_output(ref, n * 1e-3));
    EXPECT_NEAR(loop.telemetry().ref_theta2_rad, sp.x[2], 1e-5) << "tick " << n << " after arming";
    EXPECT_NEAR(loop.telemetry().ref_theta1_rad, sp.x[0], 1e-5) << "tick " << n << " after arming";
  };
  hw.adc = adc_code_for(0.01);
  loop.arm();
  for (int n = 0; n < 600; ++n) {
    loop.tick();
    if (n % 2 == 0) hw.adc = static_cast<std::uint16_t>(hw.adc ^ 1U);  // the ball moves by a code
    ASSERT_EQ(loop.mode(), Mode::kBalancing) << n;
    expect_at(n);
  }
  EXPECT_NEAR(loop.telemetry().ref_theta2_rad, 2.0F, 1e-6F);  // the move ended at 0.51 s
  // Disarmed, it reads 0; armed again, the reference starts over.
  loop.disarm();
  loop.tick();
  EXPECT_EQ(loop.telemetry().ref_theta2_rad, 0.0F);
  loop.arm();
  loop.tick();
  expect_at(0);
  EXPECT_NEAR(loop.telemetry().ref_theta2_rad, 0.5F, 1e-6F);
}

TEST(LoopReference, WithoutAReferenceTheSetpointIsZero) {
  FakePeripherals hw;
  ControlLoop loop(hw, fw::default_loop_config());
  hw.adc = adc_code_for(0.05);
  loop.arm();
  loop.tick();
  EXPECT_EQ(loop.telemetry().ref_theta1_rad, 0.0F);
  EXPECT_EQ(loop.telemetry().ref_theta2_rad, 0.0F);
  EXPECT_EQ(fw::default_loop_config().reference.kind, control::ReferenceKind::kNone);
  EXPECT_EQ(fw::default_loop_config().law.kind, control::LawKind::kLinearizing);
}

}  // namespace
