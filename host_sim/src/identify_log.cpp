#include "ballwheel/sim/identify_log.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "ballwheel/hal/board.hpp"
#include "ballwheel/sim/csv_table.hpp"
#include "ballwheel/sim/output.hpp"

namespace ballwheel::sim::identify {

namespace fs = std::filesystem;

namespace {

std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

std::string pick(const CsvTable& t, const std::string& given, const std::vector<std::string>& defaults,
                 const std::string& what, const std::string& option) {
  if (!given.empty()) {
    if (!t.has(given)) {
      throw CsvError(printable(t.name(), 200) + ": no column '" + printable(given, 64) + "' (" + option + ")");
    }
    return given;
  }
  const std::string c = t.first_of(defaults);
  if (c.empty()) {
    std::string list;
    for (const std::string& d : defaults) list += (list.empty() ? "" : ", ") + d;
    throw CsvError(printable(t.name(), 200) + ": no " + what + " column (" + list + "); name one with " + option);
  }
  return c;
}

std::vector<double> take(const std::vector<double>& v, const std::vector<std::size_t>& rows) {
  std::vector<double> out;
  out.reserve(rows.size());
  for (const std::size_t r : rows) out.push_back(v[r]);
  return out;
}

/// The rows of the longest stretch where keep(row) holds.
std::vector<std::size_t> longest_stretch(std::size_t n, const std::function<bool(std::size_t)>& keep) {
  std::size_t best_start = 0;
  std::size_t best_len = 0;
  std::size_t start = 0;
  std::size_t len = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (keep(i)) {
      if (len == 0) start = i;
      ++len;
      if (len > best_len) {
        best_len = len;
        best_start = start;
      }
    } else {
      len = 0;
    }
  }
  std::vector<std::size_t> rows(best_len);
  for (std::size_t i = 0; i < best_len; ++i) rows[i] = best_start + i;
  return rows;
}

std::vector<std::size_t> all_rows(std::size_t n) {
  std::vector<std::size_t> rows(n);
  for (std::size_t i = 0; i < n; ++i) rows[i] = i;
  return rows;
}

/// 0/1 flags of a column, or the fallback where the log has none.
std::vector<double> flags(const CsvTable& t, const std::string& column, double fallback) {
  if (!t.has(column)) return std::vector<double>(t.rows(), fallback);
  std::vector<double> v = t.number(column);
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (v[i] != 0.0 && v[i] != 1.0) {
      throw CsvError(printable(t.name(), 200) + ": column '" + column + "' must be 0 or 1 (row " +
                     std::to_string(i + 1) + ": " + num(v[i]) + ")");
    }
  }
  return v;
}

struct Wheel {
  WheelSignal signal;
  std::string column;
};

Wheel wheel_signal(const CsvTable& t, const LogRequest& q, const std::string& time_col) {
  Wheel w;
  if (!q.speed_column.empty() && !q.angle_column.empty()) {
    throw IdentifyError("identify " + q.kind + ": give --speed or --angle, not both");
  }
  if (!q.angle_column.empty()) {
    w.column = pick(t, q.angle_column, {}, "angle", "--angle");
    w.signal.is_angle = true;
  } else if (!q.speed_column.empty()) {
    w.column = pick(t, q.speed_column, {}, "speed", "--speed");
  } else if (t.has("theta2dot_rad_s")) {
    w.column = "theta2dot_rad_s";
  } else if (t.has("meas_theta2_rad")) {
    w.column = "meas_theta2_rad";  // a rig's encoder angle: no estimator lag
    w.signal.is_angle = true;
  } else {
    w.column = pick(t, "", {"est_theta2dot_rad_s", "theta2_rad"}, "wheel speed or angle", "--speed or --angle");
    w.signal.is_angle = w.column == "theta2_rad";
  }
  w.signal.t_s = t.number(time_col);
  w.signal.value = t.number(w.column);
  return w;
}

void restrict(WheelSignal& s, const std::vector<std::size_t>& rows) {
  s.t_s = take(s.t_s, rows);
  s.value = take(s.value, rows);
}

/// The wheel's speed at each sample (the signal itself, or differences of the angle).
std::vector<double> speed_of(const WheelSignal& s) {
  if (!s.is_angle) return s.value;
  std::vector<double> w(s.value.size(), 0.0);
  for (std::size_t k = 0; k < w.size(); ++k) {
    const std::size_t a = k == 0 ? 0 : k - 1;
    const std::size_t b = std::min(k + 1, w.size() - 1);
    if (b > a && s.t_s[b] > s.t_s[a]) w[k] = (s.value[b] - s.value[a]) / (s.t_s[b] - s.t_s[a]);
  }
  return w;
}

}  // namespace

/// The values a fit takes as known, from the command line: finite and in range.
void check_knowns(const LogRequest& q) {
  const auto check = [&q](double v, bool positive, const char* option) {
    if (!std::isfinite(v) || (positive ? !(v > 0.0) : !(v >= 0.0))) {
      throw IdentifyError("identify " + q.kind + ": " + option + " must be " + (positive ? "positive" : ">= 0") +
                          " (got " + num(v) + ")");
    }
  };
  check(q.knowns.inertia_kg_m2, true, "--inertia");
  check(q.knowns.coulomb_n_m, false, "--coulomb");
  check(q.knowns.viscous_n_m_s, false, "--viscous");
  check(q.min_speed_rad_s, false, "--min-speed");
  check(q.motor_constant_n_m_per_a, true, "--motor-constant");
  check(q.resistance_ohm, true, "--resistance");
}

LogResult identify_log(const LogRequest& q) {
  check_knowns(q);
  const CsvTable t = CsvTable::read(q.log_path);
  LogResult r;
  const std::string file = printable(q.log_path, 200);
  if (q.kind == "sensor") {
    const std::string angle = pick(t, q.angle_column, {"theta1_rad"}, "angle", "--angle");
    std::vector<double> voltage;
    std::string vcol;
    if (!q.voltage_column.empty()) {
      vcol = pick(t, q.voltage_column, {}, "voltage", "--voltage");
      voltage = t.number(vcol);
    } else {
      const std::string adc = pick(t, q.adc_column, {"adc_code"}, "voltage (--voltage) or ADC code", "--adc");
      const std::vector<double> codes = t.number(adc);
      const hal::BoardDescription& b = hal::kBoard;
      for (std::size_t i = 0; i < codes.size(); ++i) {
        if (!(codes[i] >= 0.0 && codes[i] < static_cast<double>(b.adc_codes) && codes[i] == std::floor(codes[i]))) {
          throw CsvError(file + ": column '" + adc + "', row " + std::to_string(i + 1) + ": not an ADC code 0.." +
                         std::to_string(b.adc_codes - 1U));
        }
        // The sensor's output through the conditioning stage, backwards.
        const double v_adc = codes[i] * static_cast<double>(b.adc_volts_per_code());
        voltage.push_back(static_cast<double>(b.ball_sign) * (v_adc - static_cast<double>(b.conditioning_offset_v)) /
                          static_cast<double>(b.conditioning_gain));
      }
      vcol = adc + " (as the sensor's volts through the board's conditioning stage)";
    }
    r.fit = fit_sensor(t.number(angle), voltage, q.degree, q.confidence,
                       static_cast<double>(hal::kBoard.ball_sensor_v_per_rad));
    r.source = file + " (angle " + angle + ", voltage " + vcol + ")";
  } else if (q.kind == "motor") {
    const std::string time = pick(t, q.time_column, {"t_s"}, "time", "--time");
    const std::string volt = pick(t, q.voltage_column, {"u_V", "cmd_V"}, "voltage", "--voltage");
    const std::string current = q.no_current ? "" : (q.current_column.empty() ? t.first_of({"i_A"}) : q.current_column);
    if (!current.empty() && !t.has(current)) {
      throw CsvError(file + ": no column '" + printable(current, 64) + "' (--current)");
    }
    const std::vector<double> amp = flags(t, "amp_on", 1.0);
    if (!current.empty()) {
      const std::vector<double> limited = flags(t, "i_limited", 0.0);
      std::vector<std::size_t> rows;
      for (std::size_t i = 0; i < t.rows(); ++i) {
        if (amp[i] == 1.0 && limited[i] == 0.0) rows.push_back(i);
      }
      const std::string speed = pick(t, q.speed_column, {"theta2dot_rad_s", "est_theta2dot_rad_s"}, "speed", "--speed");
      r.fit = fit_motor_with_current(take(t.number(volt), rows), take(t.number(speed), rows),
                                     take(t.number(current), rows), q.confidence);
      r.fit.notes.push_back(std::to_string(t.rows() - rows.size()) +
                            " rows left out (amplifier off or current-limited)");
      r.source = file + " (voltage " + volt + ", speed " + speed + ", current " + current + ")";
    } else {
      Wheel w = wheel_signal(t, q, time);
      const std::vector<std::size_t> rows = longest_stretch(t.rows(), [&](std::size_t i) { return amp[i] == 1.0; });
      restrict(w.signal, rows);
      r.fit = fit_motor_response(w.signal, take(t.number(volt), rows), q.knowns, q.confidence);
      if (rows.size() < t.rows()) {
        r.fit.notes.push_back("used rows " + std::to_string(rows.empty() ? 0 : rows.front() + 1) + ".." +
                              std::to_string(rows.empty() ? 0 : rows.back() + 1) + " (the amplifier on)");
      }
      r.source = file + " (voltage " + volt + ", " + (w.signal.is_angle ? "angle " : "speed ") + w.column +
                 ", no current)";
    }
  } else if (q.kind == "friction") {
    const std::string time = pick(t, q.time_column, {"t_s"}, "time", "--time");
    if (q.method == "coastdown") {
      Wheel w = wheel_signal(t, q, time);
      const std::vector<double> amp = flags(t, "amp_on", 0.0);
      std::vector<std::size_t> rows = longest_stretch(t.rows(), [&](std::size_t i) { return amp[i] == 0.0; });
      restrict(w.signal, rows);
      // Up to where the wheel first slows to the minimum speed (the model stops there: it sticks).
      const std::vector<double> speed = speed_of(w.signal);
      std::size_t end = speed.size();
      for (std::size_t k = 0; k < speed.size(); ++k) {
        if (!(std::fabs(speed[k]) > q.min_speed_rad_s)) {
          end = k;
          break;
        }
      }
      const std::vector<std::size_t> head = all_rows(end);
      restrict(w.signal, head);
      r.fit = fit_friction_coastdown(w.signal, q.knowns.inertia_kg_m2, q.confidence);
      r.fit.notes.push_back("the coast-down: " + std::to_string(end) + " rows with the amplifier off and |speed| > " +
                            num(q.min_speed_rad_s) + " rad/s (--min-speed)");
      r.source = file + " (" + (w.signal.is_angle ? "angle " : "speed ") + w.column + ")";
    } else if (q.method == "ramp") {
      const std::string speed = pick(t, q.speed_column, {"theta2dot_rad_s", "est_theta2dot_rad_s"}, "speed", "--speed");
      const std::vector<double> w = t.number(speed);
      std::vector<double> torque;
      std::string from;
      const std::string current = q.current_column.empty() ? t.first_of({"i_A"}) : q.current_column;
      if (!current.empty()) {
        if (!t.has(current)) throw CsvError(file + ": no column '" + printable(current, 64) + "' (--current)");
        for (const double i : t.number(current)) torque.push_back(q.motor_constant_n_m_per_a * i);
        from = "K_m x current " + current;
      } else {
        const std::string volt = pick(t, q.voltage_column, {"u_V", "cmd_V"}, "current or voltage", "--current or --voltage");
        const std::vector<double> u = t.number(volt);
        for (std::size_t k = 0; k < u.size(); ++k) {
          torque.push_back(q.motor_constant_n_m_per_a / q.resistance_ohm * (u[k] - q.motor_constant_n_m_per_a * w[k]));
        }
        from = "(K_m / R_a)(u - K_m w), voltage " + volt;
      }
      r.fit = fit_friction_ramp(t.number(time), w, torque, q.knowns.inertia_kg_m2, q.min_speed_rad_s, q.confidence);
      r.fit.notes.push_back("the motor's torque is " + from + " with K_m = " + num(q.motor_constant_n_m_per_a) +
                            " N m/A" + (current.empty() ? ", R_a = " + num(q.resistance_ohm) + " ohm" : ""));
      r.source = file + " (speed " + speed + ", torque " + from + ")";
    } else {
      throw IdentifyError("identify friction: --method must be coastdown or ramp, got '" + printable(q.method, 40) + "'");
    }
  } else {
    throw IdentifyError("identify: unknown kind '" + printable(q.kind, 40) + "' (sensor, motor or friction)");
  }
  r.toml = toml_block(r.fit, r.source);
  return r;
}

void write_identify_file(const std::string& path, const std::string& text) {
  if (path.empty()) throw OutputDirError("--out: the file name must not be empty");
  std::error_code ec;
  const fs::path target = fs::weakly_canonical(fs::absolute(path), ec);
  if (ec) throw OutputDirError("--out: '" + printable(path, 200) + "': " + ec.message());
  const fs::file_status st = fs::symlink_status(target, ec);
  if (fs::exists(st)) {
    if (!fs::is_regular_file(st)) {
      throw OutputDirError("--out: '" + printable(path, 200) + "' exists and is not a regular file");
    }
    std::ifstream f(target, std::ios::binary);
    std::string first;
    std::getline(f, first);
    if (first.rfind("# ballwheel-sim identify", 0) != 0) {
      throw OutputDirError("--out: '" + printable(path, 200) +
                           "' exists and is not a file ballwheel-sim identify wrote; choose another name");
    }
  }
  const fs::path parent = target.parent_path();
  if (!fs::is_directory(parent, ec)) {
    throw OutputDirError("--out: '" + printable(parent.string(), 200) + "' is not a directory");
  }
  std::string tmpl = (parent / ("." + target.filename().string() + ".tmp-XXXXXX")).string();
  const int fd = ::mkstemp(tmpl.data());
  if (fd < 0) {
    throw std::runtime_error("cannot create a temporary file next to " + printable(target.string(), 200) + ": " +
                             std::strerror(errno));
  }
  try {
    // The permissions a new file gets from the umask (mkstemp makes it 0600).
    const mode_t mask = ::umask(0);
    ::umask(mask);
    if (::fchmod(fd, 0666 & ~mask) != 0) throw std::runtime_error(std::string("cannot set its permissions: ") + std::strerror(errno));
    for (std::size_t done = 0; done < text.size();) {
      const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) throw std::runtime_error("cannot write " + printable(target.string(), 200) + ": " + std::strerror(n < 0 ? errno : EIO));
      done += static_cast<std::size_t>(n);
    }
    if (::fsync(fd) != 0) throw std::runtime_error("cannot write " + printable(target.string(), 200) + ": " + std::strerror(errno));
    if (::close(fd) != 0) {
      throw std::runtime_error("cannot write " + printable(target.string(), 200) + ": " + std::strerror(errno));
    }
    if (::rename(tmpl.c_str(), target.c_str()) != 0) {
      throw std::runtime_error("cannot rename into " + printable(target.string(), 200) + ": " + std::strerror(errno));
    }
  } catch (...) {
    (void)::close(fd);  // EBADF if it was closed already
    (void)::unlink(tmpl.c_str());
    throw;
  }
}

}  // namespace ballwheel::sim::identify
