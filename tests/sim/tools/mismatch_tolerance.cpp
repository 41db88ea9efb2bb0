// How much model mismatch the loop tolerates in simulation: for each plant
// parameter of the issue (I_w, K_m, R_a, m_b, r_b) the simulated plant's value
// is plant.* x (1 + f) (mismatch.*_fraction) while the controller keeps Table 1,
// and f is bisected, on each side of 0, to the first value at which the
// paper's experiment (host_sim/scenarios/paper_experiment.toml without its
// tap, 10 s) no longer balances.
//
//   build/<preset>/tests/sim/ballwheel_mismatch_tolerance [SCENARIO_DIR]
//
// "Balances": no loop fault, the ball never leaves the wheel, and |theta1|
// stays below 2e-3 rad (4 ADC codes; the nominal loop's quantization limit
// cycle is 3.6e-4 rad) over the last second. The fast pole pair -1 +- 14j has
// a damping ratio of 0.07, so past the bound the oscillation grows and soon
// trips a check; inside it, it decays like e^-t and is far below 2e-3 rad
// after 9 s: the bound is that of stability, not of the threshold. Prints the markdown table of
// docs/safety.md. Not part of ctest (tests/sim/mismatch_test.cpp checks the
// table's bounds on both sides).
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"

namespace {

using namespace ballwheel;

struct Outcome {
  bool balances = false;
  std::string why;  ///< how it failed
};

Outcome run(const std::string& dir, const std::string& key, double fraction) {
  const sim::Scenario s = sim::load_scenario(
      dir + "/paper_experiment.toml",
      {"run.duration_s=10", "disturbance.tap_time_s=[]", "disturbance.tap_theta1_dot_rad_s=[]",
       "output.plots=false", "mismatch." + key + "=" + std::to_string(fraction)});
  const sim::RunResult r = sim::simulate(s);
  if (r.fault) return {false, std::string("fault ") + firmware::to_string(r.fault->reason)};
  if (r.separation) return {false, "the ball left the wheel"};
  double peak = 0.0;
  for (const sim::Row& row : r.rows) {
    if (row.t_s >= 9.0) peak = std::max(peak, std::fabs(row.x[model::kTheta1]));
  }
  if (peak >= 2e-3) return {false, "not settled (|theta1| " + std::to_string(peak) + " rad in the last second)"};
  return {true, ""};
}

/// Bisects between a balancing fraction and a failing one to 0.001.
double bisect(const std::string& dir, const std::string& key, double ok, double bad, Outcome& at_bad) {
  at_bad = run(dir, key, bad);
  while (std::fabs(bad - ok) > 1e-3) {
    const double mid = 0.5 * (ok + bad);
    const Outcome o = run(dir, key, mid);
    if (o.balances) {
      ok = mid;
    } else {
      bad = mid;
      at_bad = o;
    }
  }
  return ok;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : BALLWHEEL_SCENARIO_DIR;
  struct Param {
    const char* key;
    const char* name;
  };
  const Param params[] = {{"wheel_inertia_fraction", "I_w"},
                          {"motor_constant_fraction", "K_m"},
                          {"armature_resistance_fraction", "R_a"},
                          {"ball_mass_fraction", "m_b"},
                          {"ball_radius_fraction", "r_b"}};
  std::printf("| parameter | tolerated below | first failure below | tolerated above | first failure above |\n");
  std::printf("|---|---|---|---|---|\n");
  for (const Param& p : params) {
    std::string cells[2];
    std::string fails[2];
    const std::vector<double> sides[2] = {{-0.25, -0.5, -0.75, -0.9, -0.95, -0.99},
                                          {0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 10.0}};
    for (int side = 0; side < 2; ++side) {
      double ok = 0.0;
      bool found = false;
      for (const double f : sides[side]) {
        const Outcome o = run(dir, p.key, f);
        if (!o.balances) {
          Outcome at_bad;
          const double bound = bisect(dir, p.key, ok, f, at_bad);
          char buf[64];
          std::snprintf(buf, sizeof buf, "%+.1f %%", 100.0 * bound);
          cells[side] = buf;
          std::snprintf(buf, sizeof buf, "%+.1f %%: ", 100.0 * (bound + (side == 0 ? -1e-3 : 1e-3)));
          fails[side] = buf + at_bad.why;
          found = true;
          break;
        }
        ok = f;
      }
      if (!found) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%+.0f %% (all tried)", 100.0 * ok);
        cells[side] = buf;
        fails[side] = "none up to the key's limit";
      }
    }
    std::printf("| %s | %s | %s | %s | %s |\n", p.name, cells[0].c_str(), fails[0].c_str(), cells[1].c_str(),
                fails[1].c_str());
  }
  return 0;
}
