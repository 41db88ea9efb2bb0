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

#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>

#include "ballwheel/sim/result_directory.hpp"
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

struct WriteOptions {
  bool plots = true;
  std::ostream* log = nullptr;  ///< notes (gnuplot missing); may be null
};

/// Writes the result into out's staging directory and commits it
/// (result_directory.hpp: --out replaced in one swap, or unchanged). Throws
/// std::runtime_error on an I/O failure or a failed plot (then --out is
/// unchanged), OutputDirError if --out changed meanwhile into something that
/// may not be replaced.
void write_result_directory(ResultDirectory& out, const RunResult& r, const Summary& sm,
                            const WriteOptions& options);
/// The same into a directory prepared here (for tests and tools).
void write_result_directory(const std::string& dir, const RunResult& r, const Summary& sm,
                            const WriteOptions& options);

}  // namespace ballwheel::sim
