#include "ballwheel/sim/sweep.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <istream>
#include <iterator>
#include <numbers>
#include <ostream>
#include <set>
#include <sstream>

#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/result_directory.hpp"

namespace ballwheel::sim {

namespace fs = std::filesystem;

namespace {

constexpr std::size_t kMaxAxisCount = 100000;
constexpr std::size_t kMaxGridPoints = 10000000;

const char* const kVariableNames[] = {"theta1", "theta1dot", "theta2", "theta2dot"};
const char* const kColumnNames[] = {"theta1_rad", "theta1dot_rad_s", "theta2_rad", "theta2dot_rad_s"};

/// Limits of what merge reads from a shard (a sweep.json holds a scenario
/// and a list of shard names: kilobytes; a CSV row is about 150 bytes).
constexpr std::size_t kMaxSweepJsonBytes = 16 * 1024 * 1024;
constexpr std::size_t kMaxJsonDepth = 16;
constexpr std::size_t kMaxCsvLine = 1024;
/// At most this many missing shards are listed by number.
constexpr std::size_t kMaxListed = 10;

bool parse_double(std::string_view text, double& out) {
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  if (text.empty()) return false;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, out);
  return ec == std::errc() && ptr == end && std::isfinite(out);
}

template <typename U>
bool parse_unsigned(std::string_view text, U& out) {
  if (text.empty()) return false;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, out);
  return ec == std::errc() && ptr == end;
}

std::vector<std::string_view> split(std::string_view text, char sep) {
  std::vector<std::string_view> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t pos = text.find(sep, start);
    parts.push_back(text.substr(start, pos == std::string_view::npos ? std::string_view::npos : pos - start));
    if (pos == std::string_view::npos) break;
    start = pos + 1;
  }
  return parts;
}

std::string num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

nlohmann::ordered_json axis_json(const Axis& a) {
  return {{"variable", axis_variable_name(a.state_index)},
          {"column", axis_column(a.state_index)},
          {"min", a.min},
          {"max", a.max},
          {"count", a.count}};
}

/// A non-negative integer of a JSON document (not a float, not negative).
bool json_count(const nlohmann::ordered_json& j, std::uint64_t& out) {
  if (j.is_number_unsigned()) {
    out = j.get<std::uint64_t>();
    return true;
  }
  if (j.is_number_integer() && j.get<std::int64_t>() >= 0) {
    out = static_cast<std::uint64_t>(j.get<std::int64_t>());
    return true;
  }
  return false;
}

/// A string field of a JSON object, "" if it is absent or not a string
/// (nlohmann's value() throws on another type).
std::string json_string(const nlohmann::ordered_json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

/// A finite number of a JSON document.
bool json_number(const nlohmann::ordered_json& j, double& out) {
  if (!j.is_number()) return false;
  out = j.get<double>();
  return std::isfinite(out);
}

Axis axis_from_json(const nlohmann::ordered_json& j, const std::string& where) {
  const auto bad = [&](const std::string& what) { return ScenarioError("merge", where + ": " + what); };
  if (!j.is_object()) throw bad("is not an object");
  Axis a{};
  const auto v = j.find("variable");
  bool found = false;
  if (v != j.end() && v->is_string()) {
    for (std::size_t i = 0; i < 4; ++i) {
      if (v->get<std::string>() == kVariableNames[i]) {
        a.state_index = i;
        found = true;
      }
    }
  }
  if (!found) throw bad("variable must be theta1, theta1dot, theta2 or theta2dot");
  const auto mn = j.find("min");
  const auto mx = j.find("max");
  if (mn == j.end() || !json_number(*mn, a.min)) throw bad("min must be a finite number");
  if (mx == j.end() || !json_number(*mx, a.max)) throw bad("max must be a finite number");
  std::uint64_t count = 0;
  const auto c = j.find("count");
  if (c == j.end() || !json_count(*c, count) || count < 1 || count > kMaxAxisCount) {
    throw bad("count must be an integer in 1.." + std::to_string(kMaxAxisCount));
  }
  a.count = static_cast<std::size_t>(count);
  if (a.count > 1 && !(a.max > a.min)) throw bad("max must be above min when count > 1");
  return a;
}

/// A JSON document of at most kMaxJsonDepth levels (nlohmann compares and
/// prints by recursion: a deep file must not reach it).
nlohmann::ordered_json parse_bounded_json(const std::string& text, const std::string& name) {
  const nlohmann::ordered_json::parser_callback_t depth_limit =
      [&](int depth, nlohmann::ordered_json::parse_event_t, nlohmann::ordered_json&) {
        if (depth > static_cast<int>(kMaxJsonDepth)) {
          throw ScenarioError("merge", name + ": nested deeper than " + std::to_string(kMaxJsonDepth) +
                                           " levels: not a sweep result");
        }
        return true;
      };
  try {
    return nlohmann::ordered_json::parse(text, depth_limit);
  } catch (const nlohmann::json::exception& e) {
    throw ScenarioError("merge", name + ": not valid JSON: " + e.what());
  }
}

std::string fault_name(firmware::FaultReason r) { return firmware::to_string(r); }

bool arm_from_name(std::string_view name, firmware::ArmResult& a) {
  for (unsigned i = 0; i < 256U; ++i) {
    const auto candidate = static_cast<firmware::ArmResult>(i);
    const std::string_view text = firmware::to_string(candidate);
    if (text == "unknown") continue;
    if (text == name) {
      a = candidate;
      return true;
    }
  }
  return false;
}

bool fault_from_name(std::string_view name, firmware::FaultReason& r) {
  for (unsigned i = 0; i < 256U; ++i) {
    const auto candidate = static_cast<firmware::FaultReason>(i);
    const std::string_view text = firmware::to_string(candidate);
    if (text == "unknown") continue;
    if (text == name) {
      r = candidate;
      return true;
    }
  }
  return false;
}

}  // namespace

const char* axis_variable_name(std::size_t state_index) {
  return state_index < 4 ? kVariableNames[state_index] : "unknown";
}

std::string axis_column(std::size_t state_index) {
  return state_index < 4 ? kColumnNames[state_index] : "unknown";
}

Axis parse_axis(std::string_view text, const std::string& option) {
  const std::string example = " (write VARIABLE:MIN:MAX:COUNT, e.g. theta1:-0.9:0.9:91; VARIABLE is "
                              "theta1, theta1dot, theta2 or theta2dot)";
  const auto parts = split(text, ':');
  if (parts.size() != 4) {
    throw ScenarioError(option, quote_input(text) + " has " + std::to_string(parts.size()) +
                                    " fields, not 4" + example);
  }
  Axis a{};
  bool found = false;
  for (std::size_t i = 0; i < 4; ++i) {
    if (parts[0] == kVariableNames[i]) {
      a.state_index = i;
      found = true;
    }
  }
  if (!found) throw ScenarioError(option, "unknown variable " + quote_input(parts[0]) + example);
  if (!parse_double(parts[1], a.min)) {
    throw ScenarioError(option, "MIN " + quote_input(parts[1]) + " is not a finite number" + example);
  }
  if (!parse_double(parts[2], a.max)) {
    throw ScenarioError(option, "MAX " + quote_input(parts[2]) + " is not a finite number" + example);
  }
  if (!parse_unsigned(parts[3], a.count) || a.count < 1 || a.count > kMaxAxisCount) {
    throw ScenarioError(option, "COUNT " + quote_input(parts[3]) + " must be an integer in 1.." +
                                    std::to_string(kMaxAxisCount));
  }
  if (a.count > 1 && !(a.max > a.min)) {
    throw ScenarioError(option, "MAX (" + num(a.max) + ") must be above MIN (" + num(a.min) + ") when COUNT > 1");
  }
  return a;
}

double axis_value(const Axis& a, std::size_t i) {
  if (a.count <= 1) return a.min;
  if (i + 1 == a.count) return a.max;  // exactly, not min + (max - min) * 1
  return a.min + (a.max - a.min) * static_cast<double>(i) / static_cast<double>(a.count - 1);
}

Shard parse_shard(std::string_view text, const std::string& option) {
  const auto parts = split(text, '/');
  Shard s{};
  if (parts.size() != 2 || !parse_unsigned(parts[0], s.index) || !parse_unsigned(parts[1], s.count)) {
    throw ScenarioError(option, quote_input(text) + " is not I/N (e.g. 0/8: the first of 8 shards)");
  }
  if (s.count < 1) throw ScenarioError(option, "N must be at least 1 (got " + quote_input(text) + ")");
  if (s.index >= s.count) {
    throw ScenarioError(option, "I must be in 0..N-1 (got " + quote_input(text) + "; shards count from 0)");
  }
  return s;
}

void validate(const SweepSpec& spec) {
  const SweepGrid& g = spec.grid;
  if (g.x.state_index == g.y.state_index) {
    throw ScenarioError("--y", std::string("sweeps the same variable as --x (") +
                                   axis_variable_name(g.x.state_index) + "); choose two different ones");
  }
  const std::pair<const char*, const Axis*> axes[] = {{"--x", &g.x}, {"--y", &g.y}};
  for (const auto& [option, a] : axes) {
    if (a->state_index == model::kTheta1 &&
        !(std::fabs(a->min) < std::numbers::pi / 2.0 && std::fabs(a->max) < std::numbers::pi / 2.0)) {
      throw ScenarioError(option, "theta1 must stay within the domain (24) of the law, |theta1| < pi/2 = "
                                  "1.5708 rad (got " + num(a->min) + ".." + num(a->max) + ")");
    }
    // Every point of the axis lies between MIN and MAX: both within the
    // initial.* key's range, so no run can fail on its start mid-sweep.
    check_initial_value(a->state_index, a->min, std::string(option) + " MIN");
    check_initial_value(a->state_index, a->max, std::string(option) + " MAX");
    if (a->count < 1 || a->count > kMaxAxisCount) {
      throw ScenarioError(option, "COUNT must be in 1.." + std::to_string(kMaxAxisCount));
    }
  }
  if (g.x.count * g.y.count > kMaxGridPoints) {
    throw ScenarioError("--y", "the grid has " + std::to_string(g.x.count * g.y.count) +
                                   " points; at most " + std::to_string(kMaxGridPoints) +
                                   " (split a larger study into several sweeps)");
  }
}

std::size_t grid_size(const SweepGrid& grid) { return grid.x.count * grid.y.count; }

void validate(const Shard& shard, const SweepGrid& grid, const std::string& option) {
  const std::size_t points = grid_size(grid);
  if (shard.count < 1 || shard.count > points) {
    throw ScenarioError(option, "N = " + std::to_string(shard.count) + " shards of a grid of " +
                                    std::to_string(points) + " points: N must be in 1.." + std::to_string(points) +
                                    " (each shard holds at least one point)");
  }
  if (shard.index >= shard.count) {
    throw ScenarioError(option, "I = " + std::to_string(shard.index) + " must be in 0..N-1 = 0.." +
                                    std::to_string(shard.count - 1));
  }
}

std::vector<std::size_t> shard_indices(std::size_t grid_points, const Shard& shard) {
  if (shard.count < 1) throw std::logic_error("shard_indices: a shard count of 0");
  std::vector<std::size_t> out;
  out.reserve(grid_points / shard.count + 1);
  for (std::size_t i = shard.index; i < grid_points; i += shard.count) out.push_back(i);
  return out;
}

Scenario point_scenario(const SweepSpec& spec, std::size_t index) {
  const SweepGrid& g = spec.grid;
  Scenario s = spec.base;
  s.initial[g.x.state_index] = axis_value(g.x, index % g.x.count);
  s.initial[g.y.state_index] = axis_value(g.y, index / g.x.count);
  s.sensors.seed = run_seed(g.seed, index);
  s.plots = false;
  return s;
}

std::vector<SweepPoint> run_sweep(const SweepSpec& spec, const Shard& shard, unsigned threads,
                                  const ProgressFn& progress, unsigned* workers_used) {
  const SweepGrid& g = spec.grid;
  const std::vector<std::size_t> indices = shard_indices(grid_size(g), shard);
  std::vector<SweepPoint> points(indices.size());
  const unsigned workers = run_parallel(
      indices.size(), threads,
      [&](std::size_t slot) {
        const std::size_t index = indices[slot];
        const Scenario s = point_scenario(spec, index);
        SweepPoint& p = points[slot];  // this slot belongs to this job alone
        p.index = index;
        p.ix = index % g.x.count;
        p.iy = index / g.x.count;
        p.x_value = s.initial[g.x.state_index];
        p.y_value = s.initial[g.y.state_index];
        p.seed = s.sensors.seed;
        try {
          p.result = run_and_classify(s);
        } catch (const std::exception& e) {
          throw std::runtime_error("grid point " + std::to_string(index) + " (" +
                                   axis_variable_name(g.x.state_index) + " = " + num(p.x_value) + ", " +
                                   axis_variable_name(g.y.state_index) + " = " + num(p.y_value) +
                                   "): " + e.what());
        }
      },
      progress);
  if (workers_used != nullptr) *workers_used = workers;
  return points;
}

// ---------------------------------------------------------------------------
// CSV

std::uint64_t fnv1a64(std::string_view bytes, std::uint64_t hash) {
  for (const char c : bytes) {
    hash ^= static_cast<unsigned char>(c);
    hash *= 0x100000001b3ULL;
  }
  return hash;
}

std::string sweep_csv_header(const SweepGrid& grid) {
  return "index,ix,iy," + axis_column(grid.x.state_index) + "," + axis_column(grid.y.state_index) +
         ",outcome,outcome_code,time_s,fault,arm,peak_abs_law_V,peak_abs_theta1_rad,min_N_N,ticks,seed";
}

std::uint64_t write_sweep_csv(std::ostream& os, const SweepGrid& grid, const std::vector<SweepPoint>& points) {
  std::string line = sweep_csv_header(grid) + '\n';
  std::uint64_t hash = fnv1a64(line);
  os << line;
  for (const SweepPoint& p : points) {
    const RunOutcome& r = p.result;
    line.clear();
    line += std::to_string(p.index) + ',' + std::to_string(p.ix) + ',' + std::to_string(p.iy) + ',';
    line += shortest(p.x_value) + ',' + shortest(p.y_value) + ',';
    line += std::string(to_string(r.outcome)) + ',' + std::to_string(static_cast<unsigned>(r.outcome)) + ',';
    line += shortest(r.time_s) + ',' + fault_name(r.fault) + ',' + firmware::to_string(r.arm) + ',';
    line += shortest(r.peak_abs_law_v) + ',' + shortest(r.peak_abs_theta1_rad) + ',' +
            shortest(r.min_normal_force_n) + ',';
    line += std::to_string(r.ticks) + ',' + std::to_string(p.seed) + '\n';
    hash = fnv1a64(line, hash);
    os << line;
  }
  return hash;
}

std::vector<SweepPoint> read_sweep_csv(std::istream& is, const SweepSpec& spec,
                                       const std::vector<std::size_t>& expected, const std::string& name,
                                       std::uint64_t* checksum) {
  const SweepGrid& grid = spec.grid;
  const Scenario& base = spec.base;
  const double T = tick_period_s(firmware::default_loop_config().board);
  const auto max_ticks = static_cast<std::uint64_t>(std::llround(base.duration_s / T)) + 1U;
  const double max_time_s = base.duration_s + 2.0 * T;  // the last tick may be jittered past the end
  std::uint64_t hash = kFnvOffset;
  std::vector<SweepPoint> points;
  points.reserve(expected.size());
  std::size_t line_no = 0;
  std::string line;
  std::array<char, kMaxCsvLine + 2> buf{};
  const auto bad = [&](const std::string& what) {
    return ScenarioError("merge", name + ":" + std::to_string(line_no) + ": " + what);
  };
  // One line, with its '\n' (a file cut inside its last line has none).
  const auto next_line = [&]() -> bool {
    is.getline(buf.data(), static_cast<std::streamsize>(buf.size()));
    if (is.gcount() == 0 && is.eof()) return false;
    ++line_no;
    if (is.fail() && !is.eof()) throw bad("a line longer than " + std::to_string(kMaxCsvLine) + " bytes");
    if (is.eof()) throw bad("the file ends inside this line (cut short?)");
    line.assign(buf.data(), static_cast<std::size_t>(is.gcount()) - 1U);
    hash = fnv1a64(line, hash);
    hash = fnv1a64("\n", hash);
    return true;
  };
  if (!next_line()) throw bad("an empty file");
  if (line != sweep_csv_header(grid)) throw bad("the header does not match the grid of sweep.json");
  while (next_line()) {
    if (points.size() == expected.size()) throw bad("more rows than the shard has points");
    const auto f = split(line, ',');
    if (f.size() != 15) throw bad("expected 15 fields, got " + std::to_string(f.size()));
    SweepPoint p{};
    RunOutcome& r = p.result;
    unsigned code = 0;
    const bool ok = parse_unsigned(f[0], p.index) && parse_unsigned(f[1], p.ix) && parse_unsigned(f[2], p.iy) &&
                    parse_double(f[3], p.x_value) && parse_double(f[4], p.y_value) &&
                    outcome_from_string(f[5], r.outcome) && parse_unsigned(f[6], code) &&
                    parse_double(f[7], r.time_s) && fault_from_name(f[8], r.fault) && arm_from_name(f[9], r.arm) &&
                    parse_double(f[10], r.peak_abs_law_v) && parse_double(f[11], r.peak_abs_theta1_rad) &&
                    parse_double(f[12], r.min_normal_force_n) && parse_unsigned(f[13], r.ticks) &&
                    parse_unsigned(f[14], p.seed);
    if (!ok) throw bad("a field is not of its column's type");
    // The grid and the seed rule: each row is the point its index says.
    if (p.index != expected[points.size()]) {
      throw bad("point " + std::to_string(p.index) + " where the shard's next point is " +
                std::to_string(expected[points.size()]));
    }
    if (p.ix != p.index % grid.x.count || p.iy != p.index / grid.x.count) {
      throw bad("ix and iy do not fit index " + std::to_string(p.index));
    }
    if (!(p.x_value == axis_value(grid.x, p.ix)) || !(p.y_value == axis_value(grid.y, p.iy))) {
      throw bad("the initial values are not the grid's at (" + std::to_string(p.ix) + ", " + std::to_string(p.iy) +
                ")");
    }
    if (p.seed != run_seed(grid.seed, p.index)) throw bad("the seed is not the sweep's seed rule for this point");
    // The columns' rules (batch.hpp's classes).
    if (code != static_cast<unsigned>(r.outcome)) throw bad("outcome_code does not match outcome");
    if (!(r.time_s >= 0.0 && r.time_s <= max_time_s)) throw bad("time_s is outside the run");
    if (!(r.peak_abs_law_v >= 0.0) || !(r.peak_abs_theta1_rad >= 0.0)) throw bad("a peak is negative");
    const double theta1_0 = grid.x.state_index == model::kTheta1   ? p.x_value
                            : grid.y.state_index == model::kTheta1 ? p.y_value
                                                                   : base.initial[model::kTheta1];
    if (r.peak_abs_theta1_rad < std::fabs(theta1_0)) {
      throw bad("peak_abs_theta1_rad is below |theta1(0)|");
    }
    if (r.ticks > max_ticks) throw bad("more ticks than the run has");
    if ((r.outcome == Outcome::kFault) != (r.fault != firmware::FaultReason::kNone)) {
      throw bad("fault does not match outcome");
    }
    const bool firmware = base.mode == Mode::kFirmware;
    if (r.ticks == 0) {
      // N <= 0 at t = 0: no run (run_and_classify).
      if (r.outcome != Outcome::kBallLeft || r.time_s != 0.0 || r.arm != firmware::ArmResult::kNone) {
        throw bad("a row without ticks must be ball_left at 0 s");
      }
    } else if (firmware) {
      const bool refused = r.arm != firmware::ArmResult::kArmed && r.arm != firmware::ArmResult::kNone;
      if ((r.outcome == Outcome::kNotArmed) != refused || r.arm == firmware::ArmResult::kNone) {
        throw bad("arm does not match outcome");
      }
    } else if (r.arm != firmware::ArmResult::kNone || r.outcome == Outcome::kNotArmed ||
               r.outcome == Outcome::kFault) {
      throw bad(std::string("arm or outcome is not one of ") + to_string(base.mode) + " mode");
    }
    points.push_back(p);
  }
  if (points.size() != expected.size()) {
    throw bad("the file holds " + std::to_string(points.size()) + " of the shard's " +
              std::to_string(expected.size()) + " points");
  }
  if (checksum != nullptr) *checksum = hash;
  return points;
}

// ---------------------------------------------------------------------------
// JSON, counts, plot

nlohmann::ordered_json sweep_spec_json(const SweepSpec& spec) {
  nlohmann::ordered_json j;
  j["grid"] = {{"x", axis_json(spec.grid.x)}, {"y", axis_json(spec.grid.y)}};
  j["seed"] = spec.grid.seed;
  j["scenario"] = scenario_json(spec.base);
  return j;
}

SweepSpec sweep_spec_from_json(const nlohmann::ordered_json& j, const std::string& where) {
  const auto bad = [&](const std::string& what) { return ScenarioError("merge", where + ": " + what); };
  if (!j.is_object() || !j.contains("grid") || !j.contains("seed") || !j.contains("scenario") ||
      !j.at("grid").is_object()) {
    throw bad("not a sweep's spec (grid, seed, scenario)");
  }
  SweepSpec spec;
  spec.grid.x = axis_from_json(j.at("grid").value("x", nlohmann::ordered_json()), where + ": grid.x");
  spec.grid.y = axis_from_json(j.at("grid").value("y", nlohmann::ordered_json()), where + ": grid.y");
  if (!json_count(j.at("seed"), spec.grid.seed)) throw bad("seed must be an integer >= 0");
  try {
    // Every key through the scenario parser's own setters and validate().
    spec.base = scenario_from_json(j.at("scenario"));
    validate(spec);
  } catch (const ScenarioError& e) {
    throw bad(std::string("spec.") + (e.key().rfind("--", 0) == 0 ? "grid" : "scenario") + ": " + e.what());
  }
  // And nothing else: the spec must be exactly what this build writes for it.
  const nlohmann::json canonical(sweep_spec_json(spec));
  const nlohmann::json given(j);
  if (canonical != given) {  // (the order of keys does not matter)
    const nlohmann::json diff = nlohmann::json::diff(given, canonical);
    const std::string path = diff.empty() ? std::string("?") : diff.front().value("path", std::string("?"));
    throw bad("spec" + printable_line(path, 80) + " is not what ballwheel-sim writes for this sweep");
  }
  return spec;
}

std::vector<std::size_t> outcome_counts(const std::vector<SweepPoint>& points) {
  std::vector<std::size_t> counts(kOutcomeCount, 0);
  for (const SweepPoint& p : points) ++counts[static_cast<std::size_t>(p.result.outcome)];
  return counts;
}

std::string sweep_gnuplot_script(const SweepSpec& spec) {
  // Every text here is this file's own or from a fixed vocabulary (the mode's
  // and the law's names), every number a validated double: nothing of a file
  // read from elsewhere (a shard's sweep.json) reaches gnuplot as text.
  const SweepGrid& g = spec.grid;
  const char* mode = to_string(spec.base.mode);
  const double duration_s = spec.base.duration_s;
  const double law_index = spec.base.loop.law;
  std::string law = law_index >= 0.0 && law_index < static_cast<double>(std::size(firmware::kLawNames))
                        ? firmware::kLawNames[static_cast<std::size_t>(law_index)]
                        : "?";
  std::replace(law.begin(), law.end(), '_', ' ');  // gnuplot's enhanced text would read '_' as a subscript
  auto label = [](std::size_t state_index) {
    const char* labels[] = {"theta_1(0) (rad)", "dtheta_1/dt(0) (rad/s)", "theta_2(0) (rad)",
                            "dtheta_2/dt(0) (rad/s)"};
    return std::string(labels[state_index]);
  };
  // Half a cell beyond the outer points, so that the image's cells are whole.
  auto range = [](const Axis& a) {
    const double half = a.count > 1 ? 0.5 * (a.max - a.min) / static_cast<double>(a.count - 1)
                                    : std::max(0.05 * std::fabs(a.min), 0.01);
    return "[" + shortest(a.min - half) + ":" + shortest(a.max + half) + "]";
  };
  std::ostringstream gp;
  gp << "# Written by ballwheel-sim sweep; run `gnuplot sweep.gp` in this directory to redraw.\n"
     << "set terminal pngcairo size 1000,760 enhanced font 'Sans,11'\n"
     << "set output 'sweep.png'\n"
     << "set datafile separator ','\n"
     << "set datafile columnheaders\n"
     << "set title '" << grid_size(g) << " runs, " << mode << " mode, " << num(duration_s)
     << " s each, law " << law << ": what became of the ball'\n"
     << "set xlabel '" << label(g.x.state_index) << "'\n"
     << "set ylabel '" << label(g.y.state_index) << "'\n"
     << "set xrange " << range(g.x) << "\n"
     << "set yrange " << range(g.y) << "\n"
     << "set cbrange [-0.5:5.5]\n"
     << "set palette maxcolors 6\n"
     << "set palette defined (0 '#2ca02c', 1 '#a6d854', 2 '#d62728', 3 '#ff7f0e', 4 '#8c8c8c', 5 '#9467bd')\n"
     << "set cbtics (\"settled\" 0, \"settled after\\nsaturating\" 1, \"ball left\\nthe wheel\" 2, "
        "\"loop fault\" 3, \"not settled\\nin time\" 4, \"loop did\\nnot arm\" 5)\n"
     << "set rmargin at screen 0.80\n"
     << "set colorbox user origin screen 0.82, graph 0 size screen 0.025, graph 1\n"
     << "set key outside bottom center horizontal\n";
  // The paper's thresholds, on whichever axis is theta1(0).
  struct Line {
    double value;
    const char* what;
    const char* dash;
  };
  const Line lines[] = {{0.2617, "0.2617 rad (15 deg): limit found in the experiment", "3"},
                        {0.7505, "0.7505 rad: the voltage saturates (paper, simulation)", "2"},
                        {0.8, "0.8 rad: the ball leaves the wheel (paper, Fig. 10)", "1"}};
  std::string key_entries;
  const Axis* theta1_axis = g.x.state_index == model::kTheta1 ? &g.x : g.y.state_index == model::kTheta1 ? &g.y : nullptr;
  if (theta1_axis != nullptr) {
    const bool on_x = theta1_axis == &g.x;
    for (const Line& l : lines) {
      bool drawn = false;
      for (const double v : {-l.value, l.value}) {
        if (v < theta1_axis->min || v > theta1_axis->max) continue;
        drawn = true;
        const std::string at = shortest(v);
        if (on_x) {
          gp << "set arrow from " << at << ", graph 0 to " << at << ", graph 1 nohead front lw 2 dt " << l.dash
             << " lc rgb 'black'\n";
        } else {
          gp << "set arrow from graph 0, first " << at << " to graph 1, first " << at
             << " nohead front lw 2 dt " << l.dash << " lc rgb 'black'\n";
        }
      }
      if (drawn) {
        key_entries += ", NaN with lines lw 2 dt " + std::string(l.dash) + " lc rgb 'black' title '" + l.what + "'";
      }
    }
  }
  const int xc = 4;
  const int yc = 5;
  const int cc = 7;
  if (g.x.count > 1 && g.y.count > 1) {
    gp << "plot 'sweep.csv' using " << xc << ":" << yc << ":" << cc << " with image notitle" << key_entries << "\n";
  } else {
    gp << "plot 'sweep.csv' using " << xc << ":" << yc << ":" << cc
       << " with points pt 5 ps 2 lc palette notitle" << key_entries << "\n";
  }
  return gp.str();
}

// ---------------------------------------------------------------------------
// Directories

void write_sweep_directory(ResultDirectory& out, const SweepSpec& spec, const std::vector<SweepPoint>& points,
                           const SweepRunInfo& info, bool plots, std::ostream* log) {
  std::uint64_t checksum = 0;
  out.write_file("sweep.csv", [&](std::ostream& os) { checksum = write_sweep_csv(os, spec.grid, points); });
  const std::vector<std::size_t> counts = outcome_counts(points);
  nlohmann::ordered_json j;
  j["kind"] = "ballwheel-sim sweep";
  j["spec"] = sweep_spec_json(spec);
  j["shard"] = {{"index", info.shard.index}, {"count", info.shard.count}};
  j["points"] = points.size();
  nlohmann::ordered_json c;
  for (std::size_t i = 0; i < kOutcomeCount; ++i) c[to_string(static_cast<Outcome>(i))] = counts[i];
  j["counts"] = c;
  const std::size_t settled = counts[0] + counts[1];
  j["fraction_settled"] = points.empty() ? 0.0 : static_cast<double>(settled) / static_cast<double>(points.size());
  if (info.threads > 0U) {
    j["threads"] = info.threads;
    j["wall_s"] = info.wall_s;
    j["runs_per_s"] = info.wall_s > 0.0 ? static_cast<double>(points.size()) / info.wall_s : 0.0;
  } else {
    j["threads"] = nullptr;
    j["wall_s"] = nullptr;
    j["runs_per_s"] = nullptr;
  }
  j["merged_from"] = info.merged_from;
  std::array<char, 17> hex{};
  std::snprintf(hex.data(), hex.size(), "%016llx", static_cast<unsigned long long>(checksum));
  j["csv_fnv1a64"] = hex.data();
  out.write_file("sweep.json", j.dump(2) + "\n");
  if (plots) {
    out.write_file("sweep.gp", sweep_gnuplot_script(spec));
    (void)out.plot("sweep.gp", {"sweep.png"}, log);
  }
  out.commit();
}

void write_sweep_directory(const std::string& dir, const SweepSpec& spec, const std::vector<SweepPoint>& points,
                           const SweepRunInfo& info, bool plots, std::ostream* log) {
  ResultDirectory out(dir, sweep_result_kind(), log);
  write_sweep_directory(out, spec, points, info, plots, log);
}

namespace {

/// One shard's sweep.json, checked field by field; its points follow from the CSV.
struct ShardFile {
  Shard shard;
  SweepSpec spec;
  nlohmann::ordered_json spec_json;
  std::uint64_t points = 0;
  std::uint64_t checksum = 0;
};

ShardFile read_shard_json(const std::string& dir) {
  const std::string name = (fs::path(dir) / "sweep.json").string();
  std::string text;
  try {
    text = read_input_file(name, kMaxSweepJsonBytes, "shard's sweep.json");
  } catch (const ScenarioError& e) {
    throw ScenarioError("merge", std::string(e.what()) + " (not a sweep result?)");
  }
  const nlohmann::ordered_json j = parse_bounded_json(text, name);
  const auto bad = [&](const std::string& what) { return ScenarioError("merge", name + ": " + what); };
  if (!j.is_object() || json_string(j, "kind") != "ballwheel-sim sweep") {
    throw bad("not a sweep result (kind is not \"ballwheel-sim sweep\")");
  }
  ShardFile f;
  const auto shard = j.find("shard");
  std::uint64_t index = 0;
  std::uint64_t count = 0;
  if (shard == j.end() || !shard->is_object() || !json_count(shard->value("index", nlohmann::ordered_json()), index) ||
      !json_count(shard->value("count", nlohmann::ordered_json()), count)) {
    throw bad("shard.index and shard.count must be integers >= 0");
  }
  if (!j.contains("spec")) throw bad("no spec");
  f.spec = sweep_spec_from_json(j.at("spec"), name);
  f.spec_json = sweep_spec_json(f.spec);  // canonical: shards compare by it
  f.shard.index = static_cast<std::size_t>(index);
  f.shard.count = static_cast<std::size_t>(count);
  try {
    validate(f.shard, f.spec.grid, "shard");  // 1 <= N <= grid points, I < N: before any arithmetic on N
  } catch (const ScenarioError& e) {
    throw bad(e.what());
  }
  if (!json_count(j.value("points", nlohmann::ordered_json()), f.points)) throw bad("points must be an integer >= 0");
  const std::string hex = json_string(j, "csv_fnv1a64");
  const auto [ptr, ec] = std::from_chars(hex.data(), hex.data() + hex.size(), f.checksum, 16);
  if (hex.size() != 16 || ec != std::errc() || ptr != hex.data() + hex.size()) {
    throw bad("csv_fnv1a64 must be 16 hex digits (a shard of an older ballwheel-sim? run it again)");
  }
  return f;
}

}  // namespace

MergedSweep merge_sweeps(const std::vector<std::string>& shard_dirs) {
  if (shard_dirs.empty()) throw ScenarioError("merge", "give the shard directories to merge");
  MergedSweep m;
  nlohmann::ordered_json spec_json;
  std::size_t shard_count = 0;
  std::vector<bool> seen;
  for (std::size_t k = 0; k < shard_dirs.size(); ++k) {
    const std::string& dir = shard_dirs[k];
    const ShardFile f = read_shard_json(dir);
    if (k == 0) {
      m.spec = f.spec;
      spec_json = f.spec_json;
      shard_count = f.shard.count;
      seen.assign(shard_count, false);
      // More directories than shards: some are given twice or belong elsewhere (found below).
    } else {
      if (f.spec_json != spec_json) {
        throw ScenarioError("merge", quote_input(dir, 200) + " is a shard of another sweep (grid, seed or scenario " +
                                         "differ from " + quote_input(shard_dirs.front(), 200) + ")");
      }
      if (f.shard.count != shard_count) {
        throw ScenarioError("merge", quote_input(dir, 200) + " is shard " + std::to_string(f.shard.index) + "/" +
                                         std::to_string(f.shard.count) + ", the others are of " +
                                         std::to_string(shard_count));
      }
    }
    if (seen[f.shard.index]) {
      throw ScenarioError("merge", "shard " + std::to_string(f.shard.index) + "/" + std::to_string(f.shard.count) +
                                       " is given twice (" + quote_input(dir, 200) + ")");
    }
    seen[f.shard.index] = true;
    const std::vector<std::size_t> expected = shard_indices(grid_size(m.spec.grid), f.shard);
    const std::string csv_name = (fs::path(dir) / "sweep.csv").string();
    std::ifstream cf(csv_name, std::ios::binary);
    if (!cf) throw ScenarioError("merge", quote_input(csv_name, 200) + ": cannot read it");
    std::uint64_t checksum = 0;
    std::vector<SweepPoint> pts = read_sweep_csv(cf, m.spec, expected, csv_name, &checksum);
    if (f.points != pts.size()) {
      throw ScenarioError("merge", quote_input(dir, 200) + ": sweep.json says " + std::to_string(f.points) +
                                       " points, sweep.csv holds " + std::to_string(pts.size()));
    }
    if (checksum != f.checksum) {
      throw ScenarioError("merge", quote_input(csv_name, 200) + ": its checksum is not sweep.json's csv_fnv1a64: " +
                                       "the file was changed or damaged after the sweep wrote it");
    }
    m.points.insert(m.points.end(), pts.begin(), pts.end());
  }
  std::vector<std::size_t> missing;
  std::size_t missing_count = 0;
  for (std::size_t i = 0; i < shard_count; ++i) {
    if (seen[i]) continue;
    ++missing_count;
    if (missing.size() < kMaxListed) missing.push_back(i);
  }
  if (missing_count > 0) {
    std::string listed;
    for (const std::size_t i : missing) listed += (listed.empty() ? "" : ", ") + std::to_string(i);
    if (missing_count > missing.size()) listed += " and " + std::to_string(missing_count - missing.size()) + " more";
    const bool one = missing_count == 1;
    throw ScenarioError("merge", std::string(one ? "shard " : "shards ") + listed + " of " +
                                     std::to_string(shard_count) + (one ? " is missing" : " are missing"));
  }
  std::sort(m.points.begin(), m.points.end(),
            [](const SweepPoint& a, const SweepPoint& b) { return a.index < b.index; });
  return m;
}

}  // namespace ballwheel::sim
