// The host side: the whole 1 kHz tick on the host HAL, the simulator's
// real-time factor on the paper's experiment, and the sweep's throughput on 1
// and 2 threads. docs/performance.md ("Host") has the figures and the machine.
//
//   build/<preset>/tests/bench/ballwheel-bench --benchmark_filter='tick|simulator|sweep'
#include <benchmark/benchmark.h>

#include "ballwheel/sim/sweep.hpp"
#include "bench_scenarios.hpp"
#include "replay.hpp"

namespace {

using namespace ballwheel;

// begin_tick (encoder and ADC codes from the true angles, one noise draw),
// ControlLoop::tick() (the very code of the timer interrupt), motor_drive():
// what the simulator does around the loop at every tick, without the integrator.
void BM_TickHostHal(benchmark::State& state) {
  bench::TickReplay replay;
  hal::host::MotorDrive drive{};
  for (auto _ : state) {
    if (!replay.tick(drive)) {
      state.PauseTiming();
      if (replay.loop().mode() != firmware::Mode::kBalancing) {
        state.SkipWithError("the replayed loop left balancing");
        break;
      }
      replay.restart();
      state.ResumeTiming();
      (void)replay.tick(drive);
    }
    benchmark::DoNotOptimize(drive);
  }
}
BENCHMARK(BM_TickHostHal)->Name("tick/host_hal");

/// One full run per iteration; counters: simulated seconds per wall second
/// ("realtime_factor") and wall time per simulated tick.
void run_simulator(benchmark::State& state, const sim::Scenario& s) {
  std::size_t ticks = 0;
  for (auto _ : state) {
    const sim::RunResult r = sim::simulate(s);
    ticks = r.rows.size();
    benchmark::DoNotOptimize(r.rows.back());
  }
  const auto iterations = static_cast<double>(state.iterations());
  state.counters["realtime_factor"] = benchmark::Counter(s.duration_s * iterations, benchmark::Counter::kIsRate);
  state.counters["s_per_tick"] = benchmark::Counter(static_cast<double>(ticks) * iterations,
                                                    benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_SimulatorFirmwareAllSensors(benchmark::State& state) {
  run_simulator(state, bench::paper_experiment_all_sensors());
}
BENCHMARK(BM_SimulatorFirmwareAllSensors)
    ->Name("simulator/paper_experiment/firmware_all_sensors")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_SimulatorSampled(benchmark::State& state) { run_simulator(state, bench::paper_experiment_sampled()); }
BENCHMARK(BM_SimulatorSampled)->Name("simulator/paper_experiment/sampled")->Unit(benchmark::kMillisecond)->UseRealTime();

// A 8 x 6 grid of 5 s firmware-mode runs inside the loop's arming window (every
// run lasts the full 5 s): runs per wall second on `threads` workers.
void BM_Sweep(benchmark::State& state) {
  sim::SweepSpec spec;
  spec.base = sim::load_scenario("", {"run.duration_s=5"});
  spec.grid.x = sim::parse_axis("theta1:-0.14:0.14:8", "--x");
  spec.grid.y = sim::parse_axis("theta1dot:-0.45:0.45:6", "--y");
  sim::validate(spec);
  const auto threads = static_cast<unsigned>(state.range(0));
  std::size_t runs = 0;
  for (auto _ : state) {
    const auto points = sim::run_sweep(spec, {}, threads);
    runs += points.size();
    benchmark::DoNotOptimize(points.back());
  }
  state.counters["runs_per_s"] = benchmark::Counter(static_cast<double>(runs), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Sweep)->Name("sweep/8x6_firmware_5s/threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
