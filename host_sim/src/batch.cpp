#include "ballwheel/sim/batch.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "ballwheel/hal/host/seeded_noise.hpp"
#include "ballwheel/model/plant.hpp"

namespace ballwheel::sim {

const char* to_string(Outcome o) {
  switch (o) {
    case Outcome::kSettled: return "settled";
    case Outcome::kSettledAfterSaturating: return "settled_after_saturating";
    case Outcome::kBallLeft: return "ball_left";
    case Outcome::kFault: return "fault";
    case Outcome::kNotSettled: return "not_settled";
    case Outcome::kNotArmed: return "not_armed";
  }
  return "unknown";
}

bool outcome_from_string(std::string_view text, Outcome& o) {
  for (std::size_t i = 0; i < kOutcomeCount; ++i) {
    const auto candidate = static_cast<Outcome>(i);
    if (text == to_string(candidate)) {
      o = candidate;
      return true;
    }
  }
  return false;
}

RunOutcome classify(const RunResult& r, const Summary& sm) {
  RunOutcome o{};
  o.peak_abs_law_v = sm.peak_abs_law_v;
  o.min_normal_force_n = sm.min_normal_force_n;
  o.ticks = static_cast<std::uint32_t>(sm.ticks);
  o.peak_abs_theta1_rad = sm.peak_abs_theta1_rad;
  o.arm = r.arm;
  if (r.scenario.mode == Mode::kFirmware && r.arm != firmware::ArmResult::kArmed) {
    o.outcome = Outcome::kNotArmed;
    o.time_s = 0.0;
  } else if (r.fault) {
    o.outcome = Outcome::kFault;
    o.time_s = r.fault->time_s;
    o.fault = r.fault->reason;
  } else if (r.separation) {
    o.outcome = Outcome::kBallLeft;
    o.time_s = r.separation->time_s;
  } else if (sm.initial.settled) {
    o.outcome = sm.saturated ? Outcome::kSettledAfterSaturating : Outcome::kSettled;
    o.time_s = sm.initial.time_s;
  } else {
    o.outcome = Outcome::kNotSettled;
    o.time_s = sm.end_time_s;
  }
  return o;
}

RunOutcome run_and_classify(const Scenario& s) {
  const double n0 = model::normal_force_n(s.plant, s.initial[model::kTheta1], s.initial[model::kTheta1Dot]);
  if (s.ball_on_wheel && !(n0 > 0.0)) {
    RunOutcome o{};
    o.outcome = Outcome::kBallLeft;
    o.time_s = 0.0;
    o.peak_abs_theta1_rad = std::fabs(s.initial[model::kTheta1]);
    o.min_normal_force_n = n0;
    return o;
  }
  // Rows are summarised as they come and not kept: a 3600 s run would hold
  // 3.6 million of them (about 0.4 GB) per worker for a handful of numbers.
  SummaryBuilder summary(s);
  const RunResult r = simulate(s, [&](const Row& row) { summary.add(row); });
  return classify(r, summary.finish(r));
}

std::uint64_t run_seed(std::uint64_t base_seed, std::uint64_t index) {
  return hal::host::splitmix64(hal::host::splitmix64(base_seed) ^ hal::host::splitmix64(~index));
}

unsigned worker_count(unsigned threads) {
  if (threads > 0U) return std::min(threads, kMaxThreads);
  return std::clamp(std::thread::hardware_concurrency(), 1U, kMaxThreads);
}

unsigned run_parallel(std::size_t count, unsigned threads, const std::function<void(std::size_t)>& job,
                      const ProgressFn& progress) {
  const unsigned wanted =
      static_cast<unsigned>(std::min<std::size_t>(worker_count(threads), std::max<std::size_t>(count, 1U)));
  std::atomic<std::size_t> next{0};
  std::atomic<std::size_t> done{0};
  std::atomic<bool> stop{false};
  std::mutex m;
  std::condition_variable cv;
  std::exception_ptr error;
  std::size_t finished_workers = 0;

  auto work = [&] {
    while (!stop.load(std::memory_order_relaxed)) {
      const std::size_t i = next.fetch_add(1, std::memory_order_relaxed);
      if (i >= count) break;
      try {
        job(i);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(m);
        if (!error) error = std::current_exception();
        stop = true;
      }
      done.fetch_add(1, std::memory_order_relaxed);
    }
    const std::lock_guard<std::mutex> lock(m);
    ++finished_workers;
    cv.notify_all();
  };

  // A thread that cannot start (no memory for its stack, a process limit)
  // leaves the batch to the workers that did: the indices are shared, so the
  // results are the same. Only when none starts does the batch fail.
  std::vector<std::thread> pool;
  pool.reserve(wanted);
  std::string start_failure;
  for (unsigned w = 0; w < wanted; ++w) {
    try {
      pool.emplace_back(work);
    } catch (const std::system_error& e) {
      start_failure = e.what();
      break;
    }
  }
  const auto workers = static_cast<unsigned>(pool.size());
  if (workers == 0U) throw std::runtime_error("cannot start a worker thread: " + start_failure);
  std::exception_ptr progress_error;
  {
    std::unique_lock<std::mutex> lock(m);
    while (finished_workers < workers) {
      cv.wait_for(lock, std::chrono::milliseconds(200));
      if (progress && !progress_error && finished_workers < workers) {
        lock.unlock();
        try {
          progress(std::min(done.load(), count), count);
        } catch (...) {
          progress_error = std::current_exception();  // stop the workers, join them, then report
          stop = true;
        }
        lock.lock();
      }
    }
  }
  for (std::thread& t : pool) t.join();
  if (error) std::rethrow_exception(error);
  if (progress_error) std::rethrow_exception(progress_error);
  if (progress) progress(count, count);
  return workers;
}

}  // namespace ballwheel::sim
