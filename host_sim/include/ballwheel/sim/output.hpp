#pragma once
// What a run writes (docs/simulator.md lists every column and field):
//   trajectory.csv  one row per tick, a header naming each column with its unit
//   summary.json    settling, peaks, saturation, minimum N, separation, fault
//   plot.gp + theta1.png, theta2.png, voltage.png, normal_force.png
//                   gnuplot (pngcairo), shaped like the paper's Figs. 6-10
//
// write_result_directory() writes everything into a staging directory beside
// --out and swaps it into place at the end (result_directory.hpp has the
// whole contract): a failed or interrupted run never leaves a half-written
// result under the final name, and the previous result survives it.
//
// Host only.

#include <functional>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/sim/result_directory.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"

namespace ballwheel::sim {

/// The resolved scenario, every key with its value (the summary's "scenario").
[[nodiscard]] nlohmann::ordered_json scenario_json(const Scenario& s);

/// summary.json's content.
[[nodiscard]] nlohmann::ordered_json summary_json(const RunResult& r, const Summary& sm);

/// Which of trajectory.csv's columns: all of the simulator's, or only those
/// the board knows (its telemetry: meas_*, est_*, law_V, cmd_V, dac_code,
/// encoder_count, adc_code, mode, fault, law_flags, tick, and t_s), for a run
/// recorded on the rig by ballwheel-link (the same names, units and format).
enum class ColumnSet { kSimulation, kBoard };

/// Columns appended after the set's (a recorded run's board-only values):
/// their names, and a writer that appends ",v1,v2,..." for row i.
struct ExtraColumns {
  std::vector<std::string> names;
  std::function<void(std::string& line, std::size_t row)> write;
};

/// trajectory.csv's header line (without the newline) and the whole file.
[[nodiscard]] std::string csv_header(ColumnSet set = ColumnSet::kSimulation, const ExtraColumns* extra = nullptr);
void write_csv(std::ostream& os, const RunResult& r, ColumnSet set = ColumnSet::kSimulation,
               const ExtraColumns* extra = nullptr);
/// The names of a set's columns, in order.
[[nodiscard]] std::vector<std::string> csv_columns(ColumnSet set);

/// The gnuplot script that draws the four PNGs from trajectory.csv in its own
/// directory. kBoard: the same figures from the measured and estimated
/// columns (meas_theta1_rad, meas_theta2_rad, cmd_V, est_N_N).
[[nodiscard]] std::string gnuplot_script(const RunResult& r, const Summary& sm,
                                         ColumnSet set = ColumnSet::kSimulation);

struct WriteOptions {
  bool plots = true;
  std::ostream* log = nullptr;  ///< notes (gnuplot missing); may be null
};

/// What was written without a figure: gnuplot refused the script at
/// failed_png (the script and the data cannot both be right: a bug), so it
/// and the figures after it are missing while everything else is in place
/// (the commands then exit 4, docs/simulator.md).
struct WriteOutcome {
  std::string failed_png;          ///< "" when every figure was drawn (or none was asked for)
  std::string why;                 ///< gnuplot's complaint
  std::vector<std::string> pngs;   ///< the figures, in drawing order
  [[nodiscard]] bool ok() const { return failed_png.empty(); }
  /// One line: which plot failed, why, which figures are and are not drawn.
  [[nodiscard]] std::string line() const;
};

/// The figures of a run (and of a recording), in plot.gp's order.
[[nodiscard]] const std::vector<std::string>& run_plot_files();

/// out.plot(), a PlotError turned into the outcome (other failures throw).
[[nodiscard]] WriteOutcome plot_into(ResultDirectory& out, const std::string& script,
                                     const std::vector<std::string>& pngs, std::ostream* log);

/// Writes the result into out's staging directory, the samples first, and
/// commits it (result_directory.hpp: --out replaced in one swap, or
/// unchanged). Throws std::runtime_error on an I/O failure or a plot that
/// could not be written (a full disk: then --out is unchanged),
/// OutputDirError if --out changed meanwhile into something that may not be
/// replaced; a figure gnuplot refused is in the outcome, the rest committed.
[[nodiscard]] WriteOutcome write_result_directory(ResultDirectory& out, const RunResult& r, const Summary& sm,
                                                  const WriteOptions& options);
/// The same into a directory prepared here (for tests and tools).
WriteOutcome write_result_directory(const std::string& dir, const RunResult& r, const Summary& sm,
                                    const WriteOptions& options);

/// An enumeration row's value by name ("lqr"), or "unknown (V)" for a value
/// that is not one of its values (a newer board's law, a corrupt list).
[[nodiscard]] std::string enum_text(const firmware::ParamRow<double>& row, double v);
/// A row's value in JSON: integer and sign rows as integers, bool rows as
/// booleans, enumeration rows by name (enum_text()), a non-finite value null.
[[nodiscard]] nlohmann::ordered_json row_json(const firmware::ParamRow<double>& row, double v);
/// JSON as the result files hold it: indented, a newline at the end, any
/// byte that is not UTF-8 replaced (U+FFFD) instead of failing the write.
[[nodiscard]] std::string json_text(const nlohmann::ordered_json& j);

}  // namespace ballwheel::sim
