#pragma once
// The 1 kHz control loop: the very code the STM32F4's timer interrupt runs and
// the simulator calls between integration steps.
//
// One tick: read encoder and ball ADC -> angles (encoder unwrapping, ball-zero
// calibration) -> velocity estimates (backward difference + low-pass) ->
// checks -> the linearizing law with saturation -> DAC code -> write.
//
// Operating states: idle (0 V, amplifier off) -> balancing (the law) ->
// fault (latched, 0 V, amplifier off, a reason code) -> idle only by reset_fault().
//
// No heap, no exceptions, no clock reads (the period is the constant
// BoardDescription::tick_period_s), no OS calls. Single precision throughout.

#include <cstdint>

#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/control/velocity_estimator.hpp"
#include "ballwheel/hal/board.hpp"
#include "ballwheel/hal/peripherals.hpp"
#include "ballwheel/model/parameters.hpp"

namespace ballwheel::firmware {

enum class Mode : std::uint8_t { kIdle = 0, kBalancing = 1, kFault = 2 };

/// Why the loop latched a fault. Stable numbers: they appear in telemetry and CSV.
enum class FaultReason : std::uint8_t {
  kNone = 0,
  kNormalForceLow = 1,    ///< estimated N of (16) below the margin: the ball is about to leave
  kTheta1OutOfRange = 2,  ///< |theta1| beyond what the sensor and the law handle
  kNonFinite = 3,         ///< a NaN or infinity in the measured state or the law
  kLawOutsideDomain = 4,  ///< the law's guard at the edge of (24) tripped
};

[[nodiscard]] const char* to_string(Mode m);
[[nodiscard]] const char* to_string(FaultReason r);

struct LoopConfig {
  control::LawConfig<float> law;               ///< coefficients, K, saturation, guard
  control::LowPassDesign<float> velocity_filter;  ///< both velocity estimators
  model::PlantParameters<float> plant;         ///< for the normal-force estimate (16)
  hal::BoardDescription board = hal::kBoard;  ///< conversions, signs, ball-sensor zero
  /// Fault when the estimated normal force falls below this [N]. Default
  /// 0.02 N, 5 % of m_b g: far below the 0.41 N of the paper's experiment.
  float normal_force_margin_n = 0.02F;
  /// Fault when |theta1| exceeds this [rad]: the ADC's range ends at 1 rad and
  /// beyond 0.8 rad the ball leaves the wheel (Fig. 10).
  float max_abs_theta1_rad = 0.9F;
};

/// Table 1, the paper's gains [2019.25 808.5 215.25 6], +-20 V, the default filter.
[[nodiscard]] LoopConfig default_loop_config();

/// What the loop measured, estimated and commanded in its latest tick.
struct Telemetry {
  std::uint32_t tick = 0;           ///< ticks since construction
  Mode mode = Mode::kIdle;
  FaultReason fault = FaultReason::kNone;
  float theta1_rad = 0.0F;          ///< measured ball angle
  float theta2_rad = 0.0F;          ///< measured (unwrapped) wheel angle
  float theta1_dot_rad_s = 0.0F;    ///< estimated
  float theta2_dot_rad_s = 0.0F;    ///< estimated
  float normal_force_n = 0.0F;      ///< estimated from the measured state, (16)
  float law_v = 0.0F;               ///< (37) before saturation (0 when not balancing)
  float commanded_v = 0.0F;         ///< after saturation and the mode: what the DAC is asked for
  std::uint16_t dac_code = 0;       ///< written this tick
  std::uint8_t law_flags = 0;       ///< control::LawFlags of this tick
};

class ControlLoop {
 public:
  /// Does not touch the hardware; the first tick() does. Computes the filter
  /// coefficients (start-up context, not the interrupt).
  ControlLoop(hal::Peripherals& hw, const LoopConfig& cfg);

  /// idle -> balancing. Ignored in fault (reset first).
  void arm();
  /// -> idle (0 V, amplifier off); a fault stays latched.
  void disarm();
  /// fault -> idle; clears the reason.
  void reset_fault();

  /// The 1 kHz step. Calling context: the timer interrupt on the board, the
  /// simulator's loop on the host. Budget: well under 1 % of the period
  /// (docs/performance.md has the measured instruction count).
  void tick();

  [[nodiscard]] const Telemetry& telemetry() const { return telemetry_; }
  [[nodiscard]] Mode mode() const { return telemetry_.mode; }
  [[nodiscard]] const LoopConfig& config() const { return cfg_; }

 private:
  void latch_fault(FaultReason reason);
  [[nodiscard]] FaultReason check(const model::State<float>& x) const;

  hal::Peripherals& hw_;
  LoopConfig cfg_;
  control::VelocityEstimator<float> ball_rate_{};
  control::VelocityEstimator<float> wheel_rate_{};
  std::int32_t wheel_counts_ = 0;       ///< unwrapped encoder position
  std::uint16_t last_encoder_ = 0;
  bool primed_ = false;                 ///< first sample taken
  Telemetry telemetry_{};
};

}  // namespace ballwheel::firmware
