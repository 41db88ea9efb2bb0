// The parameter table (firmware/parameters.hpp): its defaults are the paper's
// and the documented supervisor's, each row reaches the LoopConfig field it
// says it lives in, validate() refuses what a real rig cannot have and names
// the bound, every corner of the ranges gives finite bounds inside their
// integer types, and the set hash is the CRC-32 docs/link.md defines. The
// expected numbers are written out here from the paper (Table 1, the gains of
// its results section, the formulas below (19)) and docs/safety.md.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <complex>
#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "ballwheel/control/pole_placement.hpp"
#include "ballwheel/control/state_feedback.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel_test/fake_peripherals.hpp"

namespace {

namespace fw = ballwheel::firmware;
using fw::kParameterTable;
using fw::LoopConfig;
using fw::LoopSettings;
using fw::ParamError;

TEST(ParameterTable, IdsAndNamesAreUniqueAndEveryDefaultIsValid) {
  std::set<std::uint16_t> ids;
  std::set<std::string> names;
  for (const auto& row : kParameterTable<float>) {
    EXPECT_NE(row.id, 0U) << row.name;
    EXPECT_TRUE(ids.insert(row.id).second) << "id " << row.id << " twice";
    EXPECT_TRUE(names.insert(row.name).second) << row.name << " twice";
    EXPECT_LE(std::string(row.name).size(), ballwheel::link::kMaxNameLength) << row.name << ": longer than the link carries";
    EXPECT_LE(std::string(row.unit).size(), ballwheel::link::kMaxUnitLength) << row.name;
    EXPECT_FALSE(std::string(row.unit).empty()) << row.name;
    EXPECT_FALSE(std::string(row.meaning).empty()) << row.name;
    EXPECT_LT(row.minimum, row.maximum) << row.name;
    EXPECT_TRUE(fw::check_value(row, row.default_value()).ok()) << row.name;
    // Integer rows stay where a float holds every integer exactly.
    if (row.type != fw::ParamType::kFloat) {
      EXPECT_LE(std::fabs(row.maximum), 16777216.0F) << row.name;
    }
  }
  EXPECT_TRUE(fw::validate(LoopSettings<float>{}).ok());
  EXPECT_TRUE(fw::validate(LoopSettings<double>{}).ok());
  // Both instantiations are the same table.
  for (std::size_t i = 0; i < fw::kParamCount; ++i) {
    EXPECT_EQ(kParameterTable<float>[i].id, kParameterTable<double>[i].id);
    EXPECT_EQ(static_cast<float>(kParameterTable<double>[i].default_value()), kParameterTable<float>[i].default_value())
        << kParameterTable<float>[i].name;
  }
}

TEST(ParameterTable, DefaultGainsAreThoseThePapersPolesGive) {
  // Results section: poles {-1 +- j14, -2 +- j2.5} <-> K = [2019.25 808.5 215.25 6].
  const LoopSettings<float> d{};
  EXPECT_EQ(d.gains[0], 2019.25F);
  EXPECT_EQ(d.gains[1], 808.5F);
  EXPECT_EQ(d.gains[2], 215.25F);
  EXPECT_EQ(d.gains[3], 6.0F);
  const ballwheel::control::Poles<double> poles{std::complex<double>(-1, 14), std::complex<double>(-1, -14),
                                                std::complex<double>(-2, 2.5), std::complex<double>(-2, -2.5)};
  const auto K = ballwheel::control::place_chain_of_integrators(poles).gains;
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(static_cast<float>(K[i]), d.gains[i]) << i;
}

/// The coefficients of (19) as the paper defines them below it, in double.
struct PaperCoefficients {
  double a, b, c, p, q, r;
};
PaperCoefficients table1_coefficients() {
  const double Iw = 1.71e-3, rw = 0.075, mb = 0.042, rb = 0.011, Ra = 0.6558, Km = 0.0662, g = 9.81;
  const double D = 7 * Iw + 2 * rw * rw * mb;
  const double R = rb + rw;
  return {-2 * rw * Km * Km / (Ra * D * R), g * (5 * Iw + 2 * rw * rw * mb) / (D * R), 2 * rw * Km / (Ra * D * R),
          -7 * Km * Km / (Ra * D),          2 * g * rw * mb / D,                         7 * Km / (Ra * D)};
}

/// The DC group delay of the default velocity filter [s], as the centroid of
/// its impulse response, sum n h[n] / sum h[n] (a route independent of the
/// firmware's -z H'(z) / H(z) algebra): the bilinear 2nd-order Butterworth at
/// 50 Hz, 1 kHz, in double.
double butterworth_dc_group_delay_s() {
  const double T = 1e-3;
  const double K = std::tan(3.14159265358979323846 * 50.0 * T);
  const double norm = 1.0 / (1.0 + std::sqrt(2.0) * K + K * K);
  const double b0 = K * K * norm, b1 = 2 * b0, b2 = b0;
  const double a1 = 2 * (K * K - 1) * norm, a2 = (1 - std::sqrt(2.0) * K + K * K) * norm;
  double y1 = 0, y2 = 0, sum = 0, moment = 0;
  for (int n = 0; n < 20000; ++n) {
    const double x0 = n == 0 ? 1.0 : 0.0, x1 = n == 1 ? 1.0 : 0.0, x2 = n == 2 ? 1.0 : 0.0;
    const double y = b0 * x0 + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
    sum += y;
    moment += n * y;
    y2 = y1;
    y1 = y;
  }
  return moment / sum * T;
}

TEST(ParameterTable, DefaultConfigurationIsThePapersAndTheDocumentedSupervisor) {
  const LoopConfig c = fw::default_loop_config();
  const PaperCoefficients k = table1_coefficients();
  // float arithmetic of a few operations: a few ulp.
  EXPECT_NEAR(c.law.coefficients.a, k.a, 1e-6 * std::fabs(k.a));
  EXPECT_NEAR(c.law.coefficients.b, k.b, 1e-6 * std::fabs(k.b));
  EXPECT_NEAR(c.law.coefficients.c, k.c, 1e-6 * std::fabs(k.c));
  EXPECT_NEAR(c.law.coefficients.p, k.p, 1e-6 * std::fabs(k.p));
  EXPECT_NEAR(c.law.coefficients.q, k.q, 1e-6 * std::fabs(k.q));
  EXPECT_NEAR(c.law.coefficients.r, k.r, 1e-6 * std::fabs(k.r));
  EXPECT_EQ(c.law.gains[0], 2019.25F);
  EXPECT_EQ(c.law.gains[3], 6.0F);
  EXPECT_EQ(c.law.saturation_v, 20.0F);  // the paper's +-20 V
  EXPECT_EQ(c.velocity_filter.cutoff_hz, 50.0F);
  EXPECT_EQ(c.velocity_filter.order, 2U);
  EXPECT_EQ(c.velocity_filter.sample_period_s, 0.001F);
  EXPECT_EQ(c.plant.wheel_inertia_kg_m2, 1.71e-3F);
  EXPECT_EQ(c.plant.motor_constant_n_m_per_a, 0.0662F);
  // docs/safety.md's numbers.
  EXPECT_EQ(c.arm_max_abs_theta1_rad, 0.15F);
  EXPECT_EQ(c.arm_max_abs_theta1_dot_rad_s, 0.5F);
  EXPECT_EQ(c.normal_force_margin_n, 0.02F);
  EXPECT_EQ(c.max_abs_theta1_rad, 0.9F);
  EXPECT_EQ(c.max_saturated_ticks, 100U);  // 0.1 s
  EXPECT_EQ(c.adc_rail_margin_codes, 8U);
  EXPECT_EQ(c.frozen_lead_in_ticks, 20U);
  EXPECT_EQ(c.frozen_window_ticks, 50U);
  EXPECT_EQ(c.frozen_wheel_rate_margin_rad_s, 0.25F);
  EXPECT_EQ(c.max_frozen_ticks, 500U);
  EXPECT_TRUE(c.supervise_tick_timing);
  EXPECT_EQ(c.max_main_loop_silence_ticks, 100U);  // issue 10: 100 ms
  EXPECT_EQ(c.encoder_index_theta2_rad, 0.0F);
  // Derived: sqrt(9.81 / 0.086) = 10.68 rad/s = 10.68 mrad per tick = 20.2
  // codes of 5.28e-4 rad, rounded up, + 2 = 23; 1.25 x 20 / 0.0662 x 1 ms x
  // 8000 / 2 pi = 480.8 -> 481 counts; the lead T/2 + the filter's delay.
  const double q = 3.0 / 4096.0 / (0.1507 * 9.2);
  EXPECT_EQ(c.max_adc_step_codes, static_cast<int>(std::ceil(std::sqrt(9.81 / 0.086) * 1e-3 / q)) + 2);
  EXPECT_EQ(c.max_adc_step_codes, 23U);
  EXPECT_EQ(c.max_encoder_step_counts, 481);
  EXPECT_NEAR(c.normal_force_lead_s, 0.5e-3 + butterworth_dc_group_delay_s(), 1e-6);
  EXPECT_NEAR(c.normal_force_lead_s, 5.0e-3, 0.05e-3);
}

/// For each stable id: a valid value other than the default, and where that
/// value must appear in the LoopConfig (written out here, independently of
/// the table's own lives_in text).
struct Reach {
  double value;
  std::function<double(const LoopConfig&)> field;
  double expected;  ///< the field's value (the value converted to the field's unit)
  /// What else the row needs set to be in use (the LQR gains: law lqr); none by default.
  std::function<void(LoopSettings<float>&)> context = {};
};
std::map<std::uint16_t, Reach> reaches() {
  std::map<std::uint16_t, Reach> m;
  m[1] = {2000, [](const LoopConfig& c) { return c.law.gains[0]; }, 2000};
  m[2] = {800, [](const LoopConfig& c) { return c.law.gains[1]; }, 800};
  m[3] = {220, [](const LoopConfig& c) { return c.law.gains[2]; }, 220};
  m[4] = {7, [](const LoopConfig& c) { return c.law.gains[3]; }, 7};
  m[5] = {15, [](const LoopConfig& c) { return c.law.saturation_v; }, 15};
  m[6] = {40, [](const LoopConfig& c) { return c.velocity_filter.cutoff_hz; }, 40};
  m[7] = {3, [](const LoopConfig& c) { return c.velocity_filter.order; }, 3};
  m[8] = {0.1, [](const LoopConfig& c) { return c.arm_max_abs_theta1_rad; }, 0.1F};
  m[9] = {0.25, [](const LoopConfig& c) { return c.arm_max_abs_theta1_dot_rad_s; }, 0.25};
  m[10] = {0.05, [](const LoopConfig& c) { return c.normal_force_margin_n; }, 0.05F};
  m[11] = {0.003, [](const LoopConfig& c) { return c.normal_force_lead_s; }, 0.003F};
  m[12] = {0.8, [](const LoopConfig& c) { return c.max_abs_theta1_rad; }, 0.8F};
  m[13] = {0.05, [](const LoopConfig& c) { return c.max_saturated_ticks; }, 50};  // 0.05 s at 1 kHz
  m[14] = {10, [](const LoopConfig& c) { return c.adc_rail_margin_codes; }, 10};
  m[15] = {30, [](const LoopConfig& c) { return c.frozen_lead_in_ticks; }, 30};
  m[16] = {40, [](const LoopConfig& c) { return c.frozen_window_ticks; }, 40};
  m[17] = {0.5, [](const LoopConfig& c) { return c.frozen_wheel_rate_margin_rad_s; }, 0.5};
  m[18] = {600, [](const LoopConfig& c) { return c.max_frozen_ticks; }, 600};
  m[19] = {0.01, [](const LoopConfig& c) { return c.board.ball_zero_offset_rad; }, 0.01F};
  m[20] = {9.0, [](const LoopConfig& c) { return c.board.ball_sensor_v_per_rad; }, 9.0};
  m[21] = {-1, [](const LoopConfig& c) { return c.board.ball_sign; }, -1};
  m[22] = {-1, [](const LoopConfig& c) { return c.board.encoder_sign; }, -1};
  m[23] = {2e-3, [](const LoopConfig& c) { return c.plant.wheel_inertia_kg_m2; }, 2e-3F};
  m[24] = {0.08, [](const LoopConfig& c) { return c.plant.wheel_radius_m; }, 0.08F};
  m[25] = {0.05, [](const LoopConfig& c) { return c.plant.ball_mass_kg; }, 0.05F};
  m[26] = {0.012, [](const LoopConfig& c) { return c.plant.ball_radius_m; }, 0.012F};
  m[27] = {0.7, [](const LoopConfig& c) { return c.plant.armature_resistance_ohm; }, 0.7F};
  m[28] = {0.07, [](const LoopConfig& c) { return c.plant.motor_constant_n_m_per_a; }, 0.07F};
  m[29] = {9.8, [](const LoopConfig& c) { return c.plant.gravity_m_s2; }, 9.8F};
  m[30] = {250, [](const LoopConfig& c) { return c.max_main_loop_silence_ticks; }, 250};
  m[31] = {0.5, [](const LoopConfig& c) { return c.encoder_index_theta2_rad; }, 0.5};
  // Issue 13: the law (its kind) and the LQR gains (in use with law lqr), the reference.
  m[32] = {2, [](const LoopConfig& c) { return static_cast<double>(c.law.kind); }, 2};
  const auto lqr = [](LoopSettings<float>& s) { s.law = 2; };
  m[33] = {40, [](const LoopConfig& c) { return c.law.state_gains[0]; }, 40, lqr};
  m[34] = {4.5, [](const LoopConfig& c) { return c.law.state_gains[1]; }, 4.5, lqr};
  m[35] = {-1.5, [](const LoopConfig& c) { return c.law.state_gains[2]; }, -1.5, lqr};
  m[36] = {-0.75, [](const LoopConfig& c) { return c.law.state_gains[3]; }, -0.75, lqr};
  m[37] = {2, [](const LoopConfig& c) { return static_cast<double>(c.reference.kind); }, 2};
  m[38] = {2.5, [](const LoopConfig& c) { return c.reference.start_s; }, 2.5};
  m[39] = {0.5, [](const LoopConfig& c) { return c.reference.theta2_start_rad; }, 0.5};
  m[40] = {3, [](const LoopConfig& c) { return c.reference.theta2_end_rad; }, 3};
  m[41] = {4, [](const LoopConfig& c) { return c.reference.duration_s; }, 4};
  m[42] = {0.25, [](const LoopConfig& c) { return c.reference.amplitude_rad; }, 0.25};
  m[43] = {1.5, [](const LoopConfig& c) { return c.reference.frequency_hz; }, 1.5};
  m[44] = {1.5, [](const LoopConfig& c) { return c.reference.ramp_s; }, 1.5};
  return m;
}

/// Rows that live in validate() only (the feasibility check's headroom and
/// the amplifier's current rating): tested below.
bool lives_in_validation(std::uint16_t id) { return id == 45 || id == 46; }

TEST(ParameterTable, EachRowReachesTheFieldItLivesIn) {
  const std::map<std::uint16_t, Reach> m = reaches();
  const LoopConfig base = fw::default_loop_config();
  for (const auto& row : kParameterTable<float>) {
    SCOPED_TRACE(row.name);
    if (lives_in_validation(row.id)) continue;
    const auto it = m.find(row.id);
    ASSERT_NE(it, m.end()) << "a row this test does not know: give it an entry";
    const Reach& r = it->second;
    LoopSettings<float> s{};
    if (r.context) r.context(s);
    ASSERT_NE(r.field(fw::make_loop_config(s)), r.expected) << "the test value must differ from the default";
    row.set(s, static_cast<float>(r.value));
    ASSERT_TRUE(fw::validate(s).ok());
    const LoopConfig c = fw::make_loop_config(s);
    EXPECT_EQ(r.field(c), r.expected);
  }
  // The controller's model reaches the law's coefficients too (r = 7 K_m / (R_a D)).
  LoopSettings<float> s{};
  s.model.motor_constant_n_m_per_a = 0.07F;
  EXPECT_GT(fw::make_loop_config(s).law.coefficients.r, base.law.coefficients.r * 1.05F);
}

TEST(ParameterValidation, RefusesWithTheOffendingParameterAndTheBound) {
  const auto& cutoff = *fw::find_parameter<float>("controller.velocity_filter_cutoff_hz");
  EXPECT_EQ(cutoff.id, 6U);
  fw::ParamCheck<float> c = fw::check_value(cutoff, 600.0F);
  EXPECT_EQ(c.error, ParamError::kAboveMaximum);
  EXPECT_EQ(c.id, 6U);
  EXPECT_EQ(c.bound, 450.0F);
  c = fw::check_value(cutoff, 0.5F);
  EXPECT_EQ(c.error, ParamError::kBelowMinimum);
  EXPECT_EQ(c.bound, 1.0F);
  EXPECT_EQ(fw::check_value(cutoff, NAN).error, ParamError::kNotFinite);
  EXPECT_EQ(fw::check_value(cutoff, INFINITY).error, ParamError::kNotFinite);
  EXPECT_EQ(fw::check_value(*fw::find_parameter<float>("controller.velocity_filter_order"), 2.5F).error,
            ParamError::kNotInteger);
  EXPECT_EQ(fw::check_value(*fw::find_parameter<float>("controller.encoder_sign"), 0.0F).error, ParamError::kNotASign);
  EXPECT_TRUE(fw::check_value(*fw::find_parameter<float>("controller.encoder_sign"), -1.0F).ok());
  // Issue 9, item 10: values no rig has, which once overflowed derive_physical_limits.
  c = fw::check_value(*fw::find_parameter<float>("controller.model.motor_constant_n_m_per_a"), 1e-8F);
  EXPECT_EQ(c.error, ParamError::kBelowMinimum);
  EXPECT_EQ(c.id, 28U);
  EXPECT_EQ(fw::check_value(*fw::find_parameter<float>("controller.model.gravity_m_s2"), 1e20F).error,
            ParamError::kAboveMaximum);
  // s^4 + s^3 + s^2 + s + 1e6 has roots in the right half plane (K4 K3 K2 = 1 < K2^2 + K4^2 K1).
  LoopSettings<float> s{};
  s.gains = {1e6F, 1.0F, 1.0F, 1.0F};
  c = fw::validate(s);
  EXPECT_EQ(c.error, ParamError::kUnstableGains);
  EXPECT_EQ(c.id, 1U);
  EXPECT_EQ(fw::find_parameter<float>(std::uint16_t{999}), nullptr);
  EXPECT_EQ(fw::find_parameter<float>("controller.nonsense"), nullptr);
}

/// K1..K4 of (s^2 + p s + q)(s^2 + a s + b) = s^4 + K4 s^3 + K3 s^2 + K2 s + K1,
/// expanded here: the roots are known by construction.
ballwheel::control::Gains<float> gains_of_factors(double p, double q, double a, double b) {
  return {static_cast<float>(q * b), static_cast<float>(p * b + a * q), static_cast<float>(b + a * p + q),
          static_cast<float>(a + p)};
}

TEST(ParameterValidation, GainsAreStableExactlyWhenEveryRootIsInTheOpenLeftHalfPlane) {
  // Every coefficient positive and K4 K3 > K2 in all three, so only the last
  // Routh-Hurwitz condition decides: s^2 - 0.1 s + 1 has roots at
  // 0.05 +- 1j (unstable), s^2 + 1 at +-1j (on the axis: not stable either),
  // s^2 + 0.1 s + 1 at -0.05 +- 1j; the other factor, s^2 + 2 s + 2, at -1 +- 1j.
  LoopSettings<float> s{};
  s.gains = gains_of_factors(-0.1, 1.0, 2.0, 2.0);
  EXPECT_EQ(fw::validate(s).error, ParamError::kUnstableGains);
  s.gains = gains_of_factors(0.0, 1.0, 2.0, 2.0);
  EXPECT_EQ(fw::validate(s).error, ParamError::kUnstableGains);
  s.gains = gains_of_factors(0.1, 1.0, 2.0, 2.0);
  EXPECT_TRUE(fw::validate(s).ok());
}

/// A tick of the loop at rest on the fake HAL, for a configuration at a corner.
bool runs_finite(const LoopConfig& cfg) {
  ballwheel::test::FakePeripherals hw;
  fw::ControlLoop loop(hw, cfg);
  loop.arm();
  for (int i = 0; i < 20; ++i) {
    loop.tick();
    const fw::Telemetry& t = loop.telemetry();
    if (!std::isfinite(t.theta1_dot_rad_s) || !std::isfinite(t.normal_force_check_n) || !std::isfinite(t.commanded_v)) {
      return false;
    }
  }
  return true;
}

TEST(ParameterValidation, EveryCornerOfTheRangesGivesFiniteBoundsInsideTheirTypes) {
  int corners = 0;
  for (const auto& row : kParameterTable<float>) {
    for (const float v : {row.minimum, row.maximum}) {
      LoopSettings<float> s{};
      row.set(s, v);
      if (!fw::validate(s).ok()) continue;  // a single gain at its bound can fail Routh-Hurwitz
      ++corners;
      SCOPED_TRACE(std::string(row.name) + " = " + std::to_string(v));
      const LoopConfig c = fw::make_loop_config(s);
      EXPECT_GE(c.max_adc_step_codes, 3U);
      EXPECT_LT(c.max_adc_step_codes, 4096U);
      EXPECT_GT(c.max_encoder_step_counts, 0);
      EXPECT_LT(c.max_encoder_step_counts, 32768);  // below half the 16-bit counter: unwrapping still works
      EXPECT_TRUE(std::isfinite(c.normal_force_lead_s));
      EXPECT_EQ(fw::prepare(c).filter_error, ballwheel::control::FilterError::kNone);
      EXPECT_TRUE(runs_finite(c));
    }
  }
  EXPECT_GE(corners, 50);
}

TEST(ParameterValidation, SettingsCastKeepsEveryRow) {
  LoopSettings<double> d{};
  d.arm_max_abs_theta1_rad = 0.3;
  d.model.ball_mass_kg = 0.05;
  d.gains = {100.0, 200.0, 50.0, 4.0};
  const LoopSettings<float> f = fw::settings_cast<float>(d);
  for (std::size_t i = 0; i < fw::kParamCount; ++i) {
    EXPECT_EQ(kParameterTable<float>[i].get(f), static_cast<float>(kParameterTable<double>[i].get(d)))
        << kParameterTable<float>[i].name;
  }
}

TEST(ParameterTable, LawAndReferenceRowsNameTheirValues) {
  const auto& law = *fw::find_parameter<float>("controller.law");
  const auto& kind = *fw::find_parameter<float>("reference.kind");
  for (const auto* row : {&law, &kind}) {
    EXPECT_EQ(row->type, fw::ParamType::kEnum);
    ASSERT_NE(row->choices, nullptr);
    EXPECT_EQ(row->default_value(), 0.0F);  // the paper: its law, no reference
  }
  for (int i = 0; i <= static_cast<int>(law.maximum); ++i) {
    EXPECT_STREQ(law.choices[i], ballwheel::control::to_string(static_cast<ballwheel::control::LawKind>(i)));
  }
  for (int i = 0; i <= static_cast<int>(kind.maximum); ++i) {
    EXPECT_STREQ(kind.choices[i], ballwheel::control::to_string(static_cast<ballwheel::control::ReferenceKind>(i)));
  }
  EXPECT_EQ(fw::check_value(law, 3.0F).error, ParamError::kAboveMaximum);
  EXPECT_EQ(fw::check_value(law, 1.5F).error, ParamError::kNotInteger);
}

// Law (b) gets K_x from K1..K4 and the model: [22.81 1.1253 -0.4364 -0.2409]
// for the paper's (docs/model-and-controller.md's linearization of (37)).
TEST(ParameterTable, PolePlacementDerivesItsGainFromKAndTheModel) {
  LoopSettings<float> s{};
  s.law = 1;
  const LoopConfig c = fw::make_loop_config(s);
  EXPECT_EQ(c.law.kind, ballwheel::control::LawKind::kPolePlacement);
  EXPECT_NEAR(c.law.state_gains[0], 22.81, 0.005);
  EXPECT_NEAR(c.law.state_gains[1], 1.1253, 1e-4);
  EXPECT_NEAR(c.law.state_gains[2], -0.4364, 1e-4);
  EXPECT_NEAR(c.law.state_gains[3], -0.2409, 1e-4);
  // Other poles, another K_x: s^4 + 10 s^3 + 35 s^2 + 50 s + 24 (poles -1..-4).
  s.gains = {24.0F, 50.0F, 35.0F, 10.0F};
  EXPECT_NE(fw::make_loop_config(s).law.state_gains[0], c.law.state_gains[0]);
  EXPECT_TRUE(fw::gains_stable(ballwheel::control::state_feedback_polynomial(
      ballwheel::model::coefficients(s.model), fw::make_loop_config(s).law.state_gains)));
}

TEST(ParameterValidation, RefusesAnUnstableLqrGainOnlyWhenItIsInUse) {
  LoopSettings<float> s{};
  for (float& k : s.lqr_gains) k = -k;  // the ball's unstable mode is then pushed, not held
  EXPECT_TRUE(fw::validate(s).ok()) << "law linearizing: the LQR rows are not in use";
  s.law = 2;
  const fw::ParamCheck<float> c = fw::validate(s);
  EXPECT_EQ(c.error, ParamError::kUnstableStateFeedback);
  EXPECT_EQ(c.id, 33U);
  // The default gains, and a model they were not designed for but still stabilize.
  LoopSettings<float> d{};
  d.law = 2;
  EXPECT_TRUE(fw::validate(d).ok());
  d.model.wheel_inertia_kg_m2 = 2.0e-3F;
  EXPECT_TRUE(fw::validate(d).ok());
}

TEST(ParameterValidation, RefusesAnInfeasibleReferenceWithTheLimitItExceeds) {
  LoopSettings<float> s{};
  s.reference_kind = 1;
  s.reference_theta2_end_rad = 1.0F;
  s.reference_duration_s = 0.3F;  // 20.03 V nominally (tests/control)
  fw::ParamCheck<float> c = fw::validate(s);
  EXPECT_EQ(c.error, ParamError::kInfeasibleReference);
  EXPECT_EQ(c.id, 37U);
  EXPECT_NEAR(c.bound, 16.0F, 1e-5F);  // (1 - 0.2) x 20 V
  // 17.6 V: refused with the default headroom, accepted without (the row that lives in validate())
  // on an amplifier rated for the 26 A it needs.
  s.reference_duration_s = 0.31F;
  s.amplifier_current_limit_a = 100.0F;
  EXPECT_EQ(fw::validate(s).error, ParamError::kInfeasibleReference);
  s.reference_headroom = 0.0F;
  EXPECT_TRUE(fw::validate(s).ok());
  // One turn in 1 s: 2.9 A nominally, so the paper's 2.75 A amplifier, the default rating, refuses
  // it (bound 0.8 x 2.75 A); a 4 A one takes it.
  LoopSettings<float> turn{};
  turn.reference_kind = 1;
  turn.reference_theta2_end_rad = 6.2831853F;
  turn.reference_duration_s = 1.0F;
  c = fw::validate(turn);
  EXPECT_EQ(c.error, ParamError::kInfeasibleReference);
  EXPECT_NEAR(c.bound, 2.2F, 1e-5F);
  turn.amplifier_current_limit_a = 4.0F;
  EXPECT_TRUE(fw::validate(turn).ok());
  // A smaller controller.saturation_v makes the same move infeasible: the check follows the rows.
  LoopSettings<float> low = turn;
  low.saturation_v = 3.0F;
  EXPECT_EQ(fw::validate(low).error, ParamError::kInfeasibleReference);
}

/// CRC-32/ISO-HDLC bit by bit (reflected 0xEDB88320, init and final xor all ones).
std::uint32_t reference_crc32(const std::vector<std::uint8_t>& bytes) {
  std::uint32_t c = 0xFFFFFFFFU;
  for (const std::uint8_t b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c & 1U) != 0U ? (c >> 1U) ^ 0xEDB88320U : c >> 1U;
  }
  return ~c;
}

TEST(ParameterSetHash, IsTheCrc32OfIdsAndValuesInTableOrder) {
  EXPECT_EQ(reference_crc32({'1', '2', '3', '4', '5', '6', '7', '8', '9'}), 0xCBF43926U);  // the check value
  const LoopSettings<float> s{};
  std::vector<std::uint8_t> bytes;
  for (const auto& row : kParameterTable<float>) {
    const std::uint32_t v = std::bit_cast<std::uint32_t>(row.get(s) == 0.0F ? 0.0F : row.get(s));
    const std::uint32_t id = row.id;
    for (const std::uint32_t b : {id & 0xFFU, id >> 8U, v & 0xFFU, (v >> 8U) & 0xFFU, (v >> 16U) & 0xFFU, v >> 24U}) {
      bytes.push_back(static_cast<std::uint8_t>(b));
    }
  }
  EXPECT_EQ(bytes.size(), 6U * fw::kParamCount);
  EXPECT_EQ(fw::parameter_set_hash(s), reference_crc32(bytes));
}

TEST(ParameterSetHash, ChangesWithEveryValueAndNotWithTheSignOfZero) {
  const LoopSettings<float> d{};
  const std::uint32_t h = fw::parameter_set_hash(d);
  for (const auto& row : kParameterTable<float>) {
    LoopSettings<float> s = d;
    row.set(s, row.get(d) == row.maximum ? row.minimum : row.maximum);
    EXPECT_NE(fw::parameter_set_hash(s), h) << row.name;
  }
  LoopSettings<float> z = d;
  z.ball_zero_offset_rad = -0.0F;
  EXPECT_EQ(fw::parameter_set_hash(z), h);
}

}  // namespace
