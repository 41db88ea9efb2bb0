#include "ballwheel/firmware/parameters.hpp"

#include <array>
#include <bit>
#include <cmath>
#include <span>

#include "ballwheel/link/crc.hpp"

namespace ballwheel::firmware {

namespace {

/// A value validate() has bounded, as an unsigned integer (clamped again, so
/// that no float-to-integer conversion can leave its range whatever the input).
template <typename U>
U to_unsigned(float v, U max) {
  if (!(v > 0.0F)) return U{0};
  if (!(v < static_cast<float>(max))) return max;
  return static_cast<U>(v + 0.5F);  // NOLINT(bugprone-incorrect-roundings): v >= 0
}

std::int32_t to_sign(float v) { return v < 0.0F ? -1 : 1; }

}  // namespace

LoopConfig make_loop_config(const LoopSettings<float>& s, const hal::BoardDescription& board) {
  LoopConfig cfg{};
  cfg.board = board;
  cfg.board.ball_zero_offset_rad = s.ball_zero_offset_rad;
  cfg.board.ball_sensor_v_per_rad = s.ball_sensor_v_per_rad;
  cfg.board.ball_sign = to_sign(s.ball_sign);
  cfg.board.encoder_sign = to_sign(s.encoder_sign);

  cfg.plant = s.model;
  cfg.law = make_law_config(s);
  cfg.reference = make_reference_spec(s);

  cfg.velocity_filter.cutoff_hz = s.velocity_filter_cutoff_hz;
  cfg.velocity_filter.order = to_unsigned<unsigned>(s.velocity_filter_order, 4U);
  cfg.velocity_filter.sample_period_s = cfg.board.tick_period_s;

  cfg.arm_max_abs_theta1_rad = s.arm_max_abs_theta1_rad;
  cfg.arm_max_abs_theta1_dot_rad_s = s.arm_max_abs_theta1_dot_rad_s;
  cfg.normal_force_margin_n = s.normal_force_margin_n;
  cfg.max_abs_theta1_rad = s.max_abs_theta1_rad;
  cfg.max_saturated_ticks = to_unsigned<std::uint32_t>(s.max_saturation_s / cfg.board.tick_period_s, 0xFFFF'FFFFU);

  cfg.adc_rail_margin_codes = to_unsigned<std::uint16_t>(s.adc_rail_margin_codes, 0xFFFFU);
  cfg.frozen_lead_in_ticks = to_unsigned<std::uint32_t>(s.frozen_lead_in_ticks, 0xFFFF'FFFFU);
  cfg.frozen_window_ticks = to_unsigned<std::uint32_t>(s.frozen_window_ticks, 0xFFFF'FFFFU);
  cfg.frozen_wheel_rate_margin_rad_s = s.frozen_wheel_rate_margin_rad_s;
  cfg.max_frozen_ticks = to_unsigned<std::uint32_t>(s.max_frozen_ticks, 0xFFFF'FFFFU);

  cfg.encoder_index_theta2_rad = s.encoder_index_theta2_rad;
  cfg.supervise_tick_timing = true;
  cfg.max_main_loop_silence_ticks = to_unsigned<std::uint32_t>(s.max_main_loop_silence_ticks, 0xFFFF'FFFFU);
  derive_physical_limits(cfg);  // the ADC and encoder steps, the N check's lead
  if (s.normal_force_lead_s >= 0.0F) cfg.normal_force_lead_s = s.normal_force_lead_s;
  return cfg;
}

LoopConfig default_loop_config() { return make_loop_config(LoopSettings<float>{}); }

std::uint32_t parameter_set_hash(const LoopSettings<float>& s) {
  std::uint32_t state = link::kCrc32Init;
  for (const ParamRow<float>& row : kParameterTable<float>) {
    const std::uint32_t bits = std::bit_cast<std::uint32_t>(canonical_value(row.get(s)));
    const std::array<std::uint8_t, 6> entry{
        static_cast<std::uint8_t>(row.id & 0xFFU), static_cast<std::uint8_t>(row.id >> 8U),
        static_cast<std::uint8_t>(bits & 0xFFU),   static_cast<std::uint8_t>((bits >> 8U) & 0xFFU),
        static_cast<std::uint8_t>((bits >> 16U) & 0xFFU), static_cast<std::uint8_t>(bits >> 24U)};
    state = link::crc32_update(state, entry);
  }
  return link::crc32_final(state);
}

}  // namespace ballwheel::firmware
