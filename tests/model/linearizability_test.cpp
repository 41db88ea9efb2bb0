// Feedback linearizability of (19), checked by automatic differentiation of the
// model's own templates (model::drift, model::input_field) instead of from the
// paper's printed derivatives:
//  - relative degree four of h = r x1 - c x3: L_g h = L_g L_f h = L_g L_f^2 h = 0,
//    L_g L_f^3 h = c (br - cq) cos x1, (29)-(32);
//  - the brackets ad_f^k g after (23), det G(x) (coefficient and physical form);
//  - involutivity of span{g, ad_f g, ad_f^2 g}.
// States are drawn in the domain (24), |x1| < pi/2, for Table 1 and for random
// positive parameter sets.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <limits>

#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel_test/lie.hpp"
#include "ballwheel_test/random.hpp"

namespace {

namespace model = ballwheel::model;
namespace bt = ballwheel::test;
using model::Coefficients;
using State = model::State<double>;

constexpr double kEps = std::numeric_limits<double>::epsilon();

// The vector fields of (19) and the output of (33), generic in the scalar.
struct Fields {
  Coefficients<double> k;
  [[nodiscard]] auto f() const {
    return [k = k](const auto& x) { return model::drift(k, x); };
  }
  [[nodiscard]] auto g() const {
    return [k = k](const auto& x) { return model::input_field(k, x); };
  }
  [[nodiscard]] auto h() const {
    return [k = k](const auto& x) { return k.r * x[0] - k.c * x[2]; };
  }
};

Fields table1_fields() { return {model::coefficients(model::table1<double>())}; }

constexpr int kStates = 300;  // per parameter set; AD to depth 4 costs ~1 us each

// A bound on the size of every product the nested AD forms for L_g L_f^k h,
// k <= 3: one of c, r times up to three factors among a, b, p, q, x2, x4 (and
// 1). Rounding residues (e.g. of ar - cp, which is 0 only in exact arithmetic)
// are a few eps of such products, so 64 eps of this bound covers them; it is
// ~4e-11 of L_g L_f^3 h for Table 1, far below any error in a formula.
double lie_scale(const Coefficients<double>& k, const State& x) {
  const double m = 1.0 + std::abs(k.a) + std::abs(k.b) + std::abs(k.p) + std::abs(k.q) +
                   std::abs(x[1]) + std::abs(x[3]);
  return (std::abs(k.c) + std::abs(k.r)) * m * m * m;
}

void expect_relative_degree_four(const Coefficients<double>& k, bt::Sampler& s) {
  const Fields F{k};
  const auto f = F.f();
  const auto g = F.g();
  const auto h = F.h();
  const auto lgh = bt::lie_derivative(g, h);
  const auto lglfh = bt::lie_derivative(g, bt::lie_derivative_n<1>(f, h));
  const auto lglf2h = bt::lie_derivative(g, bt::lie_derivative_n<2>(f, h));
  const auto lglf3h = bt::lie_derivative(g, bt::lie_derivative_n<3>(f, h));
  for (int i = 0; i < kStates; ++i) {
    const State x = s.state_in_domain(0.01);
    // The vanishing ones are exact cancellations like r c - c r: the residue
    // is rounding of products of size ~ the scale, 64 eps of it.
    const double tol = 64.0 * kEps * lie_scale(k, x);
    EXPECT_NEAR(lgh(x), 0.0, tol);
    EXPECT_NEAR(lglfh(x), 0.0, tol);
    EXPECT_NEAR(lglf2h(x), 0.0, tol);
    const double expected = k.c * k.br_minus_cq() * std::cos(x[0]);
    EXPECT_NEAR(lglf3h(x), expected, tol) << "x1 = " << x[0];
    // (32): nonzero in the domain, with the sign of cos x1 > 0.
    EXPECT_GT(lglf3h(x), 0.0);
  }
}

TEST(Linearization, RelativeDegreeFourForTable1) {
  bt::Sampler s(40);
  expect_relative_degree_four(table1_fields().k, s);
}

TEST(Linearization, RelativeDegreeFourForRandomParameters) {
  bt::Sampler s(41);
  for (int j = 0; j < 20; ++j) expect_relative_degree_four(model::coefficients(s.parameters()), s);
}

// The paper's printed ad_f g, ad_f^2 g, ad_f^3 g after Theorem 2, against AD
// brackets. The paper's fourth entry of ad_f^3 g reads "... - cpr cos x1 - p^3 r";
// expanding (d ad_f^2 g/dx) f - (df/dx) ad_f^2 g gives "- cpq cos x1" there
// (a misprint: q and r differ by 11x for Table 1). We check the corrected entry.
TEST(Linearization, BracketsMatchThePaperExceptOneMisprint) {
  const Coefficients<double> k = table1_fields().k;
  const Fields F{k};
  const auto adg1 = bt::ad_n<1>(F.f(), F.g());
  const auto adg2 = bt::ad_n<2>(F.f(), F.g());
  const auto adg3 = bt::ad_n<3>(F.f(), F.g());
  const double a = k.a, b = k.b, c = k.c, p = k.p, q = k.q, r = k.r;
  bt::Sampler s(42);
  for (int i = 0; i < kStates; ++i) {
    const State x = s.state_in_domain(0.01);
    const double c1 = std::cos(x[0]), s1 = std::sin(x[0]), x2 = x[1];
    const std::array<double, 4> e1{-c, -a * r, -r, -p * r};
    const std::array<double, 4> e2{a * r, b * c * c1 + a * p * r, p * r, c * q * c1 + p * p * r};
    const std::array<double, 4> e3{
        -b * c * c1 - a * p * r,
        -b * c * x2 * s1 - a * b * r * c1 - a * c * q * c1 - a * p * p * r,
        -c * q * c1 - p * p * r,
        -c * q * x2 * s1 - a * q * r * c1 - c * p * q * c1 - p * p * p * r};
    const State v1 = adg1(x), v2 = adg2(x), v3 = adg3(x);
    // Entries are sums of up to four products of size <= |b c x2| or |p^3 r|;
    // 64 eps of that bounds both sides' rounding.
    const double tol = 64.0 * kEps * (std::abs(b * c * x2) + std::abs(p * p * p * r) +
                                      std::abs(a * b * r) + std::abs(c * q * x2));
    for (std::size_t j = 0; j < 4; ++j) {
      EXPECT_NEAR(v1[j], e1[j], tol) << "ad_f g entry " << j + 1;
      EXPECT_NEAR(v2[j], e2[j], tol) << "ad_f^2 g entry " << j + 1;
      EXPECT_NEAR(v3[j], e3[j], tol) << "ad_f^3 g entry " << j + 1;
    }
  }
}

// G(x) = [g, ad_f g, ad_f^2 g, ad_f^3 g] from AD brackets, in the scalar Real.
template <typename Real>
Eigen::Matrix<Real, 4, 4> controllability_g(const Coefficients<Real>& k,
                                            const std::array<Real, 4>& x) {
  const auto f = [k](const auto& y) { return model::drift(k, y); };
  const auto g = [k](const auto& y) { return model::input_field(k, y); };
  const std::array<std::array<Real, 4>, 4> cols{g(x), bt::ad_n<1>(f, g)(x), bt::ad_n<2>(f, g)(x),
                                                bt::ad_n<3>(f, g)(x)};
  Eigen::Matrix<Real, 4, 4> G;
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i)
      G(i, j) = cols[static_cast<std::size_t>(j)][static_cast<std::size_t>(i)];
  return G;
}

// det G(x) = (c^4 q^2 - 2 b c^3 q r + b^2 c^2 r^2) cos^2 x1 (the paper, after (23)).
// In physical parameters the paper prints 400 g^2 K_m^4 r_w^2 / (D^4 R^4 R_a^4) cos^2 x1
// (D = 7 I_w + 2 r_w^2 m_b, R = r_b + r_w). Its own coefficient form, and its
// own L_g L_f^3 h (det G = (L_g L_f^3 h)^2 = (10 ...)^2), both give 100, not 400:
// the printed 400 is a misprint, and the test checks 100 (and that the ratio is 4).
//
// G is a Krylov-like sequence and can be badly conditioned: the det (~cos^2 x1)
// comes out of entries up to ~|p^3 r|. LU's error in a determinant is a small
// multiple of eps times the Hadamard bound prod_j |G e_j| (measured: < 4 eps of
// it), so the tolerance is 1024 eps of that bound; Real = long double (eps
// 1.1e-19) keeps it below 3e-6 of det G for the random sets drawn here, and
// the test also asserts the tolerance stays below 1e-4 of det G, so it cannot
// pass vacuously.
template <typename Real>
void expect_det_g(const model::PlantParameters<double>& P_double, bt::Sampler& s, int states) {
  const model::PlantParameters<Real> P = P_double.cast<Real>();
  const Coefficients<Real> k = model::coefficients(P);
  const Real b = k.b, c = k.c, q = k.q, r = k.r;
  const Real D = Real(7) * P.wheel_inertia_kg_m2 +
                 Real(2) * P.wheel_radius_m * P.wheel_radius_m * P.ball_mass_kg;
  const Real R = P.wheel_radius_m + P.ball_radius_m;
  const Real Km = P.motor_constant_n_m_per_a;
  const Real Ra = P.armature_resistance_ohm;
  const Real g = P.gravity_m_s2;
  const Real physical_100 = Real(100) * g * g * Km * Km * Km * Km * P.wheel_radius_m *
                            P.wheel_radius_m / (D * D * D * D * R * R * R * R * Ra * Ra * Ra * Ra);
  const Real eps = std::numeric_limits<Real>::epsilon();
  for (int i = 0; i < states; ++i) {
    const State xd = s.state_in_domain(0.01);
    const std::array<Real, 4> x{xd[0], xd[1], xd[2], xd[3]};
    const Eigen::Matrix<Real, 4, 4> G = controllability_g(k, x);
    const Real det = G.determinant();
    const Real cos2 = std::cos(x[0]) * std::cos(x[0]);
    const Real coefficient_form =
        (c * c * c * c * q * q - Real(2) * b * c * c * c * q * r + b * b * c * c * r * r) * cos2;
    Real hadamard = 1;
    for (int j = 0; j < 4; ++j) hadamard *= G.col(j).norm();
    const Real tol = Real(1024) * eps * hadamard;
    EXPECT_LT(tol, Real(1e-4) * coefficient_form) << "the check would be too weak here";
    EXPECT_NEAR(static_cast<double>(det), static_cast<double>(coefficient_form),
                static_cast<double>(tol))
        << "x1 = " << x[0];
    EXPECT_NEAR(static_cast<double>(det), static_cast<double>(physical_100 * cos2),
                static_cast<double>(tol))
        << "x1 = " << x[0];
    EXPECT_GT(det, Real(0));  // full rank in (24)
  }
}

TEST(Linearization, DetGClosedFormsForTable1) {
  bt::Sampler s(43);
  expect_det_g<double>(model::table1<double>(), s, kStates);
}

TEST(Linearization, DetGClosedFormsForRandomParameters) {
  bt::Sampler s(44);
  // Parameters within 2x of Table 1: wider spreads make G so ill-conditioned
  // that even long double cannot resolve det G near the edge of (24).
  for (int j = 0; j < 30; ++j) expect_det_g<long double>(s.parameters(2.0), s, 100);
}

TEST(Linearization, DetGPrintedPhysicalFormIsFourTimesTooLarge) {
  const model::PlantParameters<double> P = model::table1<double>();
  const double D = 7.0 * P.wheel_inertia_kg_m2 +
                   2.0 * P.wheel_radius_m * P.wheel_radius_m * P.ball_mass_kg;
  const double R = P.wheel_radius_m + P.ball_radius_m;
  const double printed_400 =
      400.0 * P.gravity_m_s2 * P.gravity_m_s2 * std::pow(P.motor_constant_n_m_per_a, 4) *
      P.wheel_radius_m * P.wheel_radius_m /
      (std::pow(D, 4) * std::pow(R, 4) * std::pow(P.armature_resistance_ohm, 4));
  const double det0 =
      controllability_g(model::coefficients(P), State{0.0, 0.0, 0.0, 0.0}).determinant();
  // At x = 0 the tolerance above is ~2e-10 of det G; 1e-9 on the ratio.
  EXPECT_NEAR(printed_400 / det0, 4.0, 1e-9);
}

// Involutivity (22): [g, ad_f g] = [g, ad_f^2 g] = 0, and [ad_f g, ad_f^2 g]
// lies in span{g, ad_f g, ad_f^2 g}.
//
// With the paper's own bracket [f, g] = (dg/dx) f - (df/dx) g and its
// ad_f g = -[c ar r pr]^T, AD gives [ad_f g, ad_f^2 g] = [0, +b c^2 sin x1, 0, +c^2 q sin x1]^T
// = +cp tan(x1) ad_f g + c tan(x1) ad_f^2 g. The paper prints both with the
// opposite sign (a sign slip: the bracket of the constant field ad_f g = -c e_1 + ...
// with ad_f^2 g is -c d(ad_f^2 g)/dx1, and d(bc cos x1)/dx1 = -bc sin x1). The
// conclusion, involutivity, is unaffected; the test checks the sign AD finds.
void expect_involutive(const Coefficients<double>& k, bt::Sampler& s) {
  const Fields F{k};
  const auto f = F.f();
  const auto g = F.g();
  const auto adg1 = bt::ad_n<1>(f, g);
  const auto adg2 = bt::ad_n<2>(f, g);
  const auto b01 = bt::lie_bracket(g, adg1);
  const auto b02 = bt::lie_bracket(g, adg2);
  const auto b12 = bt::lie_bracket(adg1, adg2);
  for (int i = 0; i < kStates; ++i) {
    const State x = s.state_in_domain(0.05);
    const double t1 = std::tan(x[0]), s1 = std::sin(x[0]);
    const State v0 = g(x), v1 = adg1(x), v2 = adg2(x);
    const State z01 = b01(x), z02 = b02(x), w = b12(x);
    // Entries are products of <= 3 coefficients (|b c^2| ~ 1.7e4 for Table 1);
    // tan x1 <= 20 at the margin 0.05: 64 eps of |b c^2| + |c p^2 r| times (1 + |tan|).
    const double tol = 64.0 * kEps *
                       (std::abs(k.b * k.c * k.c) + std::abs(k.c * k.p * k.p * k.r) +
                        std::abs(k.c * k.c * k.q)) * (1.0 + std::abs(t1));
    const State expected_w{0.0, k.b * k.c * k.c * s1, 0.0, k.c * k.c * k.q * s1};
    for (std::size_t j = 0; j < 4; ++j) {
      EXPECT_NEAR(z01[j], 0.0, tol);
      EXPECT_NEAR(z02[j], 0.0, tol);
      EXPECT_NEAR(w[j], expected_w[j], tol) << "entry " << j + 1 << " x1 = " << x[0];
      const double combo = k.c * k.p * t1 * v1[j] + k.c * t1 * v2[j];
      EXPECT_NEAR(w[j], combo, tol) << "entry " << j + 1 << " x1 = " << x[0];
    }
    // In the span whatever the combination: [g ad_f g ad_f^2 g w] is singular
    // while [g ad_f g ad_f^2 g] has rank 3 (nonsingular distribution).
    // Columns scaled to unit length first: g and ad_f^2 g differ by ~30x in
    // size for Table 1, more for random sets.
    Eigen::Matrix<double, 4, 3> basis;
    for (int r = 0; r < 4; ++r) {
      const auto ru = static_cast<std::size_t>(r);
      basis(r, 0) = v0[ru];
      basis(r, 1) = v1[ru];
      basis(r, 2) = v2[ru];
    }
    basis.colwise().normalize();
    const Eigen::Vector4d wv(w[0], w[1], w[2], w[3]);
    const Eigen::JacobiSVD<Eigen::Matrix<double, 4, 3>> svd(basis, Eigen::ComputeFullU);
    // Rank 3 (nonsingular distribution); a 4x3 SVD is accurate to ~eps.
    EXPECT_GT(svd.singularValues()(2), 1e-6);
    const Eigen::Vector4d normal = svd.matrixU().col(3);  // orthogonal to the span
    // The normal is accurate to ~eps / sigma_min; w's own rounding is tol.
    EXPECT_NEAR(normal.dot(wv), 0.0, 1e-12 / svd.singularValues()(2) * wv.norm() + 2.0 * tol);
  }
}

TEST(Linearization, DistributionIsInvolutiveForTable1) {
  bt::Sampler s(45);
  expect_involutive(table1_fields().k, s);
}

TEST(Linearization, DistributionIsInvolutiveForRandomParameters) {
  bt::Sampler s(46);
  for (int j = 0; j < 20; ++j) expect_involutive(model::coefficients(s.parameters()), s);
}

}  // namespace
