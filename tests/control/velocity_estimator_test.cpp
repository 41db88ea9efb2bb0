// Velocity estimation (backward difference + Butterworth low-pass):
//  - the filter's measured gain and phase (a sinusoid fed in, fitted after the
//    transient) match the analog Butterworth prototype at the pre-warped
//    frequency, |H| = 1 / sqrt(1 + (w_a / w_c)^(2n)), orders 1..4;
//  - the estimate of a ramp converges to its slope;
//  - of a slow sinusoid it is the derivative, late by the filter's phase lag;
//  - a change of the angle's origin or scale (shift_origin, rescale) leaves
//    the estimate of a ramp exact;
//  - bad designs are rejected and leave a pass-through filter.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>

#include "ballwheel/control/velocity_estimator.hpp"
#include "ballwheel_test/report.hpp"

namespace {

namespace control = ballwheel::control;
namespace bt = ballwheel::test;
using control::FilterError;
using control::LowPassDesign;

constexpr double kPi = std::numbers::pi;

// Analog Butterworth of order n with cutoff 1 at the pre-warped frequency
// w_a / w_c = tan(pi f T) / tan(pi f_c T): the bilinear transform maps it onto
// the unit circle exactly, so the digital response at f is this value.
std::complex<double> butterworth_response(unsigned n, double f_hz, double fc_hz, double T_s) {
  const double w = std::tan(kPi * f_hz * T_s) / std::tan(kPi * fc_hz * T_s);
  const std::complex<double> s(0.0, w);
  std::complex<double> h(1.0, 0.0);
  for (unsigned k = 1; k <= n; ++k) {
    // Left-half-plane poles of the normalized prototype on the unit circle.
    const double ang = kPi * (2.0 * k + n - 1.0) / (2.0 * n);
    h /= s - std::polar(1.0, ang);
  }
  return h;
}

struct Fit {
  double gain = 0.0;
  double phase_rad = 0.0;
};

// Feed sin(2 pi f k T) for `settle` samples, then project the output on sin
// and cos over `periods` whole periods: exact for an integer number of
// samples per period (the sampled sin and cos are orthogonal then).
template <typename T, typename Stepper>
Fit measure(Stepper&& step, double f_hz, double T_s, int samples_per_period, int settle, int periods) {
  const auto x = [&](long k) { return std::sin(2.0 * kPi * f_hz * T_s * static_cast<double>(k)); };
  long k = 0;
  for (; k < settle; ++k) (void)step(static_cast<T>(x(k)));
  double ss = 0.0, sc = 0.0;
  const long n = static_cast<long>(samples_per_period) * periods;
  for (long i = 0; i < n; ++i, ++k) {
    const double y = static_cast<double>(step(static_cast<T>(x(k))));
    const double ph = 2.0 * kPi * f_hz * T_s * static_cast<double>(k);
    ss += y * std::sin(ph);
    sc += y * std::cos(ph);
  }
  const double a = 2.0 * ss / static_cast<double>(n);  // y = a sin + b cos
  const double b = 2.0 * sc / static_cast<double>(n);
  return {std::hypot(a, b), std::atan2(b, a)};
}

double wrap(double rad) { return std::remainder(rad, 2.0 * kPi); }

// Frequencies with an integer number of samples per period at 1 kHz.
constexpr std::array<int, 6> kSamplesPerPeriod{200, 50, 20, 10, 5, 4};  // 5..250 Hz

template <typename T>
double expect_butterworth(double fc_hz, double gain_tol, double phase_tol_rad) {
  constexpr double T_s = 1e-3;
  double worst = 0.0;
  for (unsigned order = 1; order <= 4; ++order) {
    control::ButterworthLowPass<T> lp;
    EXPECT_EQ(lp.configure(LowPassDesign<T>{T(fc_hz), order, T(T_s)}), FilterError::kNone);
    EXPECT_EQ(lp.section_count(), (order + 1) / 2);
    for (const int spp : kSamplesPerPeriod) {
      lp.settle_at(T(0));
      const double f = 1.0 / (T_s * spp);
      // Slowest pole of the order-4 prototype decays at w_c sin(pi/8): at 20 Hz
      // cutoff that is 48 /s, so 1000 samples leave e^-48 of the transient.
      const Fit fit = measure<T>([&](T v) { return lp.step(v); }, f, T_s, spp, 1000, 10);
      const std::complex<double> h = butterworth_response(order, f, fc_hz, T_s);
      const double expected_gain =
          1.0 / std::sqrt(1.0 + std::pow(std::tan(kPi * f * T_s) / std::tan(kPi * fc_hz * T_s),
                                         2.0 * order));
      EXPECT_NEAR(std::abs(h), expected_gain, 1e-12);  // the prototype is a Butterworth
      EXPECT_NEAR(fit.gain, expected_gain, gain_tol) << "order " << order << " f " << f;
      EXPECT_NEAR(wrap(fit.phase_rad - std::arg(h)), 0.0, phase_tol_rad)
          << "order " << order << " f " << f;
      worst = std::max({worst, std::abs(fit.gain - expected_gain),
                        std::abs(wrap(fit.phase_rad - std::arg(h)))});
    }
  }
  return worst;
}

// double: transient e^-48 and rounding ~1e-15: 1e-9 in gain and phase.
TEST(ButterworthLowPass, GainAndPhaseMatchTheDesignDouble) {
  const double worst = std::max({expect_butterworth<double>(50.0, 1e-9, 1e-9),
                                 expect_butterworth<double>(20.0, 1e-9, 1e-9),
                                 expect_butterworth<double>(120.0, 1e-9, 1e-9)});
  RecordProperty("worst_gain_or_phase_error", bt::sci(worst));
}

// float (the board): coefficients and states in float. Near the pole pair
// the response's sensitivity to a coefficient error is ~Q / (1 - r) for pole
// radius r; at 20 Hz cutoff (r ~ 0.95, order 4) that amplifies float's
// 6e-8 to ~2e-5. 2e-4 in gain and in phase.
TEST(ButterworthLowPass, GainAndPhaseMatchTheDesignFloat) {
  const double worst = std::max(expect_butterworth<float>(50.0, 2e-4, 2e-4),
                                expect_butterworth<float>(20.0, 2e-4, 2e-4));
  RecordProperty("worst_gain_or_phase_error", bt::sci(worst));
}

TEST(ButterworthLowPass, RejectsBadDesigns) {
  const auto check = [](LowPassDesign<float> d, FilterError want) {
    control::ButterworthLowPass<float> lp;
    EXPECT_EQ(lp.configure(d), want) << "order " << d.order << " cutoff " << d.cutoff_hz;
    if (want != FilterError::kNone) {
      // A rejected design leaves a pass-through filter.
      EXPECT_EQ(lp.section_count(), 0U);
      EXPECT_EQ(lp.step(1.25F), 1.25F);
      EXPECT_EQ(lp.step(-3.5F), -3.5F);
    }
  };
  check({50.0F, 0, 0.001F}, FilterError::kBadOrder);
  check({50.0F, 5, 0.001F}, FilterError::kBadOrder);
  check({500.0F, 2, 0.001F}, FilterError::kCutoffNotBelowNyquist);  // exactly Nyquist
  check({600.0F, 2, 0.001F}, FilterError::kCutoffNotBelowNyquist);
  check({std::numeric_limits<float>::infinity(), 2, 0.001F}, FilterError::kCutoffNotBelowNyquist);
  check({0.0F, 2, 0.001F}, FilterError::kNonPositive);
  check({-5.0F, 2, 0.001F}, FilterError::kNonPositive);
  check({std::numeric_limits<float>::quiet_NaN(), 2, 0.001F}, FilterError::kNonPositive);
  check({50.0F, 2, 0.0F}, FilterError::kNonPositive);
  check({499.0F, 4, 0.001F}, FilterError::kNone);  // just below Nyquist is allowed
  // The velocity estimator passes the verdict on.
  control::VelocityEstimator<float> est;
  EXPECT_EQ(est.configure({50.0F, 7, 0.001F}), FilterError::kBadOrder);
}

// A ramp theta = w t: every backward difference is w, the filter's DC gain is 1,
// so the estimate converges to w. Float on the board: the angle grows to ~1 rad,
// whose spacing 1.2e-7 rad over the 1 ms period gives differences off by up to
// 1.2e-4 rad/s; the filter (DC gain 1) averages them. 2.5e-4 rad/s.
TEST(VelocityEstimator, RampConvergesToItsSlope) {
  for (const unsigned order : {1U, 2U, 3U, 4U}) {
    for (const double slope : {2.0, -0.7, 15.0}) {
      control::VelocityEstimator<double> ed;
      control::VelocityEstimator<float> ef;
      ASSERT_EQ(ed.configure({50.0, order, 1e-3}), FilterError::kNone);
      ASSERT_EQ(ef.configure({50.0F, order, 1e-3F}), FilterError::kNone);
      const double theta0 = 0.3;
      EXPECT_EQ(ed.update(theta0), 0.0);  // the first sample only primes
      (void)ef.update(static_cast<float>(theta0));
      double rd = 0.0;
      float rf = 0.0F;
      for (int k = 1; k <= 400; ++k) {  // 0.4 s, >> the filters' ~10 ms settling
        const double th = theta0 + slope * 1e-3 * k;
        rd = ed.update(th);
        rf = ef.update(static_cast<float>(th));
      }
      // double: differences of angles up to 6 rad carry ~1e-15 / 1e-3 rad/s.
      EXPECT_NEAR(rd, slope, 1e-10 * std::abs(slope)) << "order " << order;
      const double angle_max = std::abs(theta0) + std::abs(slope) * 0.4;
      const double ulp = angle_max * static_cast<double>(std::numeric_limits<float>::epsilon());
      EXPECT_NEAR(static_cast<double>(rf), slope, 2.0 * ulp / 1e-3) << "order " << order;
    }
  }
}

// A slow sinusoid theta = A sin(w t): the backward difference has the exact
// response D = (1 - e^{-jwT}) / T = (2/T) sin(wT/2) e^{-jwT/2} j, the filter H;
// the steady estimate is A |D H| sin(w t + arg(D H)). So (i) it matches that to
// 1e-9 A w in double, and (ii) it is the true derivative A w cos(w t) within the
// lag: |error| <= A w (|phase lag| + |1 - gain|) + 1e-9 A w.
TEST(VelocityEstimator, SlowSinusoidGivesTheDerivativeWithinThePhaseLag) {
  constexpr double T = 1e-3, A = 0.05;
  for (const unsigned order : {1U, 2U, 3U, 4U}) {
    for (const double f : {0.5, 2.23, 5.0}) {  // 2.23 Hz = |-1 + 14j| rad/s
      const double w = 2.0 * kPi * f;
      control::VelocityEstimator<double> est;
      ASSERT_EQ(est.configure({50.0, order, T}), FilterError::kNone);
      const std::complex<double> D =
          std::complex<double>(0.0, 2.0 / T * std::sin(w * T / 2)) * std::polar(1.0, -w * T / 2);
      const std::complex<double> DH = D * butterworth_response(order, f, 50.0, T);
      const double lag = -std::arg(DH / std::complex<double>(0.0, w));  // > 0: late
      const double gain = std::abs(DH) / w;
      EXPECT_GT(lag, 0.0);
      (void)est.update(0.0);
      double worst_exact = 0.0, worst_true = 0.0;
      for (int k = 1; k <= 4000; ++k) {
        const double t = k * T;
        const double r = est.update(A * std::sin(w * t));
        if (k < 500) continue;  // the transient, e^-60 for the slowest pole
        worst_exact = std::max(worst_exact, std::abs(r - A * std::abs(DH) * std::sin(w * t + std::arg(DH))));
        worst_true = std::max(worst_true, std::abs(r - A * w * std::cos(w * t)));
      }
      EXPECT_LT(worst_exact, 1e-9 * A * w) << "order " << order << " f " << f;
      EXPECT_LT(worst_true, A * w * (lag + std::abs(1.0 - gain)) + 1e-9 * A * w)
          << "order " << order << " f " << f;
      // And the lag is not trivially small: at least half the bound is used.
      EXPECT_GT(worst_true, 0.5 * A * w * lag) << "order " << order << " f " << f;
      if (order == 2 && f == 2.23) RecordProperty("lag_rad_at_14_rad_s", bt::sci(lag));
    }
  }
}

// The origin of the angle moves (the wheel zeroed, a new sensor offset): with
// shift_origin(c) and the samples from then on taken as angle - c, the
// estimate of a ramp is its slope at every tick, as if nothing had happened;
// a shift the wrong way would be a pulse of 2 c / T. Both directions, every order.
TEST(VelocityEstimator, AnOriginShiftIsInvisibleToTheEstimate) {
  constexpr double T = 1e-3, slope = 2.0;
  for (const unsigned order : {1U, 2U, 4U}) {
    for (const double c : {0.37, -0.37, 1e-3}) {
      control::VelocityEstimator<double> est;
      ASSERT_EQ(est.configure({50.0, order, T}), FilterError::kNone);
      (void)est.update(0.1);
      double origin = 0.0;
      double worst = 0.0;
      for (int k = 1; k <= 600; ++k) {
        if (k == 300) {
          est.shift_origin(c);
          origin += c;
        }
        const double r = est.update(0.1 + slope * T * k - origin);
        if (k >= 250) worst = std::max(worst, std::abs(r - slope));
      }
      EXPECT_LT(worst, 1e-9) << "order " << order << " shift " << c;
    }
  }
}

// The angle's scale changes (a new sensor gain, a sign reversed): the last
// sample moved into the new terms with shift_origin(), rescale(factor), and
// the samples from then on in the new scale: the estimate of a ramp is
// factor x slope at once (rate_rad_s() too) and at every tick after.
TEST(VelocityEstimator, ARescaleContinuesTheEstimateInTheNewScale) {
  constexpr double T = 1e-3, slope = 2.0;
  for (const unsigned order : {1U, 2U, 4U}) {
    for (const double factor : {-1.0, 2.0, 0.5}) {
      control::VelocityEstimator<double> est;
      ASSERT_EQ(est.configure({50.0, order, T}), FilterError::kNone);
      (void)est.update(0.1);
      double scale = 1.0;
      double worst = 0.0;
      for (int k = 1; k <= 600; ++k) {
        if (k == 300) {
          const double last = 0.1 + slope * T * (k - 1);
          est.shift_origin(last - factor * last);
          est.rescale(factor);
          scale = factor;
          EXPECT_NEAR(est.rate_rad_s(), factor * slope, 1e-9) << "order " << order << " factor " << factor;
        }
        const double r = est.update(scale * (0.1 + slope * T * k));
        if (k >= 250) worst = std::max(worst, std::abs(r - scale * slope));
      }
      EXPECT_LT(worst, 1e-9) << "order " << order << " factor " << factor;
    }
  }
}

}  // namespace
