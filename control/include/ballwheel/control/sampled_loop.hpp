#pragma once
// The sampled closed loop, linearized at the top: how far a plant may differ
// from the controller's model before the loop the board runs goes unstable,
// from eigenvalues instead of from simulated runs (docs/safety.md, "Model
// mismatch").
//
// The loop as the firmware runs it, every T (1 ms):
//   - the angles theta1, theta2 sampled at t_k;
//   - each rate the backward difference (theta(t_k) - theta(t_k-1)) / T through
//     the velocity filter (control/velocity_estimator.hpp: a Butterworth
//     low-pass as a cascade of sections);
//   - u_k = -K_x [theta1, rate1, theta2, rate2]: the linear law, or the
//     linearizing law (37), (42), whose linearization at the top is
//     linearized_state_gains() of its K on the controller's model;
//   - u_k held over [t_k, t_k+1) (zero-order hold) on the plant's Jacobian
//     linearization (19) at x = 0, with the plant's own parameters.
// The state of the loop: the plant's 4 states, the two previous angle
// samples, and each filter's section states; the loop is stable when every
// eigenvalue of its one-period matrix lies inside the unit circle. Leaves
// out what is not linear: the +-20 V saturation, the ADC's and the encoder's
// quantization, the supervisor's checks.
//
// Host-side design tool (Eigen), not compiled into the board image.

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>
#include <cmath>
#include <complex>
#include <cstddef>

#include "ballwheel/control/state_feedback.hpp"
#include "ballwheel/control/linear_design.hpp"
#include "ballwheel/control/velocity_estimator.hpp"
#include "ballwheel/model/parameters.hpp"

namespace ballwheel::control {

/// Zero-order-hold discretization of (A, B) over T: x+ = Phi x + Gamma u.
struct DiscreteModel {
  Matrix4d Phi;
  Vector4d Gamma;
};

[[nodiscard]] inline DiscreteModel zero_order_hold(const LinearModel& m, double T) {
  // exp([[A, B], [0, 0]] T) = [[Phi, Gamma], [0, 1]].
  Eigen::Matrix<double, 5, 5> M = Eigen::Matrix<double, 5, 5>::Zero();
  M.topLeftCorner<4, 4>() = m.A * T;
  M.topRightCorner<4, 1>() = m.B * T;
  const Eigen::Matrix<double, 5, 5> E = M.exp();
  return {E.topLeftCorner<4, 4>(), E.topRightCorner<4, 1>()};
}

/// The one-period matrix of the sampled loop (see above): plant, from its
/// coefficients (19); K_x the law's state gains; the velocity filter as
/// configured; T the period [s].
[[nodiscard]] inline Eigen::MatrixXd sampled_closed_loop(const model::Coefficients<double>& plant,
                                                         const StateGains<double>& Kx,
                                                         const ButterworthLowPass<double>& filter, double T) {
  const DiscreteModel d = zero_order_hold(jacobian_linearization(plant), T);
  const std::size_t sections = filter.section_count();
  const Eigen::Index n = 6 + 4 * static_cast<Eigen::Index>(sections);  // x, two previous samples, 2 x 2 per section
  // One period of the loop from state z (linear in z): the matrix's columns are its images of the unit vectors.
  const auto step = [&](const Eigen::VectorXd& z) {
    Eigen::VectorXd next(n);
    const Vector4d x = z.head<4>();
    double rate[2] = {0.0, 0.0};
    for (int ch = 0; ch < 2; ++ch) {
      const double angle = x(ch == 0 ? model::kTheta1 : model::kTheta2);
      double in = (angle - z(4 + ch)) / T;
      for (std::size_t s = 0; s < sections; ++s) {
        const FilterSection<double>& f = filter.section(s);
        const Eigen::Index at = 6 + 4 * static_cast<Eigen::Index>(s) + 2 * ch;
        const double y = f.b0 * in + z(at);
        next(at) = f.b1 * in - f.a1 * y + z(at + 1);
        next(at + 1) = f.b2 * in - f.a2 * y;
        in = y;
      }
      rate[ch] = in;
      next(4 + ch) = angle;
    }
    const double u = -(Kx[0] * x(model::kTheta1) + Kx[1] * rate[0] + Kx[2] * x(model::kTheta2) + Kx[3] * rate[1]);
    next.head<4>() = d.Phi * x + d.Gamma * u;
    return next;
  };
  Eigen::MatrixXd M(n, n);
  for (Eigen::Index i = 0; i < n; ++i) M.col(i) = step(Eigen::VectorXd::Unit(n, i));
  return M;
}

/// The largest |eigenvalue|: below 1, the sampled loop is stable.
[[nodiscard]] inline double spectral_radius(const Eigen::MatrixXd& M) {
  const Eigen::EigenSolver<Eigen::MatrixXd> es(M, false);
  return es.eigenvalues().cwiseAbs().maxCoeff();
}

}  // namespace ballwheel::control
