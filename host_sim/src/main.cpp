// ballwheel-sim: the command line over the ballwheel_sim library (a thin main).
//
//   ballwheel-sim run [SCENARIO.toml] [--set KEY=VALUE ...] --out DIR [--no-plots]
//   ballwheel-sim design [SCENARIO.toml] [--poles=LIST] [--set KEY=VALUE ...]
//   ballwheel-sim keys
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

#include "ballwheel/sim/design.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"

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
  std::cout << "| key | unit | default | meaning |\n|---|---|---|---|\n";
  for (const auto& k : ballwheel::sim::scenario_keys()) {
    std::cout << "| `" << k.key << "` | " << cell(k.unit) << " | `" << cell(k.default_value) << "` | "
              << cell(k.meaning) << " |\n";
  }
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
  CLI::App* design = app.add_subcommand("design", "print a..r of (19), K of (42) and the closed-loop poles");
  design->add_option("scenario", design_scenario, "scenario file for controller.model.* (optional)");
  design->add_option("--poles", poles_text,
                     "four poles, comma-separated; write --poles=-1+14j,-1-14j,-2+2.5j,-2-2.5j");
  design->add_option("--set", design_overrides, "override a scenario key, KEY=VALUE (repeatable)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);

  app.add_subcommand("keys", "print the scenario keys (markdown table)");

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

  if (app.got_subcommand("design")) {
    try {
      if (!poles_text.empty()) design_overrides.push_back("controller.poles=" + poles_text);
      const Scenario s = load_scenario(design_scenario, design_overrides);
      std::cout << design_report(s.controller_model, s.feedback_gains());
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
