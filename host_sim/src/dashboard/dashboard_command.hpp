#pragma once
// ballwheel-link dashboard --port PORT [--http HOST:PORT] [--results DIR]: the
// dashboard's command line (dashboard.hpp), for link_main.cpp.
#include <CLI/CLI.hpp>

#include <string>

namespace ballwheel::sim::dashboard {

struct DashboardCommandOptions {
  std::string port;
  std::string baud_text = "921600";
  std::string timeout_text = "2000";
  std::string http = "127.0.0.1:8080";
  std::string results = "dashboard-results";
  std::string web_dir = BALLWHEEL_DASHBOARD_WEB_DIR;
  std::string uplot_dir = BALLWHEEL_DASHBOARD_UPLOT_DIR;
};

CLI::App* add_dashboard_command(CLI::App& app, DashboardCommandOptions& o);
/// Serves until SIGINT or SIGTERM; 0 then. Throws on bad input or when it cannot listen.
int run_dashboard_command(const DashboardCommandOptions& o);

}  // namespace ballwheel::sim::dashboard
