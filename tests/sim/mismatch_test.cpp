// docs/safety.md's table of the model mismatch the loop tolerates stays true.
// The bounds are golden values, the output of tools/mismatch_tolerance.cpp
// (bisection to 0.1 % between a balancing and a failing fraction,
// mismatch_criterion.hpp) at the commit that wrote the table; rerun it and
// update both when the loop changes. Within a few percent of a bound the
// outcome flips back and forth with the fraction (the fast pole pair is barely
// damped there, and the quantized loop's limit cycle decides whether the last
// second stays below 2e-3 rad), so this test checks 0.8x each bound (must
// balance) and 1.2x (must fail), where the tool's scan is steady.
#include <gtest/gtest.h>

#include <string>

#include "ballwheel/sim/design.hpp"
#include "mismatch_criterion.hpp"
#include "sim_helpers.hpp"

namespace {

namespace sim = ballwheel::sim;

struct Point {
  const char* key;
  double fraction;
  bool balances;
};

TEST(ModelMismatchTable, TheDocumentedRangesBalanceAndTheDocumentedFailuresFail) {
  const Point points[] = {
      // bisected bound:  I_w -88.5 % (below it only the frozen check trips, now and then), +13.8 %
      {"wheel_inertia_fraction", 0.8 * -0.885, true},      {"wheel_inertia_fraction", 0.8 * 0.138, true},
      {"wheel_inertia_fraction", 1.2 * 0.138, false},
      // K_m -7.2 %, +188.9 %
      {"motor_constant_fraction", 0.8 * -0.072, true},     {"motor_constant_fraction", 1.2 * -0.072, false},
      {"motor_constant_fraction", 0.8 * 1.889, true},      {"motor_constant_fraction", 1.2 * 1.889, false},
      // R_a -82.4 % (below it the frozen check trips at some fractions, not all), +13.1 %
      {"armature_resistance_fraction", 0.8 * -0.824, true}, {"armature_resistance_fraction", 0.8 * 0.131, true},
      {"armature_resistance_fraction", 1.2 * 0.131, false},
      // m_b: none below (to -99 %), +306.2 %
      {"ball_mass_fraction", -0.99, true},                 {"ball_mass_fraction", 0.8 * 3.062, true},
      {"ball_mass_fraction", 1.2 * 3.062, false},
      // r_b: none below, +47.0 %
      {"ball_radius_fraction", -0.99, true},               {"ball_radius_fraction", 0.8 * 0.470, true},
      {"ball_radius_fraction", 1.2 * 0.470, false},
  };
  for (const Point& p : points) {
    const auto o = ballwheel::simtest::run_mismatch(ballwheel::simtest::kScenarioDir, p.key, p.fraction);
    EXPECT_EQ(o.balances, p.balances) << p.key << " " << p.fraction << ": " << o.why;
  }
}

// Where the loop itself goes unstable, beside where the pass test above fails:
// the sampled loop linearized at the top (control/sampled_loop.hpp: the law's
// K_x, the 50 Hz second-order velocity filter on backward differences, the
// 1 ms zero-order hold) on the mismatched plant. Expected values from
// tests/sim/reference/linear_mismatch_bounds.py (NumPy/SciPy, no shared code):
// I_w +27.72 %, R_a +26.52 %, K_m -13.93 %, the nominal loop's spectral
// radius 1 - 9.06e-4 (the slowest mode decays at 0.906 /s: the filter's lag
// takes 9 % of the design pair -1 +- 14j's damping). An independent review of
// the control results found +27.7 % and +26.5 % too; its -15.6 % for K_m is
// the continuous loop's (the script: -15.56 %), without sampling and filter.
TEST(ModelMismatchTable, TheLinearStabilityBoundsAreTheSampledLoopsEigenvalues) {
  const sim::Scenario s = sim::load_scenario(ballwheel::simtest::kScenarioDir + "/paper_experiment.toml", {});
  using P = ballwheel::model::PlantParameters<double>;
  EXPECT_NEAR(1.0 - sim::sampled_loop_spectral_radius(s, &P::wheel_inertia_kg_m2, 0.0), 9.0605e-4, 1e-8);
  EXPECT_NEAR(sim::linear_mismatch_bound(s, &P::wheel_inertia_kg_m2, 1, 10.0), 0.2772, 2e-4);
  EXPECT_NEAR(sim::linear_mismatch_bound(s, &P::armature_resistance_ohm, 1, 10.0), 0.2652, 2e-4);
  EXPECT_NEAR(sim::linear_mismatch_bound(s, &P::motor_constant_n_m_per_a, -1, -0.99), -0.1393, 2e-4);
  // Either side of a bound the radius crosses 1.
  const double b = sim::linear_mismatch_bound(s, &P::wheel_inertia_kg_m2, 1, 10.0);
  EXPECT_LT(sim::sampled_loop_spectral_radius(s, &P::wheel_inertia_kg_m2, b - 2e-3), 1.0);
  EXPECT_GT(sim::sampled_loop_spectral_radius(s, &P::wheel_inertia_kg_m2, b + 2e-3), 1.0);
}

}  // namespace
