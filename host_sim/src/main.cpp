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
// (docs/simulator.md for run, docs/sweeps.md for sweep, merge and montecarlo.)
//
// Exit codes: 0 done (whatever the simulated ball did), 2 bad input (one line
// on stderr naming the key and the reason; nothing written), 1 a failure of
// the simulation or of writing the result.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include "ballwheel/sim/batch.hpp"
#include "ballwheel/sim/design.hpp"
#include "ballwheel/sim/montecarlo.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/progress.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"
#include "ballwheel/sim/sweep.hpp"

namespace {

constexpr int kBadInput = 2;
constexpr int kFailure = 1;

int bad_input(const std::string& message) {
  std::cerr << "ballwheel-sim: error: " << message << "\n";
  return kBadInput;
}

std::string cell(std::string_view text) {  // a markdown table cell: escape '|'
  std::string out;
  for (const char c : text) {
    if (c == '|') out += '\\';
    out += c;
  }
  return out;
}

void print_keys() {
  std::cout << "| key | unit | default | range | meaning |\n|---|---|---|---|---|\n";
  for (const auto& k : ballwheel::sim::scenario_keys()) {
    std::cout << "| `" << k.key << "` | " << cell(k.unit) << " | `" << cell(k.default_value) << "` | "
              << (k.range.empty() ? std::string("-") : cell(k.range)) << " | " << cell(k.meaning) << " |\n";
  }
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void print_counts(const std::vector<std::size_t>& counts, std::size_t total) {
  for (std::size_t i = 0; i < ballwheel::sim::kOutcomeCount; ++i) {
    const double pct = total == 0 ? 0.0 : 100.0 * static_cast<double>(counts[i]) / static_cast<double>(total);
    std::printf("  %-26s %8zu  %5.1f %%\n", ballwheel::sim::to_string(static_cast<ballwheel::sim::Outcome>(i)),
                counts[i], pct);
  }
}

/// The batch commands' shared options.
struct BatchOptions {
  std::string scenario_path;
  std::vector<std::string> overrides;
  std::string out_dir;
  std::uint64_t seed = 1;
  unsigned threads = 0;
  bool no_plots = false;
  bool quiet = false;
};

void add_batch_options(CLI::App* cmd, BatchOptions& o) {
  cmd->add_option("scenario", o.scenario_path, "base scenario file (TOML); without it, the defaults");
  cmd->add_option("--set", o.overrides, "override a scenario key, KEY=VALUE (repeatable)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--seed", o.seed, "base seed; run i gets its own seed from it and i (default 1)");
  cmd->add_option("--threads", o.threads, "worker threads (default: one per core)");
  cmd->add_option("--out", o.out_dir, "result directory (replaced only if it is a previous result)")->required();
  cmd->add_flag("--no-plots", o.no_plots, "skip the PNG");
  cmd->add_flag("--quiet", o.quiet, "print nothing on success (no progress bar either)");
}

int run_sweep_command(const BatchOptions& o, const std::string& x_text, const std::string& y_text,
                      const std::string& shard_text) {
  using namespace ballwheel::sim;
  SweepSpec spec;
  Shard shard;
  try {
    spec.base = load_scenario(o.scenario_path, o.overrides);
    spec.grid.x = parse_axis(x_text, "--x");
    spec.grid.y = parse_axis(y_text, "--y");
    spec.grid.seed = o.seed;
    if (!shard_text.empty()) shard = parse_shard(shard_text, "--shard");
    validate(spec);
    check_sweep_directory(o.out_dir);
  } catch (const ScenarioError& e) {
    return bad_input(e.what());
  } catch (const OutputDirError& e) {
    return bad_input(e.what());
  }
  try {
    const unsigned workers = worker_count(o.threads);
    const auto start = std::chrono::steady_clock::now();
    std::vector<SweepPoint> points;
    {
      ProgressBar bar(std::cerr, !o.quiet && is_terminal(2));
      points = run_sweep(spec, shard, workers, [&](std::size_t done, std::size_t total) { bar.update(done, total); });
    }
    const double wall_s = seconds_since(start);
    SweepRunInfo info;
    info.shard = shard;
    info.threads = workers;
    info.wall_s = wall_s;
    write_sweep_directory(o.out_dir, sweep_spec_json(spec), points, info, !o.no_plots, &std::cerr);
    if (!o.quiet) {
      std::printf("ballwheel-sim sweep: %zu of %zu grid points (shard %zu/%zu), %s mode, %g s runs, "
                  "%u threads: %.2f s, %.1f runs/s\n",
                  points.size(), grid_size(spec.grid), shard.index, shard.count, to_string(spec.base.mode),
                  spec.base.duration_s, workers, wall_s, static_cast<double>(points.size()) / wall_s);
      print_counts(outcome_counts(points), points.size());
      std::printf("  %s/sweep.csv, sweep.json%s\n", o.out_dir.c_str(), o.no_plots ? "" : ", sweep.png");
    }
  } catch (const OutputDirError& e) {
    return bad_input(e.what());
  } catch (const std::exception& e) {
    std::cerr << "ballwheel-sim: failed: " << e.what() << "\n";
    return kFailure;
  }
  return 0;
}

int run_merge_command(const std::vector<std::string>& shard_dirs, const std::string& out_dir, bool no_plots,
                      bool quiet) {
  using namespace ballwheel::sim;
  MergedSweep merged;
  try {
    check_sweep_directory(out_dir);
    merged = merge_sweeps(shard_dirs);
  } catch (const ScenarioError& e) {
    return bad_input(e.what());
  } catch (const OutputDirError& e) {
    return bad_input(e.what());
  } catch (const std::exception& e) {
    return bad_input(std::string("merge: ") + e.what());
  }
  try {
    SweepRunInfo info;
    info.merged_from = shard_dirs;
    write_sweep_directory(out_dir, merged.spec_json, merged.points, info, !no_plots, &std::cerr);
    if (!quiet) {
      std::printf("ballwheel-sim merge: %zu shards, %zu grid points\n", shard_dirs.size(), merged.points.size());
      print_counts(outcome_counts(merged.points), merged.points.size());
      std::printf("  %s/sweep.csv, sweep.json%s\n", out_dir.c_str(), no_plots ? "" : ", sweep.png");
    }
  } catch (const OutputDirError& e) {
    return bad_input(e.what());
  } catch (const std::exception& e) {
    std::cerr << "ballwheel-sim: failed: " << e.what() << "\n";
    return kFailure;
  }
  return 0;
}

int run_montecarlo_command(const BatchOptions& o, std::size_t runs, const std::vector<std::string>& spreads,
                           const std::string& distribution, std::size_t bins) {
  using namespace ballwheel::sim;
  MonteCarloSpec spec;
  try {
    spec.base = load_scenario(o.scenario_path, o.overrides);
    spec.runs = runs;
    spec.seed = o.seed;
    spec.distribution = parse_distribution(distribution, "--distribution");
    for (const std::string& sp : spreads) apply_spread(spec, sp, "--spread");
    validate(spec);
    if (bins < 1 || bins > 1000) throw ScenarioError("--bins", "must be in 1..1000");
    check_montecarlo_directory(o.out_dir);
  } catch (const ScenarioError& e) {
    return bad_input(e.what());
  } catch (const OutputDirError& e) {
    return bad_input(e.what());
  }
  try {
    const unsigned workers = worker_count(o.threads);
    const auto start = std::chrono::steady_clock::now();
    std::vector<MonteCarloRun> results;
    {
      ProgressBar bar(std::cerr, !o.quiet && is_terminal(2));
      results = run_montecarlo(spec, workers, [&](std::size_t done, std::size_t total) { bar.update(done, total); });
    }
    const double wall_s = seconds_since(start);
    write_montecarlo_directory(o.out_dir, spec, results, bins, workers, wall_s, !o.no_plots, &std::cerr);
    if (!o.quiet) {
      const SettlingStats st = settling_stats(results);
      std::printf("ballwheel-sim montecarlo: %zu runs (%s spread), %s mode, %g s each, %u threads: %.2f s, "
                  "%.1f runs/s\n",
                  st.runs, to_string(spec.distribution), to_string(spec.base.mode), spec.base.duration_s, workers,
                  wall_s, static_cast<double>(st.runs) / wall_s);
      std::printf("  settled: %zu of %zu = %.4f (95 %% Wilson interval %.4f..%.4f)\n", st.settled, st.runs,
                  st.fraction_settled, st.wilson95_low, st.wilson95_high);
      if (st.settled > 0) {
        std::printf("  settling time: median %.3f s, 95th percentile %.3f s, range %.3f..%.3f s\n", st.median_s,
                    st.p95_s, st.min_s, st.max_s);
      }
      print_counts(std::vector<std::size_t>(st.counts.begin(), st.counts.end()), st.runs);
      std::printf("  %s/montecarlo.csv, montecarlo.json, histogram.csv%s\n", o.out_dir.c_str(),
                  o.no_plots ? "" : ", settling_time.png");
    }
  } catch (const OutputDirError& e) {
    return bad_input(e.what());
  } catch (const std::exception& e) {
    std::cerr << "ballwheel-sim: failed: " << e.what() << "\n";
    return kFailure;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace ballwheel::sim;
  CLI::App app{"ballwheel-sim: the ball-and-wheel simulator (Ho, Tu, Lin) around the real 1 kHz loop"};
  app.require_subcommand(1);

  std::string scenario_path;
  std::vector<std::string> overrides;
  std::string out_dir;
  bool no_plots = false;
  bool quiet = false;
  CLI::App* run = app.add_subcommand("run", "simulate a scenario; write trajectory.csv, summary.json, plots");
  run->add_option("scenario", scenario_path, "scenario file (TOML); without it, the defaults");
  run->add_option("--set", overrides, "override a scenario key, KEY=VALUE (repeatable)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  run->add_option("--out", out_dir, "result directory (replaced only if it is a previous result)")
      ->required();
  run->add_flag("--no-plots", no_plots, "skip the PNG plots (same as --set output.plots=false)");
  run->add_flag("--quiet", quiet, "print nothing on success");

  std::string design_scenario;
  std::vector<std::string> design_overrides;
  std::string poles_text;
  CLI::App* design = app.add_subcommand(
      "design", "print a..r of (19), K of (42), the linear laws' K_x (pole placement, LQR) and their closed-loop poles");
  design->add_option("scenario", design_scenario, "scenario file for controller.model.* (optional)");
  design->add_option("--poles", poles_text,
                     "four poles, comma-separated; write --poles=-1+14j,-1-14j,-2+2.5j,-2-2.5j");
  design->add_option("--set", design_overrides, "override a scenario key, KEY=VALUE (repeatable)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);

  app.add_subcommand("keys", "print the scenario keys (markdown table)");

  BatchOptions sweep_opts;
  std::string x_text;
  std::string y_text;
  std::string shard_text;
  CLI::App* sweep = app.add_subcommand(
      "sweep", "classify the closed loop over a grid of initial states (docs/sweeps.md); write sweep.csv, sweep.png");
  add_batch_options(sweep, sweep_opts);
  sweep->add_option("--x", x_text, "first axis, VAR:MIN:MAX:COUNT (VAR: theta1, theta1dot, theta2, theta2dot)")
      ->required();
  sweep->add_option("--y", y_text, "second axis, VAR:MIN:MAX:COUNT")->required();
  sweep->add_option("--shard", shard_text, "run only shard I of N (0 <= I < N): the points with index % N == I");

  std::vector<std::string> merge_dirs;
  std::string merge_out;
  bool merge_no_plots = false;
  bool merge_quiet = false;
  CLI::App* merge = app.add_subcommand("merge", "join the shards of a sweep into one sweep.csv and sweep.png");
  merge->add_option("shards", merge_dirs, "the shards' result directories")->required();
  merge->add_option("--out", merge_out, "result directory (replaced only if it is a previous sweep result)")
      ->required();
  merge->add_flag("--no-plots", merge_no_plots, "skip the PNG");
  merge->add_flag("--quiet", merge_quiet, "print nothing on success");

  BatchOptions mc_opts;
  std::size_t mc_runs = 100;
  std::vector<std::string> mc_spreads;
  std::string mc_distribution = "normal";
  std::size_t mc_bins = 30;
  CLI::App* mc = app.add_subcommand(
      "montecarlo", "runs with the plant's parameters drawn around Table 1, the controller nominal (docs/sweeps.md)");
  add_batch_options(mc, mc_opts);
  mc->add_option("--runs", mc_runs, "number of runs (default 100)");
  mc->add_option("--spread", mc_spreads,
                 "relative standard deviation of a plant parameter, NAME=S (NAME as in plant.*, or all: "
                 "the six rig parameters); repeatable")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  mc->add_option("--distribution", mc_distribution, "normal (truncated at 3 sigma) or uniform (default normal)");
  mc->add_option("--bins", mc_bins, "bins of the settling-time histogram (default 30)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string what = e.what();
    for (char& c : what) {
      if (c == '\n') c = ' ';
    }
    return bad_input(what + " (ballwheel-sim --help)");
  }

  if (app.got_subcommand("keys")) {
    print_keys();
    return 0;
  }

  if (app.got_subcommand("sweep")) return run_sweep_command(sweep_opts, x_text, y_text, shard_text);
  if (app.got_subcommand("merge")) return run_merge_command(merge_dirs, merge_out, merge_no_plots, merge_quiet);
  if (app.got_subcommand("montecarlo")) return run_montecarlo_command(mc_opts, mc_runs, mc_spreads, mc_distribution, mc_bins);

  if (app.got_subcommand("design")) {
    try {
      if (!poles_text.empty()) design_overrides.push_back("controller.poles=" + poles_text);
      const Scenario s = load_scenario(design_scenario, design_overrides);
      std::cout << design_report(s.loop.model, s.feedback_gains()) << state_feedback_report(s);
    } catch (const ScenarioError& e) {
      return bad_input(e.what());
    }
    return 0;
  }

  // run
  Scenario s;
  try {
    s = load_scenario(scenario_path, overrides);
    if (no_plots) s.plots = false;
    check_output_directory(out_dir);
  } catch (const ScenarioError& e) {
    return bad_input(e.what());
  } catch (const OutputDirError& e) {
    return bad_input(e.what());
  }
  try {
    const auto start = std::chrono::steady_clock::now();
    const RunResult r = simulate(s);
    const Summary sm = summarize(r);
    const auto simulated = std::chrono::steady_clock::now();
    write_result_directory(out_dir, r, sm, WriteOptions{s.plots, &std::cerr});
    const auto written = std::chrono::steady_clock::now();
    if (!quiet) {
      const auto ms = [](auto d) {
        return std::chrono::duration<double, std::milli>(d).count();
      };
      std::cout << "ballwheel-sim: " << to_string(s.mode) << " mode, " << sm.ticks << " ticks to t = "
                << sm.end_time_s << " s"
                << (r.separation ? " (the ball left the wheel)" : "")
                << (r.fault ? std::string(" (loop fault: ") + ballwheel::firmware::to_string(r.fault->reason) + ")"
                            : std::string())
                << (s.mode == Mode::kFirmware && r.arm != ballwheel::firmware::ArmResult::kArmed
                        ? std::string(" (the loop did not arm: ") + ballwheel::firmware::to_string(r.arm) + ")"
                        : std::string())
                << "; simulated in " << ms(simulated - start) << " ms, written in "
                << ms(written - simulated) << " ms\n"
                << "  " << out_dir << "/trajectory.csv\n"
                << "  " << out_dir << "/summary.json\n";
      if (s.plots) {
        std::cout << "  " << out_dir << "/{theta1,theta2,voltage,normal_force}.png\n";
      }
    }
  } catch (const OutputDirError& e) {
    return bad_input(e.what());
  } catch (const std::exception& e) {
    std::cerr << "ballwheel-sim: failed: " << e.what() << "\n";
    return kFailure;
  }
  return 0;
}
