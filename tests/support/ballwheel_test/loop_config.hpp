#pragma once
// Field-by-field comparison of two loop configurations, every float by its
// bits (a configuration that differs in the last bit of one coefficient is a
// different configuration). Each field is named, so a failure says which.
#include <gtest/gtest.h>

#include <bit>
#include <cstddef>
#include <cstdint>
#include <string>

#include "ballwheel/firmware/control_loop.hpp"

namespace ballwheel::test {

inline std::uint32_t bits(float v) { return std::bit_cast<std::uint32_t>(v); }

inline void expect_same_config(const firmware::LoopConfig& a, const firmware::LoopConfig& b) {
#define BW_SAME_FLOAT(f) EXPECT_EQ(bits(a.f), bits(b.f)) << #f << ": " << a.f << " vs " << b.f
#define BW_SAME(f) EXPECT_EQ(a.f, b.f) << #f
  BW_SAME_FLOAT(law.coefficients.a);
  BW_SAME_FLOAT(law.coefficients.b);
  BW_SAME_FLOAT(law.coefficients.c);
  BW_SAME_FLOAT(law.coefficients.p);
  BW_SAME_FLOAT(law.coefficients.q);
  BW_SAME_FLOAT(law.coefficients.r);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(bits(a.law.gains[i]), bits(b.law.gains[i])) << "law.gains[" << i << "]";
  }
  BW_SAME_FLOAT(law.saturation_v);
  BW_SAME_FLOAT(law.min_cos_theta1);
  BW_SAME_FLOAT(velocity_filter.cutoff_hz);
  BW_SAME(velocity_filter.order);
  BW_SAME_FLOAT(velocity_filter.sample_period_s);
  BW_SAME_FLOAT(plant.wheel_inertia_kg_m2);
  BW_SAME_FLOAT(plant.wheel_radius_m);
  BW_SAME_FLOAT(plant.ball_mass_kg);
  BW_SAME_FLOAT(plant.ball_radius_m);
  BW_SAME_FLOAT(plant.armature_resistance_ohm);
  BW_SAME_FLOAT(plant.motor_constant_n_m_per_a);
  BW_SAME_FLOAT(plant.gravity_m_s2);
  BW_SAME_FLOAT(board.tick_period_s);
  BW_SAME(board.encoder_lines_per_rev);
  BW_SAME(board.encoder_counts_per_rev);
  BW_SAME(board.encoder_sign);
  BW_SAME_FLOAT(board.ball_sensor_v_per_rad);
  BW_SAME_FLOAT(board.conditioning_gain);
  BW_SAME_FLOAT(board.conditioning_offset_v);
  BW_SAME(board.ball_sign);
  BW_SAME_FLOAT(board.ball_zero_offset_rad);
  BW_SAME_FLOAT(board.adc_reference_v);
  BW_SAME(board.adc_codes);
  BW_SAME_FLOAT(board.dac_reference_v);
  BW_SAME(board.dac_codes);
  BW_SAME_FLOAT(board.amplifier_zero_v);
  BW_SAME_FLOAT(board.amplifier_gain);
  BW_SAME_FLOAT(board.amplifier_limit_v);
  BW_SAME_FLOAT(arm_max_abs_theta1_rad);
  BW_SAME_FLOAT(arm_max_abs_theta1_dot_rad_s);
  BW_SAME_FLOAT(normal_force_margin_n);
  BW_SAME_FLOAT(normal_force_lead_s);
  BW_SAME_FLOAT(max_abs_theta1_rad);
  BW_SAME(max_saturated_ticks);
  BW_SAME(adc_rail_margin_codes);
  BW_SAME(max_adc_step_codes);
  BW_SAME(frozen_lead_in_ticks);
  BW_SAME(frozen_window_ticks);
  BW_SAME_FLOAT(frozen_wheel_rate_margin_rad_s);
  BW_SAME(max_frozen_ticks);
  BW_SAME(max_encoder_step_counts);
  BW_SAME(supervise_tick_timing);
#undef BW_SAME_FLOAT
#undef BW_SAME
}

}  // namespace ballwheel::test
