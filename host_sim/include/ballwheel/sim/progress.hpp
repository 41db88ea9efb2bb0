#pragma once
// A one-line progress bar for the batch commands, on stderr when it is a
// terminal (the commands stay quiet otherwise, e.g. under a batch system):
//
//   [##########..........]  4312/10000 runs  43%  12.3 s elapsed, 16.2 s left
//
// Host only. Not thread-safe: call it from the thread that started the batch
// (run_parallel's progress callback is called there).

#include <chrono>
#include <cstddef>
#include <iosfwd>
#include <string>

namespace ballwheel::sim {

/// The line (without '\r'): a bar of `width` cells, the counts, the percentage,
/// the elapsed time and, once something is done, the time left at the rate so far.
[[nodiscard]] std::string format_progress(std::size_t done, std::size_t total, double elapsed_s,
                                          std::size_t width = 30);

class ProgressBar {
 public:
  /// enabled = false: every call does nothing.
  ProgressBar(std::ostream& os, bool enabled);
  /// Redraws the line.
  void update(std::size_t done, std::size_t total);
  /// Ends the line (once; also called by the destructor).
  void finish();
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

 private:
  std::ostream& os_;
  bool enabled_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_;
};

/// True when file descriptor fd is a terminal.
[[nodiscard]] bool is_terminal(int fd);

}  // namespace ballwheel::sim
