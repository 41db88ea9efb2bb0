// Determinism: the same scenario and seed give bit-identical output, with the
// sensor noise and the tick jitter on; another seed gives other output; and
// simulators on two threads at once do not disturb each other (no global state).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "ballwheel/sim/output.hpp"
#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;
namespace fs = std::filesystem;

const std::vector<std::string> kNoisy = {"sensors.ball_noise_std_rad=5e-4", "timing.tick_jitter_s=2e-5",
                                         "run.duration_s=3"};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / "ballwheel_determinism_test" / name;
  fs::remove_all(d);
  return d;
}

fs::path write_run(const std::vector<std::string>& sets, const std::string& name) {
  const sim::RunResult r = simtest::run_file("paper_experiment.toml", sets);
  const fs::path d = fresh_dir(name);
  sim::write_result_directory(d.string(), r, sim::summarize(r), sim::WriteOptions{false, nullptr});
  return d;
}

TEST(Determinism, SameSeedGivesIdenticalFiles) {
  std::vector<std::string> sets = kNoisy;
  sets.push_back("sensors.seed=11");
  const fs::path a = write_run(sets, "a");
  const fs::path b = write_run(sets, "b");
  const std::string csv = slurp(a / "trajectory.csv");
  EXPECT_GT(csv.size(), 100000U);
  EXPECT_EQ(csv, slurp(b / "trajectory.csv"));
  EXPECT_EQ(slurp(a / "summary.json"), slurp(b / "summary.json"));
}

TEST(Determinism, AnotherSeedGivesAnotherTrajectory) {
  std::vector<std::string> s1 = kNoisy;
  s1.push_back("sensors.seed=11");
  std::vector<std::string> s2 = kNoisy;
  s2.push_back("sensors.seed=12");
  const sim::RunResult a = simtest::run_file("paper_experiment.toml", s1);
  const sim::RunResult b = simtest::run_file("paper_experiment.toml", s2);
  // The noise is really drawn (and the seed really used): the sampled noise and
  // the tick instants differ from the first tick with jitter on.
  EXPECT_NE(a.rows[1].ball_noise_rad, b.rows[1].ball_noise_rad);
  EXPECT_NE(a.rows[1].t_s, b.rows[1].t_s);
  EXPECT_NE(a.rows[1000].x[0], b.rows[1000].x[0]);
}

TEST(Determinism, SimulatorsOnTwoThreadsGiveTheSequentialResult) {
  std::vector<std::string> sets = kNoisy;
  sets.push_back("sensors.seed=5");
  const sim::Scenario s = sim::load_scenario(simtest::kScenarioDir + "/paper_experiment.toml", sets);
  const sim::RunResult sequential = sim::simulate(s);
  sim::RunResult r1;
  sim::RunResult r2;
  std::thread t1([&] { r1 = sim::simulate(s); });
  std::thread t2([&] { r2 = sim::simulate(s); });
  t1.join();
  t2.join();
  std::ostringstream a, b, c;
  sim::write_csv(a, sequential);
  sim::write_csv(b, r1);
  sim::write_csv(c, r2);
  EXPECT_EQ(a.str(), b.str());
  EXPECT_EQ(a.str(), c.str());
}

}  // namespace
