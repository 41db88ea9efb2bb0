#pragma once
// The ball sensor and the analog part of its conditioning stage, as angles: what the
// ADC's input says theta1 is (9.2 V/rad and the stage's gain and offset of
// hal::BoardDescription turn it into volts and a code).
//
//  - nonlinearity: the resistive wire's reading is a polynomial of the true angle,
//    p(theta1) = a0 + a1 theta1 + ... + a5 theta1^5 (a0 a zero offset, a1 - 1 a gain error;
//    the paper calibrated "approximately linear" over +-0.4 rad only, Fig. 3); identity by default;
//  - the anti-aliasing filter: first order, cutoff f_c, y' = 2 pi f_c (p(theta1) - y). It is
//    continuous, so the simulator integrates y with the plant (host_sim's Plant), and the ADC
//    samples y;
//  - the mercury slip ring's glitches: dropouts of duration d at the rate lambda (Poisson), each
//    pulling the sensor's output to the stage's top rail (an open wiper pulled up: the top code,
//    as faults.adc_rail_code's default). Through the filter a dropout leaves a spike of
//    (rail - p) (e^{2 pi f_c d} - 1) e^{-2 pi f_c (t - t_g)} after its start t_g; without the filter
//    a sample reads the rail when it falls inside a dropout (probability 1 - e^{-lambda d}).
//    SimulatedPeripherals draws both from their own noise stream.
//
// Pure functions, host only (double), no heap, no exceptions.

#include <array>
#include <cmath>
#include <numbers>

namespace ballwheel::hal::host {

struct BallSensorModel {
  /// a0..a5 of p(theta1) [rad, 1, 1/rad, ...]: the sensor's reading as an angle.
  std::array<double, 6> polynomial{0.0, 1.0, 0.0, 0.0, 0.0, 0.0};
  double filter_cutoff_hz = 0.0;    ///< anti-aliasing filter's cutoff f_c; 0: no filter
  double glitch_rate_hz = 0.0;      ///< slip-ring dropouts per second, lambda; 0: none
  double glitch_duration_s = 1e-4;  ///< each dropout's length d

  [[nodiscard]] bool linear() const {
    return polynomial == std::array<double, 6>{0.0, 1.0, 0.0, 0.0, 0.0, 0.0};
  }
  [[nodiscard]] bool filtered() const { return filter_cutoff_hz > 0.0; }
  [[nodiscard]] bool glitches() const { return glitch_rate_hz > 0.0; }

  /// p(theta1) [rad] (Horner); theta1 itself when linear().
  [[nodiscard]] double reading_rad(double theta1_rad) const {
    if (linear()) return theta1_rad;
    double y = polynomial[5];
    for (std::size_t k = 5; k-- > 0;) y = y * theta1_rad + polynomial[k];
    return y;
  }
  /// dp/dtheta1 [1] at theta1.
  [[nodiscard]] double slope(double theta1_rad) const {
    double y = 5.0 * polynomial[5];
    for (std::size_t k = 5; k-- > 1;) y = y * theta1_rad + static_cast<double>(k) * polynomial[k];
    return y;
  }
  /// 2 pi f_c [1/s].
  [[nodiscard]] double filter_rate_per_s() const { return 2.0 * std::numbers::pi * filter_cutoff_hz; }
  /// y' of the filter [rad/s] for its state y and the true angle theta1.
  [[nodiscard]] double filter_derivative(double theta1_rad, double filter_rad) const {
    return filter_rate_per_s() * (reading_rad(theta1_rad) - filter_rad);
  }
};

}  // namespace ballwheel::hal::host
