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

#include "mismatch_criterion.hpp"
#include "sim_helpers.hpp"

namespace {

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

}  // namespace
