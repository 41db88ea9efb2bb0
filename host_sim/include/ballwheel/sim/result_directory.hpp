#pragma once
// Result directories (--out of run, sweep, merge, montecarlo): the output
// contract of docs/simulator.md, "What --out replaces, when, and what survives".
//
//   1. Before any simulation, --out is resolved once: its parent by the
//      kernel, component by component (so "link/../x" means what `ls` shows),
//      the last component itself never followed. A last component of "." or
//      "..", a symbolic link, a mount point, a file, or a directory that holds
//      anything but a previous result of the same kind (only its files, its
//      marker among them, or nothing) is refused: OutputDirError, exit 2.
//   2. A lock (the file .NAME.lock beside --out, flock()) is taken: a second
//      run to the same --out is refused at once; no waiting, no orphan.
//   3. Stale temporaries of earlier runs to the same --out that were killed
//      (.NAME.tmp-XXXXXX holding only our files) are removed: the lock proves
//      their writer is gone. Anything else is left alone.
//   4. The result is written into the staging directory .NAME.tmp-XXXXXX
//      (created with the umask's permissions), every file checked and synced,
//      the plots checked to be whole PNGs.
//   5. commit(): --out is checked again, then swapped with the staging
//      directory in one renameat2(RENAME_EXCHANGE) (plain rename() where the
//      file system lacks it; a new --out with RENAME_NOREPLACE); the previous
//      result, now under the staging name, is checked to be the directory
//      that was checked, and its files (by name, nothing else) are removed.
//   SIGINT, SIGTERM or SIGHUP before the swap remove the staging directory
//   and the lock; --out is as it was (SignalDeferral lets a program finish
//   first; TemporaryFiles adds files of its own to that clean-up). Nothing outside --out is ever removed
//   but the staging directory, the lock and our own stale temporaries.
//
// Host only. Not thread-safe: one ResultDirectory at a time per process (the
// signal clean-up has one slot), used from one thread.

#include <cstddef>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace ballwheel::sim {

/// An output directory that cannot be used: bad input (exit code 2).
class OutputDirError : public std::runtime_error {
 public:
  explicit OutputDirError(const std::string& message);
};

/// A plot that gnuplot refused (ResultDirectory::plot()): the other files are
/// whole, and so are the figures before png(); png() and those after it are
/// not in the staging directory.
class PlotError : public std::runtime_error {
 public:
  PlotError(const std::string& message, std::string png);
  [[nodiscard]] const std::string& png() const { return png_; }

 private:
  std::string png_;
};

/// What a result directory of one kind holds.
struct ResultKind {
  const char* name;                ///< "ballwheel-sim", "sweep", "montecarlo": for messages
  std::string marker;              ///< the file that identifies a previous result
  std::vector<std::string> files;  ///< every file such a result may hold (the marker among them)
};
[[nodiscard]] const ResultKind& run_result_kind();
[[nodiscard]] const ResultKind& sweep_result_kind();
[[nodiscard]] const ResultKind& montecarlo_result_kind();

class ResultDirectory {
 public:
  /// Steps 1-4 above up to an empty staging directory. Throws OutputDirError
  /// (--out refused, or the parent cannot be created or written), or
  /// std::runtime_error (the file system failed). Notes (a stale temporary
  /// that is not ours and is left) go to log, which may be null.
  ResultDirectory(const std::string& out, const ResultKind& kind, std::ostream* log = nullptr);
  /// Not committed: removes the staging directory (its files of this kind,
  /// by name), the lock and the parents it created; --out is unchanged.
  ~ResultDirectory();
  ResultDirectory(const ResultDirectory&) = delete;
  ResultDirectory& operator=(const ResultDirectory&) = delete;

  /// The staging directory (absolute).
  [[nodiscard]] const std::filesystem::path& staging() const;

  /// Writes staging()/name (name: one of the kind's files), checked and
  /// synced. Throws std::runtime_error naming the file and the reason (e.g.
  /// "No space left on device").
  void write_file(const std::string& name, const std::string& text) const;
  void write_file(const std::string& name, const std::function<void(std::ostream&)>& write) const;

  /// Runs `gnuplot SCRIPT` in staging() (no shell; stdin /dev/null; its
  /// output into a log that is removed), then requires each of pngs to be a
  /// whole PNG (signature to IEND). Returns false, with a note on log, if
  /// gnuplot is not on PATH. Throws PlotError if gnuplot refused a command of
  /// the script (exit status 1 with a complaint: the caller may keep the
  /// rest), std::runtime_error if it failed otherwise (a signal, a file size
  /// limit), quoting its first line of complaint, or if a PNG is missing,
  /// empty or cut short (a full disk).
  bool plot(const std::string& script, const std::vector<std::string>& pngs, std::ostream* log) const;

  /// Step 5. Throws OutputDirError if --out changed into something that may
  /// not be replaced meanwhile, std::runtime_error if the swap fails; --out
  /// is then unchanged (and the destructor removes the staging directory).
  void commit();

 private:
  struct State;
  std::unique_ptr<State> st_;
};

/// Temporary files outside any result directory (absolute paths) and the
/// directory that holds them, which SIGINT, SIGTERM or SIGHUP remove too
/// (before the process dies of the signal), while this object exists: the
/// creator removes them itself on every other way out. One at a time.
class TemporaryFiles {
 public:
  static constexpr std::size_t kMaxFiles = 4;
  TemporaryFiles(const std::vector<std::string>& files, const std::string& dir);
  ~TemporaryFiles();
  TemporaryFiles(const TemporaryFiles&) = delete;
  TemporaryFiles& operator=(const TemporaryFiles&) = delete;
};

/// While one exists, the first SIGINT, SIGTERM or SIGHUP is only recorded
/// (pending()), so that the program can finish what must not be cut off (a
/// board to disarm, its telemetry to stop) and unwind, removing its staging
/// directory on the way; a second signal cleans up and ends the process at
/// once. The signals that were ignored (nohup) stay ignored.
class SignalDeferral {
 public:
  SignalDeferral();
  ~SignalDeferral();
  SignalDeferral(const SignalDeferral&) = delete;
  SignalDeferral& operator=(const SignalDeferral&) = delete;
  /// The first signal that came (0: none).
  [[nodiscard]] static int pending();
};

/// The first executable named `name` in an absolute directory of PATH, or ""
/// (no shell involved; relative PATH entries, such as ".", are skipped).
[[nodiscard]] std::string find_on_path(const std::string& name);

/// The shortest text that reads back to the same double.
[[nodiscard]] std::string shortest(double v);

/// stdout flushed and free of errors; false (errno set) when, e.g., it is
/// /dev/full or a full disk. main() checks it once, after every subcommand.
[[nodiscard]] bool flush_stdout();

}  // namespace ballwheel::sim
