// Tracking through the flat output (control/flat_reference.hpp) against
// independent expectations:
//  - the 9th-order polynomial: sigma(0) = 0, sigma(1) = 1, sigma' = 630 s^4
//    (1 - s)^4 in closed form, its first four derivatives zero at both ends,
//    and each derivative the AD derivative of the one before;
//  - the reference's derivatives are those of its value (AD in time), for
//    the move and the faded-in sinusoid, and after the fade the sinusoid is
//    theta2_start + A sin(2 pi f t);
//  - the flat parametrisation is a trajectory of the model: x_ref(t) with
//    u_ref(t) satisfies (19), d/dt x_ref = f(x_ref) + g(x_ref) u_ref (the time
//    derivative by AD), and h(x_ref) and its Lie derivatives are xi_ref;
//  - the feasibility check's peaks are those of a 20x denser evaluation
//    whose voltage comes from the Euler-Lagrange form (14), (15), (17) instead
//    of (37), and each limit is reported when, and only when, it is exceeded.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "ballwheel/control/flat_reference.hpp"
#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel_test/dual.hpp"
#include "ballwheel_test/random.hpp"
#include "ballwheel_test/report.hpp"

namespace {

namespace control = ballwheel::control;
namespace model = ballwheel::model;
namespace bt = ballwheel::test;
using D = bt::Dual<double>;

control::ReferenceSpec<double> move(double to_rad, double duration_s, double start_s = 0.5) {
  control::ReferenceSpec<double> r{};
  r.kind = control::ReferenceKind::kPointToPoint;
  r.start_s = start_s;
  r.theta2_start_rad = 0.25;
  r.theta2_end_rad = to_rad;
  r.duration_s = duration_s;
  return r;
}

control::ReferenceSpec<double> sinusoid(double amplitude_rad, double frequency_hz, double ramp_s) {
  control::ReferenceSpec<double> r{};
  r.kind = control::ReferenceKind::kSinusoid;
  r.start_s = 0.5;
  r.theta2_start_rad = -0.4;
  r.amplitude_rad = amplitude_rad;
  r.frequency_hz = frequency_hz;
  r.ramp_s = ramp_s;
  return r;
}

template <typename T>
control::ReferenceSpec<T> cast(const control::ReferenceSpec<double>& r) {
  return {r.kind, T(r.start_s), T(r.theta2_start_rad), T(r.theta2_end_rad), T(r.duration_s),
          T(r.amplitude_rad), T(r.frequency_hz), T(r.ramp_s)};
}

TEST(Smoothstep, IsTheNinthOrderPolynomialAtRestAtBothEnds) {
  const auto at0 = control::smoothstep9(0.0);
  const auto at1 = control::smoothstep9(1.0);
  EXPECT_EQ(at0[0], 0.0);
  EXPECT_EQ(at1[0], 1.0);
  for (std::size_t k = 1; k < 5; ++k) {
    EXPECT_EQ(at0[k], 0.0);
    EXPECT_EQ(at1[k], 0.0);
    // Inside, near the ends, the k-th derivative vanishes as s^(5-k) (and (1-s)^(5-k)):
    // halving s divides it by 2^(5-k).
    const double ratio = control::smoothstep9(2e-4)[k] / control::smoothstep9(1e-4)[k];
    EXPECT_NEAR(ratio, std::pow(2.0, 5.0 - static_cast<double>(k)), 0.01 * ratio) << k;
    const double back = control::smoothstep9(1.0 - 2e-4)[k] / control::smoothstep9(1.0 - 1e-4)[k];
    EXPECT_NEAR(std::abs(back), std::pow(2.0, 5.0 - static_cast<double>(k)), 0.01 * std::abs(back)) << k;
  }
  for (int i = 1; i < 100; ++i) {
    const double s = i / 100.0;
    const auto v = control::smoothstep9(s);
    EXPECT_NEAR(v[1], 630.0 * std::pow(s, 4) * std::pow(1.0 - s, 4), 1e-12);
    // sigma(1 - s) = 1 - sigma(s): the move is symmetric.
    EXPECT_NEAR(control::smoothstep9(1.0 - s)[0], 1.0 - v[0], 1e-13);
    // Each derivative is the AD derivative of the one before.
    const auto d = control::smoothstep9(D(s, 1.0));
    for (std::size_t k = 0; k < 4; ++k) EXPECT_NEAR(d[k].d, v[k + 1], 1e-9 * std::max(1.0, std::abs(v[k + 1])));
  }
}

/// y^(k+1) is the time derivative of y^(k), to rounding relative to the
/// largest |y^(k+1)| along the way.
void expect_derivatives_consistent(const control::ReferenceSpec<double>& r, double from_s, double to_s) {
  const control::ReferenceSpec<D> rd = cast<D>(r);
  std::array<double, 5> size{1, 1, 1, 1, 1};
  for (int i = 0; i <= 400; ++i) {
    const control::FlatOutput<double> y = control::flat_output(r, from_s + (to_s - from_s) * i / 400.0);
    for (std::size_t k = 0; k < 5; ++k) size[k] = std::max(size[k], std::abs(y[k]));
  }
  for (int i = 0; i <= 400; ++i) {
    const double t = from_s + (to_s - from_s) * i / 400.0;
    const control::FlatOutput<double> y = control::flat_output(r, t);
    const control::FlatOutput<D> yd = control::flat_output(rd, D(t, 1.0));
    for (std::size_t k = 0; k < 4; ++k) {
      EXPECT_NEAR(yd[k].v, y[k], 1e-12 * size[k]);
      EXPECT_NEAR(yd[k].d, y[k + 1], 1e-11 * size[k + 1]) << "t " << t << " k " << k;
    }
  }
}

TEST(FlatReference, DerivativesAreThoseOfTheReference) {
  expect_derivatives_consistent(move(3.0, 1.5), 0.0, 2.5);
  expect_derivatives_consistent(move(-1.0, 0.2), 0.4, 0.8);
  expect_derivatives_consistent(sinusoid(0.7, 0.8, 1.3), 0.0, 4.0);
  expect_derivatives_consistent(sinusoid(0.1, 5.0, 0.3), 0.0, 2.0);
}

// The board's float sin and cos of a fraction of a cycle (a quadrant
// reduction and Taylor polynomials, flat_reference.hpp) against the library's
// double at 100 001 fractions, the quadrant boundaries among them: within
// 2.5e-7 (4 float ulps of 1; the polynomials' remainders are below 2e-9, the
// rest is float rounding), and sin^2 + cos^2 = 1 as closely.
TEST(FlatReference, FloatSinCosOfACycleIsTheLibrarysToFloatRounding) {
  double worst = 0.0;
  for (int i = 0; i <= 100000; ++i) {
    const float f = std::min(static_cast<float>(i) / 100000.0F, std::nextafter(1.0F, 0.0F));
    const std::array<float, 2> sc = control::sin_cos_of_cycle(f);
    const double phase = 2.0 * std::numbers::pi * static_cast<double>(f);
    worst = std::max({worst, std::fabs(static_cast<double>(sc[0]) - std::sin(phase)),
                      std::fabs(static_cast<double>(sc[1]) - std::cos(phase))});
    EXPECT_NEAR(static_cast<double>(sc[0]) * sc[0] + static_cast<double>(sc[1]) * sc[1], 1.0, 5e-7) << f;
  }
  EXPECT_LT(worst, 2.5e-7);
  RecordProperty("worst_abs_error", ballwheel::test::sci(worst));
}

TEST(FlatReference, HoldsStartsAndEndsWhereItIsTold) {
  const control::ReferenceSpec<double> m = move(3.0, 1.5);
  EXPECT_EQ(control::flat_output(m, 0.0)[0], 0.25);
  EXPECT_EQ(control::flat_output(m, 0.5)[0], 0.25);
  EXPECT_NEAR(control::flat_output(m, 1.25)[0], 0.25 + 2.75 * 0.5, 1e-14);  // half-way: sigma(1/2) = 1/2
  EXPECT_EQ(control::flat_output(m, 2.0)[0], 3.0);
  EXPECT_EQ(control::flat_output(m, 9.0)[0], 3.0);
  for (std::size_t k = 1; k < 5; ++k) EXPECT_EQ(control::flat_output(m, 9.0)[k], 0.0);
  const control::ReferenceSpec<double> s = sinusoid(0.7, 0.8, 1.3);
  for (int i = 0; i < 50; ++i) {
    const double t = 1.8 + 0.37 * i;  // after the fade-in
    EXPECT_NEAR(control::flat_output(s, t)[0], -0.4 + 0.7 * std::sin(2.0 * std::numbers::pi * 0.8 * (t - 0.5)), 1e-12);
  }
  control::ReferenceSpec<double> none{};
  EXPECT_EQ(control::flat_output(none, 3.0)[0], 0.0);
}

// (19) with the reference's state and input, and h, L_f h, L_f^2 h, L_f^3 h
// of (33)-(36) on x_ref: the flat parametrisation inverts them.
TEST(FlatReference, SetpointIsATrajectoryOfTheModel) {
  bt::Sampler smp(150);
  double worst = 0.0;
  for (int n = 0; n < 20; ++n) {
    const model::PlantParameters<double> P = n == 0 ? model::table1<double>() : smp.parameters(2.0);
    const model::Coefficients<double> k = model::coefficients(P);
    const model::Coefficients<D> kd = k.cast<D>();
    for (const control::ReferenceSpec<double>& r : {move(2.0, 1.2), sinusoid(0.5, 1.0, 1.0)}) {
      const control::ReferenceSpec<D> rd = cast<D>(r);
      for (int i = 0; i <= 200; ++i) {
        const double t = 0.3 + 2.4 * i / 200.0;
        const control::Setpoint<D> sd = control::setpoint(kd, control::flat_output(rd, D(t, 1.0)));
        const control::Setpoint<double> sp = control::setpoint(k, control::flat_output(r, t));
        if (!sp.valid) continue;  // a random plant with a weak motor may not hold the ball on this move
        ASSERT_TRUE(sd.valid);
        const model::State<double> x = sp.x;
        const model::State<double> f = model::state_derivative(k, x, sp.u_v);
        for (std::size_t j = 0; j < 4; ++j) {
          const double scale = std::max(1.0, std::abs(f[j]));
          EXPECT_NEAR(sd.x[j].d, f[j], 1e-8 * scale) << "t " << t << " state " << j;
          worst = std::max(worst, std::abs(sd.x[j].d - f[j]) / scale);
        }
        // (33)-(36) at x_ref give back xi_ref.
        const double m = k.br_minus_cq();
        const double xi[4] = {k.r * x[0] - k.c * x[2], k.r * x[1] - k.c * x[3], m * std::sin(x[0]),
                              m * x[1] * std::cos(x[0])};
        for (std::size_t j = 0; j < 4; ++j) EXPECT_NEAR(xi[j], sp.xi[j], 1e-9 * std::max(1.0, std::abs(sp.xi[j])));
      }
    }
  }
  RecordProperty("worst_relative_residual_of_19", bt::sci(worst));
}

TEST(FlatReference, NoUprightStateBeyondTheWheelsLimit) {
  // |xi3| = c |y''| >= br - cq: the wheel accelerates faster than any tilt of
  // the ball can follow (y'' >= m / c = 327 rad/s^2 for Table 1).
  const model::Coefficients<double> k = model::coefficients(model::table1<double>());
  const double limit = k.br_minus_cq() / k.c;
  EXPECT_NEAR(limit, 327.0, 0.5);
  EXPECT_TRUE(control::setpoint(k, control::FlatOutput<double>{0, 0, 0.999 * limit, 0, 0}).valid);
  EXPECT_FALSE(control::setpoint(k, control::FlatOutput<double>{0, 0, 1.001 * limit, 0, 0}).valid);
  EXPECT_FALSE(control::setpoint(k, control::FlatOutput<double>{0, 0, -1.001 * limit, 0, 0}).valid);
}

/// The nominal input from the Euler-Lagrange form (14), (15), (17) on the
/// reference's state and its accelerations (AD in time), not from (37).
double euler_lagrange_voltage(const model::PlantParameters<double>& P, const control::ReferenceSpec<double>& r,
                              double t) {
  const model::Coefficients<D> kd = model::coefficients(P).cast<D>();
  const control::Setpoint<D> sd = control::setpoint(kd, control::flat_output(cast<D>(r), D(t, 1.0)));
  const double th1dd = sd.x[1].d;
  const double th2dd = sd.x[3].d;
  const double th2d = sd.x[3].v;
  const double rw = P.wheel_radius_m;
  const double mb = P.ball_mass_kg;
  const double rb = P.ball_radius_m;
  // (15): tau = (-2/5 r_w^2 m_b - 2/5 r_w r_b m_b) th1'' + (I_w + 2/5 r_w^2 m_b) th2''
  const double tau = (-0.4 * rw * rw * mb - 0.4 * rw * rb * mb) * th1dd + (P.wheel_inertia_kg_m2 + 0.4 * rw * rw * mb) * th2dd;
  // (17): tau = K_m / R_a u - K_m^2 / R_a th2'
  const double Km = P.motor_constant_n_m_per_a;
  const double Ra = P.armature_resistance_ohm;
  return (tau + Km * Km / Ra * th2d) * Ra / Km;
}

TEST(Feasibility, PeaksAreThoseOfADenserIndependentEvaluation) {
  const model::PlantParameters<double> P = model::table1<double>();
  const double R = P.wheel_radius_m + P.ball_radius_m;
  for (const control::ReferenceSpec<double>& r :
       {move(1.0, 0.3), move(2.0 * std::numbers::pi, 1.0), move(-4.0, 0.8), sinusoid(0.5, 2.0, 0.5)}) {
    const control::FeasibilityReport<double> rep = control::check_feasibility(r, P, control::FeasibilityLimits<double>{});
    double u_max = 0.0;
    double i_max = 0.0;
    double n_min = P.ball_mass_kg * P.gravity_m_s2;
    double th1_max = 0.0;
    const double from = r.start_s;
    const double len = r.kind == control::ReferenceKind::kPointToPoint ? r.duration_s : r.ramp_s + 1.0 / r.frequency_hz;
    const int n = 20000;
    for (int j = 0; j <= n; ++j) {
      const double t = from + len * j / n;
      const control::Setpoint<double> sp = control::setpoint(model::coefficients(P), control::flat_output(r, t));
      const double u = euler_lagrange_voltage(P, r, t);
      EXPECT_NEAR(u, sp.u_v, 1e-8 * std::max(1.0, std::abs(u)));
      u_max = std::max(u_max, std::abs(u));
      i_max = std::max(i_max, std::abs((u - P.motor_constant_n_m_per_a * sp.x[3]) / P.armature_resistance_ohm));
      n_min = std::min(n_min, P.ball_mass_kg * (P.gravity_m_s2 * std::cos(sp.x[0]) - R * sp.x[1] * sp.x[1]));
      th1_max = std::max(th1_max, std::abs(sp.x[0]));
    }
    // 500 samples per segment against 20001: the peaks agree to the sampling's
    // resolution, a relative (pi / 500)^2 / 2 ~ 2e-5 for a sinusoid-like peak; 1e-4.
    EXPECT_NEAR(rep.peak_abs_voltage_v, u_max, 1e-4 * u_max);
    EXPECT_LE(rep.peak_abs_voltage_v, u_max * (1 + 1e-12));
    EXPECT_NEAR(rep.peak_abs_current_a, i_max, 1e-4 * i_max);
    EXPECT_NEAR(rep.min_normal_force_n, n_min, 1e-4 * P.ball_mass_kg * P.gravity_m_s2);
    EXPECT_NEAR(rep.peak_abs_theta1_rad, th1_max, 1e-4 * th1_max);
  }
}

TEST(Feasibility, ReportsEachLimitWhenAndOnlyWhenItIsExceeded) {
  const model::PlantParameters<double> P = model::table1<double>();
  // One turn in 1 s: 2.685 V, 2.905 A, N >= 0.404 N, |theta1| <= 0.181 rad (docs/controllers.md).
  const control::ReferenceSpec<double> turn = move(0.25 + 2.0 * std::numbers::pi, 1.0);
  const control::FeasibilityReport<double> base = control::check_feasibility(turn, P, {});
  EXPECT_TRUE(base.feasible());
  EXPECT_NEAR(base.peak_abs_voltage_v, 2.685, 0.002);
  EXPECT_NEAR(base.peak_abs_current_a, 2.905, 0.002);
  EXPECT_NEAR(base.min_normal_force_n, 0.404, 0.001);
  EXPECT_NEAR(base.peak_abs_theta1_rad, 0.181, 0.001);
  const auto with = [&](auto change) {
    control::FeasibilityLimits<double> l{};
    change(l);
    return control::check_feasibility(turn, P, l).flags;
  };
  using L = control::FeasibilityLimits<double>;
  EXPECT_EQ(with([&](L& l) { l.max_abs_voltage_v = 0.99 * base.peak_abs_voltage_v; }), control::kVoltageTooHigh);
  EXPECT_EQ(with([&](L& l) { l.max_abs_voltage_v = 1.01 * base.peak_abs_voltage_v; }), control::kFeasible);
  EXPECT_EQ(with([&](L& l) { l.max_abs_current_a = 2.75; }), control::kCurrentTooHigh);  // the paper's amplifier
  EXPECT_EQ(with([&](L& l) { l.max_abs_current_a = 3.0; }), control::kFeasible);
  EXPECT_EQ(with([&](L& l) { l.max_abs_current_a = 0.0; }), control::kFeasible);  // not modelled
  EXPECT_EQ(with([&](L& l) { l.min_normal_force_n = 1.01 * base.min_normal_force_n; }), control::kNormalForceTooLow);
  EXPECT_EQ(with([&](L& l) { l.max_abs_theta1_rad = 0.99 * base.peak_abs_theta1_rad; }), control::kTheta1TooLarge);
  // A move the wheel cannot make with the ball on top at all.
  const control::FeasibilityReport<double> wild = control::check_feasibility(move(50.0, 0.3), P, {});
  EXPECT_NE(wild.flags & control::kNoUprightState, 0U);
  EXPECT_FALSE(wild.feasible());
  // No reference: nothing to check.
  EXPECT_TRUE(control::check_feasibility(control::ReferenceSpec<double>{}, P, {}).feasible());
}

// The board runs the check in float: the same verdicts and peaks within float rounding.
TEST(Feasibility, FloatCheckAgreesWithTheDoubleOne) {
  const model::PlantParameters<double> P = model::table1<double>();
  for (const control::ReferenceSpec<double>& r : {move(1.0, 0.3), move(6.5, 1.0), sinusoid(0.5, 2.0, 0.5)}) {
    const control::FeasibilityReport<double> d = control::check_feasibility(r, P, {});
    const control::FeasibilityReport<float> f =
        control::check_feasibility(cast<float>(r), P.cast<float>(), control::FeasibilityLimits<float>{});
    EXPECT_EQ(f.flags, d.flags);
    EXPECT_NEAR(f.peak_abs_voltage_v, d.peak_abs_voltage_v, 1e-4 * d.peak_abs_voltage_v);
    EXPECT_NEAR(f.peak_abs_current_a, d.peak_abs_current_a, 1e-4 * d.peak_abs_current_a);
  }
}

}  // namespace
