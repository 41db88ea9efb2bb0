#pragma once
// Many independent runs: how one run is classified, and the worker pool that
// runs them on all cores (sweep.hpp and montecarlo.hpp build on it).
//
// Reproducibility: a batch is a list of run indices; run i's scenario depends
// on i and the batch's base seed only (run_seed()), each worker owns the
// simulator it calls (simulate() keeps its SUNDIALS context, integrator, loop
// and noise streams on its own stack: no shared mutable state), and results
// are stored by index. So the same batch gives the same results, bit for bit,
// whatever the number of threads and whichever worker ran which index.
//
// Host only.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"

namespace ballwheel::sim {

/// What became of one run. Stable numbers: they are the CSV's outcome_code
/// and the heat map's colours.
enum class Outcome : std::uint8_t {
  kSettled = 0,                 ///< theta1 settled (summary's definition), the law never saturated
  kSettledAfterSaturating = 1,  ///< settled, but the law asked for more than controller.saturation_v
  kBallLeft = 2,                ///< N of (16) reached 0 before any fault: the ball left the wheel
  kFault = 3,                   ///< the loop latched a fault (firmware mode); the amplifier went off
  kNotSettled = 4,              ///< still on the wheel, no fault, but not settled by the end
  kNotArmed = 5,                ///< firmware mode: the loop refused to arm (outside its arming window)
};
inline constexpr std::size_t kOutcomeCount = 6;

[[nodiscard]] const char* to_string(Outcome o);
/// The inverse of to_string; false for anything else.
[[nodiscard]] bool outcome_from_string(std::string_view text, Outcome& o);

/// One run, classified.
struct RunOutcome {
  Outcome outcome = Outcome::kNotSettled;
  /// kSettled*: the settling time [s]; kBallLeft: when N reached 0 [s] (0 if
  /// the initial state already had N <= 0); kFault: when the loop faulted [s];
  /// kNotSettled: the end of the run [s]; kNotArmed: 0.
  double time_s = 0.0;
  firmware::FaultReason fault = firmware::FaultReason::kNone;  ///< kFault: why
  firmware::ArmResult arm = firmware::ArmResult::kNone;        ///< firmware mode: the arm request's fate
  double peak_abs_law_v = 0.0;       ///< largest |(37)| before saturation [V]
  double peak_abs_theta1_rad = 0.0;  ///< largest true |theta1| [rad]
  double min_normal_force_n = 0.0;   ///< smallest true N [N]
  std::uint32_t ticks = 0;           ///< tick rows simulated
};

/// Classifies a finished run: in firmware mode a refused arm request first (the
/// loop never drove the motor; time 0), then a fault (the loop's decision comes
/// before any coasting separation), then a separation, then settling
/// (summary.initial, i.e. up to the first tap), else not settled.
[[nodiscard]] RunOutcome classify(const RunResult& r, const Summary& sm);

/// Runs a validated scenario and classifies it. An initial state with N <= 0
/// (the ball cannot be on the wheel) is kBallLeft at t = 0 without a run.
/// Throws std::runtime_error if the integrator fails.
[[nodiscard]] RunOutcome run_and_classify(const Scenario& s);

/// The seed of run `index` of a batch with seed `base_seed` (SplitMix64 of
/// both): independent streams for neighbouring indices, the same for the same
/// pair on every machine.
[[nodiscard]] std::uint64_t run_seed(std::uint64_t base_seed, std::uint64_t index);

/// Called on the calling thread (never a worker), about every 0.2 s and once
/// at the end: runs finished so far, of total.
using ProgressFn = std::function<void(std::size_t done, std::size_t total)>;

/// The most worker threads a batch starts (--threads beyond it is bad input).
inline constexpr unsigned kMaxThreads = 1024;

/// Calls job(i) for i in 0..count-1 on `threads` worker threads (0: one per
/// core), each index exactly once; returns when all are done, with the number
/// of workers that ran: a thread that cannot be started (memory, limits)
/// leaves its share to the others; none at all throws std::runtime_error. job
/// must only write state that belongs to index i. If a job throws, the
/// remaining indices are skipped and the first exception is rethrown here.
unsigned run_parallel(std::size_t count, unsigned threads, const std::function<void(std::size_t)>& job,
                      const ProgressFn& progress = {});

/// The number of workers run_parallel asks for with `threads` (0: hardware
/// concurrency), in 1..kMaxThreads.
[[nodiscard]] unsigned worker_count(unsigned threads);

}  // namespace ballwheel::sim
