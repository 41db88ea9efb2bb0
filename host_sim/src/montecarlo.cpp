#include "ballwheel/sim/montecarlo.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <ostream>
#include <sstream>

#include "ballwheel/hal/host/seeded_noise.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/result_directory.hpp"

namespace ballwheel::sim {

namespace {

using P = model::PlantParameters<double>;

/// Separates the parameter stream from the sensor-noise and jitter streams of the same run seed.
constexpr std::uint64_t kParameterStream = 0x9A4A3E7E45ULL;
constexpr std::size_t kMaxRuns = 10000000;
constexpr double kTruncation = 3.0;  ///< normal draws beyond 3 sigma are redrawn

std::string num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

double limit(Distribution d) { return d == Distribution::kNormal ? 1.0 / kTruncation : 1.0 / std::sqrt(3.0); }

}  // namespace

const std::array<MismatchParameter, kMismatchParameterCount>& mismatch_parameters() {
  static const std::array<MismatchParameter, kMismatchParameterCount> params{{
      {"wheel_inertia_kg_m2", &P::wheel_inertia_kg_m2},
      {"wheel_radius_m", &P::wheel_radius_m},
      {"ball_mass_kg", &P::ball_mass_kg},
      {"ball_radius_m", &P::ball_radius_m},
      {"armature_resistance_ohm", &P::armature_resistance_ohm},
      {"motor_constant_n_m_per_a", &P::motor_constant_n_m_per_a},
      {"gravity_m_s2", &P::gravity_m_s2},
  }};
  return params;
}

const char* to_string(Distribution d) { return d == Distribution::kNormal ? "normal" : "uniform"; }

void apply_spread(MonteCarloSpec& spec, std::string_view text, const std::string& option) {
  const std::size_t eq = text.find('=');
  const std::string names = "all, wheel_inertia_kg_m2, wheel_radius_m, ball_mass_kg, ball_radius_m, "
                            "armature_resistance_ohm, motor_constant_n_m_per_a, gravity_m_s2";
  if (eq == std::string_view::npos || eq == 0) {
    throw ScenarioError(option, "expected NAME=RELATIVE_STD (e.g. ball_mass_kg=0.05 or all=0.05), got " +
                                    quote_input(text));
  }
  const std::string_view name = text.substr(0, eq);
  std::string_view value = text.substr(eq + 1);
  double s = 0.0;
  const char* end = value.data() + value.size();
  const auto [ptr, ec] = std::from_chars(value.data(), end, s);
  if (value.empty() || ec != std::errc() || ptr != end || !std::isfinite(s) || s < 0.0) {
    throw ScenarioError(option, printable_line(name, 64) + ": the relative standard deviation " + quote_input(value) +
                                    " must be a number >= 0");
  }
  const auto& params = mismatch_parameters();
  if (name == "all") {
    for (std::size_t i = 0; i < kMismatchParameterCount; ++i) {
      if (std::string_view(params[i].name) != "gravity_m_s2") spec.relative_std[i] = s;
    }
    return;
  }
  for (std::size_t i = 0; i < kMismatchParameterCount; ++i) {
    if (name == params[i].name) {
      spec.relative_std[i] = s;
      return;
    }
  }
  throw ScenarioError(option, "unknown parameter " + quote_input(name) + " (one of " + names + ")");
}

Distribution parse_distribution(std::string_view text, const std::string& option) {
  if (text == "normal") return Distribution::kNormal;
  if (text == "uniform") return Distribution::kUniform;
  throw ScenarioError(option, "must be normal or uniform, got " + quote_input(text));
}

void validate(const MonteCarloSpec& spec) {
  if (spec.runs < 1 || spec.runs > kMaxRuns) {
    throw ScenarioError("--runs", "must be in 1.." + std::to_string(kMaxRuns) + " (got " +
                                      std::to_string(spec.runs) + ")");
  }
  bool any = false;
  for (std::size_t i = 0; i < kMismatchParameterCount; ++i) {
    const double s = spec.relative_std[i];
    if (!(s >= 0.0) || !std::isfinite(s)) {
      throw ScenarioError("--spread", std::string(mismatch_parameters()[i].name) + ": must be >= 0");
    }
    if (!(s < limit(spec.distribution))) {
      throw ScenarioError("--spread", std::string(mismatch_parameters()[i].name) + "=" + num(s) +
                                          ": a " + to_string(spec.distribution) +
                                          " draw with this relative standard deviation can reach zero; keep it below " +
                                          num(limit(spec.distribution)));
    }
    any = any || s > 0.0;
    // Every draw must stay a rig the plant.* keys accept (the draws are not
    // validated one by one: a batch does not fail at run 9137).
    const MismatchParameter& mp = mismatch_parameters()[i];
    const double reach = spec.distribution == Distribution::kNormal ? kTruncation * s : std::sqrt(3.0) * s;
    const double p0 = spec.base.plant.*mp.member;
    const double lo = p0 * (1.0 - reach);
    const double hi = p0 * (1.0 + reach);
    for (const ParameterRange& r : plant_parameter_ranges()) {
      if (r.member != mp.member || (lo >= r.min && hi <= r.max)) continue;
      throw ScenarioError("--spread", std::string(mp.name) + "=" + num(s) + ": the draws reach " + num(lo) + ".." +
                                          num(hi) + " " + r.unit + ", outside plant." + r.name + "'s " + num(r.min) +
                                          ".." + num(r.max) + " " + r.unit + " (what a rig can have)");
    }
  }
  if (!any) {
    throw ScenarioError("--spread", "no parameter varies; give e.g. --spread all=0.05 or --spread ball_mass_kg=0.1");
  }
}

model::PlantParameters<double> sample_plant(const MonteCarloSpec& spec, std::size_t index) {
  hal::host::SeededNoise draw(hal::host::splitmix64(run_seed(spec.seed, index) ^ kParameterStream));
  model::PlantParameters<double> p = spec.base.plant;
  const auto& params = mismatch_parameters();
  for (std::size_t i = 0; i < kMismatchParameterCount; ++i) {
    const double s = spec.relative_std[i];
    double factor = 1.0;
    if (spec.distribution == Distribution::kNormal) {
      double z = draw.standard_normal();
      while (std::fabs(z) > kTruncation) z = draw.standard_normal();
      factor = 1.0 + s * z;
    } else {
      factor = 1.0 + std::sqrt(3.0) * s * draw.uniform(-1.0, 1.0);
    }
    // Every parameter consumes its draw, fixed or not: a parameter's draws
    // stay the same when another one's spread changes.
    if (s > 0.0) p.*params[i].member *= factor;
  }
  return p;
}

Scenario run_scenario(const MonteCarloSpec& spec, std::size_t index) {
  Scenario s = spec.base;
  s.plant = sample_plant(spec, index);
  s.sensors.seed = run_seed(spec.seed, index);
  s.plots = false;
  return s;
}

std::vector<MonteCarloRun> run_montecarlo(const MonteCarloSpec& spec, unsigned threads,
                                          const ProgressFn& progress, unsigned* workers_used) {
  std::vector<MonteCarloRun> runs(spec.runs);
  const unsigned workers = run_parallel(
      spec.runs, threads,
      [&](std::size_t i) {
        const Scenario s = run_scenario(spec, i);
        MonteCarloRun& r = runs[i];  // this slot belongs to this job alone
        r.index = i;
        r.seed = s.sensors.seed;
        r.plant = s.plant;
        try {
          r.result = run_and_classify(s);
        } catch (const std::exception& e) {
          throw std::runtime_error("run " + std::to_string(i) + ": " + e.what());
        }
      },
      progress);
  if (workers_used != nullptr) *workers_used = workers;
  return runs;
}

namespace {

std::vector<double> settled_times(const std::vector<MonteCarloRun>& runs) {
  std::vector<double> t;
  for (const MonteCarloRun& r : runs) {
    if (r.result.outcome == Outcome::kSettled || r.result.outcome == Outcome::kSettledAfterSaturating) {
      t.push_back(r.result.time_s);
    }
  }
  std::sort(t.begin(), t.end());
  return t;
}

}  // namespace

SettlingStats settling_stats(const std::vector<MonteCarloRun>& runs) {
  SettlingStats st{};
  st.runs = runs.size();
  for (const MonteCarloRun& r : runs) ++st.counts[static_cast<std::size_t>(r.result.outcome)];
  const std::vector<double> t = settled_times(runs);
  st.settled = t.size();
  if (st.runs > 0) {
    const auto n = static_cast<double>(st.runs);
    const double p = static_cast<double>(st.settled) / n;
    st.fraction_settled = p;
    const double z = 1.959963984540054;
    const double denom = 1.0 + z * z / n;
    const double centre = (p + z * z / (2.0 * n)) / denom;
    const double half = z * std::sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denom;
    st.wilson95_low = std::max(0.0, centre - half);
    st.wilson95_high = std::min(1.0, centre + half);
  }
  if (!t.empty()) {
    st.min_s = t.front();
    st.max_s = t.back();
    double sum = 0.0;
    for (const double v : t) sum += v;
    st.mean_s = sum / static_cast<double>(t.size());
    const std::size_t m = t.size() / 2;
    st.median_s = t.size() % 2 == 1 ? t[m] : 0.5 * (t[m - 1] + t[m]);
    // Nearest rank: the smallest time with at least 95 % of the runs at or below it.
    const auto rank = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(t.size())));
    st.p95_s = t[std::max<std::size_t>(rank, 1) - 1];
  }
  return st;
}

std::vector<HistogramBin> settling_histogram(const std::vector<MonteCarloRun>& runs, std::size_t bins) {
  const std::vector<double> t = settled_times(runs);
  std::vector<HistogramBin> h;
  if (t.empty() || bins == 0) return h;
  double lo = t.front();
  double hi = t.back();
  if (!(hi > lo)) {
    h.push_back({lo - 0.005, lo + 0.005, t.size()});
    return h;
  }
  const double width = (hi - lo) / static_cast<double>(bins);
  for (std::size_t b = 0; b < bins; ++b) {
    h.push_back({lo + width * static_cast<double>(b), b + 1 == bins ? hi : lo + width * static_cast<double>(b + 1), 0});
  }
  for (const double v : t) {
    auto b = static_cast<std::size_t>((v - lo) / width);
    if (b >= bins) b = bins - 1;  // the largest time falls in the last bin
    ++h[b].count;
  }
  return h;
}

void write_montecarlo_csv(std::ostream& os, const std::vector<MonteCarloRun>& runs) {
  os << "index,seed";
  for (const MismatchParameter& p : mismatch_parameters()) os << ",plant." << p.name;
  os << ",outcome,outcome_code,time_s,fault,arm,peak_abs_law_V,peak_abs_theta1_rad,min_N_N,ticks\n";
  std::string line;
  for (const MonteCarloRun& r : runs) {
    line = std::to_string(r.index) + ',' + std::to_string(r.seed);
    for (const MismatchParameter& p : mismatch_parameters()) line += ',' + shortest(r.plant.*p.member);
    const RunOutcome& o = r.result;
    line += ',' + std::string(to_string(o.outcome)) + ',' + std::to_string(static_cast<unsigned>(o.outcome)) + ',' +
            shortest(o.time_s) + ',' + firmware::to_string(o.fault) + ',' + firmware::to_string(o.arm) + ',' +
            shortest(o.peak_abs_law_v) + ',' +
            shortest(o.peak_abs_theta1_rad) + ',' + shortest(o.min_normal_force_n) + ',' +
            std::to_string(o.ticks) + '\n';
    os << line;
  }
}

nlohmann::ordered_json montecarlo_spec_json(const MonteCarloSpec& spec) {
  nlohmann::ordered_json j;
  j["runs"] = spec.runs;
  j["seed"] = spec.seed;
  j["distribution"] = to_string(spec.distribution);
  nlohmann::ordered_json s;
  for (std::size_t i = 0; i < kMismatchParameterCount; ++i) s[mismatch_parameters()[i].name] = spec.relative_std[i];
  j["relative_std"] = s;
  j["scenario"] = scenario_json(spec.base);
  return j;
}

void write_montecarlo_directory(ResultDirectory& out, const MonteCarloSpec& spec,
                                const std::vector<MonteCarloRun>& runs, std::size_t bins, unsigned threads,
                                double wall_s, bool plots, std::ostream* log) {
  const SettlingStats st = settling_stats(runs);
  const std::vector<HistogramBin> hist = settling_histogram(runs, bins);
  nlohmann::ordered_json j;
  j["kind"] = "ballwheel-sim montecarlo";
  j["spec"] = montecarlo_spec_json(spec);
  j["runs"] = st.runs;
  j["settled"] = st.settled;
  j["fraction_settled"] = st.fraction_settled;
  j["fraction_settled_wilson95"] = {st.wilson95_low, st.wilson95_high};
  nlohmann::ordered_json c;
  for (std::size_t i = 0; i < kOutcomeCount; ++i) c[to_string(static_cast<Outcome>(i))] = st.counts[i];
  j["counts"] = c;
  if (st.settled > 0) {
    j["settling_time_s"] = {{"min", st.min_s}, {"mean", st.mean_s}, {"median", st.median_s},
                            {"p95", st.p95_s}, {"max", st.max_s}};
  } else {
    j["settling_time_s"] = nullptr;
  }
  j["threads"] = threads;
  j["wall_s"] = wall_s;
  j["runs_per_s"] = wall_s > 0.0 ? static_cast<double>(st.runs) / wall_s : 0.0;

  std::ostringstream hcsv;
  hcsv << "bin_low_s,bin_high_s,count\n";
  for (const HistogramBin& b : hist) {
    hcsv << shortest(b.low_s) << ',' << shortest(b.high_s) << ',' << b.count << '\n';
  }
  std::ostringstream gp;
  gp << "# Written by ballwheel-sim montecarlo; run `gnuplot histogram.gp` in this directory to redraw.\n"
     << "set terminal pngcairo size 900,540 enhanced font 'Sans,11'\n"
     << "set output 'settling_time.png'\n"
     << "set datafile separator ','\n"
     << "set datafile columnheaders\n"
     << "set title sprintf('Settling time, %d of %d runs settled (" << to_string(spec.distribution)
     << " parameter spread)', " << st.settled << ", " << st.runs << ")\n"
     << "set xlabel 'settling time (s)'\n"
     << "set ylabel 'runs'\n"
     << "set grid ytics\n"
     << "set style fill solid 0.7 border lc rgb '#1f5fbf'\n"
     << "set yrange [0:*]\n";
  if (hist.empty()) {
    gp << "set label 'no run settled' at graph 0.5, graph 0.5 center\n"
       << "set xrange [0:1]\nplot NaN notitle\n";
  } else {
    gp << "plot 'histogram.csv' using (($1+$2)/2):3:($2-$1) with boxes lc rgb '#1f5fbf' notitle\n";
  }
  out.write_file("montecarlo.csv", [&](std::ostream& os) { write_montecarlo_csv(os, runs); });
  out.write_file("montecarlo.json", j.dump(2) + "\n");
  out.write_file("histogram.csv", hcsv.str());
  if (plots) {
    out.write_file("histogram.gp", gp.str());
    (void)out.plot("histogram.gp", {"settling_time.png"}, log);
  }
  out.commit();
}

void write_montecarlo_directory(const std::string& dir, const MonteCarloSpec& spec,
                                const std::vector<MonteCarloRun>& runs, std::size_t bins, unsigned threads,
                                double wall_s, bool plots, std::ostream* log) {
  ResultDirectory out(dir, montecarlo_result_kind(), log);
  write_montecarlo_directory(out, spec, runs, bins, threads, wall_s, plots, log);
}

}  // namespace ballwheel::sim
