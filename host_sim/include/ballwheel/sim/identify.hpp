#pragma once
// System identification from logs (`ballwheel-sim identify`, docs/identification.md):
// the estimates the paper made by least squares (Table 1's R_a and K_m, Fig. 3's
// 9.2 V/rad) and those the rig's other effects need, each with its standard error
// and a confidence interval (Student's t with the fit's degrees of freedom), and
// the scenario keys that make `ballwheel-sim run` use them.
//
//  sensor    v = c0 + c1 theta1 (+ ... + c5 theta1^5): ordinary least squares on
//            (angle, voltage) pairs, as Fig. 3; residuals per pair.
//  motor     with current: u = R_a i + K_m theta2_dot, as Table 1's caption says
//            (fitted as i = u / R_a - (K_m / R_a) theta2_dot: the current is the
//            noisy measurement, the voltage and speed the regressors); R_a and K_m
//            by the delta method.
//            without current: the wheel alone (ball removed) driven by a voltage,
//            I_w theta2'' = (K_m / R_a)(u - K_m theta2'): its response, simulated
//            exactly with u held between samples, fitted to the measured speed or
//            angle (output error: unbiased under measurement noise); gives K_m and
//            the time constant R_a I_w / K_m^2, so R_a needs I_w (Table 1 by default).
//  friction  coast-down: the wheel alone with the amplifier off, I_w theta2'' =
//            -T_c sign(theta2') - b theta2', fitted the same way (needs I_w);
//            slow ramp: the torque balance K_m i = T_c sign(theta2') + b theta2' +
//            I_w theta2'' by least squares on the samples above a minimum speed.
//
// Bad input (too few samples, an input that does not vary, parameters the log
// cannot tell apart, times that do not increase) throws IdentifyError with one line.
//
// Host only.

#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace ballwheel::sim::identify {

/// The log cannot give the estimate: bad input (exit code 2).
class IdentifyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Estimate {
  std::string name;  ///< "R_a", "K_m", ...
  std::string unit;
  double value = 0.0;
  double std_error = 0.0;
  double ci_low = 0.0;   ///< the confidence interval, value -+ t * std_error
  double ci_high = 0.0;
};

struct Fit {
  std::string what;             ///< the method, for the report
  std::size_t samples = 0;      ///< samples used
  std::size_t parameters = 0;   ///< parameters fitted (including nuisance ones: initial values)
  double confidence = 0.95;
  double t_quantile = 0.0;      ///< of Student's t with samples - parameters degrees of freedom
  std::vector<Estimate> estimates;
  double residual_rms = 0.0;
  double residual_max_abs = 0.0;
  std::string residual_unit;
  std::vector<double> residuals;  ///< per sample (the sensor's pairs)
  std::vector<std::string> notes;  ///< what the estimate assumed or left out
  std::string table;               ///< the scenario table of the keys: "plant" or "sensors"
  std::vector<std::pair<std::string, std::string>> keys;  ///< key = TOML value
};

/// Fig. 3: voltage [V] against angle [rad], a polynomial of the given degree (1..5).
/// nominal_v_per_rad: the sensitivity the board assumes (9.2 V/rad), for the
/// sensors.ball_polynomial it writes (the reading as an angle, v / 9.2).
[[nodiscard]] Fit fit_sensor(const std::vector<double>& angle_rad, const std::vector<double>& voltage_v,
                             unsigned degree, double confidence, double nominal_v_per_rad);

/// u = R_a i + K_m theta2_dot from samples [V, rad/s, A].
[[nodiscard]] Fit fit_motor_with_current(const std::vector<double>& voltage_v, const std::vector<double>& speed_rad_s,
                                         const std::vector<double>& current_a, double confidence);

/// What the wheel-alone fits take as known.
struct WheelKnowns {
  double inertia_kg_m2 = 1.71e-3;  ///< I_w (Table 1: computed from the wheel's dimensions)
  double coulomb_n_m = 0.0;        ///< T_c, if known (identify friction), else 0
  double viscous_n_m_s = 0.0;      ///< b, if known, else 0
};

/// A measured wheel signal: the speed [rad/s] or the angle [rad] at t_s.
struct WheelSignal {
  std::vector<double> t_s;
  std::vector<double> value;
  bool is_angle = false;
};

/// The wheel alone driven by voltage_v (held from each sample to the next).
[[nodiscard]] Fit fit_motor_response(const WheelSignal& measured, const std::vector<double>& voltage_v,
                                     const WheelKnowns& knowns, double confidence);

/// The wheel alone coasting (no torque but friction).
[[nodiscard]] Fit fit_friction_coastdown(const WheelSignal& measured, double inertia_kg_m2, double confidence);

/// The torque balance of a slow ramp: motor torque [N m] at each sample against the speed; the
/// samples below min_speed_rad_s (sticking, turning round) are left out.
[[nodiscard]] Fit fit_friction_ramp(const std::vector<double>& t_s, const std::vector<double>& speed_rad_s,
                                    const std::vector<double>& torque_n_m, double inertia_kg_m2,
                                    double min_speed_rad_s, double confidence);

/// The report a user reads: the estimates, their uncertainty, the residuals, the notes.
[[nodiscard]] std::string report(const Fit& fit);

/// The TOML block `ballwheel-sim run` accepts: a comment with the estimates and the
/// source, then [table] and the keys. source: what was read (file and columns).
[[nodiscard]] std::string toml_block(const Fit& fit, const std::string& source);

}  // namespace ballwheel::sim::identify
