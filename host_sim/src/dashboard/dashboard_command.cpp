#include "dashboard_command.hpp"

#include <atomic>
#include <csignal>
#include <iostream>

#include "ballwheel/sim/input_checks.hpp"
#include "dashboard.hpp"

namespace ballwheel::sim::dashboard {

namespace {

std::atomic<bool> g_stop{false};

extern "C" void on_signal(int /*sig*/) { g_stop.store(true, std::memory_order_relaxed); }

}  // namespace

CLI::App* add_dashboard_command(CLI::App& app, DashboardCommandOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "dashboard", "a live page for the board: the wheel and ball, a 1 kHz scope, parameters, commands, record "
                   "and replay (docs/dashboard.md)");
  cmd->add_option("--port", o.port, "the board: a serial device (/dev/ttyUSB0) or tcp:HOST:PORT (the rig, the emulator)")
      ->required();
  cmd->add_option("--baud", o.baud_text, "serial baud rate, 50..4000000 (default 921600, the board's)");
  cmd->add_option("--timeout", o.timeout_text, "how long any answer may take [ms], 10..60000 (default 2000)");
  cmd->add_option("--http", o.http,
                  "HOST:PORT the page is served on (default 127.0.0.1:8080, this machine only; port 0: any free one)");
  cmd->add_option("--results", o.results,
                  "the folder recordings are written to and replays are listed from (default dashboard-results)");
  cmd->add_option("--web", o.web_dir, "the page's files (default: the source tree's host_sim/web/page)");
  cmd->add_option("--uplot", o.uplot_dir, "uPlot's dist folder (default: host_sim/web/node_modules/uplot/dist)");
  return cmd;
}

int run_dashboard_command(const DashboardCommandOptions& c) {
  DashboardOptions o;
  o.port = c.port;
  o.baud = static_cast<std::uint32_t>(parse_integer_option(c.baud_text, "--baud", 50, 4000000));
  o.timeout = std::chrono::milliseconds(parse_integer_option(c.timeout_text, "--timeout", 10, 60000));
  o.http = c.http;
  o.results_dir = c.results;
  o.web_dir = c.web_dir;
  o.uplot_dir = c.uplot_dir;
  (void)std::signal(SIGINT, on_signal);
  (void)std::signal(SIGTERM, on_signal);
  (void)std::signal(SIGPIPE, SIG_IGN);
  run_dashboard(o, std::cout, g_stop);
  std::cout << "dashboard: stopped\n";
  return 0;
}

}  // namespace ballwheel::sim::dashboard
