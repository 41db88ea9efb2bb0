// How much model mismatch the loop tolerates in simulation: for each plant
// parameter of the issue (I_w, K_m, R_a, m_b, r_b) the simulated plant's value
// is plant.* x (1 + f) (mismatch.*_fraction) while the controller keeps Table 1,
// and f is bisected, on each side of 0, to the first value at which the
// paper's experiment (host_sim/scenarios/paper_experiment.toml without its
// tap, 10 s) no longer balances.
//
//   build/<preset>/tests/sim/ballwheel_mismatch_tolerance [SCENARIO_DIR] [--set KEY=VALUE ...] [--linear-only]
//
// --set applies scenario keys to every run (controller.law=lqr: the table for
// another law; docs/controllers.md).
//
// "Balances" (the pass test: |theta1| < 2e-3 rad over the last second of the
// 10 s run) is defined in ../mismatch_criterion.hpp. Beside each side's
// bisected bound the table has the linear stability bound: where the sampled
// loop linearized at the top (its filter, its 1 ms period; host_sim's
// linear_mismatch_bound()) gets an eigenvalue on the unit circle.
// --linear-only prints just those (no simulation; milliseconds). Prints the
// markdown table of docs/safety.md. Not part of ctest
// (tests/sim/mismatch_test.cpp checks the table's bounds on both sides).
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "../mismatch_criterion.hpp"
#include "ballwheel/sim/design.hpp"

namespace {

using ballwheel::simtest::MismatchOutcome;

std::vector<std::string> g_extra;  // --set KEY=VALUE

// The range the scenario accepts for mismatch.*_fraction (host_sim's
// scenario.cpp): the scan below stays inside it.
constexpr double kFractionMin = -0.99;
constexpr double kFractionMax = 10.0;

MismatchOutcome run(const std::string& dir, const std::string& key, double fraction) {
  return ballwheel::simtest::run_mismatch(dir, key, fraction, g_extra);
}

/// Bisects between a balancing fraction and a failing one to 0.001.
double bisect(const std::string& dir, const std::string& key, double ok, double bad,
              MismatchOutcome& at_bad) {
  at_bad = run(dir, key, bad);
  while (std::fabs(bad - ok) > 1e-3) {
    const double mid = 0.5 * (ok + bad);
    const MismatchOutcome o = run(dir, key, mid);
    if (o.balances) {
      ok = mid;
    } else {
      bad = mid;
      at_bad = o;
    }
  }
  return ok;
}

/// Near a bound the outcome can flip back and forth (a marginally stable
/// loop, or the frozen-sensor check tripping on a ball that happens to stay
/// still): scans 0.5 % steps from 10 % inside the bisected crossing to 10 %
/// beyond it and returns the last fraction up to which every step balances
/// and the first from which every step fails.
void scan_band(const std::string& dir, const std::string& key, double crossing, int outward,
               double& last_ok, double& first_bad) {
  std::vector<double> f;
  std::vector<bool> ok;
  for (int i = -20; i <= 20; ++i) {
    const double x = crossing + outward * 0.005 * i;
    if (x < kFractionMin || x > kFractionMax) continue;
    f.push_back(x);
    ok.push_back(run(dir, key, x).balances);
  }
  last_ok = f.front();
  for (std::size_t i = 0; i < f.size() && ok[i]; ++i) last_ok = f[i];
  first_bad = std::nan("");  // the scan's last step balances: no steady failure within it
  for (std::size_t i = f.size(); i-- > 0 && !ok[i];) first_bad = f[i];
}

}  // namespace

/// The linear bound's cell: "+27.7 %", or "none to +1000 %".
std::string linear_cell(const ballwheel::sim::Scenario& s, ballwheel::sim::PlantMember p, int direction) {
  const double limit = direction < 0 ? kFractionMin : kFractionMax;
  const double b = ballwheel::sim::linear_mismatch_bound(s, p, direction, limit);
  char buf[64];
  if (std::isnan(b)) {
    std::snprintf(buf, sizeof buf, "none to %+.0f %%", 100.0 * limit);
  } else {
    std::snprintf(buf, sizeof buf, "%+.1f %%", 100.0 * b);
  }
  return buf;
}

int main(int argc, char** argv) {
  std::string dir = BALLWHEEL_SCENARIO_DIR;
  bool linear_only = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--set" && i + 1 < argc) {
      g_extra.emplace_back(argv[++i]);
    } else if (a == "--linear-only") {
      linear_only = true;
    } else if (a.rfind("--", 0) == 0) {
      std::fprintf(stderr,
                   "ballwheel_mismatch_tolerance: unknown option %s ([SCENARIO_DIR] [--set "
                   "KEY=VALUE ...])\n",
                   a.c_str());
      return 2;
    } else {
      dir = a;
    }
  }
  try {
    (void)ballwheel::simtest::run_mismatch(dir, "ball_mass_fraction", 0.0, g_extra);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ballwheel_mismatch_tolerance: %s\n", e.what());
    return 2;
  }
  struct Param {
    const char* key;
    const char* name;
    ballwheel::sim::PlantMember which;
  };
  using P = ballwheel::model::PlantParameters<double>;
  const Param params[] = {{"wheel_inertia_fraction", "I_w", &P::wheel_inertia_kg_m2},
                          {"motor_constant_fraction", "K_m", &P::motor_constant_n_m_per_a},
                          {"armature_resistance_fraction", "R_a", &P::armature_resistance_ohm},
                          {"ball_mass_fraction", "m_b", &P::ball_mass_kg},
                          {"ball_radius_fraction", "r_b", &P::ball_radius_m}};
  std::vector<std::string> sets = g_extra;
  sets.emplace_back("output.plots=false");
  const ballwheel::sim::Scenario base = ballwheel::sim::load_scenario(dir + "/paper_experiment.toml", sets);
  if (linear_only) {
    std::printf("| parameter | below: linear stability bound | above: linear stability bound |\n|---|---|---|\n");
    for (const Param& p : params) {
      std::printf("| %s | %s | %s |\n", p.name, linear_cell(base, p.which, -1).c_str(), linear_cell(base, p.which, 1).c_str());
    }
    return 0;
  }
  try {
    std::printf(
        "| parameter | below: bisected | all balance to | all fail from | below: linear stability bound | above: "
        "bisected | all balance to | all fail from | above: linear stability bound | failure beyond |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
    for (const Param& p : params) {
      std::string cells[2][3];
      std::string why;
      const std::vector<double> sides[2] = {{-0.25, -0.5, -0.75, -0.9, -0.95, -0.99},
                                            {0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 10.0}};
      for (int side = 0; side < 2; ++side) {
        const int outward = side == 0 ? -1 : 1;
        double ok = 0.0;
        bool found = false;
        for (const double f : sides[side]) {
          const MismatchOutcome o = run(dir, p.key, f);
          if (!o.balances) {
            MismatchOutcome at_bad;
            const double bound = bisect(dir, p.key, ok, f, at_bad);
            double last_ok = 0.0;
            double first_bad = 0.0;
            scan_band(dir, p.key, bound, outward, last_ok, first_bad);
            char buf[64];
            std::snprintf(buf, sizeof buf, "%+.1f %%", 100.0 * bound);
            cells[side][0] = buf;
            std::snprintf(buf, sizeof buf, "%+.1f %%", 100.0 * last_ok);
            cells[side][1] = buf;
            if (std::isnan(first_bad)) {
              cells[side][2] = "mixed to the scan's end";
            } else {
              std::snprintf(buf, sizeof buf, "%+.1f %%", 100.0 * first_bad);
              cells[side][2] = buf;
            }
            if (!why.empty()) why.append("; ");
            why.append(side == 0 ? "below: " : "above: ");
            why.append(at_bad.why);
            found = true;
            break;
          }
          ok = f;
        }
        if (!found) {
          char buf[64];
          std::snprintf(buf, sizeof buf, "none to %+.0f %%", 100.0 * ok);
          cells[side][0] = buf;
          cells[side][1] = buf;
          cells[side][2] = "-";
        }
      }
      std::printf("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", p.name, cells[0][0].c_str(),
                  cells[0][1].c_str(), cells[0][2].c_str(), linear_cell(base, p.which, -1).c_str(), cells[1][0].c_str(),
                  cells[1][1].c_str(), cells[1][2].c_str(), linear_cell(base, p.which, 1).c_str(), why.c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ballwheel_mismatch_tolerance: %s\n", e.what());
    return 2;
  }
  return 0;
}
