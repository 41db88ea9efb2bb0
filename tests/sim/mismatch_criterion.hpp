#pragma once
// The criterion of docs/safety.md's model-mismatch table, shared by the
// bisection tool (tools/mismatch_tolerance.cpp) and its test
// (mismatch_test.cpp): the paper's experiment without its tap, 10 s, with the
// simulated plant's parameter off by `fraction` (mismatch.<key>); it
// "balances" when the loop does not fault, the ball stays on the wheel and
// |theta1| stays below 2e-3 rad (4 ADC codes; the nominal loop's quantization
// limit cycle is 3.6e-4 rad) over the last second. The fast pole pair
// -1 +- 14j has a damping ratio of 0.07, so past the bound the oscillation
// grows and soon trips a check; inside it, it decays like e^-t: the bound is
// one of stability, hardly of the 2e-3 rad threshold.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"

namespace ballwheel::simtest {

struct MismatchOutcome {
  bool balances = false;
  std::string why;  ///< how it failed
};

/// extra: further KEY=VALUE settings (e.g. controller.law=lqr), applied first.
inline MismatchOutcome run_mismatch(const std::string& scenario_dir, const std::string& key, double fraction,
                                    const std::vector<std::string>& extra = {}) {
  std::vector<std::string> sets = extra;
  for (const char* s : {"run.duration_s=10", "disturbance.tap_time_s=[]", "disturbance.tap_theta1_dot_rad_s=[]",
                        "output.plots=false"}) {
    sets.emplace_back(s);
  }
  sets.push_back("mismatch." + key + "=" + std::to_string(fraction));
  const sim::Scenario s = sim::load_scenario(scenario_dir + "/paper_experiment.toml", sets);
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

}  // namespace ballwheel::simtest
