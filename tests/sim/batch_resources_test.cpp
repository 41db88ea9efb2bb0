// Resources of the batch commands (issue 9): a sweep's memory does not grow
// with the runs' duration (rows handed to a sink and summarised, not kept);
// a worker thread that cannot start leaves its share to the others instead
// of aborting; an integrator failure is reported and leaks nothing (the asan
// preset's leak check is what fails otherwise).
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "ballwheel/sim/batch.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/plant_integrator.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"

namespace {

namespace sim = ballwheel::sim;

const std::string kScenarios = BALLWHEEL_SCENARIO_DIR;

std::string csv_of(const sim::RunResult& r) {
  std::ostringstream os;
  sim::write_csv(os, r);
  return os.str();
}

// The streamed rows are the kept rows, bit for bit (same CSV), the streamed
// RunResult keeps none, and the streamed summary classifies the run exactly as
// the kept rows' summary: with taps (stretches), a separation, a fault.
TEST(BatchResources, RowsHandedToASinkAreTheKeptRowsAndNoneIsKept) {
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      {"paper_experiment.toml", {"run.duration_s=9", "disturbance.tap_time_s=[2, 7.6, 7.6, 20]",
                                 "disturbance.tap_theta1_dot_rad_s=[0.1, 0.3, -0.1, 1]"}},
      {"fig10_ball_leaves.toml", {"run.mode=ideal"}},
      {"fig10_ball_leaves.toml", {}},
      {"saturation_boundary.toml", {"run.mode=sampled", "run.duration_s=3"}},
  };
  for (const auto& [file, sets] : cases) {
    SCOPED_TRACE(file);
    const sim::Scenario s = sim::load_scenario(kScenarios + "/" + file, sets);
    const sim::RunResult kept = sim::simulate(s);
    sim::RunResult streamed_rows;
    sim::SummaryBuilder builder(s);
    const sim::RunResult streamed = sim::simulate(s, [&](const sim::Row& row) {
      streamed_rows.rows.push_back(row);
      builder.add(row);
    });
    EXPECT_TRUE(streamed.rows.empty());
    EXPECT_EQ(csv_of(streamed_rows), csv_of(kept));
    const sim::RunOutcome a = sim::classify(kept, sim::summarize(kept));
    const sim::RunOutcome b = sim::classify(streamed, builder.finish(streamed));
    EXPECT_EQ(a.outcome, b.outcome);
    EXPECT_EQ(a.time_s, b.time_s);
    EXPECT_EQ(a.peak_abs_theta1_rad, b.peak_abs_theta1_rad);
    EXPECT_EQ(a.peak_abs_law_v, b.peak_abs_law_v);
    EXPECT_EQ(a.min_normal_force_n, b.min_normal_force_n);
    EXPECT_EQ(a.ticks, b.ticks);
    // The summary's peak is the largest |theta1| of the rows (an independent pass).
    double peak = 0.0;
    for (const sim::Row& row : kept.rows) peak = std::max(peak, std::fabs(row.x[0]));
    EXPECT_EQ(sim::summarize(kept).peak_abs_theta1_rad, peak);
  }
}

// Issue 9: `--threads 2000` under `ulimit -v 3000000` aborted (exit 134):
// std::system_error escaped while threads ran. In a child process whose
// address space leaves room for a few dozen thread stacks, 1000 workers are
// asked for: the ones that start do every index once.
TEST(BatchResources, WorkersThatCannotStartLeaveTheirShareToTheOthers) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reserves terabytes of address space: RLIMIT_AS cannot be used under it";
#else
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    long pages = 0;
    std::ifstream("/proc/self/statm") >> pages;
    const auto vm = static_cast<rlim_t>(pages) * static_cast<rlim_t>(::sysconf(_SC_PAGESIZE));
    const rlimit limit{vm + (256U << 20U), vm + (256U << 20U)};  // room for about 30 stacks of 8 MB
    if (::setrlimit(RLIMIT_AS, &limit) != 0) ::_exit(10);
    constexpr std::size_t kJobs = 5000;
    std::vector<std::atomic<int>> hits(kJobs);
    unsigned workers = 0;
    try {
      workers = sim::run_parallel(kJobs, 1000, [&](std::size_t i) { ++hits[i]; });
    } catch (...) {
      ::_exit(11);
    }
    for (const auto& h : hits) {
      if (h.load() != 1) ::_exit(12);
    }
    ::_exit(workers >= 1 && workers < 1000 ? 0 : 13);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status)) << "the child died: " << status;
  EXPECT_EQ(WEXITSTATUS(status), 0) << "10: setrlimit, 11: threw, 12: an index not done once, 13: all 1000 started";
#endif
}

TEST(BatchResources, ThreadsAreBoundedAndNoThreadAtAllIsAnError) {
  EXPECT_EQ(sim::worker_count(5000), sim::kMaxThreads);
  EXPECT_GE(sim::worker_count(0), 1U);
  EXPECT_EQ(sim::run_parallel(3, 8, [](std::size_t) {}), 3U);  // no more workers than jobs
}

/// A right-hand side that is NaN from t = 1 ms on: ERKStep's error test fails.
class Poisoned final : public sim::OdeSystem {
 public:
  [[nodiscard]] std::size_t dimension() const override { return 4; }
  void derivative(double t_s, const sim::StateVector& x, sim::StateVector& dx) override {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    dx = t_s > 1e-3 ? sim::StateVector{nan, nan, nan, nan} : sim::StateVector{x[1], 0.0, x[3], 0.0};
  }
  double root(double /*t_s*/, const sim::StateVector& /*x*/) override { return 1.0; }
};

// Issue 9: the flag name from ERKStepGetReturnFlagName (malloc'ed) was never
// freed. The failure is reported with it; LeakSanitizer (asan preset) checks
// that nothing is left when the test process ends.
TEST(BatchResources, AnIntegratorFailureNamesTheFlagAndLeaksNothing) {
  Poisoned f;
  sim::PlantIntegrator integrator(f, 0.0, sim::StateVector{0.1, 0.0, 0.0, 0.0}, sim::IntegratorOptions{});
  double t = 0.0;
  sim::StateVector x{};
  EXPECT_EQ(integrator.advance(1e-3, t, x), sim::AdvanceStatus::kReachedStopTime);
  for (int i = 0; i < 3; ++i) {  // three failures, three flag names
    try {
      (void)integrator.advance(2e-3 + i * 1e-3, t, x);
      ADD_FAILURE() << "a NaN derivative was integrated";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("ERKStepEvolve failed: ARK_"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
