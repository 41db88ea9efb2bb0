#include "ballwheel/sim/scenario.hpp"

#include <toml++/toml.h>

#include "ballwheel/control/linear_design.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <deque>
#include <cmath>
#include <filesystem>
#include <functional>
#include <numbers>
#include <sstream>

namespace ballwheel::sim {

const char* to_string(Mode m) {
  switch (m) {
    case Mode::kFirmware: return "firmware";
    case Mode::kIdeal: return "ideal";
    case Mode::kSampled: return "sampled";
    case Mode::kOpenLoop: return "open_loop";
  }
  return "unknown";
}

model::PlantParameters<double> Mismatch::apply(const model::PlantParameters<double>& plant) const {
  model::PlantParameters<double> p = plant;
  p.wheel_inertia_kg_m2 *= 1.0 + wheel_inertia_fraction;
  p.motor_constant_n_m_per_a *= 1.0 + motor_constant_fraction;
  p.armature_resistance_ohm *= 1.0 + armature_resistance_fraction;
  p.ball_mass_kg *= 1.0 + ball_mass_fraction;
  p.ball_radius_m *= 1.0 + ball_radius_fraction;
  return p;
}

double OpenLoopProfile::voltage_at(double t_s) const {
  if (!enabled_at(t_s)) return 0.0;
  // The last point at or before t (the last of equal times: a step has happened).
  std::size_t i = 0;
  while (i + 1 < time_s.size() && time_s[i + 1] <= t_s) ++i;
  if (i + 1 == time_s.size()) return voltage_v[i];
  const double w = (t_s - time_s[i]) / (time_s[i + 1] - time_s[i]);  // time_s[i+1] > t >= time_s[i]
  return voltage_v[i] + w * (voltage_v[i + 1] - voltage_v[i]);
}

// ---------------------------------------------------------------------------
// Complex numbers and pole lists

std::optional<std::complex<double>> parse_complex(std::string_view text) {
  std::string s;
  for (const char ch : text) {
    if (ch != ' ' && ch != '\t') s.push_back(ch);
  }
  if (s.empty()) return std::nullopt;
  auto to_double = [](std::string_view part, double& out) {
    if (part.empty()) return false;
    if (part.front() == '+') part.remove_prefix(1);
    if (part.empty()) return false;
    const char* end = part.data() + part.size();
    const auto [ptr, ec] = std::from_chars(part.data(), end, out);
    return ec == std::errc() && ptr == end && std::isfinite(out);
  };
  const char last = s.back();
  if (last != 'j' && last != 'i') {
    double re = 0.0;
    if (!to_double(s, re)) return std::nullopt;
    return std::complex<double>(re, 0.0);
  }
  s.pop_back();  // drop the 'j'
  // The split between real and imaginary part: the last sign that is neither
  // the first character nor the sign of an exponent.
  std::size_t split = std::string::npos;
  for (std::size_t i = s.size(); i-- > 1;) {
    if ((s[i] == '+' || s[i] == '-') && s[i - 1] != 'e' && s[i - 1] != 'E') {
      split = i;
      break;
    }
  }
  double re = 0.0;
  double im = 0.0;
  std::string imag_part = split == std::string::npos ? s : s.substr(split);
  if (imag_part == "+" || imag_part == "-" || imag_part.empty()) imag_part += "1";  // "a+j"
  if (!to_double(imag_part, im)) return std::nullopt;
  if (split != std::string::npos && !to_double(std::string_view(s).substr(0, split), re)) {
    return std::nullopt;
  }
  return std::complex<double>(re, im);
}

std::string format_complex(std::complex<double> z) {
  std::ostringstream os;
  os.precision(10);
  os << z.real();
  if (z.imag() != 0.0) os << (z.imag() < 0.0 ? "-" : "+") << std::fabs(z.imag()) << "j";
  return os.str();
}

namespace {

const char* pole_example = "e.g. \"-1+14j,-1-14j,-2+2.5j,-2-2.5j\"";

control::Poles<double> poles_from_strings(const std::vector<std::string>& items,
                                          const std::string& key) {
  if (items.size() != 4) {
    throw ScenarioError(key, "expected 4 poles, got " + std::to_string(items.size()) + " (" +
                                 pole_example + ")");
  }
  control::Poles<double> poles{};
  for (std::size_t i = 0; i < 4; ++i) {
    const auto z = parse_complex(items[i]);
    if (!z) {
      throw ScenarioError(key, quote_input(items[i]) + " is not a complex number like -1+14j");
    }
    poles[i] = *z;
  }
  return poles;
}

}  // namespace

control::Poles<double> parse_pole_list(std::string_view text, const std::string& key) {
  std::vector<std::string> items;
  std::string current;
  for (const char ch : text) {
    if (ch == ',') {
      items.push_back(current);
      current.clear();
    } else {
      current.push_back(ch);
    }
  }
  items.push_back(current);
  return poles_from_strings(items, key);
}

// ---------------------------------------------------------------------------
// The key table

namespace {

/// Values read from the input that are assembled after all overrides.
struct Pending {
  std::vector<double> tap_time_s;
  std::vector<double> tap_theta1_dot_rad_s;
  std::vector<double> tap_theta2_dot_rad_s;
  bool poles_given = false;
  bool gains_given = false;
};

/// The shortest text that reads back as v: as a float when v is one (the
/// rig's float constants, 9.2F as "9.2"), else as a double.
std::string format_number(double v) {
  std::array<char, 64> buf{};
  const auto f = static_cast<float>(v);
  const auto r = static_cast<double>(f) == v ? std::to_chars(buf.data(), buf.data() + buf.size(), f)
                                             : std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), r.ptr);
}

/// "min..max", or the values a sign or bool row takes.
std::string range_text(const firmware::ParamRow<double>& row) {
  switch (row.type) {
    case firmware::ParamType::kSign: return "-1 or +1";
    case firmware::ParamType::kBool: return "true or false";
    case firmware::ParamType::kEnum: {
      std::string names;
      for (int i = 0; i <= static_cast<int>(row.maximum); ++i) {
        if (!names.empty()) names += ", ";
        names += std::string("\"") + row.choices[i] + "\"";
      }
      return names;
    }
    case firmware::ParamType::kInteger:
    case firmware::ParamType::kFloat: break;
  }
  return format_number(row.minimum) + ".." + format_number(row.maximum) +
         (row.type == firmware::ParamType::kFloat ? "" : ", whole");
}

std::string where(const toml::node& n) {
  const toml::source_region& src = n.source();
  if (!src.path || src.begin.line == 0) return "";
  return " (" + std::string(*src.path) + ":" + std::to_string(src.begin.line) + ")";
}

std::string type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a float";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    case toml::node_type::date:
    case toml::node_type::time:
    case toml::node_type::date_time: return "a date/time";
    case toml::node_type::none: break;
  }
  return "nothing";
}

[[noreturn]] void wrong_type(const std::string& key, const toml::node& n, const char* expected) {
  throw ScenarioError(key, std::string("expected ") + expected + ", got " + type_name(n) + where(n));
}

double number(const std::string& key, const toml::node& n) {
  double v = 0.0;
  if (const auto* f = n.as_floating_point()) {
    v = f->get();
  } else if (const auto* i = n.as_integer()) {
    v = static_cast<double>(i->get());
  } else {
    wrong_type(key, n, "a number");
  }
  if (!std::isfinite(v)) throw ScenarioError(key, "must be a finite number" + where(n));
  return v;
}

std::int64_t integer(const std::string& key, const toml::node& n) {
  if (const auto* i = n.as_integer()) return i->get();
  wrong_type(key, n, "an integer");
}

bool boolean(const std::string& key, const toml::node& n) {
  if (const auto* b = n.as_boolean()) return b->get();
  wrong_type(key, n, "a boolean (true or false)");
}

std::string string(const std::string& key, const toml::node& n) {
  if (const auto* s = n.as_string()) return s->get();
  wrong_type(key, n, "a string");
}

std::vector<double> numbers(const std::string& key, const toml::node& n) {
  const auto* a = n.as_array();
  if (a == nullptr) wrong_type(key, n, "an array of numbers");
  std::vector<double> out;
  for (const toml::node& item : *a) {
    if (!item.is_number()) wrong_type(key, item, "an array of numbers; an element is not a number:");
    out.push_back(number(key, item));
  }
  return out;
}

using Setter = std::function<void(Scenario&, Pending&, const std::string&, const toml::node&)>;

struct Entry {
  KeyInfo info;
  Setter set;
};

Setter set_number(double Scenario::*member) {
  return [member](Scenario& s, Pending&, const std::string& k, const toml::node& n) {
    s.*member = number(k, n);
  };
}

Setter set_fault_number(double FaultSchedule::*member) {
  return [member](Scenario& s, Pending&, const std::string& k, const toml::node& n) {
    s.faults.*member = number(k, n);
  };
}

Setter set_mismatch(double Mismatch::*member) {
  return [member](Scenario& s, Pending&, const std::string& k, const toml::node& n) {
    s.mismatch.*member = number(k, n);
  };
}

/// An integer key in lo..hi.
template <typename I>
Setter set_fault_integer(I FaultSchedule::*member, std::int64_t lo, std::int64_t hi) {
  return [member, lo, hi](Scenario& s, Pending&, const std::string& k, const toml::node& n) {
    const std::int64_t v = integer(k, n);
    if (v < lo || v > hi) {
      throw ScenarioError(k, "must be in " + std::to_string(lo) + ".." + std::to_string(hi) + where(n));
    }
    s.faults.*member = static_cast<I>(v);
  };
}

Setter set_state(std::size_t index) {
  return [index](Scenario& s, Pending&, const std::string& k, const toml::node& n) {
    s.initial[index] = number(k, n);
  };
}

using Row = firmware::ParamRow<double>;

/// Text that must outlive the key table (string_views point into it).
std::string_view keep(std::string text) {
  static std::deque<std::string> store;  // push_back keeps references valid
  store.push_back(std::move(text));
  return store.back();
}

/// A row's value from a TOML node: a number for float rows, an integer for
/// integer and sign rows, a boolean for bool rows, one of the names for
/// enumeration rows (controller.law = "lqr").
double row_value(const Row& row, const std::string& key, const toml::node& n) {
  switch (row.type) {
    case firmware::ParamType::kFloat: return number(key, n);
    case firmware::ParamType::kBool: return boolean(key, n) ? 1.0 : 0.0;
    case firmware::ParamType::kInteger:
    case firmware::ParamType::kSign: return static_cast<double>(integer(key, n));
    case firmware::ParamType::kEnum: {
      const std::string v = string(key, n);
      for (int i = 0; i <= static_cast<int>(row.maximum); ++i) {
        if (v == row.choices[i]) return static_cast<double>(i);
      }
      throw ScenarioError(key, "must be one of " + range_text(row) + ", got \"" + v + "\"" + where(n));
    }
  }
  return 0.0;
}

/// A row's default as the key table shows it (an enumeration's by name).
std::string default_text(const Row& row) {
  if (row.type == firmware::ParamType::kEnum) {
    return std::string("\"") + row.choices[static_cast<int>(row.default_value())] + "\"";
  }
  return format_number(row.default_value());
}

/// The key of a loop row (controller.*) or of its plant.* twin.
Entry loop_entry(const Row& row) {
  return {{row.name, row.unit, keep(default_text(row)),
           keep(std::string(row.meaning) +
                (std::string_view(row.name).starts_with("controller.model.") ? " (the controller's model)" : "")),
           keep(range_text(row))},
          [&row](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
            row.set(s.loop, row_value(row, key, n));
          }};
}

constexpr std::string_view kModelPrefix = "controller.model.";

/// plant.NAME for the row controller.model.NAME: the same quantity of the simulated plant.
Entry plant_entry(const Row& row) {
  const std::string_view name = std::string_view(row.name).substr(kModelPrefix.size());
  return {{keep("plant." + std::string(name)), row.unit, keep(format_number(row.default_value())),
           keep(std::string(row.meaning) + " (the simulated plant)"), keep(range_text(row))},
          [&row](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
            firmware::LoopSettings<double> holder{};
            holder.model = s.plant;
            row.set(holder, number(key, n));
            s.plant = holder.model;
          }};
}

/// The rig's effects beyond the paper's model (issue 12): the plant's inductance,
/// friction and rolling resistance (model/rig.hpp), the amplifier's current limit
/// (hal/host/power_stage.hpp), the ball sensor's polynomial, filter and glitches
/// (hal/host/ball_sensor.hpp), and the open-loop drive. Every default is the
/// paper's model; the ranges are checked in validate_rig().
void add_rig_keys(std::vector<Entry>& k) {
  using R = model::RigParameters<double>;
  auto rig = [](double R::*member) -> Setter {
    return [member](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
      s.rig.*member = number(key, n);
    };
  };
  k.push_back({{"plant.armature_inductance_h", "H", "0.0",
                "armature inductance L_a: the current becomes a state, L_a di/dt = u - R_a i - K_m theta2_dot; "
                "0 (off) or 1e-5..0.1"},
               rig(&R::armature_inductance_h)});
  k.push_back({{"plant.wheel_coulomb_friction_n_m", "N m", "0.0",
                "dry friction torque T_c on the wheel (bearings, brushes), T_c tanh(theta2_dot / v_s); 0..0.5"},
               rig(&R::wheel_coulomb_friction_n_m)});
  k.push_back({{"plant.wheel_viscous_friction_n_m_s", "N m s/rad", "0.0",
                "viscous friction b on the wheel, torque b theta2_dot; 0..0.1 (the motor's own damping K_m^2/R_a "
                "is 6.7e-3)"},
               rig(&R::wheel_viscous_friction_n_m_s)});
  k.push_back({{"plant.ball_rolling_resistance_m", "m", "0.0",
                "rolling resistance of the ball: a moment delta N against its spin relative to the wheel; 0..1e-3"},
               rig(&R::ball_rolling_resistance_m)});
  k.push_back({{"plant.friction_smoothing_rad_s", "rad/s", "0.01",
                "v_s of tanh(v / v_s) that smooths the dry friction's sign (and the rolling resistance's) near "
                "zero speed; 1e-4..1"},
               rig(&R::friction_smoothing_rad_s)});
  k.push_back({{"plant.ball_on_wheel", "-", "true",
                "false: the ball removed, the wheel alone (I_w theta2'' = torque; the ball sensor reads the top "
                "rail): coast-down and motor tests"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.ball_on_wheel = boolean(key, n);
               }});
  k.push_back({{"actuator.current_limit_a", "A", "0.0 (off)",
                "the amplifier's output current limit (a voltage-mode stage that lowers its voltage at the "
                "limit); the paper's amplifier: 2.75 A; 0 (off) or 0.1..100"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.sensors.power_stage.current_limit_a = number(key, n);
               }});
  k.push_back({{"sensors.ball_polynomial", "rad, 1, 1/rad, ...", "[0.0, 1.0]",
                "firmware mode: the ball sensor's reading as an angle, a0 + a1 theta1 + ... + a5 theta1^5 (1..6 "
                "coefficients; |a0| <= 0.2 rad, a1 in 0.5..2, |a2..a5| <= 10; increasing over the ADC's +-1.08 rad)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 const std::vector<double> v = numbers(key, n);
                 if (v.empty() || v.size() > 6) {
                   throw ScenarioError(key, "expected 1 to 6 coefficients a0..a5, got " + std::to_string(v.size()) +
                                                where(n));
                 }
                 s.sensors.ball_sensor.polynomial = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
                 std::copy(v.begin(), v.end(), s.sensors.ball_sensor.polynomial.begin());
               }});
  k.push_back({{"sensors.ball_filter_cutoff_hz", "Hz", "0.0 (off)",
                "firmware mode: cutoff of the conditioning stage's first-order anti-aliasing filter (integrated "
                "with the plant); 0 (off) or 1..10000"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.sensors.ball_sensor.filter_cutoff_hz = number(key, n);
               }});
  k.push_back({{"sensors.ball_glitch_rate_hz", "1/s", "0.0 (off)",
                "firmware mode: mean rate of the slip ring's dropouts (Poisson), each pulling the sensor to the "
                "top rail for sensors.ball_glitch_duration_s; 0..1000"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.sensors.ball_sensor.glitch_rate_hz = number(key, n);
               }});
  k.push_back({{"sensors.ball_glitch_duration_s", "s", "1e-4", "...each dropout's length, 1e-7..1e-3"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.sensors.ball_sensor.glitch_duration_s = number(key, n);
               }});
  k.push_back({{"openloop.time_s", "s", "[]",
                "open_loop mode: the times of the voltage profile's points, nondecreasing, >= 0 (the amplifier is "
                "off before the first)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.open_loop.time_s = numbers(key, n);
               }});
  k.push_back({{"openloop.voltage_v", "V", "[]",
                "...the setpoint at each, within +-20 V; linear in between, held after the last (equal times: a "
                "step)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.open_loop.voltage_v = numbers(key, n);
               }});
}

std::vector<Entry> make_entries() {
  std::vector<Entry> k;
  k.push_back({{"run.mode", "-", "\"firmware\"",
                "\"firmware\": the real loop at 1 kHz through the simulated sensors and DAC; "
                "\"ideal\": the continuous-time law in double on the exact state, no sampling; "
                "\"sampled\": that law on the exact state at each 1 ms tick, held until the next; "
                "\"open_loop\": no controller, the amplifier follows openloop.* (system identification)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 const std::string v = string(key, n);
                 if (v == "firmware") {
                   s.mode = Mode::kFirmware;
                 } else if (v == "ideal") {
                   s.mode = Mode::kIdeal;
                 } else if (v == "sampled") {
                   s.mode = Mode::kSampled;
                 } else if (v == "open_loop") {
                   s.mode = Mode::kOpenLoop;
                 } else {
                   throw ScenarioError(key, "must be \"firmware\" or \"ideal\" or \"sampled\" or \"open_loop\", got " +
                                                quote_input(v) + where(n));
                 }
               }});
  k.push_back({{"run.duration_s", "s", "10.0", "simulated time, > 0 and <= 3600 (one CSV row per 1 ms tick)"},
               set_number(&Scenario::duration_s)});
  k.push_back({{"initial.theta1_rad", "rad", "0.0", "ball angle theta1(0); its magnitude must be below pi/2, the domain (24)"},
               set_state(model::kTheta1)});
  k.push_back({{"initial.theta1_dot_rad_s", "rad/s", "0.0", "ball angular velocity at t = 0, -100..100 (and N of (16) > 0)"},
               set_state(model::kTheta1Dot)});
  k.push_back({{"initial.theta2_rad", "rad", "0.0", "wheel angle theta2(0), -1000..1000"}, set_state(model::kTheta2)});
  k.push_back({{"initial.theta2_dot_rad_s", "rad/s", "0.0", "wheel angular velocity at t = 0, -1000..1000"},
               set_state(model::kTheta2Dot)});
  k.push_back({{"controller.poles", "1/s", "[\"-1+14j\", \"-1-14j\", \"-2+2.5j\", \"-2-2.5j\"]",
                "closed-loop poles of (38)-(42) (the paper's); the host places them and the loop gets "
                "the gains; an array of 4 strings or one comma-separated string",
                "open left half plane, conjugate pairs; the gains they give within the controller.k1..k4 ranges"},
               [](Scenario& s, Pending& p, const std::string& key, const toml::node& n) {
                 if (const auto* str = n.as_string()) {
                   s.poles = parse_pole_list(str->get(), key);
                 } else if (const auto* a = n.as_array()) {
                   std::vector<std::string> items;
                   for (const toml::node& item : *a) {
                     if (!item.is_string()) wrong_type(key, item, "poles as strings like \"-1+14j\";");
                     items.push_back(string(key, item));
                   }
                   s.poles = poles_from_strings(items, key);
                 } else {
                   wrong_type(key, n, "an array of 4 complex numbers as strings");
                 }
                 p.poles_given = true;
               }});
  k.push_back({{"controller.gains", "(42)", "[] (from the poles)",
                "K1..K4 of (42) given directly instead of poles; the closed loop must be stable",
                "each within its controller.k1..k4 range (docs/link.md); Routh-Hurwitz stable"},
               [](Scenario& s, Pending& p, const std::string& key, const toml::node& n) {
                 const std::vector<double> v = numbers(key, n);
                 if (v.empty()) {
                   p.gains_given = false;
                   return;
                 }
                 if (v.size() != 4) {
                   throw ScenarioError(key, "expected 4 gains, got " + std::to_string(v.size()));
                 }
                 s.loop.gains = control::Gains<double>{v[0], v[1], v[2], v[3]};
                 p.gains_given = true;
               }});
  k.push_back({{"controller.lqr.q", "1/rad^2, s^2/rad^2", "[1.0, 0.0, 1.0, 0.0]",
                "law lqr: the diagonal of Q for [theta1, theta1_dot, theta2, theta2_dot] in J = integral of "
                "x^T Q x + R u^2; the host solves the Riccati equation on the controller's model and the loop "
                "gets K_x (controller.lqr.k_*)",
                "4 numbers >= 0 that make every mode of the model visible (theta2's weight > 0)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 const std::vector<double> v = numbers(key, n);
                 if (v.size() != 4) throw ScenarioError(key, "expected 4 weights, got " + std::to_string(v.size()));
                 for (std::size_t i = 0; i < 4; ++i) {
                   if (!(v[i] >= 0.0) || v[i] > 1e9) throw ScenarioError(key, "each weight must be in 0..1e9");
                   s.lqr.q[i] = v[i];
                 }
               }});
  k.push_back({{"controller.lqr.r", "1/V^2", "1.0", "law lqr: R, the weight of u^2", "1e-9..1e9"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 const double v = number(key, n);
                 if (!(v >= 1e-9 && v <= 1e9)) throw ScenarioError(key, "must be in 1e-9..1e9 (got " + format_number(v) + ")");
                 s.lqr.r = v;
               }});
  // The loop's keys: firmware's parameter table, row by row (K1..K4 are the two keys above).
  for (const Row& row : firmware::kParameterTable<double>) {
    if (row.scenario_key) k.push_back(loop_entry(row));
  }
  for (const Row& row : firmware::kParameterTable<double>) {
    if (std::string_view(row.name).starts_with(kModelPrefix)) k.push_back(plant_entry(row));
  }
  k.push_back({{"sensors.quantize", "-", "true",
                "firmware mode: false is the quantization-free test seam (exact float angles in, the "
                "loop's float command out; no rig behaves so)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.sensors.quantize = boolean(key, n);
               }});
  k.push_back({{"sensors.ball_noise_std_rad", "rad", "0.0",
                "firmware mode: std. deviation of Gaussian noise on the ball sensor, as an angle (x 9.2 V/rad at the sensor), 0..1"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.sensors.ball_noise_std_rad = number(key, n);
               }});
  k.push_back({{"sensors.seed", "-", "1", "firmware mode: seed of the noise and jitter streams (an integer >= 0)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 const std::int64_t v = integer(key, n);
                 if (v < 0) throw ScenarioError(key, "must be >= 0" + where(n));
                 s.sensors.seed = static_cast<std::uint64_t>(v);
               }});
  k.push_back({{"sensors.encoder_offset_counts", "counts", "0",
                "firmware mode: encoder counter value at theta2 = 0, 0..65535 (the counter is 16 bits)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 const std::int64_t v = integer(key, n);
                 if (v < 0 || v > 65535) throw ScenarioError(key, "must be in 0..65535" + where(n));
                 s.sensors.encoder_offset_counts = static_cast<std::int32_t>(v);
               }});
  k.push_back({{"sensors.wheel_origin", "-", "\"zeroed\"",
                "firmware mode: where the loop's theta2 = 0 is: \"zeroed\", the rig was zeroed with the "
                "wheel at theta2 = 0 before the run; \"index\", the encoder's index pulse at "
                "sensors.encoder_index_rad (the rig homed through it before the run, and each pass "
                "while not balancing); \"counter\", the counter's own zero (no zeroing)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 const std::string v = string(key, n);
                 if (v == "zeroed") {
                   s.sensors.wheel_origin = hal::host::WheelOrigin::kZeroed;
                 } else if (v == "index") {
                   s.sensors.wheel_origin = hal::host::WheelOrigin::kIndex;
                 } else if (v == "counter") {
                   s.sensors.wheel_origin = hal::host::WheelOrigin::kCounter;
                 } else {
                   throw ScenarioError(key, "must be \"zeroed\" or \"index\" or \"counter\", got " +
                                                quote_input(v) + where(n));
                 }
               }});
  k.push_back({{"sensors.encoder_index_rad", "rad", "0.0",
                "firmware mode: the wheel angle theta2 of the encoder's index pulse, -pi..pi (the loop "
                "is calibrated to the same angle)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 const double v = number(key, n);
                 if (!(v >= -std::numbers::pi && v <= std::numbers::pi)) {
                   throw ScenarioError(key, "must be in -pi..pi rad" + where(n));
                 }
                 s.sensors.encoder_index_rad = v;
               }});
  k.push_back({{"actuator.output_delay_ticks", "ticks", "0",
                "firmware mode: 0, a DAC write drives the motor at once; 1, from the next tick on"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 const std::int64_t v = integer(key, n);
                 if (v != 0 && v != 1) throw ScenarioError(key, "must be 0 or 1" + where(n));
                 s.sensors.output_delay_ticks = static_cast<unsigned>(v);
               }});
  add_rig_keys(k);
  k.push_back({{"timing.tick_jitter_s", "s", "0.0",
                "firmware mode: every tick instant after the first moves by a uniform draw in "
                "[-j, j); j < half the 1 ms period"},
               set_number(&Scenario::tick_jitter_s)});
  k.push_back({{"disturbance.tap_time_s", "s", "[]", "times of impulsive taps, 0..3600 (Fig. 6 taps at 7.6 s); taps after the end do not happen"},
               [](Scenario&, Pending& p, const std::string& key, const toml::node& n) {
                 p.tap_time_s = numbers(key, n);
               }});
  k.push_back({{"disturbance.tap_theta1_dot_rad_s", "rad/s", "[]",
                "jump of the ball's angular velocity at each tap (one per tap time), -100..100"},
               [](Scenario&, Pending& p, const std::string& key, const toml::node& n) {
                 p.tap_theta1_dot_rad_s = numbers(key, n);
               }});
  k.push_back({{"disturbance.tap_theta2_dot_rad_s", "rad/s", "[] (zeros)",
                "jump of the wheel's angular velocity at each tap (empty: none), -1000..1000"},
               [](Scenario&, Pending& p, const std::string& key, const toml::node& n) {
                 p.tap_theta2_dot_rad_s = numbers(key, n);
               }});
  using F = FaultSchedule;
  const char* never = "-1 (never)";
  k.push_back({{"faults.adc_rail_time_s", "s", never,
                "firmware mode: from this time the ball ADC reads faults.adc_rail_code (a sensor "
                "open or shorted, the slip ring losing contact); < 0: never"},
               set_fault_number(&F::adc_rail_time_s)});
  k.push_back({{"faults.adc_rail_code", "code", "4095", "...the code it reads then, 0..4095"},
               set_fault_integer(&F::adc_rail_code, 0, 4095)});
  k.push_back({{"faults.adc_stuck_time_s", "s", never, "firmware mode: from this time the ball ADC repeats its last code"},
               set_fault_number(&F::adc_stuck_time_s)});
  k.push_back({{"faults.adc_timeout_time_s", "s", never,
                "firmware mode: from this time the ball ADC delivers no conversion (every sample stale)"},
               set_fault_number(&F::adc_timeout_time_s)});
  k.push_back({{"faults.ball_jump_time_s", "s", never,
                "firmware mode: at this time the ball sensor's reading steps by faults.ball_jump_rad (and stays)"},
               set_fault_number(&F::ball_jump_time_s)});
  k.push_back({{"faults.ball_jump_rad", "rad", "0.05", "...the step, finite and nonzero"},
               set_fault_number(&F::ball_jump_rad)});
  k.push_back({{"faults.noise_burst_time_s", "s", never,
                "firmware mode: from this time Gaussian noise of faults.noise_burst_std_rad is added to the ball sensor..."},
               set_fault_number(&F::noise_burst_time_s)});
  k.push_back({{"faults.noise_burst_duration_s", "s", "0.1", "...for this long, > 0"},
               set_fault_number(&F::noise_burst_duration_s)});
  k.push_back({{"faults.noise_burst_std_rad", "rad", "0.02", "...its standard deviation, > 0"},
               set_fault_number(&F::noise_burst_std_rad)});
  k.push_back({{"faults.encoder_jump_time_s", "s", never,
                "firmware mode: at this time the encoder counter jumps by faults.encoder_jump_counts"},
               set_fault_number(&F::encoder_jump_time_s)});
  k.push_back({{"faults.encoder_jump_counts", "counts", "1000", "...the jump, -32767..32767, nonzero"},
               set_fault_integer(&F::encoder_jump_counts, -32767, 32767)});
  k.push_back({{"faults.encoder_missed_time_s", "s", never,
                "firmware mode: from this time the encoder misses faults.encoder_missed_counts edges, "
                "one per tick in which the wheel moves"},
               set_fault_number(&F::encoder_missed_time_s)});
  k.push_back({{"faults.encoder_missed_counts", "counts", "100", "...how many, 1..1000000"},
               set_fault_integer(&F::encoder_missed_counts, 1, 1000000)});
  k.push_back({{"faults.dac_stuck_time_s", "s", never,
                "firmware mode: from this time the amplifier keeps the DAC code it has then (the enable still works)"},
               set_fault_number(&F::dac_stuck_time_s)});
  k.push_back({{"faults.weak_amplifier_time_s", "s", never,
                "firmware mode: from this time the amplifier clips at +-faults.weak_amplifier_limit_v"},
               set_fault_number(&F::weak_amplifier_time_s)});
  k.push_back({{"faults.weak_amplifier_limit_v", "V", "10.0", "...that limit, > 0 and below the board's 20 V"},
               set_fault_number(&F::weak_amplifier_limit_v)});
  k.push_back({{"faults.skip_ticks_time_s", "s", never,
                "firmware mode: from this time faults.skip_ticks_count ticks do not run (the timer "
                "counts on; the DAC holds; the watchdog is not refreshed)"},
               set_fault_number(&F::skip_ticks_time_s)});
  k.push_back({{"faults.skip_ticks_count", "ticks", "3", "...how many, 1..1000"},
               set_fault_integer(&F::skip_ticks_count, 1, 1000)});
  k.push_back({{"faults.overrun_time_s", "s", never,
                "firmware mode: the tick at this time runs into the next timer period"},
               set_fault_number(&F::overrun_time_s)});
  k.push_back({{"mismatch.time_s", "s", "0.0",
                "the simulated plant's parameters change to plant.* x (1 + mismatch.*_fraction) at this time, >= 0"},
               set_mismatch(&Mismatch::time_s)});
  k.push_back({{"mismatch.wheel_inertia_fraction", "-", "0.0", "relative error of the plant's I_w, -0.99..10"},
               set_mismatch(&Mismatch::wheel_inertia_fraction)});
  k.push_back({{"mismatch.motor_constant_fraction", "-", "0.0", "... of the plant's K_m"},
               set_mismatch(&Mismatch::motor_constant_fraction)});
  k.push_back({{"mismatch.armature_resistance_fraction", "-", "0.0", "... of the plant's R_a"},
               set_mismatch(&Mismatch::armature_resistance_fraction)});
  k.push_back({{"mismatch.ball_mass_fraction", "-", "0.0", "... of the plant's m_b"},
               set_mismatch(&Mismatch::ball_mass_fraction)});
  k.push_back({{"mismatch.ball_radius_fraction", "-", "0.0", "... of the plant's r_b"},
               set_mismatch(&Mismatch::ball_radius_fraction)});
  k.push_back({{"integrator.relative_tolerance", "-", "1e-8", "ERKStep relative tolerance, 1e-14..1e-3"},
               set_number(&Scenario::relative_tolerance)});
  k.push_back({{"integrator.absolute_tolerance", "rad, rad/s", "1e-10", "ERKStep absolute tolerance, 1e-14..1e-3"},
               set_number(&Scenario::absolute_tolerance)});
  k.push_back({{"settling.fraction", "-", "0.02",
                "settling band (summary.json): this fraction of the magnitude of theta1(0)..."},
               set_number(&Scenario::settling_fraction)});
  k.push_back({{"settling.min_band_rad", "rad", "0.001", "...but never narrower than this, 0..pi/2"},
               set_number(&Scenario::settling_min_band_rad)});
  k.push_back({{"settling.hold_s", "s", "1.0",
                "...and the ball must have stayed in it at least this long when the stretch ends, 0..3600"},
               set_number(&Scenario::settling_hold_s)});
  k.push_back({{"output.plots", "-", "true", "write the PNG plots (needs gnuplot)"},
               [](Scenario& s, Pending&, const std::string& key, const toml::node& n) {
                 s.plots = boolean(key, n);
               }});
  return k;
}

const std::vector<Entry>& entries() {
  static const std::vector<Entry> table = make_entries();
  return table;
}

const Entry* find_entry(std::string_view key) {
  for (const Entry& e : entries()) {
    if (e.info.key == key) return &e;
  }
  return nullptr;
}

void apply(Scenario& s, Pending& p, const std::string& key, const toml::node& n) {
  const Entry* e = find_entry(key);
  if (e == nullptr) {
    throw ScenarioError(printable_line(key, 64), "unknown key" + where(n) + " ('ballwheel-sim keys' lists the keys)");
  }
  e->set(s, p, key, n);
}

void apply_table(Scenario& s, Pending& p, const std::string& prefix, const toml::table& t) {
  for (const auto& [k, node] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const auto* sub = node.as_table()) {
      // A table that no key starts with is a misspelt section: name it.
      const std::string head = key + ".";
      const bool known = std::any_of(entries().begin(), entries().end(), [&](const Entry& e) {
        return e.info.key.substr(0, head.size()) == head;
      });
      if (!known) {
        throw ScenarioError(printable_line(key, 64), "unknown table" + where(node) +
                                     " ('ballwheel-sim keys' lists the keys)");
      }
      apply_table(s, p, key, *sub);
    } else {
      apply(s, p, key, node);
    }
  }
}

std::string one_line(std::string text) {
  std::replace(text.begin(), text.end(), '\n', ' ');
  std::replace(text.begin(), text.end(), '\r', ' ');
  return text;
}

void assemble(Scenario& s, const Pending& p) {
  if (p.poles_given && p.gains_given) {
    throw ScenarioError("controller.gains", "give either controller.poles or controller.gains, not both");
  }
  s.gains_given = p.gains_given;
  // The host's design convenience: the loop gets the gains that place the poles.
  if (!s.gains_given) s.loop.gains = control::place_chain_of_integrators(s.poles).gains;
  const std::size_t n = p.tap_time_s.size();
  if (p.tap_theta1_dot_rad_s.size() != n) {
    throw ScenarioError("disturbance.tap_theta1_dot_rad_s",
                        "needs one value per tap time: " + std::to_string(n) + " times, " +
                            std::to_string(p.tap_theta1_dot_rad_s.size()) + " values");
  }
  if (!p.tap_theta2_dot_rad_s.empty() && p.tap_theta2_dot_rad_s.size() != n) {
    throw ScenarioError("disturbance.tap_theta2_dot_rad_s",
                        "needs one value per tap time (or none): " + std::to_string(n) +
                            " times, " + std::to_string(p.tap_theta2_dot_rad_s.size()) + " values");
  }
  s.taps.clear();
  for (std::size_t i = 0; i < n; ++i) {
    s.taps.push_back({p.tap_time_s[i], p.tap_theta1_dot_rad_s[i],
                      p.tap_theta2_dot_rad_s.empty() ? 0.0 : p.tap_theta2_dot_rad_s[i]});
  }
  std::stable_sort(s.taps.begin(), s.taps.end(),
                   [](const Tap& a, const Tap& b) { return a.time_s < b.time_s; });
}

std::string num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

/// Bounds of the state a ball on a rig's wheel can have (initial.*, taps):
/// N > 0 of (16) keeps |theta1_dot| below sqrt(g / (r_w + r_b)), 67 rad/s at
/// the extremes of the ranges; the paper's motor runs at most 302 rad/s.
constexpr double kMaxBallRate_rad_s = 100.0;
constexpr double kMaxWheelRate_rad_s = 1000.0;
constexpr double kMaxWheelAngle_rad = 1000.0;
/// |pole| beyond the Nyquist frequency pi/T of the 1 kHz loop is no design for it.
constexpr double kMaxPoleMagnitude = 3141.5926535897932;

/// A loop row's value against its range, as ScenarioError naming `key`.
void check_row(const firmware::ParamRow<double>& row, double v, const std::string& key) {
  const firmware::ParamCheck<double> c = firmware::check_value(row, v);
  const std::string unit = std::string_view(row.unit) == "-" ? "" : std::string(" ") + row.unit;
  switch (c.error) {
    case firmware::ParamError::kNone: return;
    case firmware::ParamError::kBelowMinimum:
    case firmware::ParamError::kAboveMaximum:
      throw ScenarioError(key, num(v) + unit + " is " + firmware::to_string(c.error) + " " + num(c.bound) + unit +
                                   " (range " + range_text(row) + unit + ")");
    case firmware::ParamError::kNotASign: throw ScenarioError(key, "must be -1 or +1 (got " + num(v) + ")");
    case firmware::ParamError::kNotFinite:
    case firmware::ParamError::kNotInteger:
    case firmware::ParamError::kUnstableGains:
    case firmware::ParamError::kUnstableStateFeedback:
    case firmware::ParamError::kInfeasibleReference:
      throw ScenarioError(key, std::string("is ") + firmware::to_string(c.error) + " (got " + num(v) + ")");
  }
}

/// A plant's parameters against the model rows' ranges (a real rig's), keys prefix + NAME.
void check_parameters(const model::PlantParameters<double>& P, const std::string& prefix) {
  firmware::LoopSettings<double> holder{};
  holder.model = P;
  constexpr std::string_view model_prefix = "controller.model.";
  for (const firmware::ParamRow<double>& row : firmware::kParameterTable<double>) {
    const std::string_view name(row.name);
    if (!name.starts_with(model_prefix)) continue;
    check_row(row, row.get(holder), prefix + std::string(name.substr(model_prefix.size())));
  }
}

/// The plant a mismatch makes: positive and finite (a robustness study may go
/// beyond a real rig's ranges, e.g. docs/safety.md's m_b at -99 %).
void check_positive_parameters(const model::PlantParameters<double>& P, const std::string& prefix) {
  firmware::LoopSettings<double> holder{};
  holder.model = P;
  constexpr std::string_view model_prefix = "controller.model.";
  for (const firmware::ParamRow<double>& row : firmware::kParameterTable<double>) {
    const std::string_view name(row.name);
    if (!name.starts_with(model_prefix)) continue;
    const double v = row.get(holder);
    if (!(v > 0.0) || !std::isfinite(v)) {
      throw ScenarioError(prefix + std::string(name.substr(model_prefix.size())),
                          "must stay a positive number under the mismatch (got " + num(v) + ")");
    }
  }
}

void validate_faults(const FaultSchedule& f) {
  const std::pair<const char*, double> times[] = {
      {"faults.adc_rail_time_s", f.adc_rail_time_s},         {"faults.adc_stuck_time_s", f.adc_stuck_time_s},
      {"faults.adc_timeout_time_s", f.adc_timeout_time_s},
      {"faults.ball_jump_time_s", f.ball_jump_time_s},       {"faults.noise_burst_time_s", f.noise_burst_time_s},
      {"faults.encoder_jump_time_s", f.encoder_jump_time_s}, {"faults.encoder_missed_time_s", f.encoder_missed_time_s},
      {"faults.dac_stuck_time_s", f.dac_stuck_time_s},       {"faults.weak_amplifier_time_s", f.weak_amplifier_time_s},
      {"faults.skip_ticks_time_s", f.skip_ticks_time_s},     {"faults.overrun_time_s", f.overrun_time_s},
  };
  for (const auto& [key, t] : times) {
    if (!std::isfinite(t) || t > 3600.0) {
      throw ScenarioError(key, "must be a time in s up to 3600, or negative for never (got " + num(t) + ")");
    }
  }
  if (!(f.ball_jump_rad != 0.0) || !std::isfinite(f.ball_jump_rad) || std::fabs(f.ball_jump_rad) > 3.0) {
    throw ScenarioError("faults.ball_jump_rad", "must be nonzero and at most 3 rad in magnitude (got " +
                                                    num(f.ball_jump_rad) + " rad)");
  }
  if (!(f.noise_burst_duration_s > 0.0 && f.noise_burst_duration_s <= 3600.0)) {
    throw ScenarioError("faults.noise_burst_duration_s",
                        "must be positive, at most 3600 s (got " + num(f.noise_burst_duration_s) + " s)");
  }
  if (!(f.noise_burst_std_rad > 0.0 && f.noise_burst_std_rad <= 10.0)) {
    throw ScenarioError("faults.noise_burst_std_rad",
                        "must be positive, at most 10 rad (got " + num(f.noise_burst_std_rad) + " rad)");
  }
  if (f.encoder_jump_counts == 0) throw ScenarioError("faults.encoder_jump_counts", "must be nonzero");
  if (!(f.weak_amplifier_limit_v > 0.0 && f.weak_amplifier_limit_v < 20.0)) {
    throw ScenarioError("faults.weak_amplifier_limit_v",
                        "must be above 0 and below the board's 20 V (got " + num(f.weak_amplifier_limit_v) + " V)");
  }
}

void validate_mismatch(const Mismatch& m, const model::PlantParameters<double>& plant) {
  if (!(m.time_s >= 0.0 && m.time_s <= 3600.0)) {
    throw ScenarioError("mismatch.time_s", "must be in 0..3600 s (got " + num(m.time_s) + " s)");
  }
  struct Fraction {
    const char* key;
    double value;
  };
  const Fraction fractions[] = {
      {"mismatch.wheel_inertia_fraction", m.wheel_inertia_fraction},
      {"mismatch.motor_constant_fraction", m.motor_constant_fraction},
      {"mismatch.armature_resistance_fraction", m.armature_resistance_fraction},
      {"mismatch.ball_mass_fraction", m.ball_mass_fraction},
      {"mismatch.ball_radius_fraction", m.ball_radius_fraction},
  };
  for (const Fraction& f : fractions) {
    // -0.99..10: docs/safety.md's table goes to -99 %; at most a factor of 100
    // either way keeps the changed plant within a rig's orders of magnitude.
    if (!(f.value >= -0.99 && f.value <= 10.0)) {
      throw ScenarioError(f.key, "must be in -0.99..10 (the parameter at 1 % .. 11 times its plant.* value) (got " +
                                     num(f.value) + ")");
    }
  }
  // A robustness study may take the plant beyond a rig's ranges (docs/safety.md's
  // m_b at -99 %): the changed plant need only stay positive and finite.
  check_positive_parameters(m.apply(plant), "plant.");
}

void check_range(double v, double lo, double hi, const char* key, const char* unit, bool zero_is_off) {
  const bool ok = std::isfinite(v) && ((zero_is_off && v == 0.0) || (v >= lo && v <= hi));
  if (ok) return;
  throw ScenarioError(key, std::string("must be ") + (zero_is_off ? "0 (off) or " : "") + "in " + num(lo) + ".." +
                               num(hi) + " " + unit + " (got " + num(v) + " " + unit + ")");
}

void validate_rig(const Scenario& s) {
  const model::RigParameters<double>& r = s.rig;
  check_range(r.armature_inductance_h, 1e-5, 0.1, "plant.armature_inductance_h", "H", true);
  check_range(r.wheel_coulomb_friction_n_m, 0.0, 0.5, "plant.wheel_coulomb_friction_n_m", "N m", false);
  check_range(r.wheel_viscous_friction_n_m_s, 0.0, 0.1, "plant.wheel_viscous_friction_n_m_s", "N m s/rad", false);
  check_range(r.ball_rolling_resistance_m, 0.0, 1e-3, "plant.ball_rolling_resistance_m", "m", false);
  check_range(r.friction_smoothing_rad_s, 1e-4, 1.0, "plant.friction_smoothing_rad_s", "rad/s", false);
  check_range(s.sensors.power_stage.current_limit_a, 0.1, 100.0, "actuator.current_limit_a", "A", true);
  const hal::host::BallSensorModel& b = s.sensors.ball_sensor;
  const auto& a = b.polynomial;
  for (const double c : a) {
    if (!std::isfinite(c)) throw ScenarioError("sensors.ball_polynomial", "every coefficient must be finite");
  }
  if (!(std::fabs(a[0]) <= 0.2)) {
    throw ScenarioError("sensors.ball_polynomial", "a0 (the zero offset) must be within +-0.2 rad (got " + num(a[0]) + ")");
  }
  if (!(a[1] >= 0.5 && a[1] <= 2.0)) {
    throw ScenarioError("sensors.ball_polynomial", "a1 (the gain, 1 = 9.2 V/rad) must be in 0.5..2 (got " + num(a[1]) + ")");
  }
  for (std::size_t i = 2; i < a.size(); ++i) {
    if (!(std::fabs(a[i]) <= 10.0)) {
      throw ScenarioError("sensors.ball_polynomial", "a" + std::to_string(i) + " must be within +-10 (got " +
                                                         num(a[i]) + ")");
    }
  }
  const double span = hal::host::SimulatedPeripherals::ball_rail_rad(hal::kBoard);
  for (int i = -200; i <= 200; ++i) {
    const double theta = span * static_cast<double>(i) / 200.0;
    if (!(b.slope(theta) > 0.0)) {
      throw ScenarioError("sensors.ball_polynomial", "the reading must increase with theta1 over the ADC's +-" +
                                                         num(span) + " rad; its slope is " + num(b.slope(theta)) +
                                                         " at " + num(theta) + " rad");
    }
  }
  check_range(b.filter_cutoff_hz, 1.0, 10000.0, "sensors.ball_filter_cutoff_hz", "Hz", true);
  check_range(b.glitch_rate_hz, 0.0, 1000.0, "sensors.ball_glitch_rate_hz", "1/s", false);
  check_range(b.glitch_duration_s, 1e-7, 1e-3, "sensors.ball_glitch_duration_s", "s", false);
  const OpenLoopProfile& o = s.open_loop;
  if (o.time_s.size() != o.voltage_v.size()) {
    throw ScenarioError("openloop.voltage_v", "needs one value per time: " + std::to_string(o.time_s.size()) +
                                                  " times, " + std::to_string(o.voltage_v.size()) + " values");
  }
  for (std::size_t i = 0; i < o.time_s.size(); ++i) {
    if (!(o.time_s[i] >= 0.0 && o.time_s[i] <= 3600.0) || (i > 0 && o.time_s[i] < o.time_s[i - 1])) {
      throw ScenarioError("openloop.time_s", "the times must be nondecreasing, in 0..3600 s (got " +
                                                 num(o.time_s[i]) + " s at position " + std::to_string(i) + ")");
    }
    if (!(std::fabs(o.voltage_v[i]) <= 20.0)) {
      throw ScenarioError("openloop.voltage_v", "must be within the amplifier's +-20 V (got " + num(o.voltage_v[i]) +
                                                    " V at position " + std::to_string(i) + ")");
    }
  }
  if (s.mode == Mode::kOpenLoop && o.time_s.empty()) {
    throw ScenarioError("openloop.time_s", "open_loop mode needs a voltage profile (openloop.time_s and "
                                           "openloop.voltage_v)");
  }
}

}  // namespace

control::LqrDesign lqr_design(const Scenario& s) {
  return control::lqr(control::jacobian_linearization(model::coefficients(s.loop.model)), s.lqr);
}

std::string infeasibility_text(const Scenario& s, const control::FeasibilityReport<double>& rep) {
  const control::FeasibilityLimits<double> l = firmware::feasibility_limits(s.loop);
  std::string why;
  const auto add = [&](const std::string& part) { why += (why.empty() ? "" : "; ") + part; };
  if ((rep.flags & control::kNoUprightState) != 0U) {
    add("the wheel's acceleration it asks for cannot hold the ball on top anywhere (|xi3_ref| >= br - cq)");
  }
  if ((rep.flags & control::kNotFinite) != 0U) add("a non-finite value along the way");
  if ((rep.flags & control::kVoltageTooHigh) != 0U) {
    add("nominal |u| reaches " + num(rep.peak_abs_voltage_v) + " V at t = " + num(rep.peak_voltage_time_s) +
        " s, above " + num(l.max_abs_voltage_v) + " V");
  }
  if ((rep.flags & control::kCurrentTooHigh) != 0U) {
    add("nominal |i| reaches " + num(rep.peak_abs_current_a) + " A at t = " + num(rep.peak_current_time_s) +
        " s, above " + num(l.max_abs_current_a) + " A (of controller.amplifier_current_limit_a = " +
        num(s.loop.amplifier_current_limit_a) + " A)");
  }
  if ((rep.flags & control::kNormalForceTooLow) != 0U) {
    add("nominal N falls to " + num(rep.min_normal_force_n) + " N at t = " + num(rep.min_normal_force_time_s) +
        " s, below " + num(l.min_normal_force_n) + " N");
  }
  if ((rep.flags & control::kTheta1TooLarge) != 0U) {
    add("nominal |theta1| reaches " + num(rep.peak_abs_theta1_rad) + " rad at t = " + num(rep.peak_theta1_time_s) +
        " s, above " + num(l.max_abs_theta1_rad) + " rad");
  }
  return "the reference is infeasible: " + why + " (reference.headroom = " + num(s.loop.reference_headroom) +
         " of each limit is kept for the feedback; make the move slower or smaller)";
}

const std::array<ParameterRange, 7>& plant_parameter_ranges() {
  // The controller.model.* rows of the firmware's parameter table own these
  // ranges (one table for the image and the simulator); plant.NAME has its twin's.
  using P = model::PlantParameters<double>;
  static constexpr std::array<double P::*, 7> members{
      &P::wheel_inertia_kg_m2, &P::wheel_radius_m, &P::ball_mass_kg, &P::ball_radius_m,
      &P::armature_resistance_ohm, &P::motor_constant_n_m_per_a, &P::gravity_m_s2};
  static const std::array<ParameterRange, 7> ranges = [] {
    std::array<ParameterRange, 7> out{};
    firmware::LoopSettings<double> probe{};
    std::size_t n = 0;
    for (const firmware::ParamRow<double>& row : firmware::kParameterTable<double>) {
      const std::string_view name(row.name);
      if (!name.starts_with(kModelPrefix)) continue;
      // The row's field is the member whose value changes when the row is set.
      std::size_t which = members.size();
      for (std::size_t i = 0; i < members.size(); ++i) {
        probe = firmware::LoopSettings<double>{};
        const double before = probe.model.*members[i];
        row.set(probe, before * 2.0 + 1.0);
        if (probe.model.*members[i] != before) which = i;
      }
      if (which == members.size() || n == out.size()) throw std::logic_error("plant_parameter_ranges: table rows");
      out[n++] = {row.name + kModelPrefix.size(), row.unit, row.minimum, row.maximum, members[which]};
    }
    if (n != out.size()) throw std::logic_error("plant_parameter_ranges: a physical parameter has no row");
    return out;
  }();
  return ranges;
}

const std::vector<KeyInfo>& scenario_keys() {
  static const std::vector<KeyInfo> keys = [] {
    std::vector<KeyInfo> out;
    for (const Entry& e : entries()) out.push_back(e.info);
    return out;
  }();
  return keys;
}

void check_initial_value(std::size_t state_index, double v, const std::string& key) {
  // A ball on a wheel: faster than these it is not on the wheel, or the wheel is not a rig's.
  switch (state_index) {
    case model::kTheta1:
      if (!(std::fabs(v) < std::numbers::pi / 2.0)) {
        throw ScenarioError(key, "|theta1(0)| = " + num(std::fabs(v)) +
                                     " rad must be below pi/2 = 1.5708 rad (the domain (24) of the law)");
      }
      return;
    case model::kTheta1Dot: check_range(key, v, -kMaxBallRate_rad_s, kMaxBallRate_rad_s, "rad/s"); return;
    case model::kTheta2: check_range(key, v, -kMaxWheelAngle_rad, kMaxWheelAngle_rad, "rad"); return;
    case model::kTheta2Dot: check_range(key, v, -kMaxWheelRate_rad_s, kMaxWheelRate_rad_s, "rad/s"); return;
    default: throw std::logic_error("check_initial_value: no such state");
  }
}

namespace {

/// Every row of the loop's table that is a key of its own, in range (the
/// controller's model among them: before the Riccati equation is solved on it).
void check_loop_rows(const Scenario& s) {
  for (const firmware::ParamRow<double>& row : firmware::kParameterTable<double>) {
    if (row.scenario_key) check_row(row, row.get(s.loop), row.name);
  }
}

/// The LQR gains for Q and R on the controller's model (every law: they are
/// parameters of the loop), once that model's rows are known to be in range.
void design_lqr(Scenario& s) {
  check_loop_rows(s);
  const control::LqrDesign lqr = lqr_design(s);
  if (!lqr.ok()) throw ScenarioError("controller.lqr.q", control::to_string(lqr.error));
  s.loop.lqr_gains = lqr.K;
}

}  // namespace

void validate(const Scenario& s) {
  if (!(s.duration_s > 0.0)) {
    throw ScenarioError("run.duration_s", "must be positive (got " + num(s.duration_s) + " s)");
  }
  if (s.duration_s > 3600.0) {
    throw ScenarioError("run.duration_s", "must be at most 3600 s (got " + num(s.duration_s) + " s)");
  }
  const char* state_keys[] = {"initial.theta1_rad", "initial.theta1_dot_rad_s", "initial.theta2_rad",
                              "initial.theta2_dot_rad_s"};
  for (std::size_t i = 0; i < 4; ++i) {
    if (!std::isfinite(s.initial[i])) throw ScenarioError(state_keys[i], "must be a finite number");
  }
  for (std::size_t i = 0; i < 4; ++i) check_initial_value(i, s.initial[i], state_keys[i]);
  if (!s.gains_given) {
    const control::PoleError e = control::validate_poles(s.poles);
    if (e != control::PoleError::kNone) {
      std::string listed;
      for (const auto& p : s.poles) {
        if (!listed.empty()) listed += ',';
        listed += format_complex(p);
      }
      throw ScenarioError("controller.poles", std::string(control::to_string(e)) + " (got " + listed + ")");
    }
    for (const auto& p : s.poles) {
      if (!(std::abs(p) <= kMaxPoleMagnitude)) {
        throw ScenarioError("controller.poles",
                            "every pole must be at most " + num(kMaxPoleMagnitude) +
                                " 1/s in magnitude, the Nyquist frequency of the 1 kHz loop (got " +
                                format_complex(p) + ")");
      }
    }
    const control::Gains<double> K = s.feedback_gains();
    for (const double k : K) {
      if (!std::isfinite(k)) throw ScenarioError("controller.poles", "the gains these poles give are not finite");
    }
  }
  // K1..K4 (from the gains or the poles), then every other row of the loop's table.
  const std::string gains_key = s.gains_given ? "controller.gains" : "controller.poles";
  for (std::size_t i = 0; i < 4; ++i) {
    const firmware::ParamRow<double>& row = firmware::kParameterTable<double>[i];
    try {
      check_row(row, s.loop.gains[i], gains_key);
    } catch (const ScenarioError& e) {
      throw ScenarioError(gains_key, "K" + std::to_string(i + 1) + " = " +
                                         std::string(e.what()).substr(gains_key.size() + 2));
    }
  }
  if (!firmware::gains_stable(s.loop.gains)) {
    throw ScenarioError(gains_key, firmware::to_string(firmware::ParamError::kUnstableGains));
  }
  check_loop_rows(s);
  for (std::size_t i = 0; i < 4; ++i) {
    const firmware::ParamRow<double>& row = *firmware::find_parameter<double>(
        firmware::parameter_id<double>("controller.lqr.k_theta1") + static_cast<std::uint16_t>(i));
    check_row(row, s.loop.lqr_gains[i], "controller.lqr.q");
  }
  if (s.loop.law == 2.0 &&
      !firmware::gains_stable(control::state_feedback_polynomial(model::coefficients(s.loop.model), s.loop.lqr_gains))) {
    throw ScenarioError("controller.lqr.q", firmware::to_string(firmware::ParamError::kUnstableStateFeedback));
  }
  if (s.loop.reference_kind != 0.0) {
    const control::FeasibilityReport<double> rep = firmware::reference_feasibility(s.loop);
    if (!rep.feasible()) throw ScenarioError("reference.kind", infeasibility_text(s, rep));
  }
  check_parameters(s.plant, "plant.");
  const double n0 = model::normal_force_n(s.plant, s.initial[model::kTheta1],
                                          s.initial[model::kTheta1Dot]);
  if (s.ball_on_wheel && !(n0 > 0.0)) {
    throw ScenarioError("initial.theta1_dot_rad_s",
                        "the normal force (16) at t = 0 is " + num(n0) +
                            " N: the ball would not be on the wheel");
  }
  if (!(s.sensors.ball_noise_std_rad >= 0.0) || !std::isfinite(s.sensors.ball_noise_std_rad)) {
    throw ScenarioError("sensors.ball_noise_std_rad",
                        "must be >= 0 (got " + num(s.sensors.ball_noise_std_rad) + " rad)");
  }
  check_range("sensors.ball_noise_std_rad", s.sensors.ball_noise_std_rad, 0.0, 1.0, "rad");
  if (s.sensors.output_delay_ticks > 1U) {
    throw ScenarioError("actuator.output_delay_ticks", "must be 0 or 1");
  }
  if (!(s.tick_jitter_s >= 0.0 && s.tick_jitter_s < 0.0005)) {
    throw ScenarioError("timing.tick_jitter_s",
                        "must be >= 0 and below half the 1 ms period (got " + num(s.tick_jitter_s) + " s)");
  }
  validate_faults(s.faults);
  validate_rig(s);
  validate_mismatch(s.mismatch, s.plant);
  for (const Tap& t : s.taps) {
    // A tap after the end simply does not happen (a shortened run of a scenario).
    if (!(t.time_s >= 0.0)) {
      throw ScenarioError("disturbance.tap_time_s",
                          "a tap at " + num(t.time_s) + " s is before the start of the run");
    }
    check_range("disturbance.tap_time_s", t.time_s, 0.0, 3600.0, "s");
    check_range("disturbance.tap_theta1_dot_rad_s", t.theta1_dot_jump_rad_s, -kMaxBallRate_rad_s,
                kMaxBallRate_rad_s, "rad/s");
    check_range("disturbance.tap_theta2_dot_rad_s", t.theta2_dot_jump_rad_s, -kMaxWheelRate_rad_s,
                kMaxWheelRate_rad_s, "rad/s");
  }
  if (!(s.relative_tolerance >= 1e-14 && s.relative_tolerance <= 1e-3)) {
    throw ScenarioError("integrator.relative_tolerance",
                        "must be in 1e-14..1e-3 (got " + num(s.relative_tolerance) + ")");
  }
  // Below 1e-14 (as rtol) the step's error estimate cannot meet it near a
  // zero state: 1e-100 fails in ERKStep's error test at the first step.
  check_range("integrator.absolute_tolerance", s.absolute_tolerance, 1e-14, 1e-3, "rad, rad/s");
  if (!(s.settling_fraction > 0.0 && s.settling_fraction < 1.0)) {
    throw ScenarioError("settling.fraction", "must be in (0, 1) (got " + num(s.settling_fraction) + ")");
  }
  if (!(s.settling_hold_s >= 0.0) || !std::isfinite(s.settling_hold_s)) {
    throw ScenarioError("settling.hold_s", "must be >= 0 (got " + num(s.settling_hold_s) + " s)");
  }
  check_range("settling.hold_s", s.settling_hold_s, 0.0, 3600.0, "s");
  if (!(s.settling_min_band_rad >= 0.0) || !std::isfinite(s.settling_min_band_rad)) {
    throw ScenarioError("settling.min_band_rad", "must be >= 0 (got " + num(s.settling_min_band_rad) + ")");
  }
  check_range("settling.min_band_rad", s.settling_min_band_rad, 0.0, std::numbers::pi / 2.0, "rad",
              "the domain of theta1");
}

namespace {

/// A JSON scalar or array of scalars as the TOML value the setters take.
void insert_json_value(toml::table& t, const std::string& name, const nlohmann::ordered_json& v,
                       const std::string& key) {
  if (v.is_boolean()) {
    t.insert_or_assign(name, v.get<bool>());
  } else if (v.is_number_float()) {
    t.insert_or_assign(name, v.get<double>());
  } else if (v.is_number_unsigned()) {
    if (v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)) {
      throw ScenarioError(key, "an integer beyond 2^63 - 1");
    }
    t.insert_or_assign(name, static_cast<std::int64_t>(v.get<std::uint64_t>()));
  } else if (v.is_number_integer()) {
    t.insert_or_assign(name, v.get<std::int64_t>());
  } else if (v.is_string()) {
    t.insert_or_assign(name, v.get<std::string>());
  } else if (v.is_array()) {
    toml::array a;
    for (const auto& item : v) {
      if (item.is_number_float()) {
        a.push_back(item.get<double>());
      } else if (item.is_number_integer()) {  // (unsigned too)
        a.push_back(item.get<std::int64_t>());
      } else if (item.is_string()) {
        a.push_back(item.get<std::string>());
      } else if (item.is_boolean()) {
        a.push_back(item.get<bool>());
      } else {
        throw ScenarioError(key, "an array element that is not a number, string or boolean");
      }
    }
    t.insert_or_assign(name, std::move(a));
  } else {
    throw ScenarioError(key, std::string("must not be ") + (v.is_null() ? "null" : "of this JSON type"));
  }
}

void json_to_toml(const nlohmann::ordered_json& j, toml::table& t, const std::string& prefix) {
  for (const auto& [name, v] : j.items()) {
    const std::string key = prefix.empty() ? name : prefix + "." + name;
    if (key == "controller.gains_used") continue;            // derived from poles or gains
    if (key == "controller.lqr.gains_used") continue;        // derived from controller.lqr.q and .r
    if (key == "controller.poles" && v.is_null()) continue;  // gains given instead
    if (v.is_object()) {
      toml::table sub;
      json_to_toml(v, sub, key);
      t.insert_or_assign(name, std::move(sub));
    } else {
      insert_json_value(t, name, v, key);
    }
  }
}

}  // namespace

Scenario scenario_from_json(const nlohmann::ordered_json& j) {
  if (!j.is_object()) throw ScenarioError("scenario", "is not an object of tables");
  toml::table t;
  json_to_toml(j, t, "");
  Scenario s{};
  Pending p{};
  apply_table(s, p, "", t);
  assemble(s, p);
  validate(s);
  return s;
}

Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides) {
  Scenario s{};
  Pending p{};
  if (!path.empty()) {
    // Read and bounded here, not by toml++: a file longer or nested deeper
    // than any scenario is refused before a parser (whose tables nest by
    // recursion) sees it.
    const std::string text = read_input_file(path, kMaxScenarioFileBytes, "scenario file");
    check_toml_nesting(text, path);
    toml::table file;
    try {
      file = toml::parse(text, path);
    } catch (const toml::parse_error& e) {
      const auto& b = e.source().begin;
      throw ScenarioError(path + ":" + std::to_string(b.line) + ":" + std::to_string(b.column),
                          "not valid TOML: " + one_line(std::string(e.description())));
    }
    if (file.empty()) {
      throw ScenarioError(path, "the scenario file has no keys (run without a file for the defaults)");
    }
    apply_table(s, p, "", file);
  }
  for (const std::string& o : overrides) {
    const std::size_t eq = o.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw ScenarioError("--set", "expected KEY=VALUE, got " + quote_input(o));
    }
    const std::string key = o.substr(0, eq);
    const std::string value = o.substr(eq + 1);
    if (find_entry(key) == nullptr) {
      throw ScenarioError(printable_line(key, 64), "unknown key ('ballwheel-sim keys' lists the keys)");
    }
    if (value.size() > kMaxSetValueBytes) {
      throw ScenarioError(key, "the value is " + std::to_string(value.size()) + " bytes; at most " +
                                   std::to_string(kMaxSetValueBytes) + " (put long values in a scenario file)");
    }
    const std::string doc = "v = " + value;
    check_toml_nesting(doc, key);
    toml::table holder;
    try {
      holder = toml::parse(doc);
    } catch (const toml::parse_error&) {
      holder = toml::table{{"v", value}};  // a bare word: a string
    }
    if (holder.size() != 1 || holder.get("v") == nullptr) holder = toml::table{{"v", value}};
    apply(s, p, key, *holder.get("v"));
  }
  assemble(s, p);
  design_lqr(s);
  validate(s);
  return s;
}

}  // namespace ballwheel::sim
