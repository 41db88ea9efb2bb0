#include "ballwheel/hal/host/simulated_peripherals.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace ballwheel::hal::host {

SimulatedPeripherals::SimulatedPeripherals(const BoardDescription& board,
                                           const SensorOptions& options)
    : board_(board), options_(options), noise_(options.seed) {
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
  const auto total = static_cast<std::int64_t>(counts) + offset_counts;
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
  const std::uint32_t top = board.dac_codes - 1U;
  const std::uint32_t c = std::min<std::uint32_t>(code, top);
  const double v_dac = static_cast<double>(c) * static_cast<double>(board.dac_reference_v) /
                       static_cast<double>(board.dac_codes);
  const double u = static_cast<double>(board.amplifier_gain) *
                   (v_dac - static_cast<double>(board.amplifier_zero_v));
  const auto limit = static_cast<double>(board.amplifier_limit_v);
  return std::clamp(u, -limit, limit);
}

void SimulatedPeripherals::begin_tick(double theta1_rad, double theta2_rad) {
  noise_rad_ = options_.ball_noise_std_rad > 0.0
                   ? options_.ball_noise_std_rad * noise_.standard_normal()
                   : 0.0;
  const double measured_theta1 = theta1_rad + noise_rad_;
  encoder_ = encoder_count_for(board_, theta2_rad, options_.encoder_offset_counts);
  adc_ = adc_code_for(board_, measured_theta1);
  // The seam's angles are what the codes would say without quantization: the
  // wheel angle seen from the counter's signed origin (ControlLoop takes the
  // first count as a signed 16-bit value).
  const double step_rad = 2.0 * std::numbers::pi / static_cast<double>(board_.encoder_counts_per_rev);
  const auto origin = static_cast<std::int16_t>(static_cast<std::uint16_t>(
      static_cast<std::uint32_t>(options_.encoder_offset_counts) & 0xFFFFU));
  exact_theta1_rad_ = static_cast<float>(measured_theta1);
  exact_theta2_rad_ = static_cast<float>(
      theta2_rad + static_cast<double>(board_.encoder_sign) * static_cast<double>(origin) * step_rad);
  if (options_.output_delay_ticks > 0U) held_ = written_;
  written_.has_exact = false;
}

void SimulatedPeripherals::write_motor_dac(std::uint16_t code) {
  written_.code = std::min<std::uint16_t>(code, static_cast<std::uint16_t>(board_.dac_codes - 1U));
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
  d.enabled = w.enabled;
  if (!w.enabled) return d;
  if (w.has_exact && std::isfinite(w.exact_v)) {
    const auto limit = static_cast<double>(board_.amplifier_limit_v);
    d.voltage_v = std::clamp(static_cast<double>(w.exact_v), -limit, limit);
  } else {
    d.voltage_v = amplifier_output_v(board_, w.code);
  }
  return d;
}

}  // namespace ballwheel::hal::host
