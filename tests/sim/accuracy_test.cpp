// The integrator's own accuracy: the same run at the default tolerance and at a
// 100x tighter one must agree. Quantization is off (the hal/host seam), so the
// closed loop is a continuous map of the plant state and a difference measures
// the integrator, not a flipped ADC code.
#include <gtest/gtest.h>

#include <cmath>

#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;

struct Deviation {
  double theta1_rad = 0.0, theta2_rad = 0.0, u_v = 0.0;
};

Deviation compare(const std::vector<std::string>& sets) {
  std::vector<std::string> loose = sets;
  loose.push_back("integrator.relative_tolerance=1e-8");
  loose.push_back("integrator.absolute_tolerance=1e-10");
  std::vector<std::string> tight = sets;
  tight.push_back("integrator.relative_tolerance=1e-10");
  tight.push_back("integrator.absolute_tolerance=1e-12");
  const sim::RunResult a = simtest::run_file("paper_experiment.toml", loose);
  const sim::RunResult b = simtest::run_file("paper_experiment.toml", tight);
  EXPECT_EQ(a.rows.size(), b.rows.size());
  Deviation d;
  for (std::size_t i = 0; i < std::min(a.rows.size(), b.rows.size()); ++i) {
    d.theta1_rad = std::max(d.theta1_rad, std::fabs(a.rows[i].x[0] - b.rows[i].x[0]));
    d.theta2_rad = std::max(d.theta2_rad, std::fabs(a.rows[i].x[2] - b.rows[i].x[2]));
    d.u_v = std::max(d.u_v, std::fabs(a.rows[i].u_v - b.rows[i].u_v));
  }
  return d;
}

TEST(IntegratorAccuracy, FirmwareModeAgreesWithA100xTighterTolerance) {
  // Noise-free, quantization-free, the paper's experiment with its tap.
  const Deviation d = compare({"sensors.quantize=false"});
  // The loop computes in float: a 1e-12 rad difference in the plant can round a
  // measured angle to the neighbouring float (7e-9 rad at 0.08 rad), after which
  // the commanded voltage differs by a few float steps (~1e-6 V). Observed:
  // 1e-8 rad (theta1), 9e-8 rad (theta2), 1.2e-6 V. Bounds 10x that. (A missing
  // per-tick restart is an error both tolerances share, 1.7e-5 rad in the
  // integrator bench: the SciPy comparisons in paper_experiment_test and
  // separation_test catch that one.)
  EXPECT_LT(d.theta1_rad, 1e-7);
  EXPECT_LT(d.theta2_rad, 1e-6);
  EXPECT_LT(d.u_v, 1e-5);
}

TEST(IntegratorAccuracy, IdealModeAgreesWithA100xTighterTolerance) {
  // All double: the only difference left is the integrator's. rtol 1e-8 of
  // |theta| <= 0.1 rad allows 1e-9 rad per step; the stop time at every 1 ms
  // row keeps the steps short, and the observed difference is 5e-15 rad.
  const Deviation d = compare({"run.mode=ideal"});
  EXPECT_LT(d.theta1_rad, 1e-9);
  EXPECT_LT(d.theta2_rad, 1e-9);
}

}  // namespace
