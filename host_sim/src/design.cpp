#include "ballwheel/sim/design.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <sstream>
#include <vector>

#include "ballwheel/control/linear_design.hpp"
#include "ballwheel/sim/scenario.hpp"

namespace ballwheel::sim {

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
  const Eigen::EigenSolver<control::Matrix4d> eig(control::chain_closed_loop(K), false);
  std::vector<std::complex<double>> poles;
  for (int i = 0; i < 4; ++i) {
    std::complex<double> z = eig.eigenvalues()[i];
    if (std::abs(z.imag()) <= 1e-12 * std::abs(z)) z.imag(0.0);  // a real pole
    poles.push_back(z);
  }
  std::sort(poles.begin(), poles.end(), [](const auto& x, const auto& y) {
    return x.real() != y.real() ? x.real() > y.real() : x.imag() > y.imag();
  });
  os << "closed-loop poles (eigenvalues of A_c - B_c K):";
  for (const auto& p : poles) os << " " << format_complex(p);
  os << "\n";
  return os.str();
}

}  // namespace ballwheel::sim
