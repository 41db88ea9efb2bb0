// Pole placement for the chain of integrators (42), and the linear design
// tools (Jacobian linearization, Ackermann) that compare against it:
//  - the paper's gains for its poles;
//  - for random admissible pole sets, the closed chain has exactly those
//    eigenvalues (Eigen's EigenSolver, an independent algorithm);
//  - inadmissible sets are rejected with the right error;
//  - the Jacobian (A, B) is the AD Jacobian of f + g u at 0; Ackermann on it
//    places the poles of A - B K; and Ackermann's K is the linearization at
//    x = 0 of the linearizing law with the same poles.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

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
using cd = std::complex<double>;
using control::PoleError;
using control::Poles;

constexpr double kEps = std::numeric_limits<double>::epsilon();

Poles<double> paper_poles() { return {cd(-1, 14), cd(-1, -14), cd(-2, 2.5), cd(-2, -2.5)}; }

// (s^2 + 2 s + 197)(s^2 + 4 s + 10.25) = s^4 + 6 s^3 + 215.25 s^2 + 808.5 s + 2019.25:
// every partial product is a small multiple of 1/4, exact in binary, so the
// expansion must reproduce the paper's gains to the last bit (float too).
TEST(PolePlacement, PaperPolesGiveThePaperGains) {
  const control::GainDesign<double> d = control::place_chain_of_integrators(paper_poles());
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.gains[0], 2019.25);
  EXPECT_EQ(d.gains[1], 808.5);
  EXPECT_EQ(d.gains[2], 215.25);
  EXPECT_EQ(d.gains[3], 6.0);
  const Poles<float> pf{std::complex<float>(-1, 14), std::complex<float>(-1, -14),
                        std::complex<float>(-2, 2.5F), std::complex<float>(-2, -2.5F)};
  const control::GainDesign<float> f = control::place_chain_of_integrators(pf);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f.gains[0], 2019.25F);
  EXPECT_EQ(f.gains[1], 808.5F);
  EXPECT_EQ(f.gains[2], 215.25F);
  EXPECT_EQ(f.gains[3], 6.0F);
}

// Random admissible sets: two conjugate pairs, one pair and two reals, four reals.
// Poles are kept >= 1 apart so that each is well conditioned.
Poles<double> random_poles(bt::Sampler& s, int kind) {
  for (;;) {
    Poles<double> p{};
    const auto pair = [&](std::size_t i) {
      const cd z(s.uniform(-20.0, -0.5), s.uniform(0.5, 20.0));
      p[i] = z;
      p[i + 1] = std::conj(z);
    };
    const auto real = [&](std::size_t i) { p[i] = cd(s.uniform(-25.0, -0.5), 0.0); };
    if (kind == 0) {
      pair(0);
      pair(2);
    } else if (kind == 1) {
      pair(0);
      real(2);
      real(3);
    } else {
      for (std::size_t i = 0; i < 4; ++i) real(i);
    }
    double sep = 1e300;
    for (std::size_t i = 0; i < 4; ++i)
      for (std::size_t j = i + 1; j < 4; ++j) sep = std::min(sep, std::abs(p[i] - p[j]));
    if (sep >= 1.0) return p;
  }
}

// Greedy matching of computed eigenvalues to the requested poles; returns the
// largest distance.
template <typename Vec>
double match_distance(const Vec& eig, const Poles<double>& want) {
  std::array<bool, 4> used{};
  double worst = 0.0;
  for (const cd& w : want) {
    double best = 1e300;
    std::size_t bi = 0;
    for (std::size_t i = 0; i < 4; ++i) {
      const double dist = std::abs(cd(eig(static_cast<Eigen::Index>(i))) - w);
      if (!used[i] && dist < best) {
        best = dist;
        bi = i;
      }
    }
    used[bi] = true;
    worst = std::max(worst, best);
  }
  return worst;
}

double max_modulus(const Poles<double>& p) {
  double m = 0.0;
  for (const cd& z : p) m = std::max(m, std::abs(z));
  return m;
}

// Bauer-Fike: a backward-stable eigen-solver returns the exact eigenvalues of
// M + E with |E| ~ eps |M|, which moves each eigenvalue by at most
// cond(V) |E| (V the eigenvectors). In units of eps |M|_F cond(V) the
// tolerance is 4 (measured worst: 0.012, recorded as a property).
TEST(PolePlacement, ChainClosedLoopHasTheRequestedEigenvalues) {
  bt::Sampler s(60);
  double worst = 0.0;
  for (int n = 0; n < 600; ++n) {
    const Poles<double> p = n == 0 ? paper_poles() : random_poles(s, n % 3);
    const control::GainDesign<double> d = control::place_chain_of_integrators(p);
    ASSERT_TRUE(d.ok());
    for (const double k : d.gains) EXPECT_GT(k, 0.0);  // Hurwitz => all coefficients positive
    const control::Matrix4d M = control::chain_closed_loop(d.gains);
    const Eigen::EigenSolver<control::Matrix4d> es(M, true);
    const Eigen::JacobiSVD<Eigen::Matrix4cd> svd(es.eigenvectors());
    const double cond_v = svd.singularValues()(0) / svd.singularValues()(3);
    const double unit = kEps * M.norm() * cond_v;
    const double dist = match_distance(es.eigenvalues(), p);
    EXPECT_LT(dist, 4.0 * unit) << "set " << n;
    worst = std::max(worst, dist / unit);
  }
  RecordProperty("worst_error_in_bauer_fike_units", bt::sci(worst));
}

TEST(PolePlacement, RejectsPolesNotInTheOpenLeftHalfPlane) {
  for (const cd bad : {cd(0, 0), cd(0, 3), cd(1e-12, 0), cd(0.5, 0), cd(3, 0)}) {
    Poles<double> p{cd(-1, 2), cd(-1, -2), cd(-3, 0), bad};
    if (bad.imag() != 0) p = {cd(-1, 0), cd(-3, 0), bad, std::conj(bad)};
    const control::GainDesign<double> d = control::place_chain_of_integrators(p);
    EXPECT_EQ(d.error, PoleError::kNotInOpenLeftHalfPlane) << bad;
    EXPECT_FALSE(d.ok());
  }
}

TEST(PolePlacement, RejectsSetsNotClosedUnderConjugation) {
  const std::vector<Poles<double>> sets{
      {cd(-1, 2), cd(-1, 2), cd(-3, 0), cd(-4, 0)},       // pair without its conjugate
      {cd(-1, 2), cd(-1, -2.1), cd(-3, 0), cd(-4, 0)},    // near miss (5 % off)
      {cd(-1, 2), cd(-3, 0), cd(-4, 0), cd(-5, 0)},       // lone complex pole
      {cd(-1, 2), cd(-1, -2), cd(-2, 1), cd(-2, 1)},      // second pair unmatched
  };
  for (const Poles<double>& p : sets) {
    EXPECT_EQ(control::place_chain_of_integrators(p).error, PoleError::kNotConjugateClosed);
  }
  // A conjugate equal to rounding (1e-12 relative) is accepted.
  const Poles<double> close{cd(-1, 2), cd(-1, -2 * (1 + 1e-12)), cd(-3, 0), cd(-4, 0)};
  EXPECT_TRUE(control::place_chain_of_integrators(close).ok());
}

TEST(PolePlacement, RejectsNonFinitePoles) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const cd bad : {cd(nan, 0), cd(-1, nan), cd(-inf, 0), cd(-1, inf)}) {
    const Poles<double> p{cd(-1, 2), cd(-1, -2), cd(-3, 0), bad};
    EXPECT_EQ(control::place_chain_of_integrators(p).error, PoleError::kNonFinite);
  }
}

TEST(PolePlacement, ErrorMessagesAreDistinctSentences) {
  const PoleError all[] = {PoleError::kNone, PoleError::kNotInOpenLeftHalfPlane,
                           PoleError::kNotConjugateClosed, PoleError::kNonFinite};
  for (std::size_t i = 0; i < 4; ++i) {
    ASSERT_NE(control::to_string(all[i]), nullptr);
    EXPECT_GT(std::strlen(control::to_string(all[i])), 1U);
    for (std::size_t j = 0; j < i; ++j)
      EXPECT_STRNE(control::to_string(all[i]), control::to_string(all[j]));
  }
}

// The Jacobian linearization against AD of model::state_derivative at x = 0,
// u = 0: sin'(0) = 1 exactly, so the two must agree to the last bit.
TEST(LinearDesign, JacobianMatchesAdJacobianAtTheTop) {
  bt::Sampler s(61);
  for (int i = 0; i < 50; ++i) {
    const model::Coefficients<double> k =
        model::coefficients(i == 0 ? model::table1<double>() : s.parameters());
    const control::LinearModel lin = control::jacobian_linearization(k);
    const auto field = [k](const auto& x) {
      using S = typename std::decay_t<decltype(x)>::value_type;
      return model::state_derivative(k, x, S(0));
    };
    const bt::Vec4<double> zero{};
    for (std::size_t j = 0; j < 4; ++j) {
      const bt::Vec4<double> col = bt::jacobian_column(field, zero, j);
      for (std::size_t r = 0; r < 4; ++r)
        EXPECT_EQ(lin.A(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(j)), col[r]);
    }
    // d/du of f + g u is g.
    using D = bt::Dual<double>;
    const model::State<D> x0{D(0.0), D(0.0), D(0.0), D(0.0)};
    const model::State<D> du = model::state_derivative(k, x0, D(0.0, 1.0));
    for (std::size_t r = 0; r < 4; ++r) EXPECT_EQ(lin.B(static_cast<Eigen::Index>(r)), du[r].d);
  }
}

// Ackermann on (A, B): eig(A - B K) are the requested poles. The controllability
// matrix of Table 1 has cond ~1e7, so K carries ~1e-9 relative error and the
// eigenvalues ~1e-8 of their modulus (measured worst 3e-10); 1e-6.
TEST(LinearDesign, AckermannPlacesThePolesOfTheJacobian) {
  bt::Sampler s(62);
  const control::LinearModel lin =
      control::jacobian_linearization(model::coefficients(model::table1<double>()));
  double worst = 0.0;
  for (int i = 0; i < 300; ++i) {
    const Poles<double> p = i == 0 ? paper_poles() : random_poles(s, i % 3);
    const control::AckermannDesign d = control::ackermann(lin, p);
    ASSERT_TRUE(d.ok());
    const control::Matrix4d Acl = lin.A - lin.B * d.K;
    const Eigen::EigenSolver<control::Matrix4d> es(Acl, false);
    const double dist = match_distance(es.eigenvalues(), p);
    EXPECT_LT(dist, 1e-6 * max_modulus(p)) << "set " << i;
    worst = std::max(worst, dist / max_modulus(p));
  }
  RecordProperty("worst_relative_error", bt::sci(worst));
}

TEST(LinearDesign, AckermannRejectsBadPolesAndUncontrollablePairs) {
  const control::LinearModel lin =
      control::jacobian_linearization(model::coefficients(model::table1<double>()));
  const Poles<double> unstable{cd(-1, 2), cd(-1, -2), cd(-3, 0), cd(0.1, 0)};
  EXPECT_EQ(control::ackermann(lin, unstable).error, PoleError::kNotInOpenLeftHalfPlane);
  EXPECT_FALSE(control::ackermann(lin, unstable).ok());
  control::LinearModel no_input = lin;
  no_input.B.setZero();
  const control::AckermannDesign d = control::ackermann(no_input, paper_poles());
  EXPECT_FALSE(d.controllable);
  EXPECT_FALSE(d.ok());
}

// The linearizing law (37), (42) linearized at x = 0 is a linear state
// feedback u = -K_lin x that gives the Jacobian closed loop the poles of the
// chain (the change of coordinates is a diffeomorphism, so similar matrices).
// For a single-input controllable pair that K is unique, so K_lin must equal
// Ackermann's K. K_lin = -du/dx(0) by AD through control::evaluate itself.
// Tolerance: Ackermann's ~1e-9 relative error (cond of the controllability matrix).
TEST(LinearDesign, AckermannEqualsTheLinearizedLinearizingLaw) {
  using D = bt::Dual<double>;
  bt::Sampler s(63);
  double worst = 0.0;
  for (int i = 0; i < 100; ++i) {
    const model::Coefficients<double> k =
        model::coefficients(i < 50 ? model::table1<double>() : s.parameters(2.0));
    const Poles<double> p = i == 0 ? paper_poles() : random_poles(s, i % 3);
    const control::GainDesign<double> chain = control::place_chain_of_integrators(p);
    control::LawConfig<D> cfg{};
    cfg.coefficients = k.cast<D>();
    for (std::size_t j = 0; j < 4; ++j) cfg.gains[j] = D(chain.gains[j]);
    cfg.saturation_v = D(1e300);
    const control::AckermannDesign ack = control::ackermann(control::jacobian_linearization(k), p);
    ASSERT_TRUE(ack.ok());
    for (std::size_t j = 0; j < 4; ++j) {
      model::State<D> x{D(0.0), D(0.0), D(0.0), D(0.0)};
      x[j].d = 1.0;
      const control::LawOutput<D> out = control::evaluate(cfg, x);
      ASSERT_EQ(out.flags, control::kLawOk);
      const double k_lin = -out.voltage_v.d;
      const double k_ack = ack.K(static_cast<Eigen::Index>(j));
      EXPECT_NEAR(k_lin, k_ack, 1e-7 * ack.K.norm()) << "set " << i << " gain " << j;
      worst = std::max(worst, std::abs(k_lin - k_ack) / ack.K.norm());
    }
  }
  RecordProperty("worst_relative_error", bt::sci(worst));
}

}  // namespace
