#pragma once
// Monte Carlo over model mismatch: the simulated plant's parameters drawn
// around the base scenario's plant (Table 1 unless set) while the controller
// keeps its own model (controller.model.*, the nominal Table 1), every run
// classified (batch.hpp); the fraction that settles and the distribution of
// the settling time.
//
// A parameter p with relative standard deviation s is drawn as
//   normal:  p = p0 (1 + s z),        z ~ N(0, 1) truncated to |z| <= 3 (redrawn beyond)
//   uniform: p = p0 (1 + sqrt(3) s u), u ~ U[-1, 1)  (the same standard deviation)
// s must keep p positive: s < 1/3 (normal), s < 1/sqrt(3) (uniform).
// Run i draws from its own stream, seeded by run_seed(seed, i), in the fixed
// order of kMismatchParameters, and its sensors.seed is that run seed too: the
// results depend on (base scenario, spreads, distribution, seed, i) only, not
// on the thread count.
//
// Host only. Bad input throws ScenarioError naming the option.

#include <array>
#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "ballwheel/model/parameters.hpp"
#include "ballwheel/sim/batch.hpp"
#include "ballwheel/sim/result_directory.hpp"
#include "ballwheel/sim/scenario.hpp"

namespace ballwheel::sim {

inline constexpr std::size_t kMismatchParameterCount = 7;

struct MismatchParameter {
  const char* name;  ///< as in the plant.* keys: "ball_mass_kg", ...
  double model::PlantParameters<double>::*member;
};
/// The plant's parameters in the order they are drawn.
[[nodiscard]] const std::array<MismatchParameter, kMismatchParameterCount>& mismatch_parameters();

enum class Distribution { kNormal, kUniform };
[[nodiscard]] const char* to_string(Distribution d);

struct MonteCarloSpec {
  Scenario base;  ///< validated; base.plant is the centre of the draws
  std::size_t runs = 100;
  std::uint64_t seed = 1;
  Distribution distribution = Distribution::kNormal;
  /// Relative standard deviation of each parameter (kMismatchParameters order); 0: fixed.
  std::array<double, kMismatchParameterCount> relative_std{};
};

/// Applies "NAME=S" (NAME a parameter name or "all": the six rig parameters,
/// not g) to spec.relative_std. Throws ScenarioError(option, reason).
void apply_spread(MonteCarloSpec& spec, std::string_view text, const std::string& option);
/// "normal" or "uniform". Throws ScenarioError(option, reason).
[[nodiscard]] Distribution parse_distribution(std::string_view text, const std::string& option);
/// Checks runs (1..10^7), the spreads (finite, >= 0, below the positivity
/// limit), that some spread is non-zero. Throws ScenarioError.
void validate(const MonteCarloSpec& spec);

/// The plant of run `index`.
[[nodiscard]] model::PlantParameters<double> sample_plant(const MonteCarloSpec& spec, std::size_t index);
/// The scenario of run `index`: the base with that plant and sensors.seed = run_seed(seed, index).
[[nodiscard]] Scenario run_scenario(const MonteCarloSpec& spec, std::size_t index);

struct MonteCarloRun {
  std::size_t index = 0;
  std::uint64_t seed = 0;
  model::PlantParameters<double> plant{};
  RunOutcome result;
};

/// *workers_used (if given): the workers that ran (run_parallel).
[[nodiscard]] std::vector<MonteCarloRun> run_montecarlo(const MonteCarloSpec& spec, unsigned threads,
                                                        const ProgressFn& progress = {},
                                                        unsigned* workers_used = nullptr);

struct SettlingStats {
  std::size_t runs = 0;
  std::size_t settled = 0;  ///< settled, with or without saturating
  double fraction_settled = 0.0;
  double wilson95_low = 0.0;   ///< 95 % Wilson score interval of the fraction
  double wilson95_high = 0.0;
  std::array<std::size_t, kOutcomeCount> counts{};
  // Settling times of the settled runs [s] (0 when none settled).
  double min_s = 0.0;
  double mean_s = 0.0;
  double median_s = 0.0;
  double p95_s = 0.0;
  double max_s = 0.0;
};
[[nodiscard]] SettlingStats settling_stats(const std::vector<MonteCarloRun>& runs);

struct HistogramBin {
  double low_s = 0.0;
  double high_s = 0.0;
  std::size_t count = 0;
};
/// `bins` equal bins from the smallest to the largest settling time of the
/// settled runs (one bin of width 0.01 s when they are all equal; none when
/// no run settled).
[[nodiscard]] std::vector<HistogramBin> settling_histogram(const std::vector<MonteCarloRun>& runs,
                                                           std::size_t bins);

/// montecarlo.csv: one row per run (index, seed, the seven plant parameters,
/// outcome, times, peaks).
void write_montecarlo_csv(std::ostream& os, const std::vector<MonteCarloRun>& runs);

/// montecarlo.json's "spec": runs, seed, distribution, spreads, base scenario.
[[nodiscard]] nlohmann::ordered_json montecarlo_spec_json(const MonteCarloSpec& spec);

/// Writes {montecarlo.csv, montecarlo.json, histogram.csv, histogram.gp,
/// settling_time.png} into out and commits it (result_directory.hpp).
void write_montecarlo_directory(ResultDirectory& out, const MonteCarloSpec& spec,
                                const std::vector<MonteCarloRun>& runs, std::size_t bins, unsigned threads,
                                double wall_s, bool plots, std::ostream* log);
/// The same into a directory prepared here (for tests and tools).
void write_montecarlo_directory(const std::string& dir, const MonteCarloSpec& spec,
                                const std::vector<MonteCarloRun>& runs, std::size_t bins, unsigned threads,
                                double wall_s, bool plots, std::ostream* log);

}  // namespace ballwheel::sim
