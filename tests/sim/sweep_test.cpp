// The region-of-attraction sweep (host_sim/sweep.hpp): each class of outcome
// against the paper's thresholds or the loop's own check, the grid and shard
// arithmetic, reproducibility whatever the thread count, and shards that
// merge into exactly the unsharded result.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "ballwheel/sim/progress.hpp"
#include "ballwheel/sim/sweep.hpp"
#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;
using sim::Outcome;
namespace fs = std::filesystem;

sim::SweepSpec spec_of(const std::vector<std::string>& sets, const std::string& x, const std::string& y,
                       std::uint64_t seed = 1) {
  sim::SweepSpec spec;
  spec.base = sim::load_scenario("", sets);
  spec.grid.x = sim::parse_axis(x, "--x");
  spec.grid.y = sim::parse_axis(y, "--y");
  spec.grid.seed = seed;
  sim::validate(spec);
  return spec;
}

std::string csv_of(const sim::SweepSpec& spec, const std::vector<sim::SweepPoint>& points) {
  std::ostringstream os;
  sim::write_sweep_csv(os, spec.grid, points);
  return os.str();
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("ballwheel_sweep_test_" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

// The paper (ideal, continuous law, theta1_dot(0) = theta2(0) = theta2_dot(0) = 0):
// the voltage saturates from theta1(0) = 0.7505 rad and the ball leaves from 0.8 rad
// (Fig. 10: at 0.0976 s for 0.8 rad). 0.70, 0.765 and 0.83 rad sit clearly inside each
// band (a grid step of 0.065 rad), so the classes are the paper's, not a rounding.
TEST(Sweep, IdealModeClassesFollowThePapersThresholds) {
  const sim::SweepSpec spec = spec_of({"run.mode=ideal", "run.duration_s=10"}, "theta1:0.70:0.83:3", "theta2:0:0:1");
  const auto points = sim::run_sweep(spec, {}, 2);
  ASSERT_EQ(points.size(), 3U);
  EXPECT_DOUBLE_EQ(points[1].x_value, 0.765);
  EXPECT_EQ(points[0].result.outcome, Outcome::kSettled) << sim::to_string(points[0].result.outcome);
  EXPECT_LT(points[0].result.peak_abs_law_v, 20.0);
  EXPECT_EQ(points[1].result.outcome, Outcome::kSettledAfterSaturating) << sim::to_string(points[1].result.outcome);
  EXPECT_GT(points[1].result.peak_abs_law_v, 20.0);
  EXPECT_EQ(points[2].result.outcome, Outcome::kBallLeft) << sim::to_string(points[2].result.outcome);
  // Farther out than Fig. 10's 0.8 rad the ball leaves sooner than its 0.0976 s, and
  // certainly within the first 0.2 s (the law is saturated at -20 V from the start).
  EXPECT_GT(points[2].result.time_s, 0.0);
  EXPECT_LT(points[2].result.time_s, 0.0976);
  // Settled runs report a settling time inside the run; the 2 % band of 0.7 rad is
  // reached after several seconds with the slowest poles at -1 +- 14j (e^-t).
  EXPECT_GT(points[0].result.time_s, 2.0);
  EXPECT_LT(points[0].result.time_s, 9.0);
}

// The loop's own check (firmware/): |theta1| beyond controller.max_abs_theta1_rad
// latches theta1_out_of_range in the first tick. With the limit at 0.05 rad, a start
// at 0.02 rad is balanced, one at 0.1 rad faults at t = 0 with that reason.
TEST(Sweep, FirmwareModeReportsTheFaultAndItsReason) {
  const sim::SweepSpec spec =
      spec_of({"run.duration_s=6", "controller.max_abs_theta1_rad=0.05"}, "theta1:0.02:0.1:2", "theta2:0:0:1");
  const auto points = sim::run_sweep(spec, {}, 2);
  ASSERT_EQ(points.size(), 2U);
  EXPECT_EQ(points[0].result.outcome, Outcome::kSettled) << sim::to_string(points[0].result.outcome);
  EXPECT_EQ(points[1].result.outcome, Outcome::kFault) << sim::to_string(points[1].result.outcome);
  EXPECT_EQ(points[1].result.fault, firmware::FaultReason::kTheta1OutOfRange);
  EXPECT_DOUBLE_EQ(points[1].result.time_s, 0.0);
}

// The loop arms only inside its window (controller.arm_max_abs_theta1_rad, 0.15 rad by
// default): from 0.3 rad it refuses (and says why), the motor stays off and the run is
// "not armed", not "ball left"; with the window widened to 0.5 rad the same start settles.
TEST(Sweep, FirmwareModeOutsideTheArmingWindowIsNotArmed) {
  const auto narrow = sim::run_sweep(spec_of({"run.duration_s=6"}, "theta1:0.3:0.3:1", "theta2:0:0:1"), {}, 1);
  ASSERT_EQ(narrow.size(), 1U);
  EXPECT_EQ(narrow[0].result.outcome, Outcome::kNotArmed) << sim::to_string(narrow[0].result.outcome);
  EXPECT_EQ(narrow[0].result.arm, firmware::ArmResult::kRefusedTheta1);
  const auto wide = sim::run_sweep(
      spec_of({"run.duration_s=6", "controller.arm_max_abs_theta1_rad=0.5"}, "theta1:0.3:0.3:1", "theta2:0:0:1"), {}, 1);
  EXPECT_EQ(wide[0].result.outcome, Outcome::kSettled) << sim::to_string(wide[0].result.outcome);
  EXPECT_EQ(wide[0].result.arm, firmware::ArmResult::kArmed);
}

// 0.3 rad needs about 4 s to enter its 2 % band (slowest decay e^-t): a 1 s run is
// "not settled", and its time is the end of the run.
TEST(Sweep, ShortRunsAreNotSettledInTime) {
  const sim::SweepSpec spec = spec_of({"run.mode=ideal", "run.duration_s=1"}, "theta1:0.3:0.3:1", "theta2:0:0:1");
  const auto points = sim::run_sweep(spec, {}, 1);
  ASSERT_EQ(points.size(), 1U);
  EXPECT_EQ(points[0].result.outcome, Outcome::kNotSettled);
  EXPECT_DOUBLE_EQ(points[0].result.time_s, 1.0);
}

// N of (16) at t = 0 is m_b (g cos theta1 - (r_w + r_b) theta1_dot^2): at the top it is
// negative beyond sqrt(9.81 / 0.086) = 10.68 rad/s. Such a start is "ball left" at t = 0.
TEST(Sweep, StartsOffTheWheelAreBallLeftAtTimeZero) {
  const sim::SweepSpec spec =
      spec_of({"run.mode=ideal", "run.duration_s=1"}, "theta1dot:10.5:10.9:2", "theta2:0:0:1");
  const auto points = sim::run_sweep(spec, {}, 1);
  ASSERT_EQ(points.size(), 2U);
  EXPECT_GT(points[0].result.time_s, 0.0);  // 10.5 rad/s: still on the wheel at t = 0
  EXPECT_EQ(points[1].result.outcome, Outcome::kBallLeft);
  EXPECT_DOUBLE_EQ(points[1].result.time_s, 0.0);
  EXPECT_LT(points[1].result.min_normal_force_n, 0.0);
}

TEST(Sweep, GridIndexAxisValuesAndShardsPartitionTheGrid) {
  const sim::SweepSpec spec = spec_of({}, "theta1:-0.3:0.3:7", "theta2dot:-1:2:4");
  EXPECT_EQ(sim::grid_size(spec.grid), 28U);
  EXPECT_EQ(sim::axis_value(spec.grid.x, 0), -0.3);
  EXPECT_EQ(sim::axis_value(spec.grid.x, 6), 0.3);  // the end exactly, not -0.3 + 0.6
  EXPECT_DOUBLE_EQ(sim::axis_value(spec.grid.x, 3), 0.0);
  EXPECT_DOUBLE_EQ(sim::axis_value(spec.grid.y, 2), 1.0);
  const sim::Scenario s = sim::point_scenario(spec, 13);  // ix = 6, iy = 1
  EXPECT_EQ(s.initial[model::kTheta1], 0.3);
  EXPECT_DOUBLE_EQ(s.initial[model::kTheta2Dot], 0.0);
  EXPECT_EQ(s.initial[model::kTheta2], 0.0);  // not swept: the base scenario's
  std::multiset<std::size_t> all;
  for (std::size_t i = 0; i < 5; ++i) {
    for (const std::size_t k : sim::shard_indices(28, {i, 5})) {
      EXPECT_EQ(k % 5, i);
      all.insert(k);
    }
  }
  ASSERT_EQ(all.size(), 28U);
  std::size_t expected = 0;
  for (const std::size_t k : all) EXPECT_EQ(k, expected++);  // each index once
}

TEST(Sweep, BadAxesAndShardsNameTheOption) {
  auto error_of = [](auto&& f) {
    try {
      f();
    } catch (const sim::ScenarioError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(error_of([] { (void)sim::parse_axis("theta3:0:1:2", "--x"); }).rfind("--x: unknown variable 'theta3'", 0), 0U);
  EXPECT_EQ(error_of([] { (void)sim::parse_axis("theta1:0:1", "--y"); }).rfind("--y: ", 0), 0U);
  EXPECT_EQ(error_of([] { (void)sim::parse_axis("theta1:1:0:3", "--x"); }).rfind("--x: MAX", 0), 0U);
  EXPECT_EQ(error_of([] { (void)sim::parse_axis("theta1:0:1:0", "--x"); }).rfind("--x: COUNT", 0), 0U);
  EXPECT_EQ(error_of([] { (void)sim::parse_shard("2/2", "--shard"); }).rfind("--shard: I must be", 0), 0U);
  EXPECT_EQ(error_of([] { (void)sim::parse_shard("1of2", "--shard"); }).rfind("--shard: ", 0), 0U);
  EXPECT_NE(error_of([] { (void)spec_of({}, "theta1:-1.6:0:3", "theta2:0:0:1"); }).find("pi/2"), std::string::npos);
  EXPECT_NE(error_of([] { (void)spec_of({}, "theta2:0:1:3", "theta2:0:0:1"); }).find("--y"), std::string::npos);
}

// With sensor noise and tick jitter on, every run draws from its own streams
// (seeded from the base seed and its index): the map is the same on 1, 2 or 3
// threads, bit for bit, and another base seed changes the draws.
TEST(Sweep, ResultsDoNotDependOnTheThreadCount) {
  const std::vector<std::string> sets = {"run.duration_s=1", "sensors.ball_noise_std_rad=2e-3",
                                         "timing.tick_jitter_s=2e-5"};
  const sim::SweepSpec spec = spec_of(sets, "theta1:-0.1:0.1:4", "theta2dot:-0.4:0.4:3", 7);
  const std::string one = csv_of(spec, sim::run_sweep(spec, {}, 1));
  EXPECT_EQ(one, csv_of(spec, sim::run_sweep(spec, {}, 2)));
  EXPECT_EQ(one, csv_of(spec, sim::run_sweep(spec, {}, 3)));
  const auto points = sim::run_sweep(spec, {}, 2);
  std::set<std::uint64_t> seeds;
  for (const auto& p : points) seeds.insert(p.seed);
  EXPECT_EQ(seeds.size(), points.size());  // one stream per run
  const sim::SweepSpec other = spec_of(sets, "theta1:-0.1:0.1:4", "theta2dot:-0.4:0.4:3", 8);
  EXPECT_NE(one, csv_of(other, sim::run_sweep(other, {}, 2)));
}

TEST(Sweep, ShardsMergeIntoExactlyTheUnshardedSweep) {
  const sim::SweepSpec spec =
      spec_of({"run.duration_s=0.5", "sensors.ball_noise_std_rad=1e-3"}, "theta1:-0.2:0.2:5", "theta2:-1:1:3");
  const nlohmann::ordered_json spec_json = sim::sweep_spec_json(spec);
  const fs::path whole = fresh_dir("whole");
  sim::SweepRunInfo info;
  info.threads = 2;
  sim::write_sweep_directory(whole.string(), spec, sim::run_sweep(spec, {}, 2), info, false, nullptr);
  std::vector<std::string> dirs;
  for (std::size_t i = 0; i < 4; ++i) {
    const fs::path d = fresh_dir("shard" + std::to_string(i));
    sim::SweepRunInfo si;
    si.shard = {i, 4};
    si.threads = 1;
    sim::write_sweep_directory(d.string(), spec, sim::run_sweep(spec, si.shard, 1), si, false, nullptr);
    dirs.push_back(d.string());
  }
  std::reverse(dirs.begin(), dirs.end());  // any order
  const sim::MergedSweep m = sim::merge_sweeps(dirs);
  EXPECT_EQ(sim::sweep_spec_json(m.spec), spec_json);
  std::ostringstream merged;
  sim::write_sweep_csv(merged, spec.grid, m.points);
  EXPECT_EQ(merged.str(), slurp(whole / "sweep.csv"));

  auto merge_error = [](const std::vector<std::string>& d) {
    try {
      (void)sim::merge_sweeps(d);
    } catch (const sim::ScenarioError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(merge_error({dirs[0], dirs[1], dirs[2]}).find("is missing"), std::string::npos);
  EXPECT_NE(merge_error({dirs[0], dirs[0], dirs[1], dirs[2]}).find("twice"), std::string::npos);
  // A shard of another sweep (another seed) does not merge.
  sim::SweepSpec other = spec;
  other.grid.seed = 99;
  const fs::path foreign = fresh_dir("foreign");
  sim::SweepRunInfo fi;
  fi.shard = {0, 4};
  fi.threads = 1;
  sim::write_sweep_directory(foreign.string(), other, sim::run_sweep(other, fi.shard, 1), fi, false, nullptr);
  EXPECT_NE(merge_error({dirs[0], dirs[1], dirs[2], foreign.string()}).find("another sweep"), std::string::npos);
}

// The progress line: half done after 10 s means 10 s left at that rate; the bar is half full.
TEST(Progress, LineShowsTheRunsAndTheTimeLeftAtTheRateSoFar) {
  const std::string half = sim::format_progress(50, 100, 10.0, 20);
  EXPECT_EQ(half.rfind("[##########..........] ", 0), 0U) << half;
  EXPECT_NE(half.find("50/100 runs"), std::string::npos) << half;
  EXPECT_NE(half.find(" 50%"), std::string::npos) << half;
  EXPECT_NE(half.find("10.0 s elapsed, 10.0 s left"), std::string::npos) << half;
  const std::string start = sim::format_progress(0, 100, 0.5, 20);
  EXPECT_EQ(start.find("left"), std::string::npos) << start;  // no rate yet
  const std::string done = sim::format_progress(100, 100, 125.0, 20);
  EXPECT_NE(done.find("2 min 05 s elapsed"), std::string::npos) << done;
  EXPECT_EQ(done.find("left"), std::string::npos) << done;
}

}  // namespace
