#pragma once
// The region-of-attraction sweep: the closed loop from every initial state of
// a grid over two of theta1(0), theta1_dot(0), theta2(0), theta2_dot(0) (the
// other two from the base scenario), each run classified (batch.hpp).
//
// Grid: axis values min + i (max - min) / (count - 1), i = 0..count-1 (count 1:
// min alone); point index = iy * x.count + ix. Run `index` is the base
// scenario with the two initial values set and sensors.seed = run_seed(seed,
// index). A shard I/N (0 <= I < N) holds the indices with index % N == I, so
// the shards of a grid are disjoint, cover it, and each is a balanced mix of
// the grid; merge_sweeps() joins them into exactly what one unsharded run
// writes (docs/sweeps.md).
//
// Bad input throws ScenarioError naming the option ("--x", "--shard", ...).
// Host only.

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "ballwheel/sim/batch.hpp"
#include "ballwheel/sim/result_directory.hpp"
#include "ballwheel/sim/scenario.hpp"

namespace ballwheel::sim {

struct Axis {
  std::size_t state_index = 0;  ///< model::kTheta1 .. model::kTheta2Dot
  double min = 0.0;             ///< [rad] or [rad/s]
  double max = 0.0;
  std::size_t count = 1;        ///< grid points along the axis, >= 1
};

/// "theta1", "theta1dot", "theta2", "theta2dot" (the CSV's state names, without units).
[[nodiscard]] const char* axis_variable_name(std::size_t state_index);
/// The CSV column of an axis: "theta1_rad", "theta1dot_rad_s", ...
[[nodiscard]] std::string axis_column(std::size_t state_index);

/// Parses "VARIABLE:MIN:MAX:COUNT", e.g. "theta1:-0.9:0.9:91". Throws
/// ScenarioError(option, reason).
[[nodiscard]] Axis parse_axis(std::string_view text, const std::string& option);

/// The value of grid point i along the axis.
[[nodiscard]] double axis_value(const Axis& a, std::size_t i);

struct Shard {
  std::size_t index = 0;  ///< I, 0 <= I < count
  std::size_t count = 1;  ///< N
};
/// Parses "I/N". Throws ScenarioError(option, reason).
[[nodiscard]] Shard parse_shard(std::string_view text, const std::string& option);

/// The grid and the seed: with the base scenario, all a sweep's results depend on.
struct SweepGrid {
  Axis x;
  Axis y;
  std::uint64_t seed = 1;  ///< base seed of the runs' sensor-noise and jitter streams
};

struct SweepSpec {
  Scenario base;  ///< validated; its initial state gives the two values not swept
  SweepGrid grid;
};

/// Checks the axes (different variables; theta1 within the law's domain
/// |theta1| < pi/2; MIN and MAX within the range of their initial.* key;
/// count in 1..100000; at most 10^7 points). Throws ScenarioError.
void validate(const SweepSpec& spec);

[[nodiscard]] std::size_t grid_size(const SweepGrid& grid);
/// Checks a shard of a grid: 1 <= N <= the grid's points (none empty), I < N.
/// Throws ScenarioError(option, reason).
void validate(const Shard& shard, const SweepGrid& grid, const std::string& option);
/// The indices of a shard, ascending.
[[nodiscard]] std::vector<std::size_t> shard_indices(std::size_t grid_points, const Shard& shard);
/// The scenario of grid point `index`.
[[nodiscard]] Scenario point_scenario(const SweepSpec& spec, std::size_t index);

struct SweepPoint {
  std::size_t index = 0;
  std::size_t ix = 0;
  std::size_t iy = 0;
  double x_value = 0.0;
  double y_value = 0.0;
  std::uint64_t seed = 0;  ///< the run's sensors.seed
  RunOutcome result;
};

/// Runs the points of a shard on `threads` workers (0: all cores); the result
/// is in index order and the same for any thread count. *workers_used (if
/// given): the workers that ran (fewer when threads could not be started).
[[nodiscard]] std::vector<SweepPoint> run_sweep(const SweepSpec& spec, const Shard& shard,
                                                unsigned threads, const ProgressFn& progress = {},
                                                unsigned* workers_used = nullptr);

// ---- files (docs/sweeps.md lists the columns and fields) ----

/// FNV-1a, 64 bits: sweep.json's csv_fnv1a64, which detects a sweep.csv
/// damaged or edited after it was written (not forgery: a shard is untrusted
/// input, validated field by field, whatever its checksum says).
inline constexpr std::uint64_t kFnvOffset = 0xcbf29ce484222325ULL;
[[nodiscard]] std::uint64_t fnv1a64(std::string_view bytes, std::uint64_t hash = kFnvOffset);

/// sweep.csv: a header, then one row per point in index order. Returns the
/// file's fnv1a64.
[[nodiscard]] std::string sweep_csv_header(const SweepGrid& grid);
std::uint64_t write_sweep_csv(std::ostream& os, const SweepGrid& grid, const std::vector<SweepPoint>& points);
/// Reads a shard's sweep.csv, which must hold exactly the points `expected`
/// (index order), each row checked: the header, 15 fields of their columns'
/// types, every line ended, index/ix/iy and the x and y values the grid's
/// (axis_value, bit for bit), the seed the seed rule's (run_seed), and the
/// classes' rules (outcome_code, time within the run, fault only for a
/// fault, arm as the mode has it, ...). Sets *checksum (fnv1a64 of the
/// bytes). Throws ScenarioError("merge", "NAME:LINE: reason").
[[nodiscard]] std::vector<SweepPoint> read_sweep_csv(std::istream& is, const SweepSpec& spec,
                                                     const std::vector<std::size_t>& expected,
                                                     const std::string& name, std::uint64_t* checksum);

/// {"grid", "seed", "scenario"}: what the shards of one sweep share (and all
/// its results depend on). The scenario is output.hpp's scenario_json().
[[nodiscard]] nlohmann::ordered_json sweep_spec_json(const SweepSpec& spec);
/// The spec of a sweep.json read from elsewhere: the grid checked as --x and
/// --y are, every scenario key through the scenario parser
/// (scenario_from_json) and validate(), and the whole required to be what
/// sweep_spec_json() writes for the result (no field more, none altered).
/// Throws ScenarioError("merge", "WHERE: reason").
[[nodiscard]] SweepSpec sweep_spec_from_json(const nlohmann::ordered_json& spec_json, const std::string& where);

/// Counts per outcome, indexed by Outcome.
[[nodiscard]] std::vector<std::size_t> outcome_counts(const std::vector<SweepPoint>& points);

/// The gnuplot script drawing sweep.png from sweep.csv in its directory: the
/// classes as a heat map over the grid, and, on a theta1 axis, the paper's
/// thresholds (saturation from 0.7505 rad, the ball leaves from 0.8 rad, the
/// experiment's 0.2617 rad = 15 degrees). Its text is fixed but for validated
/// numbers and the mode's name: nothing read from a file reaches gnuplot.
[[nodiscard]] std::string sweep_gnuplot_script(const SweepSpec& spec);

struct SweepRunInfo {
  Shard shard{};
  unsigned threads = 0;  ///< 0: not a run (a merge)
  double wall_s = 0.0;   ///< 0: not measured (a merge)
  std::vector<std::string> merged_from;  ///< shard directories of a merge
};

/// Writes {sweep.csv, sweep.json, sweep.gp, sweep.png} into out and commits
/// it (result_directory.hpp). Throws std::runtime_error on an I/O failure or a
/// failed plot (--out unchanged).
void write_sweep_directory(ResultDirectory& out, const SweepSpec& spec, const std::vector<SweepPoint>& points,
                           const SweepRunInfo& info, bool plots, std::ostream* log);
/// The same into a directory prepared here (for tests and tools).
void write_sweep_directory(const std::string& dir, const SweepSpec& spec, const std::vector<SweepPoint>& points,
                           const SweepRunInfo& info, bool plots, std::ostream* log);

/// Reads the shard directories (untrusted: each sweep.json through
/// sweep_spec_from_json, each CSV through read_sweep_csv and its checksum),
/// checks that they are distinct shards of one N of one sweep and together
/// cover the grid, and returns the spec and all points in index order.
/// Throws ScenarioError (key "merge") naming the shard and the reason.
struct MergedSweep {
  SweepSpec spec;
  std::vector<SweepPoint> points;
};
[[nodiscard]] MergedSweep merge_sweeps(const std::vector<std::string>& shard_dirs);

}  // namespace ballwheel::sim
