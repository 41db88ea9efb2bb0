#pragma once
// Runs the real ballwheel-sim executable as a user would, for the CLI tests:
// exit code, stdout and stderr of one invocation. Each test process gets its
// own scratch directory (ctest runs the tests of one binary as separate
// processes in parallel).
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace simtest::cli {

namespace fs = std::filesystem;

inline const std::string kExe = BALLWHEEL_SIM_EXE;

struct Outcome {
  int exit_code = -1;
  std::string out;
  std::string err;
};

inline std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

/// A fresh scratch directory for this process, created on first use.
inline fs::path work_dir() {
  static const fs::path d = [] {
    const fs::path p =
        fs::temp_directory_path() / ("ballwheel_cli_test_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

/// Runs `ballwheel-sim ARGS` (ARGS already shell-quoted) with an optional
/// environment prefix (e.g. "PATH=/nonexistent"), stdin from /dev/null.
inline Outcome run(const std::string& args, const std::string& env = "") {
  const fs::path out = work_dir() / "stdout.txt";
  const fs::path err = work_dir() / "stderr.txt";
  std::string cmd = env;
  cmd += " '";
  cmd += kExe;
  cmd += "' ";
  cmd += args;
  cmd += " >'";
  cmd += out.string();
  cmd += "' 2>'";
  cmd += err.string();
  cmd += "' </dev/null";
  const int status = std::system(cmd.c_str());
  Outcome o;
  o.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  o.out = slurp(out);
  o.err = slurp(err);
  return o;
}

}  // namespace simtest::cli
