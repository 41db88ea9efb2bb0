#pragma once
// `ballwheel-sim compare DIR_A DIR_B --out DIR`: two runs side by side (a rig run
// recorded by `ballwheel-link record` against a simulation, processor-in-the-loop
// against software-in-the-loop, or two simulations), docs/compare.md.
//
//  - reads DIR/trajectory.csv of each (untrusted: csv_table.hpp's checks; t_s must
//    increase), and DIR/summary.json where present;
//  - aligns them on t_s: B is interpolated linearly at A's times within the span both
//    cover (with both on the same 1 ms grid the samples coincide and nothing is
//    interpolated);
//  - per signal both have (the simulator's column names: theta1_rad ... cmd_V), the
//    difference B - A: its RMS, its largest magnitude and when;
//  - side by side: the settling time, the peak voltage, the minimum N and the fault of
//    each (from summary.json, or computed from the CSV with summary.json's
//    definitions when a side has none);
//  - writes DIR/compare.json, compare.dat (the aligned samples), compare.gp and one
//    PNG per signal: A and B overlaid, the difference below. The gnuplot script holds
//    nothing read from the inputs: the data go through compare.dat.
// Files that cannot be compared (missing, malformed, no common signal, no common
// time) throw CompareError (or CsvError) with one line: bad input, exit code 2.
//
// Host only.

#include <iosfwd>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ballwheel/sim/result_directory.hpp"

namespace ballwheel::sim {

class CompareError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SignalDifference {
  std::string name;
  std::string unit;
  double rms_diff = 0.0;
  double max_abs_diff = 0.0;
  double max_abs_diff_time_s = 0.0;
  double rms_a = 0.0;
  double rms_b = 0.0;
};

/// The side-by-side numbers of one run.
struct RunFigures {
  std::string source;  ///< "summary.json" or "trajectory.csv"
  std::optional<double> settling_time_s;  ///< none: did not settle
  double peak_abs_u_v = 0.0;
  std::optional<double> min_normal_force_n;  ///< none: the log has no N
  std::optional<std::string> fault;          ///< the first fault's reason, if any
};

struct Comparison {
  std::string dir_a;
  std::string dir_b;
  std::size_t rows_a = 0;
  std::size_t rows_b = 0;
  double from_s = 0.0;
  double to_s = 0.0;
  bool interpolated = false;  ///< some of B's samples were interpolated (the grids differ)
  std::vector<double> t_s;    ///< the aligned times (A's)
  std::vector<SignalDifference> signals;
  std::vector<std::vector<double>> a;  ///< per signal, at t_s
  std::vector<std::vector<double>> b;
  RunFigures figures_a;
  RunFigures figures_b;
};

struct CompareOptions {
  std::vector<std::string> signals;  ///< empty: every known signal both logs have
};

/// The signals compare knows: trajectory.csv's physical columns, with their units.
[[nodiscard]] const std::vector<std::pair<std::string, std::string>>& comparable_signals();

[[nodiscard]] Comparison compare_runs(const std::string& dir_a, const std::string& dir_b, const CompareOptions& o);

[[nodiscard]] nlohmann::ordered_json comparison_json(const Comparison& c);

/// The table printed on the console.
[[nodiscard]] std::string comparison_report(const Comparison& c);

/// What a comparison's result directory holds (compare.json is its marker).
[[nodiscard]] const ResultKind& compare_result_kind();

/// Writes compare.json, compare.dat and, with plots, compare.gp and the PNGs
/// into out (constructed with compare_result_kind() before the work: the
/// contract of result_directory.hpp), then commits it.
void write_compare_directory(ResultDirectory& out, const Comparison& c, bool plots, std::ostream* log);

}  // namespace ballwheel::sim
