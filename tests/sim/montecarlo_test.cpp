// Monte Carlo over model mismatch (host_sim/montecarlo.hpp): the draws have the
// requested distribution, only the plant varies (the controller keeps Table 1),
// the statistics are those of their textbook definitions, and the results do not
// depend on the thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "ballwheel/sim/montecarlo.hpp"
#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;
using sim::Outcome;

sim::MonteCarloSpec spec_of(const std::vector<std::string>& sets, const std::vector<std::string>& spreads,
                            std::size_t runs, sim::Distribution d = sim::Distribution::kNormal) {
  sim::MonteCarloSpec spec;
  spec.base = sim::load_scenario("", sets);
  spec.runs = runs;
  spec.seed = 3;
  spec.distribution = d;
  for (const std::string& s : spreads) sim::apply_spread(spec, s, "--spread");
  sim::validate(spec);
  return spec;
}

struct Moments {
  double mean = 0.0;
  double std = 0.0;
  double min = 1e300;
  double max = -1e300;
};

Moments ball_mass_moments(const sim::MonteCarloSpec& spec, std::size_t n) {
  Moments m;
  double sum = 0.0;
  double sum2 = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = sim::sample_plant(spec, i).ball_mass_kg / 0.042;
    sum += r;
    sum2 += r * r;
    m.min = std::min(m.min, r);
    m.max = std::max(m.max, r);
  }
  m.mean = sum / static_cast<double>(n);
  m.std = std::sqrt(sum2 / static_cast<double>(n) - m.mean * m.mean);
  return m;
}

// Normal, relative std 0.1, truncated at 3 sigma: the truncated normal's std is
// sqrt(1 - 6 phi(3) / (2 Phi(3) - 1)) = 0.98664 of the untruncated one, so 0.098664.
// With n = 20000 draws the mean's standard error is 0.1 / sqrt(n) = 7.1e-4 and the
// std's about 0.1 / sqrt(2 n) = 5e-4: tolerances of 4 standard errors.
TEST(MonteCarlo, NormalDrawsHaveTheRequestedRelativeSpread) {
  const auto spec = spec_of({}, {"ball_mass_kg=0.1"}, 1);
  const Moments m = ball_mass_moments(spec, 20000);
  EXPECT_NEAR(m.mean, 1.0, 4 * 7.1e-4);
  EXPECT_NEAR(m.std, 0.098664, 4 * 5e-4);
  EXPECT_GE(m.min, 1.0 - 3 * 0.1 - 1e-12);  // the truncation
  EXPECT_LE(m.max, 1.0 + 3 * 0.1 + 1e-12);
  // The other parameters are not drawn: exactly Table 1.
  const auto p = sim::sample_plant(spec, 5);
  EXPECT_EQ(p.wheel_inertia_kg_m2, 1.71e-3);
  EXPECT_EQ(p.motor_constant_n_m_per_a, 0.0662);
  EXPECT_EQ(p.gravity_m_s2, 9.81);
}

// Uniform with relative std 0.1: p0 (1 + sqrt(3) 0.1 u), u ~ U[-1, 1): the bounds are
// 1 -+ 0.1732 and the std 0.1 (u's std is 1/sqrt(3)); same standard errors as above.
TEST(MonteCarlo, UniformDrawsHaveTheRequestedRelativeSpread) {
  const auto spec = spec_of({}, {"ball_mass_kg=0.1"}, 1, sim::Distribution::kUniform);
  const Moments m = ball_mass_moments(spec, 20000);
  EXPECT_NEAR(m.mean, 1.0, 4 * 7.1e-4);
  EXPECT_NEAR(m.std, 0.1, 4 * 5e-4);
  EXPECT_GE(m.min, 1.0 - std::sqrt(3.0) * 0.1);
  EXPECT_LT(m.max, 1.0 + std::sqrt(3.0) * 0.1);
  EXPECT_LT(m.min, 1.0 - 0.17);  // and they reach the bounds
  EXPECT_GT(m.max, 1.0 + 0.17);
}

TEST(MonteCarlo, OnlyThePlantVariesTheControllerKeepsTable1) {
  const auto spec = spec_of({}, {"all=0.05"}, 10);
  const sim::Scenario s = sim::run_scenario(spec, 4);
  const auto t1 = model::table1<double>();
  EXPECT_EQ(s.loop.model.ball_mass_kg, t1.ball_mass_kg);
  EXPECT_EQ(s.loop.model.wheel_inertia_kg_m2, t1.wheel_inertia_kg_m2);
  EXPECT_NE(s.plant.ball_mass_kg, t1.ball_mass_kg);
  EXPECT_NE(s.plant.wheel_inertia_kg_m2, t1.wheel_inertia_kg_m2);
  EXPECT_EQ(s.plant.gravity_m_s2, t1.gravity_m_s2);  // "all" leaves g alone
  // The loop's model is the controller's: the float Table 1.
  const firmware::LoopConfig cfg = sim::loop_config(s);
  EXPECT_EQ(cfg.plant.ball_mass_kg, 0.042F);
}

// A spread of 1e-9 changes the plant by a part in a billion: in the smooth sampled
// mode every run then settles exactly when the nominal run does (the same tick).
TEST(MonteCarlo, NegligibleSpreadReproducesTheNominalRun) {
  const std::vector<std::string> sets = {"run.mode=sampled", "run.duration_s=6", "initial.theta1_rad=-0.08",
                                         "initial.theta2_rad=0.08"};
  const sim::RunOutcome nominal = sim::run_and_classify(sim::load_scenario("", sets));
  ASSERT_EQ(nominal.outcome, Outcome::kSettled);
  const auto spec = spec_of(sets, {"all=1e-9"}, 6);
  for (const sim::MonteCarloRun& r : sim::run_montecarlo(spec, 2)) {
    EXPECT_EQ(r.result.outcome, Outcome::kSettled);
    EXPECT_EQ(r.result.time_s, nominal.time_s);
  }
}

TEST(MonteCarlo, ResultsDoNotDependOnTheThreadCount) {
  const auto spec = spec_of({"run.duration_s=1", "initial.theta1_rad=0.05", "sensors.ball_noise_std_rad=1e-3"},
                            {"all=0.1"}, 10);
  auto csv = [&](unsigned threads) {
    std::ostringstream os;
    sim::write_montecarlo_csv(os, sim::run_montecarlo(spec, threads));
    return os.str();
  };
  const std::string one = csv(1);
  EXPECT_EQ(one, csv(2));
  EXPECT_EQ(one, csv(3));
}

TEST(MonteCarlo, StatisticsFollowTheirDefinitions) {
  std::vector<sim::MonteCarloRun> runs(10);
  const double times[] = {1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0};
  for (std::size_t i = 0; i < 10; ++i) {
    runs[i].index = i;
    if (i < 8) {
      runs[i].result.outcome = i == 7 ? Outcome::kSettledAfterSaturating : Outcome::kSettled;
      runs[i].result.time_s = times[i];
    } else {
      runs[i].result.outcome = i == 8 ? Outcome::kFault : Outcome::kBallLeft;
    }
  }
  const sim::SettlingStats st = sim::settling_stats(runs);
  EXPECT_EQ(st.settled, 8U);
  EXPECT_DOUBLE_EQ(st.fraction_settled, 0.8);
  // Wilson score interval for 8 of 10 at 95 % (z = 1.96): 0.4902..0.9433.
  EXPECT_NEAR(st.wilson95_low, 0.4902, 1e-4);
  EXPECT_NEAR(st.wilson95_high, 0.9433, 1e-4);
  EXPECT_DOUBLE_EQ(st.median_s, 4.5);
  EXPECT_DOUBLE_EQ(st.mean_s, 4.5);
  EXPECT_DOUBLE_EQ(st.p95_s, 8.0);  // nearest rank: ceil(0.95 * 8) = 8th
  EXPECT_EQ(st.counts[static_cast<std::size_t>(Outcome::kFault)], 1U);
  const auto h = sim::settling_histogram(runs, 7);
  ASSERT_EQ(h.size(), 7U);
  std::size_t total = 0;
  for (const auto& b : h) total += b.count;
  EXPECT_EQ(total, 8U);
  EXPECT_DOUBLE_EQ(h.front().low_s, 1.0);
  EXPECT_DOUBLE_EQ(h.back().high_s, 8.0);
  EXPECT_EQ(h.back().count, 2U);  // 7 and 8: the largest falls in the last bin
}

TEST(MonteCarlo, BadSpreadsNameTheOption) {
  sim::MonteCarloSpec spec;
  auto error_of = [&](auto&& f) {
    try {
      f();
    } catch (const sim::ScenarioError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(error_of([&] { sim::validate(spec); }).rfind("--spread: no parameter varies", 0), 0U);
  EXPECT_EQ(error_of([&] { sim::apply_spread(spec, "ball_weight=0.1", "--spread"); })
                .rfind("--spread: unknown parameter 'ball_weight'", 0),
            0U);
  EXPECT_EQ(error_of([&] { sim::apply_spread(spec, "ball_mass_kg=-1", "--spread"); }).rfind("--spread: ", 0), 0U);
  sim::apply_spread(spec, "ball_mass_kg=0.4", "--spread");  // can reach zero within 3 sigma
  EXPECT_NE(error_of([&] { sim::validate(spec); }).find("keep it below 0.333333"), std::string::npos);
  EXPECT_EQ(error_of([&] { (void)sim::parse_distribution("gauss", "--distribution"); }).rfind("--distribution: ", 0),
            0U);
}

}  // namespace
