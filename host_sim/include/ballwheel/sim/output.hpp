#pragma once
// What a run writes (docs/simulator.md lists every column and field):
//   trajectory.csv  one row per tick, a header naming each column with its unit
//   summary.json    settling, peaks, saturation, minimum N, separation, fault
//   plot.gp + theta1.png, theta2.png, voltage.png, normal_force.png
//                   gnuplot (pngcairo), shaped like the paper's Figs. 6-10
//
// write_result_directory() writes everything into a fresh temporary directory
// next to the destination and renames it into place at the end, so a failed or
// interrupted run never leaves a half-written result under the final name. An
// existing destination is replaced only if it is itself a ballwheel-sim result
// (it holds summary.json and nothing but the files above).
//
// Host only.

#include <iosfwd>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"

namespace ballwheel::sim {

/// The resolved scenario, every key with its value (the summary's "scenario").
[[nodiscard]] nlohmann::ordered_json scenario_json(const Scenario& s);

/// summary.json's content.
[[nodiscard]] nlohmann::ordered_json summary_json(const RunResult& r, const Summary& sm);

/// trajectory.csv's header line (without the newline) and the whole file.
[[nodiscard]] std::string csv_header();
void write_csv(std::ostream& os, const RunResult& r);

/// The gnuplot script that draws the four PNGs from trajectory.csv in its own directory.
[[nodiscard]] std::string gnuplot_script(const RunResult& r, const Summary& sm);

/// An output directory that cannot be used: bad input (exit code 2).
class OutputDirError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Checks that dir may receive a result (absent, or a previous result).
/// Throws OutputDirError.
void check_output_directory(const std::string& dir);

struct WriteOptions {
  bool plots = true;
  std::ostream* log = nullptr;  ///< notes (gnuplot missing, where the files are); may be null
};

/// Writes the result into dir (see above). Throws OutputDirError on an unusable
/// destination, std::runtime_error on an I/O failure.
void write_result_directory(const std::string& dir, const RunResult& r, const Summary& sm,
                            const WriteOptions& options);

/// The first executable named `name` on PATH, or "" (no shell involved).
[[nodiscard]] std::string find_on_path(const std::string& name);

}  // namespace ballwheel::sim
