#pragma once
// Shared by the closed-loop tests: run a scenario file of host_sim/scenarios
// with --set style overrides, through the real loop and the real integrator.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"

namespace ballwheel::simtest {

inline const std::string kScenarioDir = BALLWHEEL_SCENARIO_DIR;

inline sim::RunResult run_file(const std::string& file, const std::vector<std::string>& sets = {}) {
  return sim::simulate(sim::load_scenario(kScenarioDir + "/" + file, sets));
}

/// Largest |f(row)| over the tick rows with t in [t0, t1].
template <typename F>
double max_over(const sim::RunResult& r, double t0, double t1, F f) {
  double m = 0.0;
  for (const sim::Row& row : r.rows) {
    if (row.event == sim::RowEvent::kTick && row.t_s >= t0 && row.t_s <= t1) m = std::max(m, std::fabs(f(row)));
  }
  return m;
}

/// Table 1 written out (the paper), independent of model/parameters.hpp.
struct Table1 {
  static constexpr double Iw = 1.71e-3, rw = 0.075, mb = 0.042, rb = 0.011, Ra = 0.6558, Km = 0.0662,
                          g = 9.81;
  static constexpr double R = rw + rb;
};

/// With no motor torque theta2 is cyclic: its momentum p2 = dL/d(theta2_dot)
/// is conserved, and so is the energy E = T + V (the paper's Lagrangian).
inline double energy_j(const model::State<double>& x) {
  using T = Table1;
  const double w1 = x[1];
  const double w2 = x[3];
  const double slip = T::rw * w2 - T::R * w1;  // r_b theta3_dot, (7)
  return 0.5 * T::Iw * w2 * w2 + 0.5 * T::mb * T::R * T::R * w1 * w1 + 0.2 * T::mb * slip * slip +
         T::mb * T::g * T::R * std::cos(x[0]);
}
inline double wheel_momentum(const model::State<double>& x) {
  using T = Table1;
  return T::Iw * x[3] + 0.4 * T::mb * T::rw * (T::rw * x[3] - T::R * x[1]);
}

}  // namespace ballwheel::simtest
