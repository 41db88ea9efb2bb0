#pragma once
// The board description shared by the host and the target builds: how raw
// peripheral codes relate to physical quantities. The host HAL uses it forward
// (angle -> code), the loop backward (code -> angle); change the rig here and
// both follow: the simulator predicts the rig the image drives. The STM32F4 pin
// map and clocks are in hal/stm32f4/board_stm32f4.hpp; a port to another board
// changes those and, if its converters or analog stages differ, the numbers here.
//
// constexpr, float only (the board's FPU is single precision), no heap.

#include <cmath>
#include <cstdint>
#include <numbers>

namespace ballwheel::hal {

/// Fig. 3: the ball sensor's output per radian [V/rad]. A double constant so
/// that the simulator's scenario keys show and take it as written; the board
/// uses its float.
inline constexpr double kBallSensorVPerRad = 9.2;

struct BoardDescription {
  // Loop timing.
  float tick_period_s = 0.001F;  ///< the control period: 1 kHz, as in the paper

  // Wheel encoder: 2000 lines/rev read in quadrature into a 16-bit counter.
  std::uint32_t encoder_lines_per_rev = 2000;
  std::uint32_t encoder_counts_per_rev = 8000;  ///< 4 x lines
  std::int32_t encoder_sign = 1;                ///< +1: counting up is theta2 increasing (step 3)

  // Ball sensor (Fig. 3): v_b = 9.2 V/rad * theta1, through a conditioning stage
  // v_adc = conditioning_offset_v + conditioning_gain * v_b into a 12-bit ADC.
  // The numbers are the rig of docs/hardware.md on the STM32F4-Discovery, whose
  // converters' reference is its 3.0 V supply: the stage's resistor network
  // gives 1.50 V + 0.1507 v_b, i.e. the ADC's 0..3.0 V spans theta1 = +-1.082 rad
  // (5.28e-4 rad per code).
  float ball_sensor_v_per_rad = static_cast<float>(kBallSensorVPerRad);
  float conditioning_gain = 0.1507F;       ///< V at the ADC per V of sensor output
  float conditioning_offset_v = 1.5F;      ///< ADC voltage at theta1 = 0
  std::int32_t ball_sign = 1;              ///< +1: sensor voltage rises with theta1 (bring-up step 4)
  float ball_zero_offset_rad = 0.0F;       ///< sensor zero, subtracted after conversion (step 5)
  float adc_reference_v = 3.0F;            ///< the Discovery's VDDA = VREF+
  std::uint32_t adc_codes = 4096;          ///< 12 bits

  // Motor: 12-bit DAC (0..3.0 V) into a voltage-mode power amplifier,
  // u = amplifier_gain * (v_dac - amplifier_zero_v), clipped at +-amplifier_limit_v.
  // +-20 V needs 1.50 +- 1.25 V: inside the buffered DAC's 0.2..2.8 V swing.
  float dac_reference_v = 3.0F;
  std::uint32_t dac_codes = 4096;            ///< 12 bits
  float amplifier_zero_v = 1.5F;             ///< DAC voltage for 0 V at the motor (code 2048)
  float amplifier_gain = 16.0F;              ///< V at the motor per V of DAC output
  float amplifier_limit_v = 20.0F;           ///< the amplifier's rails (the paper's +-20 V)

  // Derived quantities.
  [[nodiscard]] constexpr float encoder_rad_per_count() const {
    return 2.0F * std::numbers::pi_v<float> / static_cast<float>(encoder_counts_per_rev);
  }
  [[nodiscard]] constexpr float adc_volts_per_code() const {
    return adc_reference_v / static_cast<float>(adc_codes);
  }
  [[nodiscard]] constexpr float ball_rad_per_adc_volt() const {
    return 1.0F / (conditioning_gain * ball_sensor_v_per_rad);
  }
  /// Ball angle [rad] for an ADC code (the code is the nearest level), with the
  /// sensor zero removed.
  [[nodiscard]] constexpr float ball_angle_rad(std::uint16_t code) const {
    const float v = static_cast<float>(code) * adc_volts_per_code();
    return static_cast<float>(ball_sign) * (v - conditioning_offset_v) * ball_rad_per_adc_volt() -
           ball_zero_offset_rad;
  }
  /// Motor voltage [V] that a DAC code produces (before the amplifier's rails).
  [[nodiscard]] constexpr float motor_voltage_v(std::uint16_t code) const {
    const float v_dac = static_cast<float>(code) * dac_reference_v / static_cast<float>(dac_codes);
    return amplifier_gain * (v_dac - amplifier_zero_v);
  }
  /// The DAC code nearest to a motor voltage [V], clamped to 0..dac_codes-1.
  /// Non-finite input gives the code for 0 V. ~10 flops, ISR-safe.
  [[nodiscard]] std::uint16_t dac_code_for_voltage(float u_v) const {
    const float scale = static_cast<float>(dac_codes) / dac_reference_v;  // codes per DAC volt
    float code = (u_v / amplifier_gain + amplifier_zero_v) * scale;
    if (!std::isfinite(code)) code = amplifier_zero_v * scale;
    if (code <= 0.0F) return 0;
    const float top = static_cast<float>(dac_codes - 1U);
    if (code >= top) return static_cast<std::uint16_t>(dac_codes - 1U);
    // code is in (0, top): adding one half and truncating rounds to nearest.
    return static_cast<std::uint16_t>(code + 0.5F);  // NOLINT(bugprone-incorrect-roundings)
  }
};

/// The rig of this project (docs/hardware.md has the wiring).
inline constexpr BoardDescription kBoard{};

/// The serial link to the host (docs/link.md): 8 data bits, no parity, one
/// stop bit, so 10 bit times per byte. 921600 baud is a standard rate of
/// USB-serial adapters; the STM32F4's USART1 at 84 MHz (OVER8 = 0) makes it
/// with BRR = 91, 0.16 % fast.
struct HostLinkDescription {
  std::uint32_t baud = 921'600;
  [[nodiscard]] constexpr std::uint32_t bytes_per_second() const { return baud / 10U; }
};
inline constexpr HostLinkDescription kHostLink{};

}  // namespace ballwheel::hal
