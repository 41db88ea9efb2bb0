// The paper's experiment (Figs. 6-9) through the real loop at 1 kHz, with the
// rig's quantization: theta1(0) = -0.08 rad, theta2(0) = 0.08 rad, the tap at
// 7.6 s. Run for 14 s instead of the file's 10 s so that the recovery after the
// tap can be seen to end (the slowest closed-loop poles, -1 +- 14j, decay as
// e^-t: 2.4 s after the tap is not enough to re-enter the band).
#include <gtest/gtest.h>

#include <cmath>

#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;
using simtest::max_over;

// One ball-ADC step: 3.0 V / 4096 through 0.1507 V/V and 9.2 V/rad (docs/hardware.md).
constexpr double kAdcLsbRad = 3.0 / 4096.0 / (0.1507 * 9.2);  // 5.28e-4 rad
// Settled bound: 3 ADC steps (1.6e-3 rad, 0.091 deg). The loop cannot see |theta1|
// below half a step, and the wheel's 7.85e-4 rad count step enters
// xi1 = r theta1 - c theta2 like (c / r) 7.85e-4 = 2e-4 rad of theta1; the
// quantized loop therefore limit-cycles around the top with an amplitude of a
// few steps, not zero.
constexpr double kSettledRad = 3.0 * kAdcLsbRad;

const sim::RunResult& paper_run() {
  static const sim::RunResult r = simtest::run_file("paper_experiment.toml", {"run.duration_s=14"});
  return r;
}

TEST(PaperExperiment, BallSettlesAtTheTopBeforeTheTap) {
  const sim::RunResult& r = paper_run();
  EXPECT_LT(max_over(r, 5.0, 7.6, [](const sim::Row& row) { return row.x[model::kTheta1]; }), kSettledRad);
  const sim::Summary sm = sim::summarize(r);
  EXPECT_TRUE(sm.initial.settled);
  // Fig. 6: the response has died out within about 5 s (slowest envelope e^-t:
  // 0.08 rad e^-5 = 5e-4 rad, one ADC step).
  EXPECT_LT(sm.initial.time_s, 5.5);
}

TEST(PaperExperiment, VoltageNeverSaturates) {
  const sim::RunResult& r = paper_run();
  for (const sim::Row& row : r.rows) {
    EXPECT_EQ(row.law_flags & control::kLawSaturated, 0) << row.t_s;
    EXPECT_LT(std::fabs(row.u_v), 20.0) << row.t_s;
  }
  EXPECT_FALSE(sim::summarize(r).saturated);
}

TEST(PaperExperiment, NormalForceStaysPositiveNearBallWeight) {
  // Fig. 9: N stays near m_b g = 0.412 N. With |theta1| <= 0.09 rad and
  // |theta1_dot| <= 1 rad/s in this run, (16) gives N >= 0.407 N; 0.95 m_b g
  // leaves room for the tap.
  const double weight_n = simtest::Table1::mb * simtest::Table1::g;
  const sim::RunResult& r = paper_run();
  for (const sim::Row& row : r.rows) EXPECT_GT(row.normal_force_n, 0.95 * weight_n) << row.t_s;
  EXPECT_FALSE(r.separation.has_value());
}

TEST(PaperExperiment, LoopBalancesThroughoutAndRecoversFromTheTap) {
  const sim::RunResult& r = paper_run();
  EXPECT_FALSE(r.fault.has_value());
  for (const sim::Row& row : r.rows) {
    ASSERT_EQ(row.mode, static_cast<std::uint8_t>(firmware::Mode::kBalancing)) << row.t_s;
  }
  const auto theta1 = [](const sim::Row& row) { return row.x[model::kTheta1]; };
  // The tap really disturbs the ball (a 0.3 rad/s jump: tens of ADC steps)...
  const double disturbed = max_over(r, 7.6, 8.6, theta1);
  EXPECT_GT(disturbed, 20.0 * kAdcLsbRad);
  // ...and the loop brings it back to the same settled band as before.
  EXPECT_LT(max_over(r, 12.5, 14.0, theta1), kSettledRad);
  const sim::Summary sm = sim::summarize(r);
  ASSERT_EQ(sm.taps.size(), 1U);
  EXPECT_TRUE(sm.taps[0].settled);
}

TEST(PaperExperiment, QuantizationFreeLoopMatchesTheIndependentSampledReference) {
  // tests/sim/reference/sampled_loop_reference.py: the paper's law sampled at
  // 1 kHz in SciPy (double, DOP853 rtol 1e-12, Butterworth from scipy.signal),
  // exact sensors, no tap. Printed values:
  struct Probe {
    double t_s, theta1_rad, theta2_rad, u_v;
  };
  const Probe probes[] = {
      {0.1, -4.076411641956e-03, 4.917252275779e-01, 5.275826716e-01},
      {0.5, -5.343966711127e-02, -6.328832782036e-02, 1.084741653e+00},
      {1.0, -1.347912463601e-02, -9.826628275077e-02, 3.386521628e-01},
      {2.0, 1.470401109598e-02, 7.588429243490e-02, -2.545909436e-01},
      {5.0, -1.025057220256e-03, -5.887100625495e-03, 2.121788423e-02},
  };
  const sim::RunResult r = simtest::run_file(
      "paper_experiment.toml", {"sensors.quantize=false", "run.duration_s=5", "disturbance.tap_time_s=[]",
                                "disturbance.tap_theta1_dot_rad_s=[]"});
  for (const Probe& p : probes) {
    const sim::Row& row = r.rows.at(static_cast<std::size_t>(std::lround(p.t_s / 1e-3)));
    ASSERT_NEAR(row.t_s, p.t_s, 1e-12);
    // The loop is single precision (float coefficients, law and filter) and the
    // reference double: observed differences up to 7e-8 rad (theta1), 6e-7 rad
    // (theta2), 2e-6 V. Bounds 5e-7 rad, 5e-6 rad, 2e-5 V: float rounding grown
    // over 5000 ticks, yet 100x below the 1e-4 rad that a one-tick shift in the
    // sampling, the hold or the velocity estimate would make.
    EXPECT_NEAR(row.x[model::kTheta1], p.theta1_rad, 5e-7) << p.t_s;
    EXPECT_NEAR(row.x[model::kTheta2], p.theta2_rad, 5e-6) << p.t_s;
    EXPECT_NEAR(row.u_v, p.u_v, 2e-5) << p.t_s;
  }
}

}  // namespace
