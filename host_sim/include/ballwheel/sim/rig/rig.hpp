#pragma once
// The virtual rig (ballwheel-sim rig, docs/dashboard.md): the simulator as a
// board behind a TCP port. The board's own code, app::Application,
// firmware::ControlLoop and ParameterStore (on a simulated flash), speaks the
// board's link byte for byte over a simulated USART1 (921600 baud: 92 bytes a
// tick), and its loop closes on the scenario's plant, integrated as
// `ballwheel-sim run` integrates it: simulate() with its tick endpoint for a
// remote loop (the same simulated sensors, faults, current limit, friction and
// integrator as a PIL run), paced by the host's clock at one tick per period.
//
// A hand holds the ball (and the wheel) where they are until the loop
// balances, as on the rig, and again after a disarm or a fault. The rig's own
// actions (rig_messages.hpp: place the ball, tap it, inject a fault) come over
// the same link as frames no board serves.
//
// One connection at a time (a board has one line); a second one is closed at
// once. The board's state persists between connections. What the rig
// transmits while no one is connected is lost, as on a line with no listener.
//
// Host only. Single-threaded: the link, the ticks and the plant all run on
// the caller's thread.

#include <atomic>
#include <cstdint>
#include <iosfwd>
#include <string>

#include "ballwheel/sim/scenario.hpp"

namespace ballwheel::sim::rig {

struct RigOptions {
  std::string listen = "127.0.0.1:5555";  ///< HOST:PORT (port 0: any free one, printed)
  double max_seconds = 0.0;               ///< stop after this much wall time (0: only on `stop`)
  unsigned bad_frames = 0;                ///< uart_line.hpp's injection: this many of each bad kind
  unsigned flash_erase_ms = 0;            ///< each sector erase stalls the board this long [ms] (a board: 1000-2000)
};

struct RigReport {
  std::uint64_t ticks = 0;
  std::uint64_t late_ticks = 0;  ///< ticks that began more than one period after their time
  double max_late_ms = 0.0;      ///< the largest lateness of a tick's start [ms]
  double wall_s = 0.0;
  unsigned ball_falls = 0;       ///< times the ball left the wheel (the hand put it back)
};

/// Runs the rig until `stop` becomes true or max_seconds pass. Prints
/// "rig: listening on tcp:HOST:PORT" (then flushes) once it listens, and what
/// happens (connections, the ball leaving the wheel) to `log`. Throws
/// std::runtime_error when it cannot listen; ScenarioError for a scenario a
/// rig cannot run (open loop, ideal or sampled mode, exact sensors, skipped ticks).
RigReport run_rig(const Scenario& s, const RigOptions& o, std::ostream& log, const std::atomic<bool>& stop);

}  // namespace ballwheel::sim::rig
