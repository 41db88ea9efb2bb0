#include "rig_command.hpp"

#include <atomic>
#include <csignal>
#include <iostream>

#include "ballwheel/sim/input_checks.hpp"
#include "ballwheel/sim/rig/rig.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "../animate/animate.hpp"

namespace ballwheel::sim::rig {

namespace {

std::atomic<bool> g_stop{false};

extern "C" void on_signal(int /*sig*/) { g_stop.store(true, std::memory_order_relaxed); }

}  // namespace

CLI::App* add_rig_command(CLI::App& app, RigCommandOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "rig", "the virtual rig: the board's code on the scenario's plant in real time behind a TCP port, for "
             "ballwheel-link and its dashboard (docs/dashboard.md)");
  cmd->add_option("scenario", o.scenario_path, "scenario file (TOML); without it, the defaults");
  cmd->add_option("--set", o.overrides, "override a scenario key, KEY=VALUE (repeatable)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--listen", o.listen, "HOST:PORT to listen on (default 127.0.0.1:5555; port 0: any free one)");
  cmd->add_option("--max-seconds", o.max_seconds_text, "stop after this many seconds (default 0: on Ctrl-C)");
  cmd->add_option("--bad-frames", o.bad_frames_text,
                  "add this many bad frames of each kind (corrupted, truncated, wrong version, replayed) to the "
                  "board's stream, to see the host's checks (default 0)");
  cmd->add_option("--flash-erase-ms", o.flash_erase_ms_text,
                  "each flash sector erase stalls the board this long, as a board's CPU stalls while its flash "
                  "erases (an STM32F405/407 128 KB sector: 1000-2000 ms; default 0)");
  return cmd;
}

int run_rig_command(const RigCommandOptions& o) {
  const Scenario s = load_scenario(o.scenario_path, o.overrides);
  RigOptions r;
  r.listen = o.listen;
  r.max_seconds = static_cast<double>(parse_integer_option(o.max_seconds_text, "--max-seconds", 0, 31'536'000));
  r.bad_frames = static_cast<unsigned>(parse_integer_option(o.bad_frames_text, "--bad-frames", 0, 1000));
  r.flash_erase_ms = static_cast<unsigned>(parse_integer_option(o.flash_erase_ms_text, "--flash-erase-ms", 0, 10'000));
  (void)std::signal(SIGINT, on_signal);
  (void)std::signal(SIGTERM, on_signal);
  std::cout << "rig: " << (o.scenario_path.empty() ? std::string("the default scenario") : o.scenario_path)
            << "; the hand holds the ball at theta1 = " << s.initial[model::kTheta1]
            << " rad until the loop balances; Ctrl-C stops\n";
  const RigReport rep = run_rig(s, r, std::cout, g_stop);
  std::cout << "rig: " << rep.ticks << " ticks in " << rep.wall_s << " s; " << rep.late_ticks
            << " late (began more than one period after their time), the latest by " << rep.max_late_ms
            << " ms; the ball left the wheel " << rep.ball_falls << " times\n";
  return 0;
}

}  // namespace ballwheel::sim::rig

namespace ballwheel::sim::animate {

CLI::App* add_animate_command(CLI::App& app, AnimateCommandOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "animate", "a video of a result directory with the dashboard's drawing of the wheel and the ball (ffmpeg)");
  cmd->add_option("dir", o.dir, "result directory (ballwheel-sim run or ballwheel-link record)")->required();
  cmd->add_option("--out", o.out, "the video to write, a new .mp4 file")->required();
  cmd->add_option("--overlay", o.overlay, "a second result directory, drawn as a grey ghost");
  cmd->add_option("--size", o.size, "WIDTHxHEIGHT in pixels (default 1280x720)");
  cmd->add_option("--fps", o.fps_text, "frames per second, 1..120 (default 30)");
  return cmd;
}

int run_animate_command(const AnimateCommandOptions& c) {
  Options o;
  o.dir = c.dir;
  o.overlay = c.overlay;
  o.out = c.out;
  const std::size_t x = c.size.find('x');
  if (x == std::string::npos) throw ScenarioError("--size", "WIDTHxHEIGHT, e.g. 1280x720");
  o.width = static_cast<int>(parse_integer_option(c.size.substr(0, x), "--size's width", 160, 3840));
  o.height = static_cast<int>(parse_integer_option(c.size.substr(x + 1), "--size's height", 120, 2160));
  o.fps = static_cast<double>(parse_integer_option(c.fps_text, "--fps", 1, 120));
  render(o, std::cout);
  return 0;
}

}  // namespace ballwheel::sim::animate
