#include "result_dir.hpp"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <fstream>
#include <ostream>
#include <stdexcept>

#include "ballwheel/sim/output.hpp"

extern char** environ;

namespace ballwheel::sim::detail {

namespace fs = std::filesystem;

void check_result_directory(const std::string& dir, const ResultKind& kind) {
  if (dir.empty()) throw OutputDirError("--out: the output directory must not be empty");
  std::error_code ec;
  const fs::path p(dir);
  const fs::file_status st = fs::status(p, ec);
  if (!fs::exists(st)) {
    fs::path probe = fs::absolute(p, ec).parent_path();
    while (!probe.empty() && !fs::exists(probe, ec)) probe = probe.parent_path();
    if (!probe.empty() && !fs::is_directory(probe, ec)) {
      throw OutputDirError("--out: '" + dir + "': " + probe.string() + " is not a directory");
    }
    return;
  }
  if (!fs::is_directory(st)) throw OutputDirError("--out: '" + dir + "' exists and is not a directory");
  bool has_marker = false;
  for (const fs::directory_entry& e : fs::directory_iterator(p, ec)) {
    const std::string name = e.path().filename().string();
    if (!e.is_regular_file() || std::find(kind.files.begin(), kind.files.end(), name) == kind.files.end()) {
      throw OutputDirError("--out: '" + dir + "' exists and holds '" + name + "', so it is not a " +
                           kind.name + " result to replace; choose another directory");
    }
    has_marker = has_marker || name == kind.marker;
  }
  if (ec) throw OutputDirError("--out: '" + dir + "': " + ec.message());
  if (!has_marker && !fs::is_empty(p, ec)) {
    throw OutputDirError("--out: '" + dir + "' exists and has no " + kind.marker +
                         "; choose another directory");
  }
}

namespace {

std::string sibling(const fs::path& parent, const fs::path& target, const char* suffix) {
  return (parent / ("." + target.filename().string() + suffix)).string();
}

}  // namespace

void write_result_atomically(const std::string& dir, const ResultKind& kind,
                             const std::function<void(const fs::path&)>& fill) {
  check_result_directory(dir, kind);
  const fs::path dest = fs::absolute(fs::path(dir)).lexically_normal();
  const fs::path target = dest.filename().empty() ? dest.parent_path() : dest;
  const fs::path parent = target.parent_path();
  fs::create_directories(parent);
  std::string tmpl = sibling(parent, target, ".tmp-XXXXXX");
  if (::mkdtemp(tmpl.data()) == nullptr) {
    throw std::runtime_error("cannot create a temporary directory next to " + target.string());
  }
  const fs::path tmp(tmpl);
  try {
    fs::permissions(tmp, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                             fs::perms::others_read | fs::perms::others_exec);
    fill(tmp);
    std::error_code ec;
    if (fs::exists(target, ec)) {
      std::string old = sibling(parent, target, ".old-XXXXXX");
      if (::mkdtemp(old.data()) == nullptr) throw std::runtime_error("cannot move the old result aside");
      fs::rename(target, old);
      fs::rename(tmp, target);
      fs::remove_all(old, ec);
    } else {
      fs::rename(tmp, target);
    }
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw;
  }
}

void write_text_file(const fs::path& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
  f.close();
  if (!f) throw std::runtime_error("cannot write " + path.string());
}

void run_gnuplot_in(const fs::path& dir, const std::string& script, std::ostream* log) {
  const std::string gnuplot = find_on_path("gnuplot");
  if (gnuplot.empty()) {
    if (log != nullptr) *log << "ballwheel-sim: gnuplot not found on PATH: no PNG written (the CSV and " << script << " are)\n";
    return;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addchdir_np(&actions, dir.c_str());
  std::string arg0 = gnuplot;
  std::string arg1 = script;
  char* argv[] = {arg0.data(), arg1.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, gnuplot.c_str(), &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  int status = 0;
  const bool ok = rc == 0 && waitpid(pid, &status, 0) >= 0 && WIFEXITED(status) && WEXITSTATUS(status) == 0;
  if (!ok && log != nullptr) *log << "ballwheel-sim: gnuplot failed on " << script << ": the PNG may be missing\n";
}

std::string shortest(double v) {
  std::array<char, 32> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), res.ptr);
}

}  // namespace ballwheel::sim::detail
