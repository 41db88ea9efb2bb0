// The saturation boundary of the paper's results section: "the control voltage
// becomes saturated when theta1(0) reaches 0.7505 rad" (at rest, theta2(0) = 0).
#include <gtest/gtest.h>

#include <cmath>

#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;

sim::Summary run_at(double theta1_rad, const char* mode) {
  const sim::RunResult r = simtest::run_file(
      "saturation_boundary.toml",
      {"initial.theta1_rad=" + std::to_string(theta1_rad), std::string("run.mode=") + mode, "run.duration_s=0.5"});
  return sim::summarize(r);
}

/// (37) with (42) at rest at (theta1, 0, 0, 0), from the paper's coefficients:
/// xi = (r th, 0, m sin th, 0), L_f^4 h = m b sin th cos th, L_g L_f^3 h = c m cos th.
double paper_u_at_rest(double th) {
  using T = simtest::Table1;
  const double D = 7 * T::Iw + 2 * T::rw * T::rw * T::mb;
  const double b = T::g * (5 * T::Iw + 2 * T::rw * T::rw * T::mb) / (D * T::R);
  const double c = 2 * T::rw * T::Km / (T::Ra * D * T::R);
  const double q = 2 * T::g * T::rw * T::mb / D;
  const double r = 7 * T::Km / (T::Ra * D);
  const double m = b * r - c * q;
  const double v = -2019.25 * r * th - 215.25 * m * std::sin(th);
  return (v - m * b * std::sin(th) * std::cos(th)) / (c * m * std::cos(th));
}

TEST(SaturationBoundary, IdealModeSaturatesAt0p7505ButNotAt0p74) {
  // SciPy (DOP853, rtol 1e-12, unsaturated law sampled every 1 ms as the rows
  // are): peak |u| 20.0050 V at 0.7505 rad, 19.6223 V at 0.74 rad; the peak
  // crosses 20 V at 0.75036 rad (0.75035 rad for the continuous peak), so the
  // paper's 0.7505 is "at or just above" the boundary. Tolerance 2e-3 V: the
  // integrator's error is far smaller; the margin covers sampling the peak.
  const sim::Summary at = run_at(0.7505, "ideal");
  EXPECT_TRUE(at.saturated);
  EXPECT_NEAR(at.peak_abs_law_v, 20.0050, 2e-3);
  EXPECT_EQ(at.peak_abs_u_v, 20.0);

  const sim::Summary below = run_at(0.74, "ideal");
  EXPECT_FALSE(below.saturated);
  EXPECT_NEAR(below.peak_abs_law_v, 19.6223, 2e-3);
  EXPECT_LT(below.peak_abs_u_v, 20.0);
}

TEST(SaturationBoundary, IdealModeBoundaryLiesBetween0p7503And0p7504) {
  // Brackets SciPy's 0.75036 rad.
  EXPECT_FALSE(run_at(0.7503, "ideal").saturated);
  EXPECT_TRUE(run_at(0.7504, "ideal").saturated);
}

TEST(SaturationBoundary, FirmwareModePeaksAtTheFirstTickAndDoesNotSaturateAt0p7505) {
  // Through the loop, the first tick sees the ball at rest (velocity estimates
  // start at 0) and commands (37) at rest, 19.969 V in magnitude at 0.7505 rad;
  // afterwards the lagging velocity estimates keep |u| lower than the continuous
  // law's peak (20.005 V at 2.3 ms), so the loop does not saturate here. The
  // applied voltage is that value through the 12-bit DAC: within half a DAC
  // step (16 V/V * 3.0 V / 4096 / 2 = 5.9 mV) plus the effect of the ADC's half
  // step of theta1 (2.6e-4 rad, times |du/dtheta1| <= 50 V/rad near 0.75 rad: 0.013 V).
  const sim::Summary fw = run_at(0.7505, "firmware");
  EXPECT_FALSE(fw.saturated);
  EXPECT_NEAR(fw.peak_abs_u_v, std::fabs(paper_u_at_rest(0.7505)), 16.0 * 3.0 / 4096.0 / 2.0 + 0.013);
  EXPECT_EQ(fw.peak_abs_u_time_s, 0.0);
  const sim::Summary fw_below = run_at(0.74, "firmware");
  EXPECT_FALSE(fw_below.saturated);
  EXPECT_NEAR(fw_below.peak_abs_u_v, std::fabs(paper_u_at_rest(0.74)), 16.0 * 3.0 / 4096.0 / 2.0 + 0.013);
}

}  // namespace
