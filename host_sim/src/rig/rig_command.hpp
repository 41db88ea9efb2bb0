#pragma once
// ballwheel-sim rig SCENARIO.toml [--set KEY=VALUE ...] [--listen HOST:PORT]
// [--max-seconds S] [--bad-frames N]: the virtual rig (rig.hpp), its command
// line for main.cpp.
#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace ballwheel::sim::rig {

struct RigCommandOptions {
  std::string scenario_path;
  std::vector<std::string> overrides;
  std::string listen = "127.0.0.1:5555";
  std::string max_seconds_text = "0";
  std::string bad_frames_text = "0";
  std::string flash_erase_ms_text = "0";
};

CLI::App* add_rig_command(CLI::App& app, RigCommandOptions& o);
/// Runs until SIGINT or SIGTERM (or --max-seconds); prints the rig's report. 0 when stopped.
int run_rig_command(const RigCommandOptions& o);

}  // namespace ballwheel::sim::rig

namespace ballwheel::sim::animate {

struct AnimateCommandOptions {
  std::string dir;
  std::string overlay;
  std::string out;
  std::string size = "1280x720";
  std::string fps_text = "30";
};
CLI::App* add_animate_command(CLI::App& app, AnimateCommandOptions& o);
int run_animate_command(const AnimateCommandOptions& o);

}  // namespace ballwheel::sim::animate
