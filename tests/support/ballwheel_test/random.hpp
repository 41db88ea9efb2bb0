#pragma once
// Reproducible random draws for property tests: fixed seeds, so a failure
// names a state that the next run draws again.

#include <array>
#include <cmath>
#include <cstdint>
#include <random>

#include "ballwheel/model/parameters.hpp"

namespace ballwheel::test {

class Sampler {
 public:
  explicit Sampler(std::uint64_t seed) : rng_(seed) {}

  double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng_); }

  /// Log-uniform in [nominal / spread, nominal * spread].
  double around(double nominal, double spread) {
    return nominal * std::exp(uniform(-std::log(spread), std::log(spread)));
  }

  /// A state in the domain (24), |x1| < pi/2, kept off its edge by margin_rad,
  /// with rates up to rate_max_rad_s and wheel angles up to +-10 rad.
  std::array<double, 4> state_in_domain(double margin_rad = 0.05, double rate_max_rad_s = 20.0) {
    const double edge = std::acos(-1.0) / 2.0 - margin_rad;
    return {uniform(-edge, edge), uniform(-rate_max_rad_s, rate_max_rad_s), uniform(-10.0, 10.0),
            uniform(-rate_max_rad_s, rate_max_rad_s)};
  }

  /// A positive parameter set: each Table 1 value scaled by up to `spread`
  /// either way (log-uniform), gravity between 1 and 25 m/s^2.
  model::PlantParameters<double> parameters(double spread = 5.0) {
    const model::PlantParameters<double> t = model::table1<double>();
    return {around(t.wheel_inertia_kg_m2, spread),     around(t.wheel_radius_m, spread),
            around(t.ball_mass_kg, spread),            around(t.ball_radius_m, spread),
            around(t.armature_resistance_ohm, spread), around(t.motor_constant_n_m_per_a, spread),
            uniform(1.0, 25.0)};
  }

  std::mt19937_64& engine() { return rng_; }

 private:
  std::mt19937_64 rng_;
};

}  // namespace ballwheel::test
