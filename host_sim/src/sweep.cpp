#include "ballwheel/sim/sweep.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <istream>
#include <numbers>
#include <ostream>
#include <set>
#include <sstream>

#include "ballwheel/model/plant.hpp"
#include "ballwheel/sim/output.hpp"
#include "result_dir.hpp"

namespace ballwheel::sim {

namespace fs = std::filesystem;

namespace {

constexpr std::size_t kMaxAxisCount = 100000;
constexpr std::size_t kMaxGridPoints = 10000000;

const char* const kVariableNames[] = {"theta1", "theta1dot", "theta2", "theta2dot"};
const char* const kColumnNames[] = {"theta1_rad", "theta1dot_rad_s", "theta2_rad", "theta2dot_rad_s"};

const detail::ResultKind& sweep_kind() {
  static const detail::ResultKind kind{"sweep", "sweep.json", {"sweep.csv", "sweep.json", "sweep.gp", "sweep.png"}};
  return kind;
}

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

Axis axis_from_json(const nlohmann::ordered_json& j, const std::string& which) {
  try {
    Axis a{};
    const std::string v = j.at("variable").get<std::string>();
    bool found = false;
    for (std::size_t i = 0; i < 4; ++i) {
      if (v == kVariableNames[i]) {
        a.state_index = i;
        found = true;
      }
    }
    if (!found) throw ScenarioError("merge", "sweep.json: grid." + which + ".variable '" + v + "' is unknown");
    a.min = j.at("min").get<double>();
    a.max = j.at("max").get<double>();
    a.count = j.at("count").get<std::size_t>();
    if (a.count < 1) throw ScenarioError("merge", "sweep.json: grid." + which + ".count must be >= 1");
    return a;
  } catch (const nlohmann::json::exception& e) {
    throw ScenarioError("merge", "sweep.json: grid." + which + ": " + e.what());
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
    throw ScenarioError(option, "'" + std::string(text) + "' has " + std::to_string(parts.size()) +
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
  if (!found) throw ScenarioError(option, "unknown variable '" + std::string(parts[0]) + "'" + example);
  if (!parse_double(parts[1], a.min)) {
    throw ScenarioError(option, "MIN '" + std::string(parts[1]) + "' is not a finite number" + example);
  }
  if (!parse_double(parts[2], a.max)) {
    throw ScenarioError(option, "MAX '" + std::string(parts[2]) + "' is not a finite number" + example);
  }
  if (!parse_unsigned(parts[3], a.count) || a.count < 1 || a.count > kMaxAxisCount) {
    throw ScenarioError(option, "COUNT '" + std::string(parts[3]) + "' must be an integer in 1.." +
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
    throw ScenarioError(option, "'" + std::string(text) + "' is not I/N (e.g. 0/8: the first of 8 shards)");
  }
  if (s.count < 1) throw ScenarioError(option, "N must be at least 1 (got " + std::string(text) + ")");
  if (s.index >= s.count) {
    throw ScenarioError(option, "I must be in 0..N-1 (got " + std::string(text) + "; shards count from 0)");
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
  }
  if (g.x.count * g.y.count > kMaxGridPoints) {
    throw ScenarioError("--y", "the grid has " + std::to_string(g.x.count * g.y.count) +
                                   " points; at most " + std::to_string(kMaxGridPoints) +
                                   " (split a larger study into several sweeps)");
  }
}

std::size_t grid_size(const SweepGrid& grid) { return grid.x.count * grid.y.count; }

std::vector<std::size_t> shard_indices(std::size_t grid_points, const Shard& shard) {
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
                                  const ProgressFn& progress) {
  const SweepGrid& g = spec.grid;
  const std::vector<std::size_t> indices = shard_indices(grid_size(g), shard);
  std::vector<SweepPoint> points(indices.size());
  run_parallel(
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
  return points;
}

// ---------------------------------------------------------------------------
// CSV

std::string sweep_csv_header(const SweepGrid& grid) {
  return "index,ix,iy," + axis_column(grid.x.state_index) + "," + axis_column(grid.y.state_index) +
         ",outcome,outcome_code,time_s,fault,arm,peak_abs_law_V,peak_abs_theta1_rad,min_N_N,ticks,seed";
}

void write_sweep_csv(std::ostream& os, const SweepGrid& grid, const std::vector<SweepPoint>& points) {
  using detail::shortest;
  os << sweep_csv_header(grid) << '\n';
  std::string line;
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
    os << line;
  }
}

std::vector<SweepPoint> read_sweep_csv(std::istream& is, const SweepGrid& grid, const std::string& name) {
  std::string line;
  if (!std::getline(is, line)) throw std::runtime_error(name + ": empty file");
  if (line != sweep_csv_header(grid)) {
    throw std::runtime_error(name + ":1: the header does not match the grid of sweep.json");
  }
  std::vector<SweepPoint> points;
  std::size_t line_no = 1;
  while (std::getline(is, line)) {
    ++line_no;
    if (line.empty()) continue;
    const auto f = split(line, ',');
    auto bad = [&](const char* what) {
      return std::runtime_error(name + ":" + std::to_string(line_no) + ": " + what);
    };
    if (f.size() != 15) throw bad("expected 15 fields");
    SweepPoint p{};
    unsigned code = 0;
    bool ok = parse_unsigned(f[0], p.index) && parse_unsigned(f[1], p.ix) && parse_unsigned(f[2], p.iy) &&
              parse_double(f[3], p.x_value) && parse_double(f[4], p.y_value) &&
              outcome_from_string(f[5], p.result.outcome) && parse_unsigned(f[6], code) &&
              code == static_cast<unsigned>(p.result.outcome) && parse_double(f[7], p.result.time_s) &&
              fault_from_name(f[8], p.result.fault) && arm_from_name(f[9], p.result.arm) &&
              parse_double(f[10], p.result.peak_abs_law_v) && parse_double(f[11], p.result.peak_abs_theta1_rad) &&
              parse_double(f[12], p.result.min_normal_force_n) && parse_unsigned(f[13], p.result.ticks) &&
              parse_unsigned(f[14], p.seed);
    if (!ok) throw bad("a field does not parse");
    if (p.index >= grid_size(grid) || p.ix != p.index % grid.x.count || p.iy != p.index / grid.x.count) {
      throw bad("index, ix and iy do not fit the grid of sweep.json");
    }
    points.push_back(p);
  }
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

SweepGrid sweep_grid_from_json(const nlohmann::ordered_json& spec_json) {
  SweepGrid g{};
  try {
    g.x = axis_from_json(spec_json.at("grid").at("x"), "x");
    g.y = axis_from_json(spec_json.at("grid").at("y"), "y");
    g.seed = spec_json.at("seed").get<std::uint64_t>();
  } catch (const nlohmann::json::exception& e) {
    throw ScenarioError("merge", std::string("sweep.json: ") + e.what());
  }
  return g;
}

std::vector<std::size_t> outcome_counts(const std::vector<SweepPoint>& points) {
  std::vector<std::size_t> counts(kOutcomeCount, 0);
  for (const SweepPoint& p : points) ++counts[static_cast<std::size_t>(p.result.outcome)];
  return counts;
}

std::string sweep_gnuplot_script(const nlohmann::ordered_json& spec_json) {
  const SweepGrid g = sweep_grid_from_json(spec_json);
  const auto& run = spec_json.at("scenario").at("run");
  const std::string mode = run.at("mode").get<std::string>();
  const double duration_s = run.at("duration_s").get<double>();
  const auto& controller = spec_json.at("scenario").at("controller");
  std::string law = controller.contains("law") ? controller.at("law").get<std::string>() : "linearizing";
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
    return "[" + detail::shortest(a.min - half) + ":" + detail::shortest(a.max + half) + "]";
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
        const std::string at = detail::shortest(v);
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

void check_sweep_directory(const std::string& dir) { detail::check_result_directory(dir, sweep_kind()); }

void write_sweep_directory(const std::string& dir, const nlohmann::ordered_json& spec_json,
                           const std::vector<SweepPoint>& points, const SweepRunInfo& info, bool plots,
                           std::ostream* log) {
  const SweepGrid g = sweep_grid_from_json(spec_json);
  const std::vector<std::size_t> counts = outcome_counts(points);
  nlohmann::ordered_json j;
  j["kind"] = "ballwheel-sim sweep";
  j["spec"] = spec_json;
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
  detail::write_result_atomically(dir, sweep_kind(), [&](const fs::path& tmp) {
    {
      std::ofstream csv(tmp / "sweep.csv", std::ios::binary);
      write_sweep_csv(csv, g, points);
      csv.close();
      if (!csv) throw std::runtime_error("cannot write " + (tmp / "sweep.csv").string());
    }
    detail::write_text_file(tmp / "sweep.json", j.dump(2) + "\n");
    if (plots) {
      detail::write_text_file(tmp / "sweep.gp", sweep_gnuplot_script(spec_json));
      detail::run_gnuplot_in(tmp, "sweep.gp", log);
    }
  });
}

MergedSweep merge_sweeps(const std::vector<std::string>& shard_dirs) {
  if (shard_dirs.empty()) throw ScenarioError("merge", "give the shard directories to merge");
  MergedSweep m;
  std::size_t shard_count = 0;
  std::set<std::size_t> seen_shards;
  for (const std::string& dir : shard_dirs) {
    const fs::path jp = fs::path(dir) / "sweep.json";
    std::ifstream jf(jp);
    if (!jf) throw ScenarioError("merge", "'" + dir + "' has no sweep.json: not a sweep result");
    nlohmann::ordered_json j;
    try {
      j = nlohmann::ordered_json::parse(jf);
    } catch (const nlohmann::json::exception& e) {
      throw ScenarioError("merge", jp.string() + ": not valid JSON: " + e.what());
    }
    if (!j.contains("spec") || !j.contains("shard")) {
      throw ScenarioError("merge", jp.string() + ": not a sweep result (no spec or shard)");
    }
    Shard s{};
    try {
      s.index = j.at("shard").at("index").get<std::size_t>();
      s.count = j.at("shard").at("count").get<std::size_t>();
    } catch (const nlohmann::json::exception& e) {
      throw ScenarioError("merge", jp.string() + ": shard: " + e.what());
    }
    if (m.points.empty() && seen_shards.empty()) {
      m.spec_json = j.at("spec");
      shard_count = s.count;
    } else {
      if (j.at("spec") != m.spec_json) {
        throw ScenarioError("merge", "'" + dir + "' is a shard of another sweep (grid, seed or scenario differ from '" +
                                         shard_dirs.front() + "')");
      }
      if (s.count != shard_count) {
        throw ScenarioError("merge", "'" + dir + "' is shard " + std::to_string(s.index) + "/" +
                                         std::to_string(s.count) + ", the others are of " + std::to_string(shard_count));
      }
    }
    if (!seen_shards.insert(s.index).second) {
      throw ScenarioError("merge", "shard " + std::to_string(s.index) + "/" + std::to_string(s.count) +
                                       " is given twice ('" + dir + "')");
    }
    const SweepGrid g = sweep_grid_from_json(m.spec_json);
    std::ifstream cf(fs::path(dir) / "sweep.csv", std::ios::binary);
    if (!cf) throw std::runtime_error((fs::path(dir) / "sweep.csv").string() + ": cannot read");
    std::vector<SweepPoint> pts = read_sweep_csv(cf, g, (fs::path(dir) / "sweep.csv").string());
    const std::vector<std::size_t> expected = shard_indices(grid_size(g), s);
    if (pts.size() != expected.size()) {
      throw ScenarioError("merge", "'" + dir + "' holds " + std::to_string(pts.size()) + " points; shard " +
                                       std::to_string(s.index) + "/" + std::to_string(s.count) + " has " +
                                       std::to_string(expected.size()));
    }
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (pts[i].index != expected[i]) {
        throw ScenarioError("merge", "'" + dir + "': point " + std::to_string(pts[i].index) +
                                         " does not belong to shard " + std::to_string(s.index) + "/" +
                                         std::to_string(s.count));
      }
    }
    m.points.insert(m.points.end(), pts.begin(), pts.end());
  }
  if (seen_shards.size() != shard_count) {
    std::string missing;
    for (std::size_t i = 0; i < shard_count; ++i) {
      if (seen_shards.count(i) == 0) missing += (missing.empty() ? "" : ", ") + std::to_string(i);
    }
    const bool one = missing.find(',') == std::string::npos;
    throw ScenarioError("merge", std::string(one ? "shard " : "shards ") + missing + " of " +
                                     std::to_string(shard_count) + (one ? " is missing" : " are missing"));
  }
  std::sort(m.points.begin(), m.points.end(),
            [](const SweepPoint& a, const SweepPoint& b) { return a.index < b.index; });
  return m;
}

}  // namespace ballwheel::sim
