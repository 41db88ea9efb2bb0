// The workload for tests/bench/callgrind_per_tick.py: N ticks of one of
//   tick      the loop on the host HAL (replayed angles, no integrator)
//   firmware  the simulator, paper's experiment, firmware mode, all sensor models on
//   sampled   the simulator, paper's experiment, sampled mode (the peer's work)
// The script runs it under valgrind --tool=callgrind for two values of N and
// divides the difference of the instruction counts by the difference of N, so
// that start-up and set-up cancel: instructions per tick, repeatable where wall
// time is not.
//
//   ballwheel-callgrind-driver tick|firmware|sampled N
#include <cstdio>
#include <cstdlib>
#include <string>

#include "bench_scenarios.hpp"
#include "replay.hpp"

namespace {

int usage() {
  std::fprintf(stderr, "usage: ballwheel-callgrind-driver tick|firmware|sampled N (1 <= N <= 10000)\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace ballwheel;
  if (argc != 3) return usage();
  const std::string what = argv[1];
  char* end = nullptr;
  const long n = std::strtol(argv[2], &end, 10);
  if (end == argv[2] || *end != '\0' || n < 1 || n > 10000) return usage();
  if (what == "tick") {
    bench::TickReplay replay;  // set-up (a recorded run) is the same for every N
    hal::host::MotorDrive drive{};
    double sum_v = 0.0;
    for (long k = 0; k < n; ++k) {
      if (!replay.tick(drive)) return 1;
      sum_v += drive.voltage_v;
    }
    std::printf("%ld ticks, mode %s, sum of u %.6g V\n", n, firmware::to_string(replay.loop().mode()), sum_v);
    return 0;
  }
  sim::Scenario s;
  if (what == "firmware") {
    s = bench::paper_experiment_all_sensors();
  } else if (what == "sampled") {
    s = bench::paper_experiment_sampled();
  } else {
    return usage();
  }
  s.duration_s = static_cast<double>(n) * 1e-3;  // N ticks after the one at t = 0
  const sim::RunResult r = sim::simulate(s);
  std::printf("%zu rows, final theta1 %.6g rad\n", r.rows.size(), r.rows.back().x[model::kTheta1]);
  return 0;
}
