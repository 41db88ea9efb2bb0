#include "ballwheel/sim/design.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "ballwheel/control/linear_design.hpp"
#include "ballwheel/control/sampled_loop.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/sim/scenario.hpp"

namespace ballwheel::sim {

namespace {

std::string sorted_poles(const control::Matrix4d& M) {
  const Eigen::EigenSolver<control::Matrix4d> eig(M, false);
  std::vector<std::complex<double>> poles;
  for (int i = 0; i < 4; ++i) {
    std::complex<double> z = eig.eigenvalues()[i];
    if (std::abs(z.imag()) <= 1e-12 * std::abs(z)) z.imag(0.0);  // a real pole
    poles.push_back(z);
  }
  std::sort(poles.begin(), poles.end(), [](const auto& x, const auto& y) {
    return x.real() != y.real() ? x.real() > y.real() : x.imag() > y.imag();
  });
  std::ostringstream os;
  for (const auto& p : poles) os << " " << format_complex(p);
  return os.str();
}

}  // namespace

std::string state_feedback_report(const Scenario& s) {
  const model::Coefficients<double> k = model::coefficients(s.loop.model);
  const control::LinearModel m = control::jacobian_linearization(k);
  std::ostringstream os;
  os.precision(10);
  const auto closed = [&](const control::StateGains<double>& K) {
    const Eigen::Matrix<double, 1, 4> row(K[0], K[1], K[2], K[3]);
    return sorted_poles(m.A - m.B * row);
  };
  const control::StateGains<double> pp = control::linearized_state_gains(k, s.loop.gains);
  os << "controller.law = pole_placement: u = -K_x x on the Jacobian at x = 0, the poles of K\n"
     << "  K_x = [" << pp[0] << " " << pp[1] << " " << pp[2] << " " << pp[3] << "] (V/rad, V s/rad, V/rad, V s/rad)\n"
     << "  poles of A - B K_x:" << closed(pp) << "\n";
  const control::LqrDesign d = lqr_design(s);
  os << "controller.law = lqr: Q = diag(" << s.lqr.q[0] << ", " << s.lqr.q[1] << ", " << s.lqr.q[2] << ", "
     << s.lqr.q[3] << "), R = " << s.lqr.r << "\n";
  if (!d.ok()) {
    os << "  no solution: " << control::to_string(d.error) << "\n";
    return os.str();
  }
  os << "  K_x = [" << d.K[0] << " " << d.K[1] << " " << d.K[2] << " " << d.K[3] << "] (V/rad, V s/rad, V/rad, V s/rad)\n"
     << "  poles of A - B K_x:" << closed(d.K) << "\n";
  os.precision(3);
  os << "  Riccati residual (Frobenius norm): " << control::riccati_residual(m, d.P, s.lqr).norm() << "\n";
  return os.str();
}

std::string design_report(const model::PlantParameters<double>& P, const control::Gains<double>& K) {
  const model::Coefficients<double> k = model::coefficients(P);
  std::ostringstream os;
  os.precision(10);
  os << "coefficients of (19):\n"
     << "  a = " << k.a << " 1/s\n"
     << "  b = " << k.b << " 1/s^2\n"
     << "  c = " << k.c << " rad/(V s^2)\n"
     << "  p = " << k.p << " 1/s\n"
     << "  q = " << k.q << " 1/s^2\n"
     << "  r = " << k.r << " rad/(V s^2)\n"
     << "  br - cq = " << k.br_minus_cq() << " rad/(V s^4)\n";
  os << "K = [" << K[0] << " " << K[1] << " " << K[2] << " " << K[3] << "]\n";
  os << "closed-loop poles (eigenvalues of A_c - B_c K):" << sorted_poles(control::chain_closed_loop(K));
  os << "\n";
  return os.str();
}

double sampled_loop_spectral_radius(const Scenario& s, PlantMember p, double fraction) {
  model::PlantParameters<double> plant = s.plant;
  plant.*p *= 1.0 + fraction;
  // The law's state gains as the loop's settings give them (linearizing and
  // pole_placement: the same K_x; lqr: its own).
  const control::LawConfig<double> law = firmware::make_law_config(s.loop);
  const control::StateGains<double> Kx = law.kind == control::LawKind::kLinearizing
                                             ? control::linearized_state_gains(law.coefficients, s.loop.gains)
                                             : law.state_gains;
  const double T = static_cast<double>(hal::kBoard.tick_period_s);
  control::ButterworthLowPass<double> filter;
  (void)filter.configure({s.loop.velocity_filter_cutoff_hz, static_cast<unsigned>(s.loop.velocity_filter_order), T});
  return control::spectral_radius(control::sampled_closed_loop(model::coefficients(plant), Kx, filter, T));
}

double linear_mismatch_bound(const Scenario& s, PlantMember p, int direction, double limit) {
  constexpr double kStep = 0.005;
  double ok = 0.0;
  for (double f = kStep * direction; direction * (f - limit) <= 1e-12; f += kStep * direction) {
    if (sampled_loop_spectral_radius(s, p, f) >= 1.0) {
      double bad = f;
      while (std::fabs(bad - ok) > 1e-4) {
        const double mid = 0.5 * (ok + bad);
        (sampled_loop_spectral_radius(s, p, mid) >= 1.0 ? bad : ok) = mid;
      }
      return 0.5 * (ok + bad);
    }
    ok = f;
  }
  return std::nan("");
}

}  // namespace ballwheel::sim
