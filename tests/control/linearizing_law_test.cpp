// The linearizing law (33)-(37), (42):
//  - xi(x), L_f^4 h and L_g L_f^3 h are the AD Lie derivatives of h = r x1 - c x3;
//  - along f + g u with u from (37), d xi/dt = [xi2 xi3 xi4 v], (38)-(41);
//  - the paper's saturation boundary 0.7505 rad, by the state value and by
//    integrating the ideal closed loop (37)+(19) with RK4 here;
//  - saturation and the domain guard give finite, bounded, flagged outputs;
//  - float (the board) and double (the simulator) agree.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>

#include "ballwheel/control/linear_design.hpp"
#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/control/pole_placement.hpp"
#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel_test/lie.hpp"
#include "ballwheel_test/random.hpp"
#include "ballwheel_test/report.hpp"

namespace {

namespace control = ballwheel::control;
namespace model = ballwheel::model;
namespace bt = ballwheel::test;
using State = model::State<double>;

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr float kEpsF = std::numeric_limits<float>::epsilon();

template <typename T>
control::Poles<T> paper_poles() {
  return {std::complex<T>(-1, 14), std::complex<T>(-1, -14), std::complex<T>(-2, T(2.5)),
          std::complex<T>(-2, T(-2.5))};
}

template <typename T>
control::LawConfig<T> paper_law(T saturation_v = T(20)) {
  control::LawConfig<T> cfg{};
  cfg.coefficients = model::coefficients(model::table1<T>());
  cfg.gains = control::place_chain_of_integrators(paper_poles<T>()).gains;
  cfg.saturation_v = saturation_v;
  return cfg;
}

// A size bound for every product in the nested AD of L_f^k h (see
// tests/model/linearizability_test.cpp): one of c, r times k factors.
double lie_scale(const model::Coefficients<double>& k, const State& x, int order) {
  const double m = 1.0 + std::abs(k.a) + std::abs(k.b) + std::abs(k.p) + std::abs(k.q) +
                   std::abs(x[1]) + std::abs(x[3]);
  return (std::abs(k.c) + std::abs(k.r)) * std::pow(m, order);
}

void expect_coordinates_are_lie_derivatives(const model::Coefficients<double>& k, bt::Sampler& s) {
  const auto f = [k](const auto& x) { return model::drift(k, x); };
  const auto g = [k](const auto& x) { return model::input_field(k, x); };
  const auto h = [k](const auto& x) { return k.r * x[0] - k.c * x[2]; };
  const auto lf1 = bt::lie_derivative_n<1>(f, h);
  const auto lf2 = bt::lie_derivative_n<2>(f, h);
  const auto lf3 = bt::lie_derivative_n<3>(f, h);
  const auto lf4 = bt::lie_derivative_n<4>(f, h);
  const auto lglf3 = bt::lie_derivative(g, lf3);
  for (int i = 0; i < 300; ++i) {
    const State x = s.state_in_domain(0.01);
    const control::Xi<double> xi = control::linearizing_coordinates(k, x);
    // 64 eps of the size of the largest products (rounding residues of
    // cancellations such as ar - cp): ~1e-10 relative for Table 1.
    EXPECT_NEAR(xi[0], h(x), 64.0 * kEps * lie_scale(k, x, 0) * (1.0 + std::abs(x[2])));
    EXPECT_NEAR(xi[1], lf1(x), 64.0 * kEps * lie_scale(k, x, 1));
    EXPECT_NEAR(xi[2], lf2(x), 64.0 * kEps * lie_scale(k, x, 2));
    EXPECT_NEAR(xi[3], lf3(x), 64.0 * kEps * lie_scale(k, x, 3));
    EXPECT_NEAR(control::lf4h(k, x), lf4(x), 64.0 * kEps * lie_scale(k, x, 4));
    EXPECT_NEAR(control::lglf3h(k, x), lglf3(x), 64.0 * kEps * lie_scale(k, x, 3));
  }
}

TEST(LinearizingLaw, CoordinatesAreLieDerivativesOfHForTable1) {
  bt::Sampler s(50);
  expect_coordinates_are_lie_derivatives(model::coefficients(model::table1<double>()), s);
}

TEST(LinearizingLaw, CoordinatesAreLieDerivativesOfHForRandomParameters) {
  bt::Sampler s(51);
  for (int j = 0; j < 10; ++j) expect_coordinates_are_lie_derivatives(model::coefficients(s.parameters()), s);
}

// (38)-(41): with u from (37), xi' = J_xi(x) (f(x) + g u) is [xi2 xi3 xi4 v].
// J_xi by AD of control::linearizing_coordinates itself (chain rule).
TEST(LinearizingLaw, ClosedLoopIsChainOfIntegrators) {
  control::LawConfig<double> cfg = paper_law<double>(1e300);  // never saturates
  const model::Coefficients<double> k = cfg.coefficients;
  const auto xi_of = [k](const auto& x) { return control::linearizing_coordinates(k, x); };
  bt::Sampler s(52);
  for (int i = 0; i < 2000; ++i) {
    const State x = s.state_in_domain(0.08);  // cos x1 > min_cos_theta1: the law is evaluated
    const control::LawOutput<double> out = control::evaluate(cfg, x);
    ASSERT_EQ(out.flags, control::kLawOk);
    const State xdot = model::state_derivative(k, x, out.voltage_v);
    const std::array<double, 4> xi = xi_of(x);
    const std::array<double, 4> xi_dot = bt::directional_derivative_field(xi_of, x, xdot);
    const double v = control::outer_loop(cfg.gains, xi);
    // The rounding budget: the magnitudes of what is added up in xi4' =
    // L_f^4 h + L_g L_f^3 h u = v (the terms K_i xi_i and those of L_f^4 h),
    // and the AD's own products (lie_scale). 64 eps of their sum.
    double terms = std::abs(control::lglf3h(k, x) * out.voltage_v) + lie_scale(k, x, 4);
    for (std::size_t j = 0; j < 4; ++j) terms += std::abs(cfg.gains[j] * xi[j]);
    EXPECT_NEAR(xi_dot[0], xi[1], 64.0 * kEps * lie_scale(k, x, 1));
    EXPECT_NEAR(xi_dot[1], xi[2], 64.0 * kEps * lie_scale(k, x, 2));
    EXPECT_NEAR(xi_dot[2], xi[3], 64.0 * kEps * lie_scale(k, x, 3));
    EXPECT_NEAR(xi_dot[3], v, 64.0 * kEps * terms) << "x1 = " << x[0] << " u = " << out.voltage_v;
  }
}

// --- The saturation boundary: "the control voltage becomes saturated when
// theta1(0) reaches 0.7505 rad" with the other states 0.

// The paper's 0.7505 rad is where the PEAK |u| of the closed-loop trajectory
// reaches 20 V; that peak comes ~2.3 ms after t = 0, by which time |u| has
// grown by ~0.037 V (0.18 %) over its value at the initial state (SciPy
// solve_ivp, rtol 1e-11: 19.969 V at t = 0, 20.0055 V at the peak). So the law
// at the state itself must be within 0.2 % below 20 V.
TEST(SaturationBoundary, LawAtTheInitialStateIsJustBelowTheLimit) {
  const control::LawOutput<double> d = control::evaluate(paper_law<double>(), State{0.7505, 0, 0, 0});
  EXPECT_EQ(d.flags, control::kLawOk);  // below the limit at t = 0 ...
  EXPECT_LT(std::abs(d.unsaturated_v), 20.0);
  EXPECT_GT(std::abs(d.unsaturated_v), 20.0 * (1.0 - 0.002));  // ... by less than 0.2 %
  // The board's float law says the same (float error is ~1e-5 V here, see below).
  const control::LawOutput<float> f =
      control::evaluate(paper_law<float>(), model::State<float>{0.7505F, 0, 0, 0});
  EXPECT_EQ(f.flags, control::kLawOk);
  EXPECT_GT(std::abs(f.unsaturated_v), 20.0F * (1.0F - 0.002F));
  EXPECT_LT(std::abs(f.unsaturated_v), 20.0F);
}

struct Peak {
  double abs_u_v = 0.0;
  double time_s = 0.0;
  State final_state{};
};

// The ideal closed loop (37)+(19), unsaturated, by classic RK4 with step h.
// |u| is sampled at every step: near its peak u is smooth (|u''| ~ 1e4 V/s^2),
// so sampling misses the peak by at most |u''| h^2 / 8 ~ 1e-7 V at h = 1e-5 s.
Peak closed_loop_peak(double theta1_0_rad, double h_s, double duration_s) {
  const control::LawConfig<double> cfg = paper_law<double>(1e300);
  const model::Coefficients<double> k = cfg.coefficients;
  const auto rhs = [&](const State& x) {
    return model::state_derivative(k, x, control::evaluate(cfg, x).unsaturated_v);
  };
  const auto axpy = [](const State& x, double a, const State& y) {
    return State{x[0] + a * y[0], x[1] + a * y[1], x[2] + a * y[2], x[3] + a * y[3]};
  };
  Peak pk;
  State x{theta1_0_rad, 0.0, 0.0, 0.0};
  const auto steps = static_cast<long>(std::llround(duration_s / h_s));
  for (long n = 0; n <= steps; ++n) {
    const double u = control::evaluate(cfg, x).unsaturated_v;
    if (std::abs(u) > pk.abs_u_v) {
      pk.abs_u_v = std::abs(u);
      pk.time_s = static_cast<double>(n) * h_s;
    }
    if (n == steps) break;
    const State k1 = rhs(x);
    const State k2 = rhs(axpy(x, h_s / 2, k1));
    const State k3 = rhs(axpy(x, h_s / 2, k2));
    const State k4 = rhs(axpy(x, h_s, k3));
    for (std::size_t i = 0; i < 4; ++i) x[i] += h_s / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  }
  pk.final_state = x;
  return pk;
}

TEST(SaturationBoundary, PeakOfIdealClosedLoopCrosses20VBetween074And07505) {
  constexpr double h = 1e-5, duration = 0.02;  // the peak is at ~2.3 ms; later |u| < 18.2 V
  const Peak lo = closed_loop_peak(0.74, h, duration);
  const Peak hi = closed_loop_peak(0.7505, h, duration);
  const Peak hi_half = closed_loop_peak(0.7505, h / 2, duration);
  // Convergence: halving h changes the peak by < 1e-6 V (measured 3.4e-8 V,
  // which is the sampling of the peak on the step grid, not RK4's O(h^4)
  // error), far below the 5.5 mV by which the peak exceeds 20 V.
  EXPECT_NEAR(hi.abs_u_v, hi_half.abs_u_v, 1e-6);
  EXPECT_LT(lo.abs_u_v, 20.0);
  EXPECT_GT(hi.abs_u_v, 20.0);
  // The peak is after t = 0 and well inside the window (so it is the peak).
  EXPECT_GT(hi.time_s, 1e-3);
  EXPECT_LT(hi.time_s, 5e-3);
  // Bisect for the angle where the peak reaches 20 V.
  double a = 0.74, b = 0.7505;
  for (int i = 0; i < 20; ++i) {
    const double mid = 0.5 * (a + b);
    (closed_loop_peak(mid, h, duration).abs_u_v < 20.0 ? a : b) = mid;
  }
  RecordProperty("boundary_theta1_rad", bt::sci(0.5 * (a + b)));
  RecordProperty("peak_at_07505_v", bt::sci(hi.abs_u_v));
  RecordProperty("peak_time_s", bt::sci(hi.time_s));
  RecordProperty("peak_change_on_halving_h_v", bt::sci(std::abs(hi.abs_u_v - hi_half.abs_u_v)));
  EXPECT_GT(a, 0.74);
  EXPECT_LT(b, 0.7505);
}

// The ideal closed loop is exactly linear in xi: along the RK4 trajectory,
// xi(t) = exp(A_cl t) xi(0) with A_cl the chain of integrators closed by K.
TEST(SaturationBoundary, IdealClosedLoopFollowsTheLinearXiDynamics) {
  const control::LawConfig<double> cfg = paper_law<double>();
  const model::Coefficients<double> k = cfg.coefficients;
  constexpr double duration = 0.02;
  const Peak run = closed_loop_peak(0.5, 1e-5, duration);
  const control::Xi<double> xi0 = control::linearizing_coordinates(k, State{0.5, 0, 0, 0});
  const control::Xi<double> xi_t = control::linearizing_coordinates(k, run.final_state);
  const Eigen::ComplexEigenSolver<Eigen::Matrix4cd> es(
      control::chain_closed_loop(cfg.gains).cast<std::complex<double>>());
  const Eigen::Matrix4cd V = es.eigenvectors();
  const Eigen::Vector4cd expo = (es.eigenvalues() * duration).array().exp();
  const Eigen::Vector4cd z0(xi0[0], xi0[1], xi0[2], xi0[3]);
  const Eigen::Vector4cd z = V * expo.asDiagonal() * V.inverse() * z0;
  double worst = 0.0;
  for (int i = 0; i < 4; ++i) {
    // RK4 at h = 1e-5 s (local error ~(14 rad/s h)^5) and the eigen-
    // decomposition are both good to ~1e-14 of |xi| (measured 7e-16); a wrong
    // law breaks the linear dynamics at O(1). 1e-10 of the largest component.
    const double scale = std::max({std::abs(xi0[0]), std::abs(xi0[1]), std::abs(xi0[2]),
                                   std::abs(xi0[3]), std::abs(xi_t[3])});
    EXPECT_NEAR(xi_t[static_cast<std::size_t>(i)], z(i).real(), 1e-10 * scale) << "xi" << i + 1;
    worst = std::max(worst, std::abs(xi_t[static_cast<std::size_t>(i)] - z(i).real()) / scale);
  }
  RecordProperty("worst_relative_error", bt::sci(worst));
}

// --- Saturation and the domain guard.

template <typename T>
void expect_safe(const control::LawConfig<T>& cfg, const model::State<T>& x) {
  const control::LawOutput<T> out = control::evaluate(cfg, x);
  ASSERT_TRUE(std::isfinite(out.voltage_v));
  EXPECT_LE(std::abs(out.voltage_v), cfg.saturation_v);
  if (out.flags == control::kLawOk) {
    EXPECT_EQ(out.voltage_v, out.unsaturated_v);
  }
  if (out.flags == control::kLawSaturated) {
    EXPECT_EQ(std::abs(out.voltage_v), cfg.saturation_v);
    EXPECT_GT(std::abs(out.unsaturated_v), cfg.saturation_v);
    EXPECT_EQ(out.voltage_v > 0, out.unsaturated_v > 0);
  }
  if ((out.flags & (control::kLawOutsideDomain | control::kLawNonFinite)) != 0) {
    EXPECT_EQ(out.voltage_v, T(0));
  }
}

TEST(LawSafety, OutputIsFiniteAndWithinTheLimitEverywhere) {
  bt::Sampler s(53);
  const control::LawConfig<double> cd = paper_law<double>();
  const control::LawConfig<float> cf = paper_law<float>();
  for (int i = 0; i < 5000; ++i) {
    // Far outside anything physical too: angles over +-4 pi, rates to 1e4 rad/s.
    const double scale = std::pow(10.0, s.uniform(-3.0, 4.0));
    const State x{s.uniform(-12.6, 12.6), s.uniform(-scale, scale), s.uniform(-100.0, 100.0),
                  s.uniform(-scale, scale)};
    expect_safe(cd, x);
    expect_safe(cf, model::State<float>{static_cast<float>(x[0]), static_cast<float>(x[1]),
                                        static_cast<float>(x[2]), static_cast<float>(x[3])});
  }
}

template <typename T>
void expect_outside_domain(T theta1_rad) {
  const control::LawConfig<T> cfg = paper_law<T>();
  const control::LawOutput<T> out = control::evaluate(cfg, model::State<T>{theta1_rad, 0, 0, 0});
  EXPECT_EQ(out.voltage_v, T(0)) << "theta1 = " << theta1_rad;
  EXPECT_EQ(out.flags, control::kLawOutsideDomain) << "theta1 = " << theta1_rad;
}

// The guard is cos x1 > cos(1.5 rad): 1.5 rad is the last angle evaluated.
// Between it and pi/2 and beyond, up to a full turn either way (where cos x1
// comes back above the threshold), the output is 0 V with the flag.
TEST(LawSafety, DomainGuardNearAndBeyondHalfPi) {
  const double half_pi = std::numbers::pi / 2;
  for (const double th : {1.5001, half_pi - 1e-9, half_pi, half_pi + 1e-9, 2.0, 3.0,
                          std::numbers::pi, 4.0, 4.8, 5.0, 6.0, 2.0 * std::numbers::pi, 7.0, 100.0}) {
    expect_outside_domain(th);
    expect_outside_domain(-th);
    expect_outside_domain(static_cast<float>(th));
    expect_outside_domain(static_cast<float>(-th));
  }
  // Just inside the guard the law is evaluated (and saturates: u = -226 V there).
  const control::LawOutput<double> in = control::evaluate(paper_law<double>(), State{1.49, 0, 0, 0});
  EXPECT_EQ(in.flags, control::kLawSaturated);
  EXPECT_EQ(std::abs(in.voltage_v), 20.0);
}

template <typename T>
void expect_non_finite_rejected() {
  const control::LawConfig<T> cfg = paper_law<T>();
  for (const T bad : {std::numeric_limits<T>::quiet_NaN(), std::numeric_limits<T>::infinity(),
                      -std::numeric_limits<T>::infinity()}) {
    for (std::size_t i = 0; i < 4; ++i) {
      model::State<T> x{T(0.1), T(0.2), T(0.3), T(0.4)};
      x[i] = bad;
      const control::LawOutput<T> out = control::evaluate(cfg, x);
      EXPECT_EQ(out.voltage_v, T(0)) << "component " << i << " = " << bad;
      EXPECT_EQ(out.flags, control::kLawNonFinite) << "component " << i << " = " << bad;
    }
  }
  // Finite input whose intermediates overflow (x2^2 for x2 ~ 1e200 or 1e30 in float).
  const T huge = std::sqrt(std::numeric_limits<T>::max()) * T(10);
  const control::LawOutput<T> out = control::evaluate(cfg, model::State<T>{T(0.1), huge, 0, 0});
  EXPECT_EQ(out.voltage_v, T(0));
  EXPECT_EQ(out.flags, control::kLawNonFinite);
}

TEST(LawSafety, NonFiniteInputGivesZeroVoltsWithFlag) {
  expect_non_finite_rejected<double>();
  expect_non_finite_rejected<float>();
}

// Float (the board) against double (the simulator), same float-representable
// input. u = (v - L_f^4 h) / L_g L_f^3 h: each term carries a few float
// roundings (inputs and coefficients are rounded to float too), so the error
// is bounded by a few eps_f times the sum of the magnitudes of the terms over
// |L_g L_f^3 h|. 32 eps_f of that (measured worst: 2.0 eps_f).
TEST(LawPrecision, FloatAgreesWithDouble) {
  bt::Sampler s(54);
  const control::LawConfig<double> cd = paper_law<double>(1e30);
  const control::LawConfig<float> cf = paper_law<float>(1e30F);
  const model::Coefficients<double> k = cd.coefficients;
  double worst = 0.0;
  for (int i = 0; i < 5000; ++i) {
    const State xr = s.state_in_domain(0.08, 5.0);
    const model::State<float> xf{static_cast<float>(xr[0]), static_cast<float>(xr[1]),
                                 static_cast<float>(xr[2]), static_cast<float>(xr[3])};
    const State x{xf[0], xf[1], xf[2], xf[3]};
    const control::LawOutput<double> od = control::evaluate(cd, x);
    const control::LawOutput<float> of = control::evaluate(cf, xf);
    ASSERT_EQ(od.flags, control::kLawOk);
    ASSERT_EQ(of.flags, control::kLawOk);
    const control::Xi<double> xi = control::linearizing_coordinates(k, x);
    const double m = k.br_minus_cq();
    double terms = std::abs(m * x[1] * x[1] * std::sin(x[0])) +
                   std::abs(m * k.a * x[3] * std::cos(x[0])) +
                   std::abs(m * k.b * std::sin(x[0]) * std::cos(x[0])) +
                   std::abs(k.r * x[0]) * cd.gains[0] + std::abs(k.c * x[2]) * cd.gains[0] +
                   std::abs(k.r * x[1]) * cd.gains[1] + std::abs(k.c * x[3]) * cd.gains[1];
    for (std::size_t j = 2; j < 4; ++j) terms += std::abs(cd.gains[j] * xi[j]);
    const double bound = static_cast<double>(kEpsF) * terms / control::lglf3h(k, x);
    const double err = std::abs(static_cast<double>(of.voltage_v) - od.voltage_v);
    worst = std::max(worst, err / bound);
    EXPECT_LT(err, 32.0 * bound) << "x = " << x[0] << " " << x[1] << " " << x[2] << " " << x[3];
  }
  RecordProperty("worst_error_in_eps_f_units", bt::sci(worst));
}

}  // namespace
