#include "ballwheel/hal/host/simulated_peripherals.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace ballwheel::hal::host {

SimulatedPeripherals::SimulatedPeripherals(const BoardDescription& board,
                                           const SensorOptions& options)
    : board_(board),
      options_(options),
      noise_(options.seed),
      burst_noise_(splitmix64(options.seed ^ 0xB0A5ULL)),
      glitch_noise_(splitmix64(options.seed ^ 0x611C4ULL)) {
  // Before the first write the DAC sits at the code for 0 V, amplifier off.
  written_.code = board_.dac_code_for_voltage(0.0F);
  held_ = written_;
}

std::uint16_t SimulatedPeripherals::encoder_count_for(const BoardDescription& board,
                                                      double theta2_rad,
                                                      std::int32_t offset_counts) {
  const double step_rad = 2.0 * std::numbers::pi / static_cast<double>(board.encoder_counts_per_rev);
  const double counts = std::floor(static_cast<double>(board.encoder_sign) * theta2_rad / step_rad);
  if (!std::isfinite(counts)) return static_cast<std::uint16_t>(offset_counts);
  // The 16-bit counter keeps counts mod 2^16. fmod is exact, so this is the
  // integer cast's result wherever that cast is defined, and defined beyond
  // it (|counts| >= 2^63 was undefined behaviour: theta2 = 1e300 rad).
  double wrapped = std::fmod(counts, 65536.0);  // in (-65536, 65536), an integer
  if (wrapped < 0.0) wrapped += 65536.0;
  const auto total = static_cast<std::int64_t>(wrapped) + offset_counts;
  return static_cast<std::uint16_t>(static_cast<std::uint64_t>(total) & 0xFFFFU);
}

std::uint16_t SimulatedPeripherals::adc_code_for(const BoardDescription& board, double theta1_rad) {
  const double sensor_v =
      static_cast<double>(board.ball_sign) * static_cast<double>(board.ball_sensor_v_per_rad) *
      theta1_rad;
  const double adc_v = static_cast<double>(board.conditioning_offset_v) +
                       static_cast<double>(board.conditioning_gain) * sensor_v;
  const double code = std::floor(adc_v / static_cast<double>(board.adc_reference_v) *
                                     static_cast<double>(board.adc_codes) +
                                 0.5);
  if (!(code > 0.0)) return 0;  // also NaN
  const auto top = static_cast<double>(board.adc_codes - 1U);
  return static_cast<std::uint16_t>(std::min(code, top));
}

double SimulatedPeripherals::amplifier_output_v(const BoardDescription& board, std::uint16_t code) {
  return amplifier_output_v(board, code, static_cast<double>(board.amplifier_limit_v));
}

double SimulatedPeripherals::amplifier_output_v(const BoardDescription& board, std::uint16_t code,
                                                double limit_v) {
  const std::uint32_t top = board.dac_codes - 1U;
  const std::uint32_t c = std::min<std::uint32_t>(code, top);
  const double v_dac = static_cast<double>(c) * static_cast<double>(board.dac_reference_v) /
                       static_cast<double>(board.dac_codes);
  const double u = static_cast<double>(board.amplifier_gain) *
                   (v_dac - static_cast<double>(board.amplifier_zero_v));
  return std::clamp(u, -limit_v, limit_v);
}

void SimulatedPeripherals::start_period() {
  period_count_ = static_cast<std::uint16_t>(period_count_ + 1U);
  period_reads_ = 0;
  faults_.overrun = false;  // one tick only
  if (options_.output_delay_ticks > 0U) held_ = written_;
  if (++periods_since_refresh_ > options_.watchdog_periods) watchdog_expired_ = true;
}

void SimulatedPeripherals::skip_tick() { start_period(); }

double SimulatedPeripherals::ball_rail_rad(const BoardDescription& board) {
  const double top_v = static_cast<double>(board.adc_codes - 1U) * static_cast<double>(board.adc_volts_per_code());
  return static_cast<double>(board.ball_sign) * (top_v - static_cast<double>(board.conditioning_offset_v)) /
         (static_cast<double>(board.conditioning_gain) * static_cast<double>(board.ball_sensor_v_per_rad));
}

double SimulatedPeripherals::filter_glitch_input_rad(double reading_rad, double period_s) {
  const BallSensorModel& m = options_.ball_sensor;
  if (!m.filtered() || !m.glitches()) return 0.0;
  // Poisson arrivals in [0, period): exponential gaps. Each dropout's response
  // (rail - p)(e^{w d} - 1) e^{-w (t - t_g)} equals, from t_g on, a jump of
  // (rail - p)(e^{w d} - 1) e^{w s} at the sample (s = t_g - t_sample).
  const double w = m.filter_rate_per_s();
  const double pulse = (ball_rail_rad(board_) - reading_rad) * std::expm1(w * m.glitch_duration_s);
  double jump = 0.0;
  double s = -std::log(glitch_noise_.uniform_open0()) / m.glitch_rate_hz;
  while (s < period_s) {
    jump += pulse * std::exp(w * s);
    s += -std::log(glitch_noise_.uniform_open0()) / m.glitch_rate_hz;
  }
  return jump;
}

void SimulatedPeripherals::begin_tick(double ball_signal_rad, double theta2_rad) {
  start_period();
  glitch_ = false;
  if (options_.ball_sensor.glitch_rate_hz > 0.0 && !options_.ball_sensor.filtered()) {
    // The sample falls into a dropout with probability 1 - e^{-lambda d}.
    const double p = -std::expm1(-options_.ball_sensor.glitch_rate_hz * options_.ball_sensor.glitch_duration_s);
    glitch_ = glitch_noise_.uniform_open0() <= p;
  }
  noise_rad_ = options_.ball_noise_std_rad > 0.0
                   ? options_.ball_noise_std_rad * noise_.standard_normal()
                   : 0.0;
  if (faults_.ball_noise_burst_std_rad > 0.0) {
    noise_rad_ += faults_.ball_noise_burst_std_rad * burst_noise_.standard_normal();
  }
  const double measured_theta1 = ball_signal_rad + noise_rad_ + faults_.ball_offset_rad;
  // Encoder: the true count, then the counter's faults (jumps, missed counts).
  const std::uint16_t true_count = encoder_count_for(board_, theta2_rad, options_.encoder_offset_counts);
  const auto moved = static_cast<std::int16_t>(static_cast<std::uint16_t>(true_count - last_true_encoder_));
  if (sampled_ && missed_left_ > 0 && moved != 0) {
    // The counter misses one edge of this tick's motion.
    encoder_fault_counts_ -= moved > 0 ? 1 : -1;
    --missed_left_;
  }
  last_true_encoder_ = true_count;
  if (options_.wheel_origin == WheelOrigin::kIndex) {
    // The index edges at encoder_index_rad + 2 pi n. First sample: the rig was
    // homed through the one nearest the wheel; later: one the wheel passed.
    constexpr double kTurn = 2.0 * std::numbers::pi;
    const double from_index = theta2_rad - options_.encoder_index_rad;
    const double turns = std::floor(from_index / kTurn);
    double edge_turns = turns;
    bool edge = false;
    if (!sampled_) {
      edge_turns = std::round(from_index / kTurn);
      edge = std::isfinite(edge_turns);
    } else if (turns != index_turns_ && std::isfinite(turns)) {
      edge_turns = turns > index_turns_ ? turns : turns + 1.0;  // the latest edge passed
      edge = true;
    }
    if (edge) {
      const std::uint16_t at_edge = encoder_count_for(
          board_, options_.encoder_index_rad + edge_turns * kTurn, options_.encoder_offset_counts);
      index_count_ = static_cast<std::uint16_t>(
          static_cast<std::uint32_t>(static_cast<std::int32_t>(at_edge) + encoder_fault_counts_) & 0xFFFFU);
      index_pending_ = true;
    }
    index_turns_ = turns;
  }
  sampled_ = true;
  encoder_ = static_cast<std::uint16_t>(
      static_cast<std::uint32_t>(static_cast<std::int32_t>(true_count) + encoder_fault_counts_) & 0xFFFFU);
  if (faults_.adc_timeout) {
    // No conversion arrived: the data register keeps the previous one.
  } else if (faults_.adc_forced_code >= 0) {
    adc_ = static_cast<std::uint16_t>(
        std::min<std::int32_t>(faults_.adc_forced_code, static_cast<std::int32_t>(board_.adc_codes - 1U)));
  } else if (faults_.adc_stuck) {
    adc_ = stuck_adc_;
  } else if (glitch_) {
    adc_ = static_cast<std::uint16_t>(board_.adc_codes - 1U);
  } else {
    adc_ = adc_code_for(board_, measured_theta1);
  }
  // The seam's angles are what the codes would say without quantization: the
  // wheel angle seen from the counter's signed origin (ControlLoop takes the
  // first count as a signed 16-bit value).
  const double step_rad = 2.0 * std::numbers::pi / static_cast<double>(board_.encoder_counts_per_rev);
  const auto origin = static_cast<std::int16_t>(static_cast<std::uint16_t>(
      static_cast<std::uint32_t>(options_.encoder_offset_counts) & 0xFFFFU));
  if (!faults_.adc_timeout) {
    exact_theta1_rad_ = faults_.adc_stuck ? stuck_exact_theta1_rad_ : static_cast<float>(measured_theta1);
    if (faults_.adc_forced_code >= 0 || (glitch_ && !faults_.adc_stuck)) {
      exact_theta1_rad_ = board_.ball_angle_rad(adc_) + board_.ball_zero_offset_rad;
    }
  }
  exact_theta2_rad_ = static_cast<float>(
      theta2_rad + static_cast<double>(board_.encoder_sign) *
                       (static_cast<double>(origin) + static_cast<double>(encoder_fault_counts_)) * step_rad);
  written_.has_exact = false;
}

void SimulatedPeripherals::set_faults(const InjectedFaults& faults) {
  if (faults.adc_stuck && !faults_.adc_stuck) {
    stuck_adc_ = adc_;
    stuck_exact_theta1_rad_ = exact_theta1_rad_;
  }
  if (faults.dac_stuck && !faults_.dac_stuck) stuck_dac_ = (options_.output_delay_ticks > 0U ? held_ : written_).code;
  encoder_fault_counts_ += faults.encoder_jump_counts - faults_.encoder_jump_counts;
  missed_left_ += faults.encoder_missed_counts - faults_.encoder_missed_counts;
  const bool overrun = faults_.overrun || faults.overrun;
  faults_ = faults;
  faults_.overrun = overrun;
}

void SimulatedPeripherals::reboot() {
  watchdog_expired_ = false;
  periods_since_refresh_ = 0;
}

std::uint16_t SimulatedPeripherals::tick_period_count() {
  // With an overrun the period ends during the tick: every read after the
  // first (the loop's check at the end of the tick) sees the next period.
  const bool late = faults_.overrun && period_reads_ > 0U;
  ++period_reads_;
  return late ? static_cast<std::uint16_t>(period_count_ + 1U) : period_count_;
}

void SimulatedPeripherals::tick_completed() {
  ++completed_ticks_;
  periods_since_refresh_ = 0;
}

double SimulatedPeripherals::amplifier_limit_v() const {
  const auto board_limit = static_cast<double>(board_.amplifier_limit_v);
  return faults_.amplifier_limit_v > 0.0 ? std::min(faults_.amplifier_limit_v, board_limit) : board_limit;
}

void SimulatedPeripherals::write_motor_dac(std::uint16_t code) {
  written_.code = std::min<std::uint16_t>(code, static_cast<std::uint16_t>(board_.dac_codes - 1U));
}

bool SimulatedPeripherals::encoder_index(std::uint16_t& count) {
  if (!index_pending_) return false;
  index_pending_ = false;
  count = index_count_;
  return true;
}

bool SimulatedPeripherals::exact_angles(float& theta1_rad, float& theta2_rad) {
  if (options_.quantize) return false;
  theta1_rad = exact_theta1_rad_;
  theta2_rad = exact_theta2_rad_;
  return true;
}

void SimulatedPeripherals::use_exact_command(float commanded_v) {
  if (options_.quantize) return;
  written_.has_exact = true;
  written_.exact_v = commanded_v;
}

MotorDrive SimulatedPeripherals::motor_drive() const {
  const Written& w = options_.output_delay_ticks > 0U ? held_ : written_;
  MotorDrive d{};
  d.enabled = w.enabled && !watchdog_expired_;  // in reset the enable line is pulled low
  if (!d.enabled) return d;
  const double limit = amplifier_limit_v();
  if (faults_.dac_stuck) {
    d.voltage_v = amplifier_output_v(board_, stuck_dac_, limit);
  } else if (w.has_exact && std::isfinite(w.exact_v)) {
    d.voltage_v = std::clamp(static_cast<double>(w.exact_v), -limit, limit);
  } else {
    d.voltage_v = amplifier_output_v(board_, w.code, limit);
  }
  return d;
}

}  // namespace ballwheel::hal::host
