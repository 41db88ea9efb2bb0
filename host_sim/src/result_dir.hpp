#pragma once
// Result directories of the batch commands (sweep, merge, montecarlo): the
// same contract as `run`'s (output.hpp): everything is written into a hidden
// temporary sibling and renamed into place at the end, and an existing
// destination is replaced only if it is a previous result of the same kind
// (it holds the marker file and nothing but the kind's files).
//
// Host only; private to host_sim.

#include <filesystem>
#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

namespace ballwheel::sim::detail {

struct ResultKind {
  const char* name;                 ///< "sweep", "montecarlo": for messages
  std::string marker;               ///< the file that identifies a previous result
  std::vector<std::string> files;   ///< every file such a result may hold
};

/// Throws OutputDirError (output.hpp) if dir cannot receive a result of this kind.
void check_result_directory(const std::string& dir, const ResultKind& kind);

/// Checks, creates the temporary sibling, calls fill(tmp), renames it to dir.
void write_result_atomically(const std::string& dir, const ResultKind& kind,
                             const std::function<void(const std::filesystem::path&)>& fill);

/// Writes text to a file; throws std::runtime_error on failure.
void write_text_file(const std::filesystem::path& path, const std::string& text);

/// Runs `gnuplot script` in dir if gnuplot is on PATH; notes on log (may be null)
/// when it is missing or fails.
void run_gnuplot_in(const std::filesystem::path& dir, const std::string& script, std::ostream* log);

/// The shortest text that reads back to the same double.
[[nodiscard]] std::string shortest(double v);

}  // namespace ballwheel::sim::detail
