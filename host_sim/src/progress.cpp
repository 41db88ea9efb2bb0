#include "ballwheel/sim/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>

namespace ballwheel::sim {

namespace {

std::string seconds(double s) {
  char buf[32];
  if (s < 100.0) {
    std::snprintf(buf, sizeof buf, "%.1f s", s);
  } else if (s < 6000.0) {
    std::snprintf(buf, sizeof buf, "%.0f min %02.0f s", std::floor(s / 60.0), std::fmod(s, 60.0));
  } else {
    std::snprintf(buf, sizeof buf, "%.1f h", s / 3600.0);
  }
  return buf;
}

}  // namespace

std::string format_progress(std::size_t done, std::size_t total, double elapsed_s, std::size_t width) {
  const double fraction = total == 0 ? 1.0 : static_cast<double>(std::min(done, total)) / static_cast<double>(total);
  const auto filled = static_cast<std::size_t>(fraction * static_cast<double>(width));
  std::string line;
  line.reserve(width + 80);
  line += '[';
  line.append(filled, '#');
  line.append(width - filled, '.');
  line += "] ";
  char buf[96];
  std::snprintf(buf, sizeof buf, "%zu/%zu runs  %3.0f%%  ", done, total, 100.0 * fraction);
  line += buf;
  line += seconds(elapsed_s);
  line += " elapsed";
  if (done > 0 && done < total) {
    const double left = elapsed_s * static_cast<double>(total - done) / static_cast<double>(done);
    line += ", ";
    line += seconds(left);
    line += " left";
  }
  return line;
}

ProgressBar::ProgressBar(std::ostream& os, bool enabled)
    : os_(os), enabled_(enabled), start_(std::chrono::steady_clock::now()) {}

void ProgressBar::update(std::size_t done, std::size_t total) {
  if (!enabled_) return;
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  // "\r" back to the start; "\033[K" clears what a longer previous line left.
  os_ << '\r' << format_progress(done, total, elapsed) << "\033[K" << std::flush;
  drawn_ = true;
}

void ProgressBar::finish() {
  if (enabled_ && drawn_) os_ << '\n' << std::flush;
  drawn_ = false;
}

ProgressBar::~ProgressBar() { finish(); }

bool is_terminal(int fd) { return ::isatty(fd) == 1; }

}  // namespace ballwheel::sim
