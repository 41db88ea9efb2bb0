#pragma once
// hal::Peripherals on the host: the peripherals the simulated plant drives.
//
// The simulator (host_sim/) owns one of these per run and, around every call of
// ControlLoop::tick(), does
//   begin_tick(theta1, theta2)   latch the encoder count and the ball ADC code
//                                from the true plant angles (the sample instant)
//   loop.tick()                  the loop reads the codes, writes the DAC
//   motor_drive()                what the amplifier applies until the next tick
//
// Models (hal/board.hpp's BoardDescription, shared with the loop):
//  - encoder: 2000 lines in quadrature = 8000 counts/rev; the counter holds
//    floor(theta2 / (2 pi / 8000)) + encoder_offset_counts modulo 65536 (an edge
//    at every multiple of the count step; 16 bits, wraps);
//  - ball sensor: v_b = 9.2 V/rad * (theta1 + noise), the conditioning stage
//    v_adc = 1.65 V + (1.65 / 9.2) v_b, a 12-bit ADC that rounds to the nearest
//    code (code c is the level c * 3.3 V / 4096) clamped to 0..4095;
//  - optional Gaussian noise on the ball sensor, expressed as an angle [rad],
//    drawn from SeededNoise(seed): the stream is defined by the seed alone;
//  - DAC: code -> v_dac = code * 3.3 V / 4096 -> amplifier
//    u = (20 / 1.65) (v_dac - 1.65 V) limited to +-20 V (code 0: -20 V, code
//    4095: +19.99 V); amplifier disabled: no current, zero motor torque;
//  - optional one-period output delay: what the loop writes in tick k drives
//    the motor from tick k+1 on.
//
// Quantization-free test seam (SensorOptions::quantize = false): the raw-code
// interface cannot carry an exact angle, so this backend overrides
// hal::Peripherals::exact_angles() and the loop then uses float(theta) instead
// of converting its codes; on the output side the simulator passes the loop's
// float command through use_exact_command() and motor_drive() applies that
// instead of the 12-bit DAC code. The codes are still produced and written (the
// loop's unwrapping and telemetry run as usual). Only for tests of the
// integrator: no real rig behaves like this.
//
// Single-threaded, no heap, no exceptions; each method is a few dozen flops.

#include <cstdint>

#include "ballwheel/hal/board.hpp"
#include "ballwheel/hal/host/seeded_noise.hpp"
#include "ballwheel/hal/peripherals.hpp"

namespace ballwheel::hal::host {

struct SensorOptions {
  /// false: the quantization-free test seam described above.
  bool quantize = true;
  /// Standard deviation of Gaussian noise added to the ball sensor, as an
  /// angle [rad] (9.2 V/rad times this at the sensor's output). 0: off.
  double ball_noise_std_rad = 0.0;
  /// Seed of the noise stream.
  std::uint64_t seed = 1;
  /// Counter value [counts] when theta2 = 0 (where the encoder was zeroed).
  std::int32_t encoder_offset_counts = 0;
  /// 0: the DAC code drives the motor from the tick that writes it on;
  /// 1: from the next tick on (a one-period output delay).
  unsigned output_delay_ticks = 0;
};

/// What the power amplifier does over the coming period.
struct MotorDrive {
  double voltage_v = 0.0;  ///< at the motor terminals, |u| <= amplifier_limit_v
  bool enabled = false;    ///< false: open circuit, no current, zero torque
};

// final and never deleted through hal::Peripherals (whose destructor is protected):
// the public non-virtual destructor is safe.
class SimulatedPeripherals final : public hal::Peripherals {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  SimulatedPeripherals(const BoardDescription& board, const SensorOptions& options);

  // ---- simulator side, between ticks ----

  /// The sample instant of a tick: latches the encoder count and the ball ADC
  /// code from the true plant angles [rad] (drawing one noise value when noise
  /// is on) and, with the output delay, moves last tick's command to the motor.
  void begin_tick(double theta1_rad, double theta2_rad);

  /// Test seam (quantize = false only): the loop's commanded voltage [V] of the
  /// tick just run, applied instead of the DAC code's voltage. Call after tick().
  void use_exact_command(float commanded_v);

  /// After tick(): the drive held until the next tick.
  [[nodiscard]] MotorDrive motor_drive() const;

  /// The values latched by the latest begin_tick() (for telemetry and tests).
  [[nodiscard]] std::uint16_t latched_encoder_count() const { return encoder_; }
  [[nodiscard]] std::uint16_t latched_adc_code() const { return adc_; }
  [[nodiscard]] double latched_ball_noise_rad() const { return noise_rad_; }

  // ---- the models as pure functions (used above; public for the tests) ----

  /// Counter value for a wheel angle [rad]: floor(sign theta2 / step) + offset, mod 2^16.
  [[nodiscard]] static std::uint16_t encoder_count_for(const BoardDescription& board,
                                                       double theta2_rad,
                                                       std::int32_t offset_counts);
  /// ADC code for a ball angle [rad] (noise included by the caller):
  /// nearest code, clamped to 0..adc_codes-1; non-finite input gives code 0.
  [[nodiscard]] static std::uint16_t adc_code_for(const BoardDescription& board, double theta1_rad);
  /// Amplifier output [V] for a DAC code (codes above the top are clamped),
  /// limited to +-amplifier_limit_v.
  [[nodiscard]] static double amplifier_output_v(const BoardDescription& board, std::uint16_t code);

  // ---- loop side: hal::Peripherals (called from ControlLoop::tick()) ----
  std::uint16_t encoder_count() override { return encoder_; }
  std::uint16_t ball_adc_code() override { return adc_; }
  void write_motor_dac(std::uint16_t code) override;
  void set_amplifier_enabled(bool enabled) override { written_.enabled = enabled; }
  bool exact_angles(float& theta1_rad, float& theta2_rad) override;

 private:
  BoardDescription board_;
  SensorOptions options_;
  SeededNoise noise_;
  std::uint16_t encoder_ = 0;
  std::uint16_t adc_ = 0;
  double noise_rad_ = 0.0;
  float exact_theta1_rad_ = 0.0F;
  float exact_theta2_rad_ = 0.0F;
  struct Written {
    std::uint16_t code = 0;
    bool enabled = false;
    bool has_exact = false;
    float exact_v = 0.0F;
  };
  Written written_{};  ///< what the loop wrote in the latest tick
  Written held_{};     ///< with the delay: what drives the motor this period
};

}  // namespace ballwheel::hal::host
