// The batch commands as a user (or a batch system) runs them: bad options give
// exit code 2 and one line naming the option, nothing written; shards run as
// separate processes merge into the unsharded CSV; stderr stays empty when it
// is not a terminal (no progress bar in a job log); the heat map and the
// histogram are PNG files.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli_runner.hpp"

namespace {

namespace fs = std::filesystem;

using simtest::cli::kExe;
using simtest::cli::Outcome;
using simtest::cli::run;
using simtest::cli::slurp;
using simtest::cli::work_dir;
const std::string kScenarios = BALLWHEEL_SCENARIO_DIR;

void expect_bad_input(const Outcome& o, const std::string& option, const std::string& reason) {
  EXPECT_EQ(o.exit_code, 2) << o.err;
  ASSERT_FALSE(o.err.empty());
  EXPECT_EQ(o.err.find('\n'), o.err.size() - 1) << o.err;  // one line
  EXPECT_NE(o.err.find(option), std::string::npos) << o.err;
  EXPECT_NE(o.err.find(reason), std::string::npos) << o.err;
}

bool is_png(const fs::path& p) { return slurp(p).rfind("\x89PNG\r\n\x1a\n", 0) == 0; }

bool have_gnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

const std::string kGrid = " --x theta1:-0.2:0.2:5 --y theta2dot:-0.5:0.5:3 --set run.duration_s=0.5 "
                          "--set sensors.ball_noise_std_rad=1e-3 ";

TEST(BatchCli, BadSweepOptionsAreOneLineAndWriteNothing) {
  const fs::path out = work_dir() / "bad_sweep";
  expect_bad_input(run("sweep --x theta1:-0.2:0.2 --y theta2:0:1:2 --out " + out.string()), "--x", "not 4");
  expect_bad_input(run("sweep --x theta1:-2:2:5 --y theta2:0:1:2 --out " + out.string()), "--x", "pi/2");
  expect_bad_input(run("sweep --x theta1:-0.2:0.2:3 --y omega:0:1:2 --out " + out.string()), "--y",
                   "unknown variable 'omega'");
  expect_bad_input(run("sweep" + kGrid + "--shard 4/4 --out " + out.string()), "--shard", "0..N-1");
  expect_bad_input(run("sweep" + kGrid + "--set run.mode=simulink --out " + out.string()), "run.mode", "\"sampled\"");
  // Issue 9: an axis whose span overflows (-1e308..1e308: an infinite step) ran and failed
  // mid-sweep, discarding the points done; its ends are now checked as initial.* values are.
  expect_bad_input(run("sweep --x theta2:-1e308:1e308:3 --y theta1:0:0.1:2 --out " + out.string()), "--x MIN",
                   "must be in -1000..1000 rad");
  expect_bad_input(run("sweep --x theta1:0:0.1:2 --y theta1dot:0:1e300:2 --out " + out.string()), "--y MAX",
                   "must be in -100..100 rad/s");
  EXPECT_FALSE(fs::exists(out));
  // A directory that is not a sweep result is not replaced.
  const fs::path precious = work_dir() / "precious";
  fs::create_directories(precious);
  std::ofstream(precious / "notes.txt") << "keep me";
  expect_bad_input(run("sweep" + kGrid + "--out " + precious.string()), "--out", "notes.txt");
  EXPECT_EQ(slurp(precious / "notes.txt"), "keep me");
}

TEST(BatchCli, ShardProcessesMergeIntoTheUnshardedSweep) {
  const fs::path whole = work_dir() / "whole";
  const Outcome w = run("sweep" + kGrid + "--no-plots --out " + whole.string());
  ASSERT_EQ(w.exit_code, 0) << w.err;
  EXPECT_EQ(w.err, "");  // stderr is a file here: no progress bar
  EXPECT_NE(w.out.find("15 of 15 grid points"), std::string::npos) << w.out;
  std::string shard_dirs;
  for (int i = 0; i < 3; ++i) {
    const fs::path d = work_dir() / ("shard" + std::to_string(i));
    const Outcome s = run("sweep" + kGrid + "--threads 1 --quiet --no-plots --shard " + std::to_string(i) +
                          "/3 --out " + d.string());
    ASSERT_EQ(s.exit_code, 0) << s.err;
    EXPECT_EQ(s.out, "");  // --quiet
    shard_dirs += " " + d.string();
  }
  const fs::path merged = work_dir() / "merged";
  const Outcome m = run("merge" + shard_dirs + " --no-plots --out " + merged.string());
  ASSERT_EQ(m.exit_code, 0) << m.err;
  EXPECT_EQ(slurp(merged / "sweep.csv"), slurp(whole / "sweep.csv"));
  const auto j = nlohmann::json::parse(slurp(merged / "sweep.json"));
  EXPECT_EQ(j.at("points"), 15);
  EXPECT_EQ(j.at("merged_from").size(), 3U);
  // Two of three shards: refused, nothing written.
  const fs::path partial = work_dir() / "partial";
  expect_bad_input(run("merge " + (work_dir() / "shard0").string() + " " + (work_dir() / "shard1").string() +
                       " --out " + partial.string()),
                   "merge", "shard 2 of 3 is missing");
  EXPECT_FALSE(fs::exists(partial));
}

TEST(BatchCli, SweepDrawsTheHeatMap) {
  if (!have_gnuplot()) GTEST_SKIP() << "gnuplot is not on PATH";
  const fs::path out = work_dir() / "map";
  const Outcome o = run("sweep --set run.mode=ideal --set run.duration_s=0.3 --x theta1:-0.9:0.9:7 "
                        "--y theta1dot:-1:1:3 --quiet --out " + out.string());
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_TRUE(is_png(out / "sweep.png"));
  // theta1 is an axis: the paper's three thresholds are drawn (0.2617, 0.7505, 0.8 rad).
  const std::string gp = slurp(out / "sweep.gp");
  EXPECT_NE(gp.find("0.2617"), std::string::npos);
  EXPECT_NE(gp.find("0.7505"), std::string::npos);
  EXPECT_NE(gp.find("from 0.8,"), std::string::npos);
}

TEST(BatchCli, MontecarloReportsTheSettledFractionAndDrawsTheHistogram) {
  const fs::path bad = work_dir() / "mc_bad";
  expect_bad_input(run("montecarlo --runs 4 --out " + bad.string()), "--spread", "no parameter varies");
  expect_bad_input(run("montecarlo --runs 4 --spread mass=0.1 --out " + bad.string()), "--spread", "unknown parameter");
  expect_bad_input(run("montecarlo --runs 4 --spread all=0.1 --distribution gauss --out " + bad.string()),
                   "--distribution", "normal or uniform");
  EXPECT_FALSE(fs::exists(bad));
  const fs::path out = work_dir() / "mc";
  const Outcome o = run("montecarlo " + kScenarios + "/paper_experiment.toml --set run.mode=sampled "
                        "--set run.duration_s=6 --runs 8 --spread all=0.05 --out " + out.string());
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_EQ(o.err, "");
  const auto j = nlohmann::json::parse(slurp(out / "montecarlo.json"));
  EXPECT_EQ(j.at("runs"), 8);
  // The fraction is the settled rows of the CSV over its rows.
  std::istringstream csv(slurp(out / "montecarlo.csv"));
  std::string line;
  std::getline(csv, line);
  int rows = 0;
  int settled = 0;
  while (std::getline(csv, line)) {
    ++rows;
    if (line.find(",settled,") != std::string::npos || line.find(",settled_after_saturating,") != std::string::npos) {
      ++settled;
    }
  }
  EXPECT_EQ(rows, 8);
  EXPECT_DOUBLE_EQ(j.at("fraction_settled").get<double>(), settled / 8.0);
  if (have_gnuplot()) {
    EXPECT_TRUE(is_png(out / "settling_time.png"));
  }
}

// Issue 9: `--threads 2000` under `ulimit -v 3000000` aborted (exit 134). Now
// --threads is 1..1024, and threads that cannot start (here: the address
// space is full after a few hundred stacks) leave their points to the others:
// the same CSV as one thread, exit 0, and sweep.json says how many ran.
TEST(BatchCli, ThreadsThatCannotStartFallBackAndTooManyAreRefused) {
  const fs::path out = work_dir() / "threads";
  const std::string grid = " --x theta1:-0.5:0.5:40 --y theta1dot:-0.5:0.5:25 --set run.mode=ideal "
                           "--set run.duration_s=0.002 --no-plots --quiet ";
  expect_bad_input(run("sweep" + grid + "--threads 2000 --out " + out.string()), "--threads", "1..1024");
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer needs more address space than ulimit -v leaves";
#else
  const Outcome one = run("sweep" + grid + "--threads 1 --out " + (work_dir() / "threads1").string());
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const Outcome many = run("sweep" + grid + "--threads 1000 --out " + out.string(), "ulimit -v 3000000;");
  ASSERT_EQ(many.exit_code, 0) << many.err;
  EXPECT_EQ(slurp(out / "sweep.csv"), slurp(work_dir() / "threads1" / "sweep.csv"));
  const auto threads = nlohmann::json::parse(slurp(out / "sweep.json")).at("threads").get<unsigned>();
  EXPECT_GE(threads, 1U);
  EXPECT_LT(threads, 1000U);
#endif
}

}  // namespace
