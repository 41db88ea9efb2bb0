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
//    at every multiple of the count step; 16 bits, wraps); with
//    wheel_origin = kIndex, an index pulse at encoder_index_rad + 2 pi n: when
//    a sample finds the wheel past one since the previous sample, the count at
//    that index angle is latched (the board's TIM3 input capture), and the
//    first sample reports the index nearest the initial angle (the rig was
//    homed through it before the run);
//  - ball sensor: v_b = 9.2 V/rad * (theta1 + noise), the conditioning stage
//    v_adc = 1.65 V + (1.65 / 9.2) v_b, a 12-bit ADC that rounds to the nearest
//    code (code c is the level c * 3.3 V / 4096) clamped to 0..4095;
//  - optional Gaussian noise on the ball sensor, expressed as an angle [rad],
//    drawn from SeededNoise(seed): the stream is defined by the seed alone;
//  - DAC: code -> v_dac = code * 3.3 V / 4096 -> amplifier
//    u = (20 / 1.65) (v_dac - 1.65 V) limited to +-20 V (code 0: -20 V, code
//    4095: +19.99 V); amplifier disabled: no current, zero motor torque;
//  - optional one-period output delay: what the loop writes in tick k drives
//    the motor from tick k+1 on;
//  - the ball sensor's nonlinearity, anti-aliasing filter and slip-ring glitches
//    (ball_sensor.hpp): the simulator passes begin_tick() the conditioning stage's
//    output as an angle (the filter's state, integrated with the plant, or the
//    sensor's reading p(theta1)); a glitch makes an unfiltered sample read the top
//    rail, or adds its spike to the filter's state (filter_glitch_input_rad());
//  - the amplifier's current limit (power_stage.hpp, SensorOptions::power_stage):
//    continuous in time, so the plant's right-hand side (host_sim) applies it to
//    the armature's current with the voltage setpoint motor_drive() gives.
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
// Timing: a simulated tick timer. begin_tick() starts a period whose tick
// runs, skip_tick() one whose tick does not (the simulator then does not call
// ControlLoop::tick()); tick_period_count() counts both, modulo 2^16, as the
// board's TIM5 counts TIM2's update events. tick_completed() is counted, and a
// simulated independent watchdog expires when more than watchdog_periods
// periods pass without one: from then on the amplifier is off (the board is
// in reset) until the simulator reboots it (reboot()).
//
// Fault injection (InjectedFaults): the simulator (host_sim/) schedules by time
// which of these faults are active and passes them in with set_faults(); the
// models above then read, count or drive accordingly. The loop (firmware/)
// knows nothing of them.
//
// Single-threaded, no heap, no exceptions; each method is a few dozen flops.

#include <cstdint>

#include "ballwheel/hal/board.hpp"
#include "ballwheel/hal/host/ball_sensor.hpp"
#include "ballwheel/hal/host/power_stage.hpp"
#include "ballwheel/hal/host/seeded_noise.hpp"
#include "ballwheel/hal/peripherals.hpp"

namespace ballwheel::hal::host {

/// Where the loop's wheel origin theta2 = 0 comes from on the simulated rig.
enum class WheelOrigin : std::uint8_t {
  kZeroed,   ///< the rig was zeroed with the wheel at theta2 = 0 before the run (the simulator hands the loop the count there)
  kIndex,    ///< the encoder's index pulse at encoder_index_rad (the rig was homed through it before the run)
  kCounter,  ///< nothing: the loop takes the counter's own zero (its first count as a signed 16-bit value)
};

struct SensorOptions {
  /// false: the quantization-free test seam described above.
  bool quantize = true;
  /// Standard deviation of Gaussian noise added to the ball sensor, as an
  /// angle [rad] (9.2 V/rad times this at the sensor's output). 0: off.
  double ball_noise_std_rad = 0.0;
  /// Seed of the noise stream.
  std::uint64_t seed = 1;
  /// Counter value [counts] when theta2 = 0 (0..65535).
  std::int32_t encoder_offset_counts = 0;
  /// Where the loop's wheel origin comes from (see WheelOrigin).
  WheelOrigin wheel_origin = WheelOrigin::kZeroed;
  /// The wheel angle theta2 of the encoder's index pulse [rad] (wheel_origin
  /// = kIndex; the loop is configured with the same angle).
  double encoder_index_rad = 0.0;
  /// 0: the DAC code drives the motor from the tick that writes it on;
  /// 1: from the next tick on (a one-period output delay).
  unsigned output_delay_ticks = 0;
  /// The simulated independent watchdog expires when more than this many
  /// timer periods start without a tick_completed() in between. 13: the
  /// board's IWDG (20 ms nominal) can expire from 13.6 ms on (board_stm32f4.hpp).
  unsigned watchdog_periods = 13;
  /// The ball sensor's polynomial, anti-aliasing filter and glitches (off by default).
  BallSensorModel ball_sensor{};
  /// The power amplifier's current limit (off by default).
  PowerStage power_stage{};
};

/// Sensor, actuator and timing faults active from the tick at which the
/// simulator passes them to set_faults() (all off by default).
struct InjectedFaults {
  // Ball sensor and its ADC.
  bool adc_stuck = false;            ///< the ADC repeats the code it had when this came on
  std::int32_t adc_forced_code = -1; ///< 0..4095: the ADC reads this (a rail: open or shorted sensor); -1 off
  double ball_offset_rad = 0.0;      ///< added to the sensor's angle (a step no motion explains)
  double ball_noise_burst_std_rad = 0.0;  ///< extra Gaussian noise on the sensor while > 0 [rad]
  // Encoder.
  std::int32_t encoder_jump_counts = 0;    ///< added to the counter at once (a glitch)
  std::int32_t encoder_missed_counts = 0;  ///< counts the counter misses in all, at most one per tick in which the wheel moves
  // Actuator.
  bool dac_stuck = false;            ///< the amplifier keeps the DAC code it had when this came on
  double amplifier_limit_v = 0.0;    ///< > 0: the amplifier clips here instead of at board.amplifier_limit_v [V]
  bool adc_timeout = false;          ///< the converter delivers nothing: the code holds, ball_sample_fresh() is false
  // Timing.
  bool overrun = false;              ///< the running tick's period ends while it runs (one tick: the next begin_tick clears it)
  bool main_loop_stalled = false;    ///< the board's thread-mode loop does not run: main_loop_ran() is false
  bool operator==(const InjectedFaults&) const = default;
};

/// What the power amplifier does over the coming period.
struct MotorDrive {
  double voltage_v = 0.0;  ///< the stage's voltage setpoint, |u| <= amplifier_limit_v (at the
                           ///< terminals unless the current limit acts)
  bool enabled = false;    ///< false: open circuit, no current, zero torque
};

// final and never deleted through hal::Peripherals (whose destructor is protected):
// the public non-virtual destructor is safe.
class SimulatedPeripherals final : public hal::Peripherals {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  SimulatedPeripherals(const BoardDescription& board, const SensorOptions& options);

  // ---- simulator side, between ticks ----

  /// The sample instant of a tick: latches the encoder count and the ball ADC
  /// code from the angles [rad] (drawing one noise value when noise is on) and,
  /// with the output delay, moves last tick's command to the motor.
  /// ball_signal_rad is the conditioning stage's output as an angle: the true
  /// theta1 when options.ball_sensor is linear and unfiltered, else p(theta1) or
  /// the anti-aliasing filter's state (ball_sensor.hpp); theta2_rad the true angle.
  void begin_tick(double ball_signal_rad, double theta2_rad);

  /// With the anti-aliasing filter and glitches on: the slip-ring dropouts of the
  /// period of period_s that starts at this sample, drawn now, as the jump [rad]
  /// to add to the filter's state right after the sample (each dropout's spike,
  /// extrapolated back to the sample instant, so that the filter's later samples
  /// are exact: the filter is linear). reading_rad is p(theta1) at the sample.
  /// 0 when there is no dropout (or no filter or no glitches).
  [[nodiscard]] double filter_glitch_input_rad(double reading_rad, double period_s);
  /// The latest sample fell into a dropout (unfiltered glitches).
  [[nodiscard]] bool latched_glitch() const { return glitch_; }
  /// The angle [rad] of the ADC's top code, where an open wiper pulls the signal.
  [[nodiscard]] static double ball_rail_rad(const BoardDescription& board);

  /// A timer period whose tick does not run (the simulator does not call
  /// ControlLoop::tick()): the period count advances, the DAC holds its code,
  /// and no tick_completed() comes for the watchdog.
  void skip_tick();

  /// The faults active from now on (host_sim schedules them). A fault that
  /// holds a value (adc_stuck, dac_stuck) takes it when it comes on.
  void set_faults(const InjectedFaults& faults);
  [[nodiscard]] const InjectedFaults& faults() const { return faults_; }

  /// The watchdog expired (see watchdog_periods): the amplifier is off.
  [[nodiscard]] bool watchdog_expired() const { return watchdog_expired_; }
  /// After a watchdog reset the board boots again: the watchdog runs anew
  /// and the amplifier follows the (new) loop's writes.
  void reboot();
  /// tick_completed() calls so far (the watchdog refreshes of the board).
  [[nodiscard]] std::uint32_t completed_ticks() const { return completed_ticks_; }

  /// Test seam (quantize = false only): the loop's commanded voltage [V] of the
  /// tick just run, applied instead of the DAC code's voltage. Call after tick().
  void use_exact_command(float commanded_v);

  /// After tick(): the drive held until the next tick.
  [[nodiscard]] MotorDrive motor_drive() const;

  /// The values latched by the latest begin_tick() (for telemetry and tests).
  [[nodiscard]] std::uint16_t latched_encoder_count() const { return encoder_; }
  [[nodiscard]] std::uint16_t latched_adc_code() const { return adc_; }
  [[nodiscard]] double latched_ball_noise_rad() const { return noise_rad_; }
  /// The counter value at a wheel angle [rad] without faults (the count the
  /// rig read when it was zeroed there).
  [[nodiscard]] std::uint16_t encoder_count_at(double theta2_rad) const {
    return encoder_count_for(board_, theta2_rad, options_.encoder_offset_counts);
  }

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
  /// The same with the amplifier's rails at +-limit_v instead of the board's.
  [[nodiscard]] static double amplifier_output_v(const BoardDescription& board, std::uint16_t code,
                                                 double limit_v);

  // ---- loop side: hal::Peripherals (called from ControlLoop::tick()) ----
  std::uint16_t encoder_count() override { return encoder_; }
  std::uint16_t ball_adc_code() override { return adc_; }
  bool ball_sample_fresh() override { return !faults_.adc_timeout; }
  bool encoder_index(std::uint16_t& count) override;
  bool main_loop_ran() override { return !faults_.main_loop_stalled; }
  void write_motor_dac(std::uint16_t code) override;
  void set_amplifier_enabled(bool enabled) override { written_.enabled = enabled; }
  bool exact_angles(float& theta1_rad, float& theta2_rad) override;
  std::uint16_t tick_period_count() override;
  void tick_completed() override;

 private:
  void start_period();
  [[nodiscard]] double amplifier_limit_v() const;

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
  // Timing and watchdog.
  std::uint16_t period_count_ = 0;
  unsigned period_reads_ = 0;          ///< tick_period_count() calls in this period
  unsigned periods_since_refresh_ = 0;
  std::uint32_t completed_ticks_ = 0;
  bool watchdog_expired_ = false;
  // Faults.
  InjectedFaults faults_{};
  SeededNoise burst_noise_;
  SeededNoise glitch_noise_;               ///< slip-ring dropouts (their own stream)
  bool glitch_ = false;
  std::uint16_t stuck_adc_ = 0;
  float stuck_exact_theta1_rad_ = 0.0F;
  std::uint16_t stuck_dac_ = 0;
  std::int32_t encoder_fault_counts_ = 0;  ///< jumps plus missed counts so far
  std::int32_t missed_left_ = 0;           ///< counts still to be missed
  std::uint16_t last_true_encoder_ = 0;    ///< the count without faults at the previous sample
  double index_turns_ = 0.0;               ///< floor((theta2 - index) / 2 pi) at the previous sample
  std::uint16_t index_count_ = 0;          ///< the count latched at the latest index edge
  bool index_pending_ = false;             ///< ... not yet read by encoder_index()
  bool sampled_ = false;                   ///< a begin_tick() has happened
};

}  // namespace ballwheel::hal::host
