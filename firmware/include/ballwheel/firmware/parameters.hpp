#pragma once
// The loop's and the rig's tunables, each written once (docs/link.md lists
// them; `ballwheel-sim keys` and docs/simulator.md show them as scenario keys).
//
//   LoopSettings<T>       the user's settings: one field per parameter, with its
//                         default (Table 1 from model/, the rig's calibration
//                         from hal/board.hpp, the rest here with why);
//   kParameterTable<T>    one row per parameter: stable id (never reused),
//                         name (= the scenario key and the link's name), unit,
//                         type, minimum, maximum, where it lives in LoopConfig,
//                         meaning; the default is the LoopSettings field's;
//   validate()            every row's range, then the rules between rows (the
//                         gains' stability); no exceptions: the offending
//                         parameter and the violated bound come back;
//   make_loop_config()    the derived part: LoopConfig from valid settings (the
//                         law's coefficients a..r of (19), the saturated-tick
//                         count, derive_physical_limits()), recomputed after
//                         every accepted change; ControlLoop's prepare() adds
//                         the filter coefficients.
//
// T is float on the board and double on the host (the simulator keeps the
// scenario's values in double for its ideal mode; the loop always gets the
// float conversion, as the board does). Integer, sign and enumeration
// parameters are held as T too: their ranges keep them below 2^24, where a
// float is exact.
//
// Adding a parameter (docs/link.md): a LoopSettings field with its default and
// why, a row with the next free id, its use in make_loop_config(); the tests
// then check its range, its round trip over the link and through the flash,
// and the docs' tables.
//
// Target code: no heap, no exceptions; validate() and the lookups are thread-
// mode work of a few microseconds, never the tick's.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <string_view>

#include "ballwheel/control/flat_reference.hpp"
#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/control/state_feedback.hpp"
#include "ballwheel/control/velocity_estimator.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/hal/board.hpp"
#include "ballwheel/model/parameters.hpp"

namespace ballwheel::firmware {

/// The user's settings of the loop and the rig (all of them tunable over the
/// link while idle, and scenario keys in the simulator).
template <typename T>
struct LoopSettings {
  // ---- The law (37), (42) ----
  /// K1..K4 of (42). Default: the paper's [2019.25 808.5 215.25 6], which its
  /// poles {-1 +- 14j, -2 +- 2.5j} give (the host's controller.poles places
  /// other poles; the board only ever gets gains).
  control::Gains<T> gains{T(2019.25), T(808.5), T(215.25), T(6)};
  /// |u| <= this [V]. Default: the amplifier's rails (hal::kBoard).
  T saturation_v{T(hal::kBoard.amplifier_limit_v)};

  // ---- Velocity estimate (docs/velocity-estimation.md) ----
  T velocity_filter_cutoff_hz{control::LowPassDesign<T>{}.cutoff_hz};
  T velocity_filter_order{T(control::LowPassDesign<T>{}.order)};

  // ---- Arming window: arm() is granted only inside it ----
  /// |theta1| at most this [rad]. Default 0.15 rad: the paper's experiment
  /// starts at 0.08 rad; with the rate limit below the ball's unstable mode
  /// |theta1| + |theta1_dot| / lambda (lambda = sqrt(5 g / (7 (r_w + r_b))) =
  /// 9.03 /s, (14) with the wheel held) is at most 0.15 + 0.5 / 9.03 = 0.205
  /// rad, below the 0.2617 rad the paper's rig could still stabilize from rest.
  T arm_max_abs_theta1_rad{T(0.15)};
  /// |theta1_dot| at most this [rad/s]. Default 0.5 rad/s: 6.7x the 0.075 rad/s
  /// pulse one ball-ADC code step gives the filtered estimate at rest.
  T arm_max_abs_theta1_dot_rad_s{T(0.5)};

  // ---- Operating state ----
  /// Fault when the estimated normal force falls below this [N]. Default
  /// 0.02 N, 5 % of m_b g: far below the 0.41 N of the paper's experiment.
  /// Negative values turn the check off (research runs that let the ball go).
  T normal_force_margin_n{T(0.02)};
  /// The N check's lead [s] (LoopConfig::normal_force_lead_s); negative: the
  /// estimator's own ramp lag, derived (5.0 ms for the default filter).
  T normal_force_lead_s{T(-1)};
  /// Fault when |theta1| exceeds this [rad]: the ADC's range ends at 1.08 rad and
  /// beyond 0.8 rad the ball leaves the wheel (Fig. 10).
  T max_abs_theta1_rad{T(0.9)};
  /// Fault when the law's output stays saturated longer than this [s]. Default
  /// 0.1 s, about one time constant 1/lambda = 0.11 s of the ball's unstable
  /// mode: recoverable starts from rest saturate for at most 10 consecutive
  /// ticks, Fig. 10's 0.8 rad for 20 (docs/safety.md).
  T max_saturation_s{T(0.1)};

  // ---- Ball sensor plausibility ----
  /// Fault when the ADC code is within this many codes of 0 or of full scale.
  /// Default 8: the in-range angles (|theta1| <= 0.9 rad) map to codes 344..3752.
  T adc_rail_margin_codes{T(8)};
  /// Frozen sensor, check (a) (LoopConfig has the rule): the lead-in [ticks]
  /// that lets the wheel-rate estimate's 5 ms lag pass, the window W [ticks]
  /// (0: check (a) off), and the margin for the estimate's noise [rad/s].
  T frozen_lead_in_ticks{T(20)};
  T frozen_window_ticks{T(50)};
  T frozen_wheel_rate_margin_rad_s{T(0.25)};
  /// Frozen sensor, check (b): fault when the code has not changed for this
  /// many ticks while balancing (0: off). Default 500 (0.5 s): the balancing
  /// loop moves the ball across codes (the longest constant run in 30 s of the
  /// noise-free paper experiment is 0.27 s), and a ball the wheel does not hold
  /// grows e-fold every 0.11 s.
  T max_frozen_ticks{T(500)};

  // ---- Timing ----
  /// Fault (main_loop_stalled) when the board's thread-mode loop has not run
  /// for more than this many consecutive ticks while balancing (0: off).
  /// Default 100 (100 ms): the main loop sleeps in WFI and wakes at every tick
  /// interrupt, and a pass takes well under one period, so a healthy loop is
  /// silent for at most 1-2 ticks; 100 ticks is 50x that, and one status
  /// period: the board never balances for more than 0.1 s without a working
  /// disarm command.
  T max_main_loop_silence_ticks{T(100)};

  // ---- The loop's calibration of the rig (docs/hardware.md, bring-up) ----
  /// Defaults: the rig of hal::kBoard. In the simulator these are the loop's
  /// view; the simulated sensors stay hal::kBoard's, so a changed value is a
  /// calibration error.
  T ball_zero_offset_rad{T(hal::kBoard.ball_zero_offset_rad)};
  T ball_sensor_v_per_rad{T(hal::kBallSensorVPerRad)};
  T ball_sign{T(hal::kBoard.ball_sign)};
  T encoder_sign{T(hal::kBoard.encoder_sign)};
  /// The wheel's angle at the encoder's index pulse [rad] (LoopConfig has the
  /// rule). Default 0: the index marks theta2 = 0; a rig whose home is
  /// elsewhere puts the index's angle from home here. In the simulator the
  /// loop is calibrated to the rig's index, sensors.encoder_index_rad.
  T encoder_index_theta2_rad{T(0)};

  // ---- The controller's model of the plant: Table 1 (model/parameters.hpp) ----
  model::PlantParameters<T> model{};

  // ---- Which law (issue 13, docs/controllers.md) ----
  /// control::LawKind: 0 the paper's (37), (42) (default); 1 u = -K_x x with
  /// K_x placing the poles of K1..K4 on the Jacobian at the top (derived by
  /// make_loop_config from the gains and the model: the same poles, the same
  /// linear behaviour near the top); 2 LQR, u = -K_x x with lqr_gains.
  T law{T(0)};
  /// K_x of the LQR law [V/rad, V s/rad, V/rad, V s/rad]. Default: the host's
  /// Riccati solution (control/lqr.hpp) for Q = diag(1, 0, 1, 0), R = 1 on
  /// Table 1 (a rad of ball angle, a rad of wheel angle and a volt weigh the
  /// same), poles -5.65 +- 4.90j, -9.08 +- 0.69j; tests/control checks these
  /// digits against the solver. The host's controller.lqr.q and .r give others.
  control::StateGains<T> lqr_gains{T(34.144900307191264), T(3.7713946396482889), T(-1.0000000000009521),
                                   T(-0.48746921768465645)};

  // ---- The wheel's reference (tracking through xi1, control/flat_reference.hpp) ----
  /// control::ReferenceKind: 0 none (regulation to x = 0, the paper), 1 point
  /// to point, 2 sinusoid. Default none.
  T reference_kind{T(0)};
  /// When the move or sinusoid begins, after the arming tick [s]. Default 1 s.
  T reference_start_s{T(1)};
  /// The wheel angle held before the start; the move's start; the sinusoid's centre [rad].
  T reference_theta2_start_rad{T(0)};
  /// Where the move ends [rad]. Default 0: set it (one turn is 6.283 rad).
  T reference_theta2_end_rad{T(0)};
  /// How long the move takes [s]. Default 2 s (one turn in 2 s needs 0.71 V and 0.48 A nominally).
  T reference_duration_s{T(2)};
  /// The sinusoid's amplitude [rad] and frequency [Hz]; its amplitude fades in over ramp_s [s].
  T reference_amplitude_rad{T(0)};
  T reference_frequency_hz{T(0.5)};
  T reference_ramp_s{T(2)};
  /// The fraction of each limit the reference leaves to the feedback: its
  /// nominal |u| may reach (1 - h) x saturation_v, its current (1 - h) x
  /// amplifier_current_limit_a, its |theta1| (1 - h) x max_abs_theta1_rad,
  /// and N must stay above h x m_b g (and the loop's N margin). Default 0.2.
  T reference_headroom{T(0.2)};

  // ---- The rig's amplifier, as the loop plans with it ----
  /// The current the motor amplifier can deliver [A], a fact of the board
  /// (the paper's stage is "set to operate at up to +-20 V and 2.75 A"):
  /// the reference feasibility check keeps a reference's nominal current
  /// within (1 - reference_headroom) of it, whatever the simulator's plant
  /// models (actuator.current_limit_a is the simulated amplifier's clamp).
  /// Default 2.75 A.
  T amplifier_current_limit_a{T(2.75)};
};

/// The names of controller.law's and reference.kind's values (ParamRow::choices).
inline constexpr const char* kLawNames[] = {"linearizing", "pole_placement", "lqr"};
inline constexpr const char* kReferenceKindNames[] = {"none", "point_to_point", "sinusoid"};
static_assert(std::size(kLawNames) == control::kLawKindCount);
static_assert(std::size(kReferenceKindNames) == control::kReferenceKindCount);

enum class ParamType : std::uint8_t {
  kFloat = 0,
  kInteger = 1,  ///< a whole number
  kSign = 2,     ///< -1 or +1
  kBool = 3,     ///< 0 or 1
  kEnum = 4,     ///< 0..maximum, named by ParamRow::choices
};

[[nodiscard]] constexpr const char* to_string(ParamType t) {
  switch (t) {
    case ParamType::kFloat: return "float";
    case ParamType::kInteger: return "integer";
    case ParamType::kSign: return "sign";
    case ParamType::kBool: return "bool";
    case ParamType::kEnum: return "enum";
  }
  return "unknown";
}

/// One parameter. Rows are plain constant data (no heap): the same table is in
/// the image and in the host tools.
template <typename T>
struct ParamRow {
  std::uint16_t id = 0;       ///< stable, never reused; 0 is not an id
  const char* name = "";      ///< the scenario key and the link's name
  const char* unit = "";
  ParamType type = ParamType::kFloat;
  T minimum{};
  T maximum{};
  T (*get)(const LoopSettings<T>&) = nullptr;
  void (*set)(LoopSettings<T>&, T) = nullptr;
  const char* lives_in = "";  ///< where make_loop_config() puts it (LoopConfig's field)
  const char* meaning = "";
  /// false: not a scenario key of its own (K1..K4: the scenario's
  /// controller.gains or controller.poles give them; the index's angle: the
  /// rig's sensors.encoder_index_rad, to which the loop is calibrated).
  bool scenario_key = true;
  const char* const* choices = nullptr;  ///< kEnum: the names of 0..maximum

  [[nodiscard]] constexpr T default_value() const { return get(LoopSettings<T>{}); }
};

// Field accessors for the rows (a getter and a setter per field).
#define BALLWHEEL_PARAM_FIELD(member)                                   \
  .get = [](const LoopSettings<T>& s) -> T { return s.member; },       \
  .set = [](LoopSettings<T>& s, T v) { s.member = v; }

// Rows are appended; an id is never reused or renumbered (docs/link.md:
// "Adding a parameter"). The next free id is 47.
template <typename T>
inline constexpr std::array<ParamRow<T>, 46> kParameterTable{{
    {.id = 1, .name = "controller.k1", .unit = "1/s^4", .type = ParamType::kFloat,
     .minimum = T(1e-3), .maximum = T(1e8), BALLWHEEL_PARAM_FIELD(gains[0]),
     .lives_in = "law.gains[0]",
     .meaning = "K1 of (42) (scenario: controller.gains[0], or from controller.poles)", .scenario_key = false},
    {.id = 2, .name = "controller.k2", .unit = "1/s^3", .type = ParamType::kFloat,
     .minimum = T(1e-3), .maximum = T(1e7), BALLWHEEL_PARAM_FIELD(gains[1]),
     .lives_in = "law.gains[1]", .meaning = "K2 of (42)", .scenario_key = false},
    {.id = 3, .name = "controller.k3", .unit = "1/s^2", .type = ParamType::kFloat,
     .minimum = T(1e-3), .maximum = T(1e5), BALLWHEEL_PARAM_FIELD(gains[2]),
     .lives_in = "law.gains[2]", .meaning = "K3 of (42)", .scenario_key = false},
    {.id = 4, .name = "controller.k4", .unit = "1/s", .type = ParamType::kFloat,
     .minimum = T(1e-3), .maximum = T(1e3), BALLWHEEL_PARAM_FIELD(gains[3]),
     .lives_in = "law.gains[3]",
     .meaning = "K4 of (42); K1..K4 must pass Routh-Hurwitz together (the closed loop (38)-(42) stable)",
     .scenario_key = false},
    {.id = 5, .name = "controller.saturation_v", .unit = "V", .type = ParamType::kFloat,
     .minimum = T(0.1), .maximum = T(hal::kBoard.amplifier_limit_v), BALLWHEEL_PARAM_FIELD(saturation_v),
     .lives_in = "law.saturation_v",
     .meaning = "limit of the law's output magnitude, up to the amplifier's rails"},
    {.id = 6, .name = "controller.velocity_filter_cutoff_hz", .unit = "Hz", .type = ParamType::kFloat,
     .minimum = T(1), .maximum = T(450), BALLWHEEL_PARAM_FIELD(velocity_filter_cutoff_hz),
     .lives_in = "velocity_filter.cutoff_hz",
     .meaning = "firmware mode: cutoff of the Butterworth low-pass on both velocity estimates, below "
                "the 500 Hz Nyquist frequency of the 1 kHz loop"},
    {.id = 7, .name = "controller.velocity_filter_order", .unit = "-", .type = ParamType::kInteger,
     .minimum = T(1), .maximum = T(4), BALLWHEEL_PARAM_FIELD(velocity_filter_order),
     .lives_in = "velocity_filter.order", .meaning = "firmware mode: its order"},
    {.id = 8, .name = "controller.arm_max_abs_theta1_rad", .unit = "rad", .type = ParamType::kFloat,
     .minimum = T(0), .maximum = T(1.5), BALLWHEEL_PARAM_FIELD(arm_max_abs_theta1_rad),
     .lives_in = "arm_max_abs_theta1_rad",
     .meaning = "firmware mode: the loop arms only while its measured abs(theta1) is at most this "
                "(research setting above 0.15: the paper's rig could not stabilize beyond 0.2617 rad)"},
    {.id = 9, .name = "controller.arm_max_abs_theta1_dot_rad_s", .unit = "rad/s", .type = ParamType::kFloat,
     .minimum = T(0), .maximum = T(20), BALLWHEEL_PARAM_FIELD(arm_max_abs_theta1_dot_rad_s),
     .lives_in = "arm_max_abs_theta1_dot_rad_s",
     .meaning = "firmware mode: ... and its estimated abs(theta1_dot) at most this"},
    {.id = 10, .name = "controller.normal_force_margin_n", .unit = "N", .type = ParamType::kFloat,
     .minimum = T(-1), .maximum = T(1), BALLWHEEL_PARAM_FIELD(normal_force_margin_n),
     .lives_in = "normal_force_margin_n",
     .meaning = "firmware mode: the loop faults when its estimated N of (16) falls below this (negative: "
                "never, for research runs that let the ball go)"},
    {.id = 11, .name = "controller.normal_force_lead_s", .unit = "s", .type = ParamType::kFloat,
     .minimum = T(-1), .maximum = T(0.1), BALLWHEEL_PARAM_FIELD(normal_force_lead_s),
     .lives_in = "normal_force_lead_s",
     .meaning = "firmware mode: the N check uses theta1_dot + this x its rate of change; 0 the plain "
                "estimate; negative: the estimator's ramp lag (5.0 ms), derived"},
    {.id = 12, .name = "controller.max_abs_theta1_rad", .unit = "rad", .type = ParamType::kFloat,
     .minimum = T(1e-3), .maximum = T(1.5), BALLWHEEL_PARAM_FIELD(max_abs_theta1_rad),
     .lives_in = "max_abs_theta1_rad",
     .meaning = "firmware mode: the loop faults when its measured theta1 exceeds this in magnitude"},
    {.id = 13, .name = "controller.max_saturation_s", .unit = "s", .type = ParamType::kFloat,
     .minimum = T(0), .maximum = T(60), BALLWHEEL_PARAM_FIELD(max_saturation_s),
     .lives_in = "max_saturated_ticks (rounded to ticks)",
     .meaning = "firmware mode: the loop faults (saturation_too_long) when the law stays saturated longer than this"},
    {.id = 14, .name = "controller.adc_rail_margin_codes", .unit = "codes", .type = ParamType::kInteger,
     .minimum = T(0), .maximum = T(200), BALLWHEEL_PARAM_FIELD(adc_rail_margin_codes),
     .lives_in = "adc_rail_margin_codes",
     .meaning = "firmware mode: the loop faults (ball_sensor_rail) when the ball ADC code is within this "
                "many codes of 0 or of full scale (0: off)"},
    {.id = 15, .name = "controller.frozen_lead_in_ticks", .unit = "ticks", .type = ParamType::kInteger,
     .minimum = T(0), .maximum = T(1000), BALLWHEEL_PARAM_FIELD(frozen_lead_in_ticks),
     .lives_in = "frozen_lead_in_ticks",
     .meaning = "firmware mode: frozen ball sensor, check (a): ticks of an unchanged reading before the "
                "wheel's rate is watched (docs/safety.md)"},
    {.id = 16, .name = "controller.frozen_window_ticks", .unit = "ticks", .type = ParamType::kInteger,
     .minimum = T(0), .maximum = T(1000), BALLWHEEL_PARAM_FIELD(frozen_window_ticks),
     .lives_in = "frozen_window_ticks",
     .meaning = "firmware mode: ... the window over which the wheel's rate change is bounded (0: check (a) off)"},
    {.id = 17, .name = "controller.frozen_wheel_rate_margin_rad_s", .unit = "rad/s", .type = ParamType::kFloat,
     .minimum = T(0), .maximum = T(10), BALLWHEEL_PARAM_FIELD(frozen_wheel_rate_margin_rad_s),
     .lives_in = "frozen_wheel_rate_margin_rad_s",
     .meaning = "firmware mode: ... the bound's margin for the rate estimate's noise"},
    {.id = 18, .name = "controller.max_frozen_ticks", .unit = "ticks", .type = ParamType::kInteger,
     .minimum = T(0), .maximum = T(60000), BALLWHEEL_PARAM_FIELD(max_frozen_ticks),
     .lives_in = "max_frozen_ticks",
     .meaning = "firmware mode: frozen ball sensor, check (b): the loop faults when the code has not changed "
                "for this many balancing ticks (0: off)"},
    {.id = 19, .name = "controller.ball_zero_offset_rad", .unit = "rad", .type = ParamType::kFloat,
     .minimum = T(-0.2), .maximum = T(0.2), BALLWHEEL_PARAM_FIELD(ball_zero_offset_rad),
     .lives_in = "board.ball_zero_offset_rad",
     .meaning = "firmware mode: the ball sensor's zero, subtracted from the converted angle (bring-up step 5); "
                "the simulated sensor keeps the rig's, so a nonzero value is a calibration error"},
    {.id = 20, .name = "controller.ball_sensor_v_per_rad", .unit = "V/rad", .type = ParamType::kFloat,
     .minimum = T(1), .maximum = T(50), BALLWHEEL_PARAM_FIELD(ball_sensor_v_per_rad),
     .lives_in = "board.ball_sensor_v_per_rad",
     .meaning = "firmware mode: the ball sensor's gain the loop converts with (Fig. 3: 9.2 V/rad)"},
    {.id = 21, .name = "controller.ball_sign", .unit = "-", .type = ParamType::kSign,
     .minimum = T(-1), .maximum = T(1), BALLWHEEL_PARAM_FIELD(ball_sign),
     .lives_in = "board.ball_sign",
     .meaning = "firmware mode: +1 if the sensor voltage rises with theta1, else -1 (bring-up step 4)"},
    {.id = 22, .name = "controller.encoder_sign", .unit = "-", .type = ParamType::kSign,
     .minimum = T(-1), .maximum = T(1), BALLWHEEL_PARAM_FIELD(encoder_sign),
     .lives_in = "board.encoder_sign",
     .meaning = "firmware mode: +1 if the encoder counts up as theta2 increases, else -1 (bring-up step 3)"},
    {.id = 23, .name = "controller.model.wheel_inertia_kg_m2", .unit = "kg m^2", .type = ParamType::kFloat,
     .minimum = T(1e-5), .maximum = T(0.1), BALLWHEEL_PARAM_FIELD(model.wheel_inertia_kg_m2),
     .lives_in = "plant.wheel_inertia_kg_m2", .meaning = "I_w, moment of inertia of the wheel"},
    {.id = 24, .name = "controller.model.wheel_radius_m", .unit = "m", .type = ParamType::kFloat,
     .minimum = T(0.02), .maximum = T(0.5), BALLWHEEL_PARAM_FIELD(model.wheel_radius_m),
     .lives_in = "plant.wheel_radius_m", .meaning = "r_w, radius of the wheel"},
    {.id = 25, .name = "controller.model.ball_mass_kg", .unit = "kg", .type = ParamType::kFloat,
     .minimum = T(1e-3), .maximum = T(1), BALLWHEEL_PARAM_FIELD(model.ball_mass_kg),
     .lives_in = "plant.ball_mass_kg", .meaning = "m_b, mass of the ball"},
    {.id = 26, .name = "controller.model.ball_radius_m", .unit = "m", .type = ParamType::kFloat,
     .minimum = T(1e-3), .maximum = T(0.05), BALLWHEEL_PARAM_FIELD(model.ball_radius_m),
     .lives_in = "plant.ball_radius_m", .meaning = "r_b, radius of the ball"},
    {.id = 27, .name = "controller.model.armature_resistance_ohm", .unit = "ohm", .type = ParamType::kFloat,
     .minimum = T(0.05), .maximum = T(50), BALLWHEEL_PARAM_FIELD(model.armature_resistance_ohm),
     .lives_in = "plant.armature_resistance_ohm", .meaning = "R_a, motor armature resistance"},
    {.id = 28, .name = "controller.model.motor_constant_n_m_per_a", .unit = "N m/A", .type = ParamType::kFloat,
     .minimum = T(5e-3), .maximum = T(2), BALLWHEEL_PARAM_FIELD(model.motor_constant_n_m_per_a),
     .lives_in = "plant.motor_constant_n_m_per_a", .meaning = "K_m, motor constant (also V s/rad)"},
    {.id = 29, .name = "controller.model.gravity_m_s2", .unit = "m/s^2", .type = ParamType::kFloat,
     .minimum = T(9.7), .maximum = T(9.9), BALLWHEEL_PARAM_FIELD(model.gravity_m_s2),
     .lives_in = "plant.gravity_m_s2",
     .meaning = "g, gravitational acceleration (Earth's surface: 9.78..9.83)"},
    {.id = 30, .name = "controller.max_main_loop_silence_ticks", .unit = "ticks", .type = ParamType::kInteger,
     .minimum = T(0), .maximum = T(10000), BALLWHEEL_PARAM_FIELD(max_main_loop_silence_ticks),
     .lives_in = "max_main_loop_silence_ticks",
     .meaning = "firmware mode: the loop faults (main_loop_stalled) when the board's thread-mode loop has not "
                "run for more than this many balancing ticks (0: off)"},
    {.id = 31, .name = "controller.encoder_index_theta2_rad", .unit = "rad", .type = ParamType::kFloat,
     .minimum = T(-3.1416), .maximum = T(3.1416), BALLWHEEL_PARAM_FIELD(encoder_index_theta2_rad),
     .lives_in = "encoder_index_theta2_rad",
     .meaning = "the wheel's angle theta2 at the encoder's index pulse, -pi..pi (scenario: the loop is "
                "calibrated to the rig's sensors.encoder_index_rad)",
     .scenario_key = false},
    {.id = 32, .name = "controller.law", .unit = "-", .type = ParamType::kEnum,
     .minimum = T(0), .maximum = T(2), BALLWHEEL_PARAM_FIELD(law),
     .lives_in = "law.kind, law.state_gains",
     .meaning = "the control law: linearizing ((37), (42), the paper's), pole_placement (u = -K_x x placing the "
                "poles of K1..K4 on the Jacobian at the top) or lqr (u = -K_x x with controller.lqr.k_*)",
     .choices = kLawNames},
    {.id = 33, .name = "controller.lqr.k_theta1", .unit = "V/rad", .type = ParamType::kFloat,
     .minimum = T(-1e4), .maximum = T(1e4), BALLWHEEL_PARAM_FIELD(lqr_gains[0]),
     .lives_in = "law.state_gains[0] (law lqr)",
     .meaning = "K_x of the LQR law u = -K_x x, theta1's entry (scenario: from controller.lqr.q and .r)",
     .scenario_key = false},
    {.id = 34, .name = "controller.lqr.k_theta1_dot", .unit = "V s/rad", .type = ParamType::kFloat,
     .minimum = T(-1e3), .maximum = T(1e3), BALLWHEEL_PARAM_FIELD(lqr_gains[1]),
     .lives_in = "law.state_gains[1] (law lqr)", .meaning = "... theta1_dot's entry", .scenario_key = false},
    {.id = 35, .name = "controller.lqr.k_theta2", .unit = "V/rad", .type = ParamType::kFloat,
     .minimum = T(-1e4), .maximum = T(1e4), BALLWHEEL_PARAM_FIELD(lqr_gains[2]),
     .lives_in = "law.state_gains[2] (law lqr)", .meaning = "... theta2's entry", .scenario_key = false},
    {.id = 36, .name = "controller.lqr.k_theta2_dot", .unit = "V s/rad", .type = ParamType::kFloat,
     .minimum = T(-1e3), .maximum = T(1e3), BALLWHEEL_PARAM_FIELD(lqr_gains[3]),
     .lives_in = "law.state_gains[3] (law lqr)",
     .meaning = "... theta2_dot's entry; with law lqr, A - B K_x on the controller's model must be stable",
     .scenario_key = false},
    {.id = 37, .name = "reference.kind", .unit = "-", .type = ParamType::kEnum,
     .minimum = T(0), .maximum = T(2), BALLWHEEL_PARAM_FIELD(reference_kind),
     .lives_in = "reference.kind",
     .meaning = "the wheel's reference, tracked through the flat output xi1 of (33): none (regulation to 0), "
                "point_to_point or sinusoid; refused before the run if it would exceed a limit",
     .choices = kReferenceKindNames},
    {.id = 38, .name = "reference.start_s", .unit = "s", .type = ParamType::kFloat,
     .minimum = T(0), .maximum = T(3600), BALLWHEEL_PARAM_FIELD(reference_start_s),
     .lives_in = "reference.start_s", .meaning = "when the move or the sinusoid begins, after the arming tick"},
    {.id = 39, .name = "reference.theta2_start_rad", .unit = "rad", .type = ParamType::kFloat,
     .minimum = T(-100), .maximum = T(100), BALLWHEEL_PARAM_FIELD(reference_theta2_start_rad),
     .lives_in = "reference.theta2_start_rad",
     .meaning = "the wheel angle the reference holds before the start: the move's start, the sinusoid's centre"},
    {.id = 40, .name = "reference.theta2_end_rad", .unit = "rad", .type = ParamType::kFloat,
     .minimum = T(-100), .maximum = T(100), BALLWHEEL_PARAM_FIELD(reference_theta2_end_rad),
     .lives_in = "reference.theta2_end_rad", .meaning = "point_to_point: where the move ends"},
    {.id = 41, .name = "reference.duration_s", .unit = "s", .type = ParamType::kFloat,
     .minimum = T(0.05), .maximum = T(600), BALLWHEEL_PARAM_FIELD(reference_duration_s),
     .lives_in = "reference.duration_s",
     .meaning = "point_to_point: the move's duration (a 9th-order polynomial, at rest at both ends)"},
    {.id = 42, .name = "reference.amplitude_rad", .unit = "rad", .type = ParamType::kFloat,
     .minimum = T(0), .maximum = T(100), BALLWHEEL_PARAM_FIELD(reference_amplitude_rad),
     .lives_in = "reference.amplitude_rad", .meaning = "sinusoid: its amplitude"},
    {.id = 43, .name = "reference.frequency_hz", .unit = "Hz", .type = ParamType::kFloat,
     .minimum = T(0.001), .maximum = T(50), BALLWHEEL_PARAM_FIELD(reference_frequency_hz),
     .lives_in = "reference.frequency_hz", .meaning = "sinusoid: its frequency"},
    {.id = 44, .name = "reference.ramp_s", .unit = "s", .type = ParamType::kFloat,
     .minimum = T(0.05), .maximum = T(600), BALLWHEEL_PARAM_FIELD(reference_ramp_s),
     .lives_in = "reference.ramp_s", .meaning = "sinusoid: its amplitude fades in over this time (from rest)"},
    {.id = 45, .name = "reference.headroom", .unit = "-", .type = ParamType::kFloat,
     .minimum = T(0), .maximum = T(0.9), BALLWHEEL_PARAM_FIELD(reference_headroom),
     .lives_in = "(the feasibility check)",
     .meaning = "the fraction of each limit (voltage, current, theta1; N: h m_b g) the reference leaves to the "
                "feedback"},
    {.id = 46, .name = "controller.amplifier_current_limit_a", .unit = "A", .type = ParamType::kFloat,
     .minimum = T(0.1), .maximum = T(100), BALLWHEEL_PARAM_FIELD(amplifier_current_limit_a),
     .lives_in = "(the feasibility check)",
     .meaning = "the current the motor amplifier delivers at most (the paper's 2.75 A), which a reference's "
                "nominal current must keep below by reference.headroom; a fact of the board, whatever the "
                "simulated plant's actuator.current_limit_a"},
}};

#undef BALLWHEEL_PARAM_FIELD

inline constexpr std::size_t kParamCount = kParameterTable<float>.size();

/// The row of the parameter with this stable id, or nullptr.
template <typename T>
[[nodiscard]] constexpr const ParamRow<T>* find_parameter(std::uint16_t id) {
  for (const ParamRow<T>& r : kParameterTable<T>) {
    if (r.id == id) return &r;
  }
  return nullptr;
}

/// The row of the parameter with this name, or nullptr.
template <typename T>
[[nodiscard]] constexpr const ParamRow<T>* find_parameter(std::string_view name) {
  for (const ParamRow<T>& r : kParameterTable<T>) {
    if (name == r.name) return &r;
  }
  return nullptr;
}

/// Ids are unique and nonzero (a compile-time check of the table).
template <typename T>
[[nodiscard]] constexpr bool parameter_ids_unique() {
  const auto& t = kParameterTable<T>;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i].id == 0U) return false;
    for (std::size_t j = i + 1; j < t.size(); ++j) {
      if (t[i].id == t[j].id) return false;
    }
  }
  return true;
}
static_assert(parameter_ids_unique<float>());

/// What validate() found.
enum class ParamError : std::uint8_t {
  kNone = 0,
  kNotFinite,
  kBelowMinimum,   ///< bound: the minimum
  kAboveMaximum,   ///< bound: the maximum
  kNotInteger,     ///< an integer, enumeration or bool parameter got a fraction
  kNotASign,       ///< a sign parameter got other than -1 or +1
  kUnstableGains,  ///< K1..K4 fail Routh-Hurwitz for s^4 + K4 s^3 + K3 s^2 + K2 s + K1
  kUnstableStateFeedback,  ///< law lqr: A - B K_x on the controller's model is not stable
  kInfeasibleReference,    ///< the reference would exceed a limit (bound: the limit; reference_feasibility() says all)
};

[[nodiscard]] constexpr const char* to_string(ParamError e) {
  switch (e) {
    case ParamError::kNone: return "ok";
    case ParamError::kNotFinite: return "not a finite number";
    case ParamError::kBelowMinimum: return "below the minimum";
    case ParamError::kAboveMaximum: return "above the maximum";
    case ParamError::kNotInteger: return "not a whole number";
    case ParamError::kNotASign: return "not -1 or +1";
    case ParamError::kUnstableGains:
      return "the closed-loop poles of s^4 + K4 s^3 + K3 s^2 + K2 s + K1 are not all in the open left half "
             "plane (Routh-Hurwitz)";
    case ParamError::kUnstableStateFeedback:
      return "A - B K_x of the LQR gains on the controller's model has a pole outside the open left half plane";
    case ParamError::kInfeasibleReference:
      return "the reference would exceed a limit of the loop (voltage, current, normal force or theta1)";
  }
  return "unknown";
}

template <typename T>
struct ParamCheck {
  ParamError error = ParamError::kNone;
  std::uint16_t id = 0;  ///< the offending parameter (kUnstableGains: K1's)
  T bound{};             ///< the violated minimum or maximum
  [[nodiscard]] constexpr bool ok() const { return error == ParamError::kNone; }
};

/// One value against its row: finite, within [minimum, maximum], and of its type.
template <typename T>
[[nodiscard]] ParamCheck<T> check_value(const ParamRow<T>& row, T v) {
  if (!std::isfinite(v)) return {ParamError::kNotFinite, row.id, T(0)};
  if (v < row.minimum) return {ParamError::kBelowMinimum, row.id, row.minimum};
  if (v > row.maximum) return {ParamError::kAboveMaximum, row.id, row.maximum};
  if (row.type != ParamType::kFloat) {
    // In range, so well inside int32 (every integer row's range is below 2^24).
    if (T(static_cast<std::int32_t>(v)) != v) return {ParamError::kNotInteger, row.id, T(0)};
    if (row.type == ParamType::kSign && v == T(0)) return {ParamError::kNotASign, row.id, T(0)};
  }
  return {};
}

/// Routh-Hurwitz for s^4 + K4 s^3 + K3 s^2 + K2 s + K1: every root in the open left half plane.
template <typename T>
[[nodiscard]] constexpr bool gains_stable(const control::Gains<T>& K) {
  return K[0] > T(0) && K[1] > T(0) && K[2] > T(0) && K[3] > T(0) && K[3] * K[2] > K[1] &&
         K[3] * K[2] * K[1] > K[1] * K[1] + K[3] * K[3] * K[0];
}

/// The name of an enumeration row's value v (choices[v]), or nullptr when v is
/// not one of its values (0..maximum, whole): a value from elsewhere (a board
/// with a newer image, a corrupt list) never indexes the names unchecked.
template <typename T>
[[nodiscard]] constexpr const char* choice_name(const ParamRow<T>& row, T v) {
  if (row.type != ParamType::kEnum || row.choices == nullptr || !(v >= T(0) && v <= row.maximum)) return nullptr;
  const auto i = static_cast<std::int32_t>(v);  // in range: exact
  return T(i) == v ? row.choices[i] : nullptr;
}

/// The stable id of the row with this name (the rules below name their row by it).
template <typename T>
[[nodiscard]] constexpr std::uint16_t parameter_id(std::string_view name) {
  for (const ParamRow<T>& r : kParameterTable<T>) {
    if (name == r.name) return r.id;
  }
  return 0;
}

/// The law of the settings, as the loop runs it (the shared part of
/// make_loop_config() and the simulator's ideal and sampled modes): the
/// coefficients a..r of (19) from the controller's model, K, the saturation,
/// the kind, and K_x (pole_placement: linearized_state_gains() of K and the
/// model, the same poles; lqr: lqr_gains). Valid settings; thread mode.
template <typename T>
[[nodiscard]] constexpr control::LawConfig<T> make_law_config(const LoopSettings<T>& s) {
  control::LawConfig<T> law{};
  law.coefficients = model::coefficients(s.model);
  law.gains = s.gains;
  law.saturation_v = s.saturation_v;
  if (s.law == T(1)) {
    law.kind = control::LawKind::kPolePlacement;
    law.state_gains = control::linearized_state_gains(law.coefficients, s.gains);
  } else if (s.law == T(2)) {
    law.kind = control::LawKind::kLqr;
    law.state_gains = s.lqr_gains;
  }
  return law;
}

/// The reference of the settings (reference.* rows).
template <typename T>
[[nodiscard]] constexpr control::ReferenceSpec<T> make_reference_spec(const LoopSettings<T>& s) {
  control::ReferenceSpec<T> r{};
  r.kind = s.reference_kind == T(1)   ? control::ReferenceKind::kPointToPoint
           : s.reference_kind == T(2) ? control::ReferenceKind::kSinusoid
                                      : control::ReferenceKind::kNone;
  r.start_s = s.reference_start_s;
  r.theta2_start_rad = s.reference_theta2_start_rad;
  r.theta2_end_rad = s.reference_theta2_end_rad;
  r.duration_s = s.reference_duration_s;
  r.amplitude_rad = s.reference_amplitude_rad;
  r.frequency_hz = s.reference_frequency_hz;
  r.ramp_s = s.reference_ramp_s;
  return r;
}

/// The limits a reference must keep (reference.headroom h of each of the
/// loop's): |u| <= (1 - h) saturation_v, |i| <= (1 - h)
/// amplifier_current_limit_a, N >= max(h m_b g, the loop's N margin),
/// |theta1| <= (1 - h) max_abs_theta1_rad.
template <typename T>
[[nodiscard]] constexpr control::FeasibilityLimits<T> feasibility_limits(const LoopSettings<T>& s) {
  const T keep = T(1) - s.reference_headroom;
  control::FeasibilityLimits<T> l{};
  l.max_abs_voltage_v = keep * s.saturation_v;
  l.max_abs_current_a = keep * s.amplifier_current_limit_a;
  const T n_min = s.reference_headroom * s.model.ball_mass_kg * s.model.gravity_m_s2;
  l.min_normal_force_n = n_min > s.normal_force_margin_n ? n_min : s.normal_force_margin_n;
  l.max_abs_theta1_rad = keep * s.max_abs_theta1_rad;
  return l;
}

/// The reference's feasibility check on the controller's model (a report
/// with every extreme; thread mode, ~1 ms on the board when a reference is set).
template <typename T>
[[nodiscard]] control::FeasibilityReport<T> reference_feasibility(const LoopSettings<T>& s) {
  return control::check_feasibility(make_reference_spec(s), s.model, feasibility_limits(s));
}

/// The limit a report exceeds first (voltage, current, N, theta1), for ParamCheck::bound.
template <typename T>
[[nodiscard]] constexpr T violated_limit(const control::FeasibilityReport<T>& rep,
                                         const control::FeasibilityLimits<T>& l) {
  if ((rep.flags & control::kVoltageTooHigh) != 0U) return l.max_abs_voltage_v;
  if ((rep.flags & control::kCurrentTooHigh) != 0U) return l.max_abs_current_a;
  if ((rep.flags & control::kNormalForceTooLow) != 0U) return l.min_normal_force_n;
  if ((rep.flags & control::kTheta1TooLarge) != 0U) return l.max_abs_theta1_rad;
  return T(0);
}

/// Every row's range, in table order, then the rules between rows: K1..K4
/// stable (Routh-Hurwitz); with law lqr, A - B K_x on the controller's model
/// stable; with a reference, its feasibility (feasibility_limits()). The
/// first violation comes back (ok() when there is none). Thread mode.
template <typename T>
[[nodiscard]] ParamCheck<T> validate(const LoopSettings<T>& s) {
  for (const ParamRow<T>& row : kParameterTable<T>) {
    const ParamCheck<T> c = check_value(row, row.get(s));
    if (!c.ok()) return c;
  }
  const auto& table = kParameterTable<T>;
  if (!gains_stable(s.gains)) return {ParamError::kUnstableGains, table.front().id, T(0)};
  if (s.law == T(2) &&
      !gains_stable(control::state_feedback_polynomial(model::coefficients(s.model), s.lqr_gains))) {
    return {ParamError::kUnstableStateFeedback, parameter_id<T>("controller.lqr.k_theta1"), T(0)};
  }
  if (s.reference_kind != T(0)) {
    const control::FeasibilityReport<T> rep = reference_feasibility(s);
    if (!rep.feasible()) {
      return {ParamError::kInfeasibleReference, parameter_id<T>("reference.kind"),
              violated_limit(rep, feasibility_limits(s))};
    }
  }
  return {};
}

/// The same settings in another scalar type, row by row (double -> float for the loop).
template <typename U, typename T>
[[nodiscard]] constexpr LoopSettings<U> settings_cast(const LoopSettings<T>& s) {
  const auto& to = kParameterTable<U>;
  const auto& from = kParameterTable<T>;
  LoopSettings<U> out{};
  for (std::size_t i = 0; i < kParamCount; ++i) to[i].set(out, static_cast<U>(from[i].get(s)));
  return out;
}

/// The loop's configuration from valid settings (validate() first: the
/// conversions to integers below assume the ranges) on a board: the rows'
/// values, then what follows from them: the law's coefficients a..r of (19)
/// from the controller's model, the saturated-tick count, and
/// derive_physical_limits() (the ADC and encoder steps, the N check's lead
/// unless normal_force_lead_s >= 0). Thread mode or start-up (sqrt, tan).
[[nodiscard]] LoopConfig make_loop_config(const LoopSettings<float>& s, const hal::BoardDescription& board = hal::kBoard);

/// A parameter's value as it is stored and hashed: +0 for zero (so -0 and +0 are one set).
[[nodiscard]] constexpr float canonical_value(float v) { return v == 0.0F ? 0.0F : v; }

/// The parameter-set hash that Hello reports: CRC-32 over every row in table
/// order, its id (u16) then its value (float bits), little-endian
/// (docs/link.md). Equal sets hash equal on the board and on the host.
[[nodiscard]] std::uint32_t parameter_set_hash(const LoopSettings<float>& s);

}  // namespace ballwheel::firmware
