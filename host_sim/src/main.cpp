// ballwheel-sim: the command line over the ballwheel_sim library (a thin main).
//
//   ballwheel-sim run [SCENARIO.toml] [--set KEY=VALUE ...] --out DIR [--no-plots]
//   ballwheel-sim design [SCENARIO.toml] [--poles=LIST] [--set KEY=VALUE ...]
//   ballwheel-sim keys
//   ballwheel-sim sweep [SCENARIO.toml] [--set KEY=VALUE ...] --x VAR:MIN:MAX:N --y VAR:MIN:MAX:N
//                       [--seed S] [--threads T] [--shard I/N] --out DIR [--no-plots] [--quiet]
//   ballwheel-sim merge SHARD_DIR... --out DIR [--no-plots] [--quiet]
//   ballwheel-sim montecarlo [SCENARIO.toml] [--set KEY=VALUE ...] --runs N --spread NAME=S ...
//                       [--distribution normal|uniform] [--seed S] [--threads T] [--bins B]
//                       --out DIR [--no-plots] [--quiet]
//   ballwheel-sim identify sensor|motor|friction LOG.csv [column and model options] [--out FILE.toml]
//   ballwheel-sim compare DIR_A DIR_B --out DIR [--signals LIST] [--no-plots] [--quiet]
//   ballwheel-sim rig [SCENARIO.toml] [--set KEY=VALUE ...] [--listen HOST:PORT] (docs/dashboard.md)
//   ballwheel-sim animate DIR --out run.mp4 [--overlay DIR_B] (docs/dashboard.md)
// (docs/simulator.md for run, docs/sweeps.md for sweep, merge and montecarlo,
// docs/identification.md for identify, docs/compare.md for compare.)
//
// Each subcommand is an options struct, a function that declares its options,
// and a function that runs it; guarded() maps what a run throws to the exit
// code and checks, once for all, that stdout took what was printed. Exit
// codes: 0 done (whatever the simulated ball did), 2 bad input (one printable
// line on stderr naming the key and the reason; nothing written), 1 a failure
// of the simulation or of writing the result (or of stdout), 4 (run) the
// result is written but gnuplot refused a figure (named on stderr), 128 + N
// killed by signal N (the staging directory removed). --out is
// prepared (resolved, checked, locked) before anything is simulated
// (result_directory.hpp).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <array>
#include <filesystem>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ballwheel/sim/batch.hpp"
#include "ballwheel/sim/cli_subcommands.hpp"
#include "ballwheel/sim/compare.hpp"
#include "ballwheel/sim/csv_table.hpp"
#include "ballwheel/sim/design.hpp"
#include "ballwheel/sim/identify_log.hpp"
#include "ballwheel/sim/montecarlo.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/pil_run.hpp"
#include "ballwheel/sim/progress.hpp"
#include "ballwheel/sim/result_directory.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"
#include "ballwheel/sim/sweep.hpp"
#include "rig/rig_command.hpp"

namespace {

using namespace ballwheel::sim;

constexpr int kBadInput = 2;
constexpr int kFailure = 1;
constexpr int kPlotFailed = 4;  ///< the result is written, but a figure is not (WriteOutcome)

/// Bad input that a subcommand finds itself (not a scenario key, not --out):
/// exit 2 with its message.
class BadInput : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Every message is one printable line, whatever input it quotes.
int bad_input(const std::string& message) {
  std::cerr << "ballwheel-sim: error: " << printable_line(message) << "\n";
  return kBadInput;
}

int failure(const std::string& message) {
  std::cerr << "ballwheel-sim: failed: " << printable_line(message) << "\n";
  return kFailure;
}

/// Runs one subcommand; what it throws becomes the exit code: bad input
/// (a scenario key, --out, BadInput) 2, anything else 1. Then stdout must
/// have taken what the subcommand printed (a full disk, `> /dev/full`): 1.
template <typename Body>
int guarded(Body&& body) {
  int code = kFailure;
  try {
    code = body();
  } catch (const ScenarioError& e) {
    code = bad_input(e.what());
  } catch (const OutputDirError& e) {
    code = bad_input(e.what());
  } catch (const BadInput& e) {
    code = bad_input(e.what());
  } catch (const CsvError& e) {  // a log or another run's file: untrusted input
    code = bad_input(e.what());
  } catch (const identify::IdentifyError& e) {
    code = bad_input(e.what());
  } catch (const CompareError& e) {
    code = bad_input(e.what());
  } catch (const std::exception& e) {
    code = failure(e.what());
  }
  if (!flush_stdout()) return failure(std::string("cannot write to standard output: ") + std::strerror(errno));
  return code;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void add_overrides(CLI::App* cmd, std::vector<std::string>& overrides) {
  cmd->add_option("--set", overrides, "override a scenario key, KEY=VALUE (repeatable)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
}

void print_counts(const std::vector<std::size_t>& counts, std::size_t total) {
  for (std::size_t i = 0; i < kOutcomeCount; ++i) {
    const double pct = total == 0 ? 0.0 : 100.0 * static_cast<double>(counts[i]) / static_cast<double>(total);
    std::printf("  %-26s %8zu  %5.1f %%\n", to_string(static_cast<Outcome>(i)), counts[i], pct);
  }
}

// ---------------------------------------------------------------- run
struct RunOptions {
  std::string scenario_path;
  std::vector<std::string> overrides;
  std::string out_dir;
  bool no_plots = false;
  bool quiet = false;
  std::string loop = "host";
  std::string port;
  std::string baud_text = "921600";
  std::string image;
  std::string qemu_transport;  ///< empty: semihost
  std::string icount_text;  ///< empty: no -icount
  std::string clock = "lockstep";
  std::string timeout_text;  ///< empty: PilOptions' default
};

CLI::App* add_run(CLI::App& app, RunOptions& o) {
  CLI::App* cmd = app.add_subcommand("run", "simulate a scenario; write trajectory.csv, summary.json, plots");
  cmd->add_option("scenario", o.scenario_path, "scenario file (TOML); without it, the defaults");
  add_overrides(cmd, o.overrides);
  cmd->add_option("--out", o.out_dir, "result directory (replaced only if it is a previous result)")->required();
  cmd->add_flag("--no-plots", o.no_plots, "skip the PNG plots (same as --set output.plots=false)");
  cmd->add_flag("--quiet", o.quiet, "print nothing on success");
  cmd->add_option("--loop", o.loop,
                  "where the loop runs: host (SIL), pil (the board image behind --port), qemu (the PIL image "
                  "under qemu-system-arm, started and stopped here), in_process (the image's PIL code on the host); "
                  "docs/pil.md")
      ->check(CLI::IsMember({"host", "pil", "qemu", "in_process"}));
  cmd->add_option("--port", o.port, "--loop pil: tcp:HOST:PORT or a serial device (/dev/ttyACM0, /dev/ttyUSB0)");
  cmd->add_option("--baud", o.baud_text, "--loop pil, serial device: baud (the image's USART1: 921600)");
  cmd->add_option("--image", o.image,
                  "--loop qemu: the PIL image (default: build/stm32f4/.../ballwheel_stm32f4_pil_semihost.elf, "
                  "with --qemu-transport usart ballwheel_stm32f4_pil.elf)");
  cmd->add_option("--qemu-transport", o.qemu_transport,
                  "--loop qemu: the image's byte transport: semihost (semihosting file I/O, fast; default) or usart "
                  "(USART1 as QEMU's serial port, the flashable image's)")
      ->check(CLI::IsMember({"semihost", "usart"}));
  cmd->add_option("--qemu-icount", o.icount_text,
                  "--loop qemu: run QEMU with -icount shift=S,align=off,sleep=off (0..10), so that the board's "
                  "cost per tick is counted in instructions (summary.json loop.board_instructions)");
  cmd->add_option("--clock", o.clock, "remote loop: lockstep (a tick per sensor frame) or real_time (TIM2 at 1 kHz)")
      ->check(CLI::IsMember({"lockstep", "real_time"}));
  cmd->add_option("--link-timeout-ticks", o.timeout_text,
                  "remote loop: the board's link time-out in its periods, 1..10000 (default 500): fault link_timeout");
  return cmd;
}

LoopRunOptions loop_options(const RunOptions& o) {
  LoopRunOptions l{};
  if (o.loop == "pil") {
    l.where = LoopWhere::kPort;
    if (o.port.empty()) throw ScenarioError("--port", "--loop pil needs it (tcp:HOST:PORT or a serial device)");
  } else if (o.loop == "qemu") {
    l.where = LoopWhere::kQemu;
  } else if (o.loop == "in_process") {
    l.where = LoopWhere::kInProcess;
  }
  if (l.where != LoopWhere::kPort && !o.port.empty()) throw ScenarioError("--port", "is for --loop pil");
  l.port = o.port;
  l.baud = static_cast<std::uint32_t>(parse_integer_option(o.baud_text, "--baud", 50, 4000000));
  l.image = o.image;
  l.qemu_transport = o.qemu_transport == "usart" ? QemuTransport::kUsart : QemuTransport::kSemihost;
  if (!o.qemu_transport.empty() && l.where != LoopWhere::kQemu) {
    throw ScenarioError("--qemu-transport", "is for --loop qemu");
  }
  if (!o.icount_text.empty()) {
    if (l.where != LoopWhere::kQemu) throw ScenarioError("--qemu-icount", "is for --loop qemu");
    l.qemu_icount_shift = static_cast<int>(parse_integer_option(o.icount_text, "--qemu-icount", 0, 10));
  }
  l.link.clock = o.clock == "real_time" ? ballwheel::link::PilClock::kRealTime : ballwheel::link::PilClock::kLockstep;
  if (!o.timeout_text.empty()) {
    l.link.timeout_ticks = static_cast<std::uint16_t>(
        parse_integer_option(o.timeout_text, "--link-timeout-ticks", 1, ballwheel::link::kMaxPilTimeoutTicks));
  }
  return l;
}

int run_run(const RunOptions& o) {
  Scenario s = load_scenario(o.scenario_path, o.overrides);
  if (o.no_plots) s.plots = false;
  const LoopRunOptions where = loop_options(o);  // bad options before anything is made
  ResultDirectory out(o.out_dir, run_result_kind(), &std::cerr);

  const auto start = std::chrono::steady_clock::now();
  const RunResult r = simulate_with_loop(s, where);
  const Summary sm = summarize(r);
  const auto simulated = std::chrono::steady_clock::now();
  const WriteOutcome written_outcome = write_result_directory(out, r, sm, WriteOptions{s.plots, &std::cerr});
  const auto written = std::chrono::steady_clock::now();
  if (!written_outcome.ok()) {
    std::cerr << "ballwheel-sim: " << printable_line(written_outcome.line()) << " (" << printable_line(o.out_dir, 200)
              << ")\n";
    return kPlotFailed;
  }
  if (o.quiet) return 0;
  const auto ms = [](auto d) { return std::chrono::duration<double, std::milli>(d).count(); };
  std::cout << "ballwheel-sim: " << to_string(s.mode) << " mode"
            << (r.loop.where == "host" ? std::string() : ", loop " + r.loop.where + " (" + r.loop.board_image + ")")
            << ", " << sm.ticks << " ticks to t = " << sm.end_time_s
            << " s" << (r.separation ? " (the ball left the wheel)" : "")
            << (r.fault ? std::string(" (loop fault: ") + ballwheel::firmware::to_string(r.fault->reason) + ")"
                        : std::string())
            << (s.mode == Mode::kFirmware && r.arm != ballwheel::firmware::ArmResult::kArmed
                    ? std::string(" (the loop did not arm: ") + ballwheel::firmware::to_string(r.arm) + ")"
                    : std::string())
            << "; simulated in " << ms(simulated - start) << " ms, written in " << ms(written - simulated)
            << " ms\n"
            << "  " << o.out_dir << "/trajectory.csv\n"
            << "  " << o.out_dir << "/summary.json\n";
  if (s.plots) std::cout << "  " << o.out_dir << "/{theta1,theta2,voltage,normal_force}.png\n";
  return 0;
}

// ---------------------------------------------------------------- design
struct DesignOptions {
  std::string scenario_path;
  std::vector<std::string> overrides;
  std::string poles_text;
};

CLI::App* add_design(CLI::App& app, DesignOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "design", "print a..r of (19), K of (42), the linear laws' K_x (pole placement, LQR) and their closed-loop poles");
  cmd->add_option("scenario", o.scenario_path, "scenario file for controller.model.* (optional)");
  cmd->add_option("--poles", o.poles_text, "four poles, comma-separated; write --poles=-1+14j,-1-14j,-2+2.5j,-2-2.5j");
  add_overrides(cmd, o.overrides);
  return cmd;
}

int run_design(const DesignOptions& o) {
  std::vector<std::string> overrides = o.overrides;
  if (!o.poles_text.empty()) overrides.push_back("controller.poles=" + o.poles_text);
  const Scenario s = load_scenario(o.scenario_path, overrides);
  std::cout << design_report(s.loop.model, s.feedback_gains()) << state_feedback_report(s);
  return 0;
}

// ---------------------------------------------------------------- keys
std::string cell(std::string_view text) {  // a markdown table cell: escape '|'
  std::string out;
  for (const char c : text) {
    if (c == '|') out += '\\';
    out += c;
  }
  return out;
}

int run_keys() {
  std::cout << "| key | unit | default | range | meaning |\n|---|---|---|---|---|\n";
  for (const auto& k : scenario_keys()) {
    std::cout << "| `" << k.key << "` | " << cell(k.unit) << " | `" << cell(k.default_value) << "` | "
              << (k.range.empty() ? std::string("-") : cell(k.range)) << " | " << cell(k.meaning) << " |\n";
  }
  return 0;
}

// ---------------------------------------------------------------- batch: sweep, merge, montecarlo
/// The batch commands' shared options.
struct BatchOptions {
  std::string scenario_path;
  std::vector<std::string> overrides;
  std::string out_dir;
  std::string seed_text = "1";
  std::string threads_text;  ///< empty: one per core
  bool no_plots = false;
  bool quiet = false;

  /// The numbers, checked (digits only: "-1" is refused, not wrapped).
  [[nodiscard]] std::uint64_t seed() const { return parse_integer_option(seed_text, "--seed", 0, UINT64_MAX); }
  [[nodiscard]] unsigned threads() const {
    if (threads_text.empty()) return 0;
    return static_cast<unsigned>(parse_integer_option(threads_text, "--threads", 1, kMaxThreads));
  }
};

void add_batch_options(CLI::App* cmd, BatchOptions& o) {
  cmd->add_option("scenario", o.scenario_path, "base scenario file (TOML); without it, the defaults");
  add_overrides(cmd, o.overrides);
  cmd->add_option("--seed", o.seed_text, "base seed, 0..2^64-1; run i gets its own seed from it and i (default 1)");
  cmd->add_option("--threads", o.threads_text, "worker threads, 1..1024 (default: one per core)");
  cmd->add_option("--out", o.out_dir, "result directory (replaced only if it is a previous result)")->required();
  cmd->add_flag("--no-plots", o.no_plots, "skip the PNG");
  cmd->add_flag("--quiet", o.quiet, "print nothing on success (no progress bar either)");
}

struct SweepOptions {
  BatchOptions batch;
  std::string x_text;
  std::string y_text;
  std::string shard_text;
};

CLI::App* add_sweep(CLI::App& app, SweepOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "sweep", "classify the closed loop over a grid of initial states (docs/sweeps.md); write sweep.csv, sweep.png");
  add_batch_options(cmd, o.batch);
  cmd->add_option("--x", o.x_text, "first axis, VAR:MIN:MAX:COUNT (VAR: theta1, theta1dot, theta2, theta2dot)")
      ->required();
  cmd->add_option("--y", o.y_text, "second axis, VAR:MIN:MAX:COUNT")->required();
  cmd->add_option("--shard", o.shard_text, "run only shard I of N (0 <= I < N): the points with index % N == I");
  return cmd;
}

int run_sweep_command(const SweepOptions& opts) {
  const BatchOptions& o = opts.batch;
  SweepSpec spec;
  Shard shard;
  spec.base = load_scenario(o.scenario_path, o.overrides);
  spec.grid.x = parse_axis(opts.x_text, "--x");
  spec.grid.y = parse_axis(opts.y_text, "--y");
  spec.grid.seed = o.seed();
  if (!opts.shard_text.empty()) shard = parse_shard(opts.shard_text, "--shard");
  validate(spec);
  validate(shard, spec.grid, "--shard");
  const unsigned threads = o.threads();
  ResultDirectory out(o.out_dir, sweep_result_kind(), &std::cerr);

  unsigned workers = 0;
  const auto start = std::chrono::steady_clock::now();
  std::vector<SweepPoint> points;
  {
    ProgressBar bar(std::cerr, !o.quiet && is_terminal(2));
    points = run_sweep(
        spec, shard, threads, [&](std::size_t done, std::size_t total) { bar.update(done, total); }, &workers);
  }
  const double wall_s = seconds_since(start);
  SweepRunInfo info;
  info.shard = shard;
  info.threads = workers;
  info.wall_s = wall_s;
  write_sweep_directory(out, spec, points, info, !o.no_plots, &std::cerr);
  if (o.quiet) return 0;
  std::printf("ballwheel-sim sweep: %zu of %zu grid points (shard %zu/%zu), %s mode, %g s runs, "
              "%u threads: %.2f s, %.1f runs/s\n",
              points.size(), grid_size(spec.grid), shard.index, shard.count, to_string(spec.base.mode),
              spec.base.duration_s, workers, wall_s, static_cast<double>(points.size()) / wall_s);
  print_counts(outcome_counts(points), points.size());
  std::printf("  %s/sweep.csv, sweep.json%s\n", o.out_dir.c_str(), o.no_plots ? "" : ", sweep.png");
  return 0;
}

struct MergeOptions {
  std::vector<std::string> shard_dirs;
  std::string out_dir;
  bool no_plots = false;
  bool quiet = false;
};

CLI::App* add_merge(CLI::App& app, MergeOptions& o) {
  CLI::App* cmd = app.add_subcommand("merge", "join the shards of a sweep into one sweep.csv and sweep.png");
  cmd->add_option("shards", o.shard_dirs, "the shards' result directories")->required();
  cmd->add_option("--out", o.out_dir, "result directory (replaced only if it is a previous sweep result)")
      ->required();
  cmd->add_flag("--no-plots", o.no_plots, "skip the PNG");
  cmd->add_flag("--quiet", o.quiet, "print nothing on success");
  return cmd;
}

/// Whether two paths name the same existing directory.
bool same_directory(const std::string& a, const std::string& b) {
  std::error_code ec;
  return std::filesystem::equivalent(a, b, ec) && !ec;
}

int run_merge_command(const MergeOptions& o) {
  for (const std::string& d : o.shard_dirs) {
    if (same_directory(d, o.out_dir)) {
      throw BadInput("--out: " + quote_input(o.out_dir, 200) + " is one of the shards to merge; write the merged "
                     "sweep elsewhere");
    }
  }
  ResultDirectory out(o.out_dir, sweep_result_kind(), &std::cerr);
  MergedSweep merged;
  try {
    merged = merge_sweeps(o.shard_dirs);
  } catch (const ScenarioError&) {
    throw;
  } catch (const std::exception& e) {
    throw BadInput(std::string("merge: ") + e.what());  // the shards are input
  }
  SweepRunInfo info;
  info.merged_from = o.shard_dirs;
  write_sweep_directory(out, merged.spec, merged.points, info, !o.no_plots, &std::cerr);
  if (o.quiet) return 0;
  std::printf("ballwheel-sim merge: %zu shards, %zu grid points\n", o.shard_dirs.size(), merged.points.size());
  print_counts(outcome_counts(merged.points), merged.points.size());
  std::printf("  %s/sweep.csv, sweep.json%s\n", o.out_dir.c_str(), o.no_plots ? "" : ", sweep.png");
  return 0;
}

struct MonteCarloOptions {
  BatchOptions batch;
  std::string runs_text = "100";
  std::vector<std::string> spreads;
  std::string distribution = "normal";
  std::string bins_text = "30";
};

CLI::App* add_montecarlo(CLI::App& app, MonteCarloOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "montecarlo", "runs with the plant's parameters drawn around Table 1, the controller nominal (docs/sweeps.md)");
  add_batch_options(cmd, o.batch);
  cmd->add_option("--runs", o.runs_text, "number of runs, 1..10000000 (default 100)");
  cmd->add_option("--spread", o.spreads,
                  "relative standard deviation of a plant parameter, NAME=S (NAME as in plant.*, or all: "
                  "the six rig parameters); repeatable")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--distribution", o.distribution, "normal (truncated at 3 sigma) or uniform (default normal)");
  cmd->add_option("--bins", o.bins_text, "bins of the settling-time histogram, 1..1000 (default 30)");
  return cmd;
}

int run_montecarlo_command(const MonteCarloOptions& opts) {
  const BatchOptions& o = opts.batch;
  MonteCarloSpec spec;
  spec.base = load_scenario(o.scenario_path, o.overrides);
  spec.runs = static_cast<std::size_t>(parse_integer_option(opts.runs_text, "--runs", 1, 10000000));
  spec.seed = o.seed();
  spec.distribution = parse_distribution(opts.distribution, "--distribution");
  for (const std::string& sp : opts.spreads) apply_spread(spec, sp, "--spread");
  validate(spec);
  const auto bins = static_cast<std::size_t>(parse_integer_option(opts.bins_text, "--bins", 1, 1000));
  const unsigned threads = o.threads();
  ResultDirectory out(o.out_dir, montecarlo_result_kind(), &std::cerr);

  unsigned workers = 0;
  const auto start = std::chrono::steady_clock::now();
  std::vector<MonteCarloRun> results;
  {
    ProgressBar bar(std::cerr, !o.quiet && is_terminal(2));
    results = run_montecarlo(
        spec, threads, [&](std::size_t done, std::size_t total) { bar.update(done, total); }, &workers);
  }
  const double wall_s = seconds_since(start);
  write_montecarlo_directory(out, spec, results, bins, workers, wall_s, !o.no_plots, &std::cerr);
  if (o.quiet) return 0;
  const SettlingStats st = settling_stats(results);
  std::printf("ballwheel-sim montecarlo: %zu runs (%s spread), %s mode, %g s each, %u threads: %.2f s, "
              "%.1f runs/s\n",
              st.runs, to_string(spec.distribution), to_string(spec.base.mode), spec.base.duration_s, workers, wall_s,
              static_cast<double>(st.runs) / wall_s);
  std::printf("  settled: %zu of %zu = %.4f (95 %% Wilson interval %.4f..%.4f)\n", st.settled, st.runs,
              st.fraction_settled, st.wilson95_low, st.wilson95_high);
  if (st.settled > 0) {
    std::printf("  settling time: median %.3f s, 95th percentile %.3f s, range %.3f..%.3f s\n", st.median_s, st.p95_s,
                st.min_s, st.max_s);
  }
  print_counts(std::vector<std::size_t>(st.counts.begin(), st.counts.end()), st.runs);
  std::printf("  %s/montecarlo.csv, montecarlo.json, histogram.csv%s\n", o.out_dir.c_str(),
              o.no_plots ? "" : ", settling_time.png");
  return 0;
}

// ---------------------------------------------------------------- identify
struct IdentifyOptions {
  identify::LogRequest request;
  std::string out_file;
  bool out_given = false;  ///< --out was on the command line (an empty name is refused, not ignored)
  bool quiet = false;
};

/// identify sensor|motor|friction: one subcommand of `identify` each, sharing the options struct.
CLI::App* add_identify(CLI::App& app, IdentifyOptions& o, std::vector<CLI::App*>& kinds) {
  CLI::App* cmd = app.add_subcommand(
      "identify", "estimate the ball sensor's, the motor's or the friction's parameters from a log "
                  "(docs/identification.md)");
  cmd->require_subcommand(1);
  identify::LogRequest& q = o.request;
  const auto common = [&](CLI::App* sub) {
    sub->add_option("log", q.log_path, "the log: a trajectory.csv (simulator or ballwheel-link record) or any CSV "
                                       "with named columns")
        ->required();
    sub->add_option("--out", o.out_file, "write the TOML block for `ballwheel-sim run` to this file (replaced only "
                                         "if identify wrote it)")
        ->each([&o](const std::string&) { o.out_given = true; });
    sub->add_option("--confidence", q.confidence, "confidence of the intervals, default 0.95");
    sub->add_option("--time", q.time_column, "time column [s] (default t_s)");
    sub->add_flag("--quiet", o.quiet, "print only the TOML block");
  };
  CLI::App* sensor = cmd->add_subcommand("sensor", "sensitivity and zero of the ball sensor from (angle, voltage) "
                                                   "pairs, as Fig. 3");
  common(sensor);
  sensor->add_option("--angle", q.angle_column, "angle column [rad] (default theta1_rad)");
  sensor->add_option("--voltage", q.voltage_column, "the sensor's output column [V]");
  sensor->add_option("--adc", q.adc_column, "or an ADC-code column, converted through the board's conditioning "
                                            "stage (default adc_code)");
  sensor->add_option("--degree", q.degree, "degree of the polynomial, 1..5 (default 1: sensitivity and zero)");
  CLI::App* motor = cmd->add_subcommand("motor", "R_a and K_m from voltage, speed and current (least squares, "
                                                 "Table 1), or from voltage and speed alone (the wheel's response)");
  common(motor);
  motor->add_option("--voltage", q.voltage_column, "voltage column [V] (default u_V, else cmd_V)");
  motor->add_option("--speed", q.speed_column, "wheel speed column [rad/s] (default theta2dot_rad_s, else "
                                               "est_theta2dot_rad_s)");
  motor->add_option("--angle", q.angle_column, "or fit the wheel's angle column [rad] (no current)");
  motor->add_option("--current", q.current_column, "armature current column [A] (default i_A when present)");
  motor->add_flag("--no-current", q.no_current, "fit the wheel's response even if the log has a current");
  motor->add_option("--inertia", q.knowns.inertia_kg_m2, "the wheel's inertia I_w the response fit needs [kg m^2] "
                                                          "(default Table 1's 1.71e-3; with the ball removed)");
  motor->add_option("--coulomb", q.knowns.coulomb_n_m, "known Coulomb friction T_c [N m] for the response fit");
  motor->add_option("--viscous", q.knowns.viscous_n_m_s, "known viscous friction b [N m s/rad]");
  CLI::App* friction = cmd->add_subcommand("friction", "Coulomb and viscous friction of the wheel from a coast-down "
                                                       "or a slow-ramp log");
  common(friction);
  friction->add_option("--method", q.method, "coastdown (default: amplifier off, the wheel slowing) or ramp (a "
                                             "slow voltage ramp, the torque balance)");
  friction->add_option("--speed", q.speed_column, "wheel speed column [rad/s]");
  friction->add_option("--angle", q.angle_column, "or the wheel's angle column [rad] (coastdown)");
  friction->add_option("--current", q.current_column, "ramp: current column [A] (default i_A when present)");
  friction->add_option("--voltage", q.voltage_column, "ramp without current: voltage column [V]");
  friction->add_option("--inertia", q.knowns.inertia_kg_m2, "the wheel's inertia I_w [kg m^2] (default 1.71e-3)");
  friction->add_option("--min-speed", q.min_speed_rad_s, "leave out the samples at or below this |speed| [rad/s] "
                                                         "(default 0.5)");
  friction->add_option("--motor-constant", q.motor_constant_n_m_per_a, "ramp: K_m [N m/A] (default 0.0662)");
  friction->add_option("--resistance", q.resistance_ohm, "ramp from voltage: R_a [ohm] (default 0.6558)");
  kinds = {sensor, motor, friction};
  return cmd;
}

int run_identify(IdentifyOptions o, const std::string& kind) {
  o.request.kind = kind;
  if (o.out_given && o.out_file.empty()) throw OutputDirError("--out: the file name must not be empty");
  if (!o.out_file.empty()) {
    // Refuse an unusable destination before the work (write_identify_file checks again).
    std::error_code ec;
    if (std::filesystem::is_directory(o.out_file, ec)) {
      throw OutputDirError("--out: '" + printable(o.out_file, 200) + "' is a directory; give a file name");
    }
  }
  const identify::LogResult r = identify::identify_log(o.request);
  if (!o.out_file.empty()) identify::write_identify_file(o.out_file, r.toml);
  if (!o.quiet) std::cout << "ballwheel-sim identify " << kind << ": " << r.source << "\n" << identify::report(r.fit) << "\n";
  std::cout << r.toml;
  if (!o.quiet && !o.out_file.empty()) std::cout << "  (written to " << printable(o.out_file, 200) << ")\n";
  return 0;
}

// ---------------------------------------------------------------- compare
struct CompareCliOptions {
  std::vector<std::string> dirs;
  std::string out_dir;
  std::string signals;
  bool no_plots = false;
  bool quiet = false;
};

CLI::App* add_compare(CLI::App& app, CompareCliOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "compare", "two runs' trajectory.csv side by side: differences per signal, plots, compare.json "
                 "(docs/compare.md)");
  cmd->add_option("dirs", o.dirs, "DIR_A DIR_B: result directories (ballwheel-sim run, ballwheel-link record)")
      ->required()
      ->expected(2);
  cmd->add_option("--out", o.out_dir, "result directory (replaced only if it is a previous comparison)")->required();
  cmd->add_option("--signals", o.signals, "comma-separated signals (default: every one both runs have)");
  cmd->add_flag("--no-plots", o.no_plots, "skip the PNGs");
  cmd->add_flag("--quiet", o.quiet, "print nothing on success");
  return cmd;
}

int run_compare(const CompareCliOptions& o) {
  CompareOptions opts;
  std::string item;
  for (const char c : o.signals + ",") {
    if (c == ',') {
      if (!item.empty()) opts.signals.push_back(item);
      item.clear();
    } else if (c != ' ') {
      item.push_back(c);
    }
  }
  ResultDirectory out(o.out_dir, compare_result_kind(), &std::cerr);
  const Comparison c = compare_runs(o.dirs.at(0), o.dirs.at(1), opts);
  write_compare_directory(out, c, !o.no_plots, &std::cerr);
  if (o.quiet) return 0;
  std::cout << comparison_report(c) << "  " << printable(o.out_dir, 200) << "/compare.json, compare.dat"
            << (o.no_plots ? "" : ", compare.gp, compare_*.png") << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ballwheel-sim: the ball-and-wheel simulator (Ho, Tu, Lin) around the real 1 kHz loop"};
  app.require_subcommand(1);

  RunOptions run_opts;
  DesignOptions design_opts;
  SweepOptions sweep_opts;
  MergeOptions merge_opts;
  MonteCarloOptions mc_opts;
  const CLI::App* run = add_run(app, run_opts);
  const CLI::App* design = add_design(app, design_opts);
  const CLI::App* keys = app.add_subcommand("keys", "print the scenario keys (markdown table)");
  const CLI::App* sweep = add_sweep(app, sweep_opts);
  const CLI::App* merge = add_merge(app, merge_opts);
  const CLI::App* mc = add_montecarlo(app, mc_opts);
  IdentifyOptions identify_opts;
  std::vector<CLI::App*> identify_kinds;
  const CLI::App* identify_cmd = add_identify(app, identify_opts, identify_kinds);
  CompareCliOptions compare_opts;
  const CLI::App* compare = add_compare(app, compare_opts);
  ballwheel::sim::rig::RigCommandOptions rig_opts;
  const CLI::App* rig = ballwheel::sim::rig::add_rig_command(app, rig_opts);
  ballwheel::sim::animate::AnimateCommandOptions animate_opts;
  const CLI::App* animate = ballwheel::sim::animate::add_animate_command(app, animate_opts);

  const int parsed = guarded([&] {
    if (const auto unknown = unknown_subcommand(app, argc, argv, "ballwheel-sim")) throw BadInput(*unknown);
    try {
      app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
      return app.exit(e) == 0 ? -1 : kBadInput;
    } catch (const CLI::CallForAllHelp& e) {
      return app.exit(e) == 0 ? -1 : kBadInput;
    } catch (const CLI::ParseError& e) {
      std::string what = e.what();
      std::replace(what.begin(), what.end(), '\n', ' ');  // (bad_input() escapes what else the user typed)
      throw BadInput(what + " (ballwheel-sim --help)");
    }
    return 0;
  });
  if (parsed == -1) return 0;  // --help printed
  if (parsed != 0) return parsed;

  if (run->parsed()) return guarded([&] { return run_run(run_opts); });
  if (design->parsed()) return guarded([&] { return run_design(design_opts); });
  if (keys->parsed()) return guarded([] { return run_keys(); });
  if (sweep->parsed()) return guarded([&] { return run_sweep_command(sweep_opts); });
  if (merge->parsed()) return guarded([&] { return run_merge_command(merge_opts); });
  if (mc->parsed()) return guarded([&] { return run_montecarlo_command(mc_opts); });
  if (identify_cmd->parsed()) {
    for (const CLI::App* kind : identify_kinds) {
      if (kind->parsed()) return guarded([&] { return run_identify(identify_opts, kind->get_name()); });
    }
  }
  if (compare->parsed()) return guarded([&] { return run_compare(compare_opts); });
  if (rig->parsed()) return guarded([&] { return ballwheel::sim::rig::run_rig_command(rig_opts); });
  if (animate->parsed()) return guarded([&] { return ballwheel::sim::animate::run_animate_command(animate_opts); });
  return bad_input("a subcommand is required (ballwheel-sim --help)");
}
