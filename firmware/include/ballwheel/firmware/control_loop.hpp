#pragma once
// The 1 kHz control loop: the very code the STM32F4's timer interrupt runs and
// the simulator calls between integration steps.
//
// One tick: read the tick-timer's period count, encoder, ball ADC (and whether
// its conversion arrived), an index capture and the thread-mode loop's
// heartbeat -> angles (encoder unwrapping, the wheel's origin, ball-zero
// calibration) -> velocity estimates (backward difference + low-pass) ->
// arming -> supervision -> the law with saturation -> DAC code -> write ->
// overrun check -> tick_completed(). The law is LoopConfig::law.kind's
// (control/linearizing_law.hpp: the paper's (37), (42) by default, or linear
// state feedback), tracking LoopConfig::reference when one is set; the
// supervisor is the same for all.
//
// The supervisor (docs/safety.md has every check, its bound and its speed):
//   idle       0 V, amplifier off. arm() asks for balancing; the next tick grants
//              it only if the measured ball is inside the arming window (near
//              the top and nearly still), else it records why not (ArmResult).
//   balancing  the law; every check runs every tick. The first that fails
//              latches its FaultReason, and that same tick writes the 0 V code
//              and disables the amplifier.
//   fault      latched: 0 V, amplifier off, the reason kept until reset_fault()
//              (-> idle). arm() is refused while a fault is latched.
// disarm() returns to idle at any time (a latched fault stays latched).
//
// No heap, no exceptions, no clock reads (the period is the constant
// BoardDescription::tick_period_s; the hardware period count only tells
// whether ticks were skipped or overran), no OS calls. Single precision throughout.

#include <cstdint>

#include "ballwheel/control/flat_reference.hpp"
#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/control/velocity_estimator.hpp"
#include "ballwheel/hal/board.hpp"
#include "ballwheel/hal/peripherals.hpp"
#include "ballwheel/model/parameters.hpp"

namespace ballwheel::firmware {

enum class Mode : std::uint8_t { kIdle = 0, kBalancing = 1, kFault = 2 };

/// Why the loop latched a fault. Stable numbers: they appear in telemetry, the
/// CSV and the board's status line; new reasons are only ever appended.
enum class FaultReason : std::uint8_t {
  kNone = 0,
  kNormalForceLow = 1,     ///< estimated N of (16) below the margin: the ball is about to leave
  kTheta1OutOfRange = 2,   ///< |theta1| beyond what the sensor and the law handle
  kNonFinite = 3,          ///< a NaN or infinity in the measured state or the law
  kLawOutsideDomain = 4,   ///< the law's guard at the edge of (24) tripped
  kBallSensorRail = 5,     ///< ball ADC code at or near 0 or full scale: open or shorted sensor, slip ring
  kBallSensorJump = 6,     ///< ball angle moved between two samples faster than N > 0 allows
  kBallSensorFrozen = 7,   ///< ball ADC code unchanged while the wheel's motion, or the time, says it must move
  kEncoderJump = 8,        ///< encoder moved between two samples faster than the motor can turn it
  kTickSkipped = 9,        ///< tick-timer periods passed without a tick (or two ticks in one period)
  kTickOverrun = 10,       ///< the tick did not finish within its period
  kSaturationTooLong = 11, ///< the law's output held at saturation longer than the limit
  kSensorTimeout = 12,     ///< the ball sample was not converted in time for this tick (hal::Peripherals::ball_sample_fresh())
  kMainLoopStalled = 13,   ///< the board's thread-mode loop (telemetry, commands) has not run for longer than the bound
  kLinkTimeout = 14,       ///< processor in the loop: no sensor frame within the session's time-out (report_fault())
  kLinkCorrupt = 15,       ///< processor in the loop: a corrupt or out-of-order frame on the link (report_fault())
  kSupplyLow = 16,         ///< the supply fell below its supervisor's threshold while balancing (hal::Peripherals::supply_low())
};

/// What became of the latest arm() request (telemetry and the status line).
enum class ArmResult : std::uint8_t {
  kNone = 0,           ///< no request since construction
  kArmed = 1,          ///< granted: idle -> balancing
  kRefusedFault = 2,   ///< a fault is latched: reset_fault() first
  kRefusedTheta1 = 3,  ///< |theta1| outside the arming window
  kRefusedRate = 4,    ///< |theta1_dot| outside the arming window
  kRefusedSupplyLow = 5,  ///< the supply is below its supervisor's threshold (hal::Peripherals::supply_low())
  kRefusedClock = 6,      ///< the board does not run on the planned clock (hal::Peripherals::clock_as_planned())
};

/// Where the wheel's origin theta2 = 0 comes from (telemetry and the status line).
enum class WheelOrigin : std::uint8_t {
  kCounter = 0,    ///< the encoder counter's own zero: the first count taken as a signed 16-bit value (on the board: where the wheel was at power-up)
  kZeroed = 1,     ///< zero_wheel(): where the wheel was at that tick
  kReference = 2,  ///< set_wheel_reference(): a count recorded at a known angle (e.g. the rig zeroed before a run)
  kIndex = 3,      ///< the encoder's index pulse, at LoopConfig::encoder_index_theta2_rad
};

[[nodiscard]] const char* to_string(Mode m);
[[nodiscard]] const char* to_string(FaultReason r);
[[nodiscard]] const char* to_string(ArmResult a);
[[nodiscard]] const char* to_string(WheelOrigin o);

/// Everything the loop runs with. Its defaults are not here: the user's
/// settings are firmware::LoopSettings (parameters.hpp: each with its default,
/// unit, range and why), and make_loop_config() turns them into a LoopConfig,
/// the derived values included; default_loop_config() is that of the defaults.
/// A value-initialized LoopConfig{} is not a usable configuration.
struct LoopConfig {
  control::LawConfig<float> law;               ///< which law; coefficients, K, K_x, saturation, guard
  /// The wheel's reference (kind kNone: regulation to x = 0); its time counts
  /// from the tick that armed the loop.
  control::ReferenceSpec<float> reference{};
  control::LowPassDesign<float> velocity_filter;  ///< both velocity estimators
  model::PlantParameters<float> plant;         ///< for the normal-force estimate (16) and the bounds below
  hal::BoardDescription board = hal::kBoard;  ///< conversions, signs, ball-sensor zero

  // ---- Arming window: arm() is granted only inside it ----
  float arm_max_abs_theta1_rad = 0.0F;        ///< |theta1| at most this [rad]
  float arm_max_abs_theta1_dot_rad_s = 0.0F;  ///< |theta1_dot| at most this [rad/s]

  // ---- Operating state ----
  /// Fault when the estimated normal force falls below this [N].
  float normal_force_margin_n = 0.0F;
  /// The N check uses theta1_dot + lead * (its change per second) [s], which
  /// cancels the estimator's lag for a constant acceleration. Derived by
  /// derive_physical_limits: the estimator's ramp lag, T/2 + the filter's DC
  /// group delay (5.0 ms for the default filter). 0: the plain estimate.
  float normal_force_lead_s = 0.0F;
  /// Fault when |theta1| exceeds this [rad].
  float max_abs_theta1_rad = 0.0F;
  /// Fault when the law's output has been saturated for more than this many
  /// consecutive ticks (LoopSettings::max_saturation_s in ticks).
  std::uint32_t max_saturated_ticks = 0;

  // ---- Ball sensor plausibility ----
  /// Fault when the ADC code is within this many codes of 0 or of full scale [codes].
  std::uint16_t adc_rail_margin_codes = 0;
  /// Fault when the code changes by more than this between two ticks [codes].
  /// Derived by derive_physical_limits: N > 0 in (16) needs (r_w + r_b) theta1_dot^2
  /// < g, i.e. |theta1_dot| < sqrt(g / (r_w + r_b)) = 10.7 rad/s, 10.7 mrad or
  /// 20.2 codes per tick; rounded up, plus 2 codes for quantization and noise: 23.
  std::uint16_t max_adc_step_codes = 0;
  /// Frozen sensor, (a): once the reading has not changed for
  /// frozen_lead_in_ticks (so that the wheel-rate estimate's 5 ms lag has
  /// passed), the wheel's rate estimate may change over each further
  /// frozen_window_ticks W only as much as (14) allows while the ball stays
  /// within one code q with a roughly constant acceleration (docs/safety.md):
  /// margin + (7 R / 2 r_w) 8 q / W + (5 g W / 2 r_w)(|theta1| + q), 0.60 rad/s
  /// at the top for W = 50 ms (the worst normal run measured uses 37 % of it).
  std::uint32_t frozen_lead_in_ticks = 0;
  std::uint32_t frozen_window_ticks = 0;       ///< 0: check (a) off
  float frozen_wheel_rate_margin_rad_s = 0.0F;  ///< for the estimate's noise [rad/s]
  /// Frozen sensor, (b): fault when the code has not changed for this many
  /// ticks while balancing (0: off).
  std::uint32_t max_frozen_ticks = 0;

  // ---- Encoder plausibility ----
  /// Fault when the count changes by more than this between two ticks
  /// [counts]. Derived by derive_physical_limits: the motor's no-load speed at the
  /// amplifier's limit, u / K_m = 20 / 0.0662 = 302 rad/s = 384.6 counts per
  /// tick, with 25 % for the uncertainty of K_m: 481.
  std::int32_t max_encoder_step_counts = 0;

  // ---- Wheel origin ----
  /// The wheel's angle theta2 at the encoder's index pulse [rad]: at every
  /// index capture the HAL reports (hal::Peripherals::encoder_index()) while
  /// the loop is not balancing, the captured count becomes this angle (so
  /// theta2 counts from the latest index pass, and missed counts are undone
  /// there), unless zero_wheel() or set_wheel_reference() set the origin since
  /// boot. Captures while balancing are dropped: a jump of theta2 there would
  /// be a step in xi1 of (33). (LoopSettings::encoder_index_theta2_rad.)
  float encoder_index_theta2_rad = 0.0F;

  // ---- Timing ----
  /// Skipped-tick and overrun checks (hal::Peripherals::tick_period_count()).
  /// Only the emulator image turns them off (QEMU's timers do not keep the period).
  bool supervise_tick_timing = true;
  /// Fault (main_loop_stalled) when hal::Peripherals::main_loop_ran() has
  /// answered false in more than this many consecutive ticks while balancing
  /// [ticks]; 0: off. (LoopSettings::max_main_loop_silence_ticks.)
  std::uint32_t max_main_loop_silence_ticks = 0;
};

/// Recomputes the bounds that follow from physics (max_adc_step_codes,
/// max_encoder_step_counts, normal_force_lead_s) from cfg.plant, cfg.board and
/// cfg.velocity_filter. Start-up or thread mode (uses sqrt). A bound beyond
/// its integer type (parameters outside any real rig) is clamped to the type.
void derive_physical_limits(LoopConfig& cfg);

/// make_loop_config(LoopSettings<float>{}) (parameters.hpp): Table 1, the
/// paper's gains [2019.25 808.5 215.25 6], +-20 V, the default filter and
/// supervisor, the rig of hal::kBoard.
[[nodiscard]] LoopConfig default_loop_config();

/// What the loop computes from a LoopConfig before it can run it: the velocity
/// filters' coefficients (a tan and a sin per section) and the frozen-sensor
/// check's bounds. prepare() is thread-mode or start-up work, so that
/// ControlLoop::reconfigure() in the tick only copies.
struct PreparedConfig {
  LoopConfig config{};
  control::ButterworthLowPass<float> velocity_filter{};  ///< configured, state cleared
  /// kNone, or why velocity_filter is a pass-through (the estimate is then the
  /// raw backward difference: noisier but finite).
  control::FilterError filter_error = control::FilterError::kNone;
  float frozen_bound_0_rad_s = 0.0F;  ///< frozen (a): rate-change bound at theta1 = 0
  float frozen_bound_per_rad = 0.0F;  ///< ... and its growth per rad of |theta1|
};
[[nodiscard]] PreparedConfig prepare(const LoopConfig& cfg);

/// What the loop measured, estimated and commanded in its latest tick.
struct Telemetry {
  std::uint32_t tick = 0;           ///< ticks since construction
  Mode mode = Mode::kIdle;
  FaultReason fault = FaultReason::kNone;
  ArmResult arm = ArmResult::kNone;  ///< result of the latest arm() request
  float theta1_rad = 0.0F;          ///< measured ball angle
  float theta2_rad = 0.0F;          ///< measured (unwrapped) wheel angle
  float theta1_dot_rad_s = 0.0F;    ///< estimated
  float theta2_dot_rad_s = 0.0F;    ///< estimated
  float normal_force_n = 0.0F;      ///< estimated from the measured state, (16)
  float normal_force_check_n = 0.0F;  ///< the value the N check compares: with the lag-compensated rate
  std::uint16_t encoder_count = 0;  ///< the raw 16-bit count read this tick
  std::uint16_t adc_code = 0;       ///< the raw ball-sensor code read this tick
  float law_v = 0.0F;               ///< the law's output before saturation (0 when not balancing)
  float commanded_v = 0.0F;         ///< after saturation and the mode: what the DAC is asked for
  std::uint16_t dac_code = 0;       ///< written this tick
  std::uint8_t law_flags = 0;       ///< control::LawFlags of this tick
  std::uint16_t skipped_periods = 0;  ///< periods without a tick before this one (0 normally)
  std::uint32_t saturated_ticks = 0;  ///< consecutive balancing ticks with the law saturated
  std::uint32_t adc_unchanged_ticks = 0;  ///< consecutive ticks with the same ball reading (ADC code)
  WheelOrigin wheel_origin = WheelOrigin::kCounter;  ///< where theta2 = 0 comes from
  std::uint32_t main_loop_silent_ticks = 0;  ///< consecutive ticks without a pass of the thread-mode loop
  /// With a reference (LoopConfig::reference), while balancing: the state the
  /// law tracks this tick (the flat parametrisation of y_ref at the time since
  /// arming); 0 otherwise.
  float ref_theta1_rad = 0.0F;
  float ref_theta2_rad = 0.0F;
};

class ControlLoop {
 public:
  /// Does not touch the hardware; the first tick() does. Computes the filter
  /// coefficients and the supervisor's constants (start-up context, not the interrupt).
  ControlLoop(hal::Peripherals& hw, const LoopConfig& cfg);
  /// The same from a configuration prepared beforehand.
  ControlLoop(hal::Peripherals& hw, const PreparedConfig& prepared);

  /// Replaces the configuration (accepted parameter changes: firmware/app).
  /// Refused (returns false, nothing changed) while balancing. The tick
  /// counter, the wheel's origin, the mode and a latched fault stay; each
  /// velocity estimator keeps its last sample and its current estimate, its
  /// new filter settled at that estimate, so the rates continue without a
  /// step. A changed calibration (sensor zero, gain, signs) converts the last
  /// samples and the estimates anew, so the next tick's difference sees no
  /// jump (which could make a moving ball look still to the arming window).
  /// Calling context: as arm(); copies a few hundred bytes and a few flops.
  bool reconfigure(const PreparedConfig& prepared);

  /// Asks for idle -> balancing. Evaluated by the next tick(): granted inside
  /// the arming window, refused otherwise or while a fault is latched
  /// (Telemetry::arm says which). A refused request is dropped, not kept.
  /// Calling context: the tick interrupt (before tick()) or thread mode with
  /// the tick masked; a few stores.
  void arm();
  /// -> idle (0 V, amplifier off) from the next tick on; drops a pending arm
  /// request; a fault stays latched.
  void disarm();
  /// fault -> idle; clears the reason. Does not arm.
  void reset_fault();
  /// Asks for the wheel's origin to be set where the wheel is: the next tick
  /// takes its encoder reading as theta2 = 0 (before it decides a pending
  /// arm() request, so zero-then-arm in one go starts from theta2 = 0). The
  /// rate estimate is unaffected. Refused (returns false, nothing pending)
  /// while balancing: a jump of theta2 there is a step in xi1 of (33), and the
  /// law would answer it with a transient. Same calling context as arm().
  bool zero_wheel();
  /// Asks for the wheel's origin to be set from a reference reading: the
  /// wheel was at theta2_rad [rad] when the encoder counted `count` (the same
  /// 16-bit counter, within 4 revolutions of where the wheel is at the next
  /// tick). The next tick applies it as zero_wheel() does: before a pending
  /// arm() request, the rate estimate unaffected, refused (false, nothing
  /// pending) while balancing. The simulator uses it for a rig that was
  /// zeroed before the run; zero_wheel() is the reference (next reading, 0).
  /// Same calling context as arm(); a few flops.
  bool set_wheel_reference(std::uint16_t count, float theta2_rad);

  /// A fault found outside the loop by whoever runs its ticks (the board's
  /// processor-in-the-loop link: FaultReason::kLinkTimeout, kLinkCorrupt).
  /// The next tick() latches it before its own checks, in any mode, and
  /// writes 0 V with the amplifier off; the reason stays until reset_fault().
  /// The loop does not know where it came from. Same calling context as
  /// arm(); one store. kNone is ignored.
  void report_fault(FaultReason reason);
  /// The 1 kHz step. Calling context: the timer interrupt on the board, the
  /// simulator's loop on the host. Budget: well under 1 % of the period
  /// (docs/performance.md has the measured instruction count).
  void tick();

  [[nodiscard]] const Telemetry& telemetry() const { return telemetry_; }
  [[nodiscard]] Mode mode() const { return telemetry_.mode; }
  [[nodiscard]] const LoopConfig& config() const { return cfg_; }

 private:
  void latch_fault(FaultReason reason);
  void update_arming(float theta1, float theta1_dot);
  [[nodiscard]] FaultReason check_sensors(std::uint16_t adc, std::int32_t encoder_step,
                                          bool frozen) const;
  [[nodiscard]] FaultReason check_state(const model::State<float>& x) const;
  /// The law tracking LoopConfig::reference at this balancing tick; sets the
  /// telemetry's ref_theta*_rad and advances the reference's clock.
  [[nodiscard]] control::LawOutput<float> evaluate_tracking(const model::State<float>& x, float tick_period_s);
  [[nodiscard]] bool frozen_reading(float theta1, float theta2_dot);
  [[nodiscard]] std::int32_t counts_for_angle(float theta2_rad) const;
  void move_wheel_origin(std::uint16_t enc, std::uint16_t ref_count, std::int32_t ref_counts,
                         bool exact, float exact_theta2, float& theta2);

  hal::Peripherals& hw_;
  LoopConfig cfg_;
  control::VelocityEstimator<float> ball_rate_{};
  control::VelocityEstimator<float> wheel_rate_{};
  std::int32_t wheel_counts_ = 0;       ///< unwrapped encoder position relative to the wheel's origin
  float exact_wheel_origin_rad_ = 0.0F;  ///< the origin in the exact-angle test seam's terms
  std::uint16_t last_encoder_ = 0;
  std::uint16_t last_adc_ = 0;
  float last_theta1_ = 0.0F;            ///< the previous tick's ball reading (frozen-sensor check)
  std::uint16_t last_period_ = 0;       ///< tick_period_count() at the previous tick's start
  bool primed_ = false;                 ///< first sample taken
  bool last_exact_ = false;             ///< the last sample came through the exact-angle seam
  bool arm_requested_ = false;
  FaultReason reported_fault_ = FaultReason::kNone;  ///< report_fault(), latched by the next tick
  bool zero_requested_ = false;
  bool reference_requested_ = false;
  std::uint16_t reference_count_ = 0;    ///< set_wheel_reference(): the count ...
  std::int32_t reference_counts_ = 0;    ///< ... and its angle in counts (encoder sign applied)
  std::int32_t index_counts_ = 0;        ///< encoder_index_theta2_rad in counts (encoder sign applied)
  float last_theta1_dot_ = 0.0F;        ///< for the N check's lag compensation
  float frozen_reference_rate_ = 0.0F;  ///< wheel-rate estimate at the start of the frozen window
  float frozen_bound_0_rad_s_ = 0.0F;   ///< PreparedConfig::frozen_bound_0_rad_s
  float frozen_bound_per_rad_ = 0.0F;   ///< PreparedConfig::frozen_bound_per_rad
  std::uint32_t reference_ticks_ = 0;   ///< balancing ticks since the arming tick (the reference's clock)
  Telemetry telemetry_{};
};

}  // namespace ballwheel::firmware
