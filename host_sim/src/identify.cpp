#include "ballwheel/sim/identify.hpp"

#include <Eigen/Dense>
#include <boost/math/distributions/students_t.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iomanip>
#include <limits>
#include <sstream>

#include "ballwheel/sim/csv_table.hpp"
#include "ballwheel/sim/result_directory.hpp"

namespace ballwheel::sim::identify {

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string num(double v, int precision = 6) {
  std::ostringstream os;
  os << std::setprecision(precision) << v;
  return os.str();
}

/// Parameters at or below this condition number (of the design with unit-norm
/// columns) are told apart; above it the log cannot separate them.
constexpr double kMaxCondition = 1e8;

struct LeastSquares {
  VectorXd beta;
  MatrixXd inverse;    ///< (X^T X)^-1
  MatrixXd cov;        ///< s^2 (X^T X)^-1
  VectorXd residuals;  ///< y - X beta
  double s2 = 0.0;
  std::size_t dof = 0;
};

/// Ordinary least squares with the checks a log needs: enough samples for an
/// uncertainty (two degrees of freedom at least), every regressor varying, the
/// regressors independent (condition number of the column-scaled design).
LeastSquares least_squares(const MatrixXd& X, const VectorXd& y, const std::vector<std::string>& names,
                           const std::string& what) {
  const auto n = static_cast<std::size_t>(X.rows());
  const auto p = static_cast<std::size_t>(X.cols());
  if (n < p + 2) {
    throw IdentifyError(what + ": too few samples: " + std::to_string(n) + " for " + std::to_string(p) +
                        " parameters (at least " + std::to_string(p + 2) + " give an uncertainty)");
  }
  VectorXd scale(X.cols());
  for (Eigen::Index j = 0; j < X.cols(); ++j) {
    scale[j] = X.col(j).norm();
    if (!(scale[j] > 0.0) || !std::isfinite(scale[j])) {
      throw IdentifyError(what + ": constant input: " + names[static_cast<std::size_t>(j)] +
                          " has no effect on this log (its regressor is zero throughout)");
    }
  }
  // Householder QR of the column-scaled design, then the SVD of its small triangle R: the
  // singular values are X's, at O(n p^2) instead of a tall SVD's cost.
  const MatrixXd Xs = X * scale.cwiseInverse().asDiagonal();
  const Eigen::HouseholderQR<MatrixXd> qr(Xs);
  const MatrixXd R = qr.matrixQR().topRows(X.cols()).triangularView<Eigen::Upper>();
  const VectorXd qty = (qr.householderQ().adjoint() * y).head(X.cols());
  const Eigen::JacobiSVD<MatrixXd> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const VectorXd sv = svd.singularValues();
  const double cond = sv[0] / sv[sv.size() - 1];
  if (!(cond <= kMaxCondition)) {
    // The right singular vector of the smallest singular value: the combination the log cannot see.
    const VectorXd v = svd.matrixV().col(sv.size() - 1);
    std::string which;
    for (Eigen::Index j = 0; j < v.size(); ++j) {
      if (std::fabs(v[j]) > 0.1) which += (which.empty() ? "" : ", ") + names[static_cast<std::size_t>(j)];
    }
    throw IdentifyError(what + ": rank deficient: this log cannot tell " + which +
                        " apart (condition number " + num(cond, 3) +
                        "); excite them independently (vary the voltage and the speed)");
  }
  LeastSquares r;
  const VectorXd bs = svd.solve(qty);
  r.beta = scale.cwiseInverse().asDiagonal() * bs;
  r.residuals = y - X * r.beta;
  r.dof = n - p;
  r.s2 = r.residuals.squaredNorm() / static_cast<double>(r.dof);
  const MatrixXd V = svd.matrixV();
  const MatrixXd inv_s = V * sv.array().square().inverse().matrix().asDiagonal() * V.transpose();
  r.inverse = scale.cwiseInverse().asDiagonal() * inv_s * scale.cwiseInverse().asDiagonal();
  r.cov = r.s2 * r.inverse;
  return r;
}

double t_quantile(double confidence, std::size_t dof) {
  const boost::math::students_t dist(static_cast<double>(dof));
  return boost::math::quantile(boost::math::complement(dist, (1.0 - confidence) / 2.0));
}

Estimate estimate(const std::string& name, const std::string& unit, double value, double variance, double t) {
  Estimate e;
  e.name = name;
  e.unit = unit;
  e.value = value;
  e.std_error = std::sqrt(std::max(variance, 0.0));
  e.ci_low = value - t * e.std_error;
  e.ci_high = value + t * e.std_error;
  return e;
}

void check_common(std::size_t n, const std::vector<std::size_t>& sizes, double confidence, const std::string& what) {
  for (const std::size_t s : sizes) {
    if (s != n) throw IdentifyError(what + ": the columns have different lengths");
  }
  if (!(confidence > 0.5 && confidence < 0.9999)) {
    throw IdentifyError(what + ": --confidence must be in (0.5, 0.9999), got " + num(confidence));
  }
}

void set_residuals(Fit& f, const VectorXd& r, const std::string& unit, bool keep) {
  f.residual_rms = std::sqrt(r.squaredNorm() / static_cast<double>(std::max<Eigen::Index>(r.size(), 1)));
  f.residual_max_abs = r.size() > 0 ? r.cwiseAbs().maxCoeff() : 0.0;
  f.residual_unit = unit;
  if (keep) f.residuals.assign(r.data(), r.data() + r.size());
}

// ---------------------------------------------------------------------------
// The wheel alone, w' = -lambda w + f (f held over each interval), simulated
// exactly from sample to sample: the responses to unit initial values and to
// unit forcing sequences, in speed or in angle.

struct Step {
  double alpha;  ///< e^{-lambda h}
  double phi1;   ///< (1 - alpha) / lambda, -> h
  double phi2;   ///< (h - phi1) / lambda, -> h^2 / 2
};

Step step(double lambda, double h) {
  const double x = lambda * h;
  Step s{};
  s.alpha = std::exp(-x);
  if (std::fabs(x) < 1e-4) {
    s.phi1 = h * (1.0 - x / 2.0 + x * x / 6.0);
    s.phi2 = h * h * (0.5 - x / 6.0 + x * x / 24.0);
  } else {
    s.phi1 = -std::expm1(-x) / lambda;
    s.phi2 = (h - s.phi1) / lambda;
  }
  return s;
}

/// The wheel's measured signal for initial speed w0, initial angle th0 and the forcing f (empty:
/// none), written into out (t.size() values).
void simulate_wheel(const std::vector<double>& t, double lambda, double w0, double th0, const std::vector<double>& f,
                    bool angle, Eigen::Ref<VectorXd> out) {
  const std::size_t n = t.size();
  double w = w0;
  double th = th0;
  double h_last = -1.0;
  Step s{};
  double* o = out.data();  // plain loops: this runs ~100 times per fit, also in Debug builds
  const double* force = f.empty() ? nullptr : f.data();
  for (std::size_t k = 0; k < n; ++k) {
    o[k] = angle ? th : w;
    if (k + 1 == n) break;
    const double h = t[k + 1] - t[k];
    if (h != h_last) {  // a log's samples are mostly evenly spaced: one exp per spacing
      s = step(lambda, h);
      h_last = h;
    }
    const double fk = force == nullptr ? 0.0 : force[k];
    th += s.phi1 * w + s.phi2 * fk;
    w = s.alpha * w + s.phi1 * fk;
  }
}

/// An output-error model: y(p) = basis(p) theta + known(p), theta linear, p scalar.
struct Affine {
  MatrixXd basis;
  VectorXd known;
};

/// Fills the model at p into a (sized by the caller, reused: no allocation per evaluation).
using AffineModel = std::function<void(double p, Affine& a)>;

struct VarPro {
  double p = 0.0;
  VectorXd theta;
  VectorXd residuals;
  MatrixXd cov;  ///< of [theta; p]
  std::size_t dof = 0;
};

/// Variable projection: for each p the linear parameters by least squares; p by
/// a scan of the given grid, refined by golden section between the best point's
/// neighbours; then the covariance of all parameters from the Jacobian.
VarPro variable_projection(const AffineModel& model, Eigen::Index columns, const VectorXd& y,
                           const std::vector<double>& grid, const std::vector<std::string>& names,
                           const std::string& what, double p_min) {
  const Eigen::Index n = y.size();
  Affine a{MatrixXd(n, columns), VectorXd::Zero(n)};
  VectorXd target(n);
  auto cost = [&](double p, VectorXd* theta) {
    model(p, a);
    // The normal equations of the column-scaled basis (a handful of columns), in plain loops
    // over the samples (the bulk of a fit's work).
    const auto m = static_cast<std::size_t>(columns);
    const auto rows = static_cast<std::size_t>(n);
    double* r = target.data();
    const double* yy = y.data();
    const double* kn = a.known.data();
    for (std::size_t k = 0; k < rows; ++k) r[k] = yy[k] - kn[k];
    MatrixXd G(columns, columns);
    VectorXd h(columns);
    for (std::size_t i = 0; i < m; ++i) {
      const double* bi = a.basis.col(static_cast<Eigen::Index>(i)).data();
      double hi = 0.0;
      for (std::size_t k = 0; k < rows; ++k) hi += bi[k] * r[k];
      h[static_cast<Eigen::Index>(i)] = hi;
      for (std::size_t j = 0; j <= i; ++j) {
        const double* bj = a.basis.col(static_cast<Eigen::Index>(j)).data();
        double g = 0.0;
        for (std::size_t k = 0; k < rows; ++k) g += bi[k] * bj[k];
        G(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = g;
        G(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)) = g;
      }
    }
    const VectorXd d = G.diagonal().cwiseSqrt().cwiseMax(1e-300).cwiseInverse();
    const VectorXd th = d.asDiagonal() * (d.asDiagonal() * G * d.asDiagonal()).ldlt().solve(d.asDiagonal() * h);
    if (theta != nullptr) *theta = th;
    std::vector<const double*> col(m);
    std::vector<double> coef(m);
    for (std::size_t i = 0; i < m; ++i) {
      col[i] = a.basis.col(static_cast<Eigen::Index>(i)).data();
      coef[i] = th[static_cast<Eigen::Index>(i)];
    }
    double c = 0.0;
    for (std::size_t k = 0; k < rows; ++k) {
      double fit = 0.0;
      for (std::size_t i = 0; i < m; ++i) fit += col[i][k] * coef[i];
      r[k] -= fit;
      c += r[k] * r[k];
    }
    return std::isfinite(c) ? c : std::numeric_limits<double>::infinity();
  };
  std::size_t best = 0;
  std::vector<double> costs(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i) {
    costs[i] = cost(grid[i], nullptr);
    if (costs[i] < costs[best]) best = i;
  }
  double lo = grid[best == 0 ? 0 : best - 1];
  double hi = grid[best + 1 == grid.size() ? best : best + 1];
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double pa = hi - g * (hi - lo);
  double pb = lo + g * (hi - lo);
  double fa = cost(pa, nullptr);
  double fb = cost(pb, nullptr);
  for (int i = 0; i < 200 && hi - lo > 1e-9 * std::max(1e-12, std::fabs(hi)); ++i) {
    if (fa < fb) {
      hi = pb;
      pb = pa;
      fb = fa;
      pa = hi - g * (hi - lo);
      fa = cost(pa, nullptr);
    } else {
      lo = pa;
      pa = pb;
      fa = fb;
      pb = lo + g * (hi - lo);
      fb = cost(pb, nullptr);
    }
  }
  VarPro r;
  r.p = std::max(0.5 * (lo + hi), p_min);
  if (costs[best] < cost(r.p, nullptr)) r.p = grid[best];
  (void)cost(r.p, &r.theta);
  r.residuals = target;  // the last cost's: at r.p
  const MatrixXd basis = a.basis;
  // Jacobian: the basis for theta, a central difference for p.
  const double h = std::max(1e-6 * std::fabs(r.p), 1e-9);
  const double p_lo = std::max(r.p - h, p_min);
  const double p_hi = r.p + h;
  model(p_hi, a);
  VectorXd dp = a.basis * r.theta + a.known;
  model(p_lo, a);
  dp -= a.basis * r.theta + a.known;
  dp /= p_hi - p_lo;
  MatrixXd J(n, columns + 1);
  J << basis, dp;
  // Its least-squares solve checks the sample count, the excitation and the rank.
  const LeastSquares ls = least_squares(J, r.residuals, names, what);
  r.dof = ls.dof;
  r.cov = ls.inverse * (r.residuals.squaredNorm() / static_cast<double>(ls.dof));
  return r;
}

std::vector<double> log_grid(double lo, double hi, int n) {
  std::vector<double> g;
  for (int i = 0; i < n; ++i) g.push_back(lo * std::pow(hi / lo, static_cast<double>(i) / (n - 1)));
  return g;
}

void check_times(const std::vector<double>& t, const std::string& what) {
  for (std::size_t k = 1; k < t.size(); ++k) {
    if (!(t[k] > t[k - 1])) {
      throw IdentifyError(what + ": the times must increase (sample " + std::to_string(k + 1) + ": " + num(t[k]) +
                          " s after " + num(t[k - 1]) + " s)");
    }
  }
}

/// The direction of the wheel's motion over each interval (for T_c sign(w)), from the signal.
std::vector<double> motion_sign(const WheelSignal& m) {
  std::vector<double> s(m.value.size(), 0.0);
  for (std::size_t k = 0; k < s.size(); ++k) {
    double v = 0.0;
    if (m.is_angle) {
      v = k + 1 < s.size() ? m.value[k + 1] - m.value[k] : (k > 0 ? m.value[k] - m.value[k - 1] : 0.0);
    } else {
      v = m.value[k];
    }
    s[k] = v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0);
  }
  return s;
}

std::string key_value(double v) { return shortest(v); }

}  // namespace

// ---------------------------------------------------------------------------

Fit fit_sensor(const std::vector<double>& angle_rad, const std::vector<double>& voltage_v, unsigned degree,
               double confidence, double nominal_v_per_rad) {
  const std::string what = "identify sensor";
  check_common(angle_rad.size(), {voltage_v.size()}, confidence, what);
  if (degree < 1 || degree > 5) throw IdentifyError(what + ": --degree must be 1..5, got " + std::to_string(degree));
  const auto n = static_cast<Eigen::Index>(angle_rad.size());
  const auto [mn, mx] = std::minmax_element(angle_rad.begin(), angle_rad.end());
  if (n > 0 && *mn == *mx) {
    throw IdentifyError(what + ": constant input: every angle is " + num(*mn) +
                        " rad (a calibration needs angles across the range, Fig. 3: -0.4..0.4 rad)");
  }
  MatrixXd X(n, degree + 1);
  VectorXd y(n);
  std::vector<std::string> names;
  for (unsigned j = 0; j <= degree; ++j) names.push_back("c" + std::to_string(j));
  for (Eigen::Index i = 0; i < n; ++i) {
    double p = 1.0;
    for (unsigned j = 0; j <= degree; ++j) {
      X(i, j) = p;
      p *= angle_rad[static_cast<std::size_t>(i)];
    }
    y[i] = voltage_v[static_cast<std::size_t>(i)];
  }
  const LeastSquares ls = least_squares(X, y, names, what);
  Fit f;
  f.what = "sensor: voltage = c0 + c1 theta1" + std::string(degree > 1 ? " + ... + c" + std::to_string(degree) +
                                                                             " theta1^" + std::to_string(degree)
                                                                       : "") +
           " (least squares, Fig. 3)";
  f.samples = angle_rad.size();
  f.parameters = degree + 1;
  f.confidence = confidence;
  f.t_quantile = t_quantile(confidence, ls.dof);
  f.estimates.push_back(estimate("zero (c0)", "V", ls.beta[0], ls.cov(0, 0), f.t_quantile));
  f.estimates.push_back(estimate("sensitivity (c1)", "V/rad", ls.beta[1], ls.cov(1, 1), f.t_quantile));
  for (unsigned j = 2; j <= degree; ++j) {
    f.estimates.push_back(
        estimate("c" + std::to_string(j), "V/rad^" + std::to_string(j), ls.beta[j], ls.cov(j, j), f.t_quantile));
  }
  // The angle at which the sensor reads 0 V (linear part), with its delta-method error.
  const double c0 = ls.beta[0];
  const double c1 = ls.beta[1];
  const double var_zero = (ls.cov(0, 0) / (c1 * c1)) + (c0 * c0 * ls.cov(1, 1) / std::pow(c1, 4)) -
                          2.0 * c0 * ls.cov(0, 1) / std::pow(c1, 3);
  f.estimates.push_back(estimate("zero angle (-c0/c1)", "rad", -c0 / c1, var_zero, f.t_quantile));
  set_residuals(f, ls.residuals, "V", true);
  f.notes.push_back("the board converts with " + num(nominal_v_per_rad) +
                    " V/rad; sensors.ball_polynomial is this fit divided by it (the loop's reading as an angle)");
  f.notes.push_back("to calibrate the board instead: ball_sensor_v_per_rad = " + num(c1) +
                    ", ball_zero_offset_rad = " + num(c0 / c1) + " (hal/board.hpp)");
  f.table = "sensors";
  std::string poly = "[";
  for (unsigned j = 0; j <= degree; ++j) poly += (j ? ", " : "") + key_value(ls.beta[j] / nominal_v_per_rad);
  f.keys.emplace_back("ball_polynomial", poly + "]");
  return f;
}

Fit fit_motor_with_current(const std::vector<double>& voltage_v, const std::vector<double>& speed_rad_s,
                           const std::vector<double>& current_a, double confidence) {
  const std::string what = "identify motor";
  check_common(voltage_v.size(), {speed_rad_s.size(), current_a.size()}, confidence, what);
  const auto n = static_cast<Eigen::Index>(voltage_v.size());
  if (n > 0) {
    const auto [ul, uh] = std::minmax_element(voltage_v.begin(), voltage_v.end());
    const auto [wl, wh] = std::minmax_element(speed_rad_s.begin(), speed_rad_s.end());
    if (*ul == *uh && *wl == *wh) {
      throw IdentifyError(what + ": constant input: the voltage (" + num(*ul) + " V) and the speed (" + num(*wl) +
                          " rad/s) never change");
    }
  }
  // i = (1/R) u - (K/R) w
  MatrixXd X(n, 2);
  VectorXd y(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    X(k, 0) = voltage_v[static_cast<std::size_t>(k)];
    X(k, 1) = speed_rad_s[static_cast<std::size_t>(k)];
    y[k] = current_a[static_cast<std::size_t>(k)];
  }
  const LeastSquares ls = least_squares(X, y, {"R_a (through the voltage)", "K_m (through the speed)"}, what);
  const double b1 = ls.beta[0];
  const double b2 = ls.beta[1];
  if (!(b1 > 0.0)) {
    throw IdentifyError(what + ": the current does not rise with the voltage in this log (1/R_a = " + num(b1) +
                        "): not a motor's voltage, speed and current?");
  }
  const double R = 1.0 / b1;
  const double K = -b2 / b1;
  // Delta method: R = 1/b1, K = -b2/b1.
  Eigen::Matrix2d G;
  G << -1.0 / (b1 * b1), 0.0, b2 / (b1 * b1), -1.0 / b1;
  const Eigen::Matrix2d C = G * ls.cov * G.transpose();
  Fit f;
  f.what = "motor: u = R_a i + K_m theta2_dot (least squares on voltage, speed and current, as Table 1)";
  f.samples = voltage_v.size();
  f.parameters = 2;
  f.confidence = confidence;
  f.t_quantile = t_quantile(confidence, ls.dof);
  f.estimates.push_back(estimate("R_a", "ohm", R, C(0, 0), f.t_quantile));
  f.estimates.push_back(estimate("K_m", "N m/A", K, C(1, 1), f.t_quantile));
  set_residuals(f, ls.residuals, "A (current)", false);
  f.notes.push_back("the current is taken as the noisy measurement; the voltage is the amplifier's setpoint at "
                    "the terminals (current-limited and amplifier-off samples are left out by the caller)");
  f.notes.push_back("armature inductance is neglected ((17)): samples right after a voltage step carry L_a di/dt");
  f.table = "plant";
  f.keys.emplace_back("armature_resistance_ohm", key_value(R));
  f.keys.emplace_back("motor_constant_n_m_per_a", key_value(K));
  return f;
}

Fit fit_motor_response(const WheelSignal& m, const std::vector<double>& voltage_v, const WheelKnowns& knowns,
                       double confidence) {
  const std::string what = "identify motor";
  check_common(m.t_s.size(), {m.value.size(), voltage_v.size()}, confidence, what);
  check_times(m.t_s, what);
  if (!(knowns.inertia_kg_m2 > 0.0)) throw IdentifyError(what + ": --inertia must be positive");
  const auto n = static_cast<Eigen::Index>(m.t_s.size());
  if (n > 0) {
    const auto [ul, uh] = std::minmax_element(voltage_v.begin(), voltage_v.end());
    if (*ul == *uh && *ul == 0.0) {
      throw IdentifyError(what + ": constant input: the voltage is 0 throughout (no drive to respond to)");
    }
  }
  const double I = knowns.inertia_kg_m2;
  const std::vector<double> sign = motion_sign(m);
  // w' = a (g u - w) - (b / I) w - (T_c / I) sign(w); p = a = 1/tau, theta = [w0, (th0,) g].
  std::vector<double> force(m.t_s.size());
  auto model = [&](double a, Affine& r) {
    const double lambda = a + knowns.viscous_n_m_s / I;
    simulate_wheel(m.t_s, lambda, 1.0, 0.0, {}, m.is_angle, r.basis.col(0));
    for (std::size_t k = 0; k < force.size(); ++k) force[k] = a * voltage_v[k];
    simulate_wheel(m.t_s, lambda, 0.0, 0.0, force, m.is_angle, r.basis.col(1));
    if (m.is_angle) r.basis.col(2).setOnes();
    if (knowns.coulomb_n_m > 0.0) {
      for (std::size_t k = 0; k < force.size(); ++k) force[k] = -knowns.coulomb_n_m / I * sign[k];
      simulate_wheel(m.t_s, lambda, 0.0, 0.0, force, m.is_angle, r.known);
    }
  };
  const VectorXd y = Eigen::Map<const VectorXd>(m.value.data(), n);
  std::vector<std::string> names = {"the initial speed", "K_m (the gain)"};
  if (m.is_angle) names.emplace_back("the initial angle");
  names.emplace_back("R_a (the time constant)");
  const VarPro vp = variable_projection(model, m.is_angle ? 3 : 2, y, log_grid(1e-2, 1e4, 25), names, what, 1e-6);
  const double a = vp.p;
  const double g = vp.theta[1];
  if (!(g > 0.0)) throw IdentifyError(what + ": the wheel does not turn with the voltage in this log (gain " + num(g) + ")");
  const Eigen::Index ia = vp.theta.size();  // index of a in cov
  Eigen::Matrix2d C2;
  C2 << vp.cov(1, 1), vp.cov(1, ia), vp.cov(ia, 1), vp.cov(ia, ia);
  const double K = 1.0 / g;
  const double R = 1.0 / (g * g * a * I);
  Eigen::Matrix2d G;  // d(K, R)/d(g, a)
  G << -1.0 / (g * g), 0.0, -2.0 / (g * g * g * a * I), -1.0 / (g * g * a * a * I);
  const Eigen::Matrix2d C = G * C2 * G.transpose();
  Fit f;
  f.what = std::string("motor: the wheel alone, I_w theta2'' = (K_m/R_a)(u - K_m theta2'), its response fitted to ") +
           (m.is_angle ? "the angle" : "the speed") + " (output error)";
  f.samples = m.t_s.size();
  f.parameters = static_cast<std::size_t>(vp.theta.size()) + 1;
  f.confidence = confidence;
  f.t_quantile = t_quantile(confidence, vp.dof);
  f.estimates.push_back(estimate("K_m", "N m/A", K, C(0, 0), f.t_quantile));
  f.estimates.push_back(estimate("R_a", "ohm", R, C(1, 1), f.t_quantile));
  f.estimates.push_back(estimate("tau_m = R_a I_w / K_m^2", "s", 1.0 / a, vp.cov(ia, ia) / std::pow(a, 4), f.t_quantile));
  set_residuals(f, vp.residuals, m.is_angle ? "rad" : "rad/s", false);
  f.notes.push_back("R_a needs the wheel's inertia: I_w = " + num(I) +
                    " kg m^2 (--inertia; Table 1's is computed from the wheel's dimensions), taken as exact");
  f.notes.push_back("friction taken as T_c = " + num(knowns.coulomb_n_m) + " N m, b = " + num(knowns.viscous_n_m_s) +
                    " N m s/rad (--coulomb, --viscous; identify friction gives them)");
  f.table = "plant";
  f.keys.emplace_back("armature_resistance_ohm", key_value(R));
  f.keys.emplace_back("motor_constant_n_m_per_a", key_value(K));
  return f;
}

Fit fit_friction_coastdown(const WheelSignal& m, double inertia_kg_m2, double confidence) {
  const std::string what = "identify friction";
  check_common(m.t_s.size(), {m.value.size()}, confidence, what);
  check_times(m.t_s, what);
  if (!(inertia_kg_m2 > 0.0)) throw IdentifyError(what + ": --inertia must be positive");
  const auto n = static_cast<Eigen::Index>(m.t_s.size());
  const std::vector<double> sign = motion_sign(m);
  if (std::all_of(sign.begin(), sign.end(), [](double s) { return s == 0.0; })) {
    throw IdentifyError(what + ": constant input: the wheel does not move in this log");
  }
  // w' = -beta w - c sign(w); p = beta = b / I, theta = [w0, (th0,) c = T_c / I].
  std::vector<double> force(sign.size());
  for (std::size_t k = 0; k < force.size(); ++k) force[k] = -sign[k];
  auto model = [&](double beta, Affine& r) {
    simulate_wheel(m.t_s, beta, 1.0, 0.0, {}, m.is_angle, r.basis.col(0));
    simulate_wheel(m.t_s, beta, 0.0, 0.0, force, m.is_angle, r.basis.col(1));
    if (m.is_angle) r.basis.col(2).setOnes();
  };
  const VectorXd y = Eigen::Map<const VectorXd>(m.value.data(), n);
  std::vector<double> grid = {0.0};
  for (const double b : log_grid(1e-6, 1e3, 28)) grid.push_back(b);
  std::vector<std::string> names = {"the initial speed", "T_c"};
  if (m.is_angle) names.emplace_back("the initial angle");
  names.emplace_back("b");
  const VarPro vp = variable_projection(model, m.is_angle ? 3 : 2, y, grid, names, what, 0.0);
  const Eigen::Index ib = vp.theta.size();
  const double I = inertia_kg_m2;
  Fit f;
  f.what = std::string("friction: coast-down of the wheel alone, I_w theta2'' = -T_c sign(theta2') - b theta2', "
                       "fitted to ") +
           (m.is_angle ? "the angle" : "the speed") + " (output error)";
  f.samples = m.t_s.size();
  f.parameters = static_cast<std::size_t>(vp.theta.size()) + 1;
  f.confidence = confidence;
  f.t_quantile = t_quantile(confidence, vp.dof);
  f.estimates.push_back(estimate("T_c", "N m", vp.theta[1] * I, vp.cov(1, 1) * I * I, f.t_quantile));
  f.estimates.push_back(estimate("b", "N m s/rad", vp.p * I, vp.cov(ib, ib) * I * I, f.t_quantile));
  set_residuals(f, vp.residuals, m.is_angle ? "rad" : "rad/s", false);
  f.notes.push_back("both need the wheel's inertia: I_w = " + num(I) + " kg m^2 (--inertia), taken as exact");
  if (vp.p == 0.0) f.notes.push_back("b is at its bound 0: this log shows no viscous friction");
  f.table = "plant";
  f.keys.emplace_back("wheel_coulomb_friction_n_m", key_value(std::max(vp.theta[1] * I, 0.0)));
  f.keys.emplace_back("wheel_viscous_friction_n_m_s", key_value(vp.p * I));
  return f;
}

Fit fit_friction_ramp(const std::vector<double>& t_s, const std::vector<double>& speed_rad_s,
                      const std::vector<double>& torque_n_m, double inertia_kg_m2, double min_speed_rad_s,
                      double confidence) {
  const std::string what = "identify friction";
  check_common(t_s.size(), {speed_rad_s.size(), torque_n_m.size()}, confidence, what);
  check_times(t_s, what);
  if (!(inertia_kg_m2 > 0.0)) throw IdentifyError(what + ": --inertia must be positive");
  // tau - I w' = T_c sign(w) + b w, w' by central differences, |w| above the minimum.
  std::vector<double> s;
  std::vector<double> w;
  std::vector<double> y;
  for (std::size_t k = 1; k + 1 < t_s.size(); ++k) {
    if (!(std::fabs(speed_rad_s[k]) > min_speed_rad_s)) continue;
    const double wdot = (speed_rad_s[k + 1] - speed_rad_s[k - 1]) / (t_s[k + 1] - t_s[k - 1]);
    s.push_back(speed_rad_s[k] > 0.0 ? 1.0 : -1.0);
    w.push_back(speed_rad_s[k]);
    y.push_back(torque_n_m[k] - inertia_kg_m2 * wdot);
  }
  const auto n = static_cast<Eigen::Index>(y.size());
  MatrixXd X(n, 2);
  for (Eigen::Index k = 0; k < n; ++k) {
    X(k, 0) = s[static_cast<std::size_t>(k)];
    X(k, 1) = w[static_cast<std::size_t>(k)];
  }
  const LeastSquares ls =
      least_squares(X, Eigen::Map<const VectorXd>(y.data(), n), {"T_c (the sign of the speed)", "b (the speed)"}, what);
  Fit f;
  f.what = "friction: slow ramp, motor torque = T_c sign(theta2') + b theta2' + I_w theta2'' (least squares)";
  f.samples = y.size();
  f.parameters = 2;
  f.confidence = confidence;
  f.t_quantile = t_quantile(confidence, ls.dof);
  f.estimates.push_back(estimate("T_c", "N m", ls.beta[0], ls.cov(0, 0), f.t_quantile));
  f.estimates.push_back(estimate("b", "N m s/rad", ls.beta[1], ls.cov(1, 1), f.t_quantile));
  set_residuals(f, ls.residuals, "N m", false);
  f.notes.push_back(std::to_string(t_s.size() - y.size()) + " samples left out (|speed| <= " + num(min_speed_rad_s) +
                    " rad/s, or the first and last)");
  f.notes.push_back("the inertia term uses I_w = " + num(inertia_kg_m2) + " kg m^2 (--inertia)");
  f.table = "plant";
  f.keys.emplace_back("wheel_coulomb_friction_n_m", key_value(std::max(ls.beta[0], 0.0)));
  f.keys.emplace_back("wheel_viscous_friction_n_m_s", key_value(std::max(ls.beta[1], 0.0)));
  return f;
}

std::string report(const Fit& f) {
  std::ostringstream os;
  os << f.what << "\n";
  os << "  " << f.samples << " samples, " << f.parameters << " parameters; " << num(100.0 * f.confidence, 4)
     << " % confidence intervals (Student's t = " << num(f.t_quantile, 4) << ")\n";
  for (const Estimate& e : f.estimates) {
    os << "  " << std::left << std::setw(26) << e.name << std::right << std::setw(14) << num(e.value, 7) << " "
       << std::left << std::setw(10) << e.unit << std::right << " +- " << num(e.std_error, 3) << " (s.e.)   ["
       << num(e.ci_low, 7) << ", " << num(e.ci_high, 7) << "]\n";
  }
  os << "  residuals: rms " << num(f.residual_rms, 4) << " " << f.residual_unit << ", largest "
     << num(f.residual_max_abs, 4) << " " << f.residual_unit << "\n";
  if (!f.residuals.empty() && f.residuals.size() <= 40) {
    os << "  residual per sample:";
    for (const double r : f.residuals) os << " " << num(r, 3);
    os << "\n";
  }
  for (const std::string& note : f.notes) os << "  note: " << note << "\n";
  return os.str();
}

std::string toml_block(const Fit& f, const std::string& source) {
  std::ostringstream os;
  os << "# ballwheel-sim identify: " << f.what << "\n";
  os << "# from " << printable(source, 300) << ", " << f.samples << " samples\n";
  for (const Estimate& e : f.estimates) {
    os << "#   " << e.name << " = " << num(e.value, 7) << " " << e.unit << "  (" << num(100.0 * f.confidence, 4)
       << " %: " << num(e.ci_low, 7) << " .. " << num(e.ci_high, 7) << ")\n";
  }
  os << "[" << f.table << "]\n";
  for (const auto& [key, value] : f.keys) os << key << " = " << value << "\n";
  return os.str();
}

}  // namespace ballwheel::sim::identify
