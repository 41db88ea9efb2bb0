#pragma once
// `ballwheel-sim identify sensor|motor|friction LOG.csv`: which columns of a log
// (the simulator's trajectory.csv, a rig's log from `ballwheel-link record`,
// which uses the same column names, or any CSV with named columns) feed which
// fit of identify.hpp, which rows are used, and the TOML file it writes.
//
// Default columns (the first one the log has; --time, --voltage, ... name others):
//   time     t_s
//   voltage  u_V, cmd_V                       (motor; sensor: the sensor's output, no default)
//   speed    theta2dot_rad_s, est_theta2dot_rad_s
//   angle    (wheel fits, when no speed column: meas_theta2_rad, theta2_rad)
//   current  i_A                               (motor: used when present unless --no-current)
//   sensor   angle theta1_rad; voltage from adc_code through the board's conditioning stage
//            (hal::BoardDescription: 1.50 V + 0.1507 v_b on 3.0 V / 4096 codes) when no --voltage
// Rows: motor with current uses the rows with the amplifier on (amp_on) and not current-limited
// (i_limited), where those columns exist; the response fit the longest stretch of rows with the
// amplifier on; the coast-down the longest stretch with it off, up to where |speed| first falls
// to --min-speed.
//
// Host only. Bad input throws CsvError or IdentifyError (exit code 2).

#include <string>

#include "ballwheel/sim/identify.hpp"

namespace ballwheel::sim::identify {

struct LogRequest {
  std::string kind;      ///< "sensor", "motor" or "friction"
  std::string log_path;
  // Column names; empty: the defaults above.
  std::string time_column;
  std::string voltage_column;
  std::string speed_column;
  std::string angle_column;
  std::string current_column;
  std::string adc_column;
  bool no_current = false;  ///< motor: fit the response even if a current column exists
  unsigned degree = 1;      ///< sensor: the polynomial's degree
  double confidence = 0.95;
  WheelKnowns knowns{};                 ///< the wheel fits: I_w (and known friction for motor)
  std::string method = "coastdown";     ///< friction: "coastdown" or "ramp"
  double min_speed_rad_s = 0.5;         ///< friction: samples at or below are left out
  double motor_constant_n_m_per_a = 0.0662;  ///< friction, ramp: K_m (Table 1) for the torque
  double resistance_ohm = 0.6558;            ///< ... and R_a, when the torque comes from the voltage
};

struct LogResult {
  Fit fit;
  std::string source;  ///< the file and the columns read (printable)
  std::string toml;    ///< the block for `ballwheel-sim run`
};

[[nodiscard]] LogResult identify_log(const LogRequest& request);

/// Writes text (a TOML block) to path atomically (a temporary sibling renamed into place); an
/// existing path is replaced only if it is a file identify wrote (its first line starts with
/// "# ballwheel-sim identify"), checked on the resolved path. Throws OutputDirError (bad input)
/// or std::runtime_error (I/O).
void write_identify_file(const std::string& path, const std::string& text);

}  // namespace ballwheel::sim::identify
