#pragma once
// ballwheel-link dashboard (docs/dashboard.md): a local web page bridged to the
// board. An HTTP and WebSocket server (Boost.Beast, one thread) serves the
// page (host_sim/web/), uPlot (npm, installed by cmake/setup-debian.sh) and
// the result directories; the link thread (bridge.hpp) talks to the board.
//
//   GET /?token=T                     the page
//   GET /app.js?token=T ...           its scripts and styles; /uplot/... uPlot
//   GET /ws?token=T                   the WebSocket: the board's telemetry,
//                                     state and answers out, the page's requests in
//   GET /api/results?token=T          the result directories under --results
//   GET /files/NAME/FILE?token=T      a file of one of them (trajectory.csv, summary.json, the plots)
//
// Every request passes http_guard.hpp's checks first (token, Host, Origin,
// GET). Host only.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <iosfwd>
#include <string>

namespace ballwheel::sim::dashboard {

struct DashboardOptions {
  std::string port;                 ///< the board: tcp:HOST:PORT or a serial device
  std::uint32_t baud = 921600;
  std::chrono::milliseconds timeout{2000};
  std::string http = "127.0.0.1:8080";  ///< HOST:PORT to serve on (port 0: any free one)
  std::string web_dir;              ///< the page's files
  std::string uplot_dir;            ///< uPlot's dist/ folder
  std::string results_dir = "dashboard-results";  ///< recordings go here; replay lists it
  std::string token;                ///< empty: a random one
};

/// Serves until `stop`; prints "dashboard: open http://HOST:PORT/?token=T"
/// (then flushes) to out once it listens. Throws std::runtime_error when it
/// cannot listen or the page's files are missing.
void run_dashboard(const DashboardOptions& o, std::ostream& out, const std::atomic<bool>& stop);

}  // namespace ballwheel::sim::dashboard
