#pragma once
// A run recorded on the board (ballwheel-link record) in the simulator's
// result format (docs/link.md, "ballwheel-link"):
//
//   trajectory.csv  the simulator's columns that the board knows (output.hpp's
//                   ColumnSet::kBoard: same names, units and number format),
//                   then the board-only ones: seq (the frame's sequence
//                   number), arm, est_N_check_N, skipped_periods, tick_cycles.
//                   t_s = (tick - first tick) * Hello::tick_period_us.
//   summary.json    the simulator's summary (summarize() and summary_json()
//                   of the same rows) without what only a simulation knows
//                   (the true plant state, current, friction, separation,
//                   integrator, scenario), plus "link": the image, the
//                   parameter set used (every row as the board listed it),
//                   the board's and the host's counters, the telemetry's
//                   sequence gaps and missing ticks. Settling, peaks and the
//                   minimum N are computed from the measured angle and the
//                   estimated rate and N: on the rig nothing else exists.
//   link.json       what identifies the directory as a recording (the marker)
//   plot.gp, theta1.png, theta2.png, voltage.png, normal_force.png
//                   the simulator's figures (gnuplot_script(ColumnSet::kBoard))
//
// Host only.

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ballwheel/link/messages.hpp"
#include "ballwheel/sim/link_client.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/result_directory.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"

namespace ballwheel::sim {

struct RecordedSample {
  link::Telemetry telemetry{};
  std::uint16_t sequence = 0;  ///< the frame's
};

struct Recording {
  std::string port;                          ///< where it was recorded from
  link::Hello hello{};
  std::vector<link::ParamInfo> parameters;   ///< the board's list at the start
  std::uint32_t param_set_hash = 0;          ///< ParamListEnd's
  std::uint16_t decimation = 1;
  bool started = false;                      ///< --start: zero, arm, log in one tick
  std::optional<link::CommandAck> start_ack; ///< its answer
  std::vector<RecordedSample> samples;       ///< in tick order (add_sample())
  std::uint64_t out_of_order = 0;            ///< samples that came after a later tick (put in their place)
  std::uint64_t duplicate_ticks = 0;         ///< samples of a tick already recorded (dropped)
  link::Counters board_before{};
  link::Counters board_after{};
  HostLinkCounters host{};
};

/// What the board's telemetry says about the run, as the simulator's types:
/// one row per sample (x = measured theta1, estimated theta1_dot, measured
/// theta2, estimated theta2_dot; N = the estimated N; u = the commanded
/// voltage while balancing), the fault (the first sample in fault), the
/// latest arm result, and a scenario that holds the board's parameter set
/// (for the summary's settling band, saturation and plots).
[[nodiscard]] RunResult recording_run(const Recording& rec);

/// Adds a sample in tick order: one that is not newer than the latest (a
/// board that sends its ticks out of order) goes to its place and is counted
/// (out_of_order), one of a tick already there is dropped and counted
/// (duplicate_ticks), so that t_s always increases. Ticks compare modulo
/// 2^32, within half the range.
void add_sample(Recording& rec, const RecordedSample& smp);

/// The board's listed values that are outside their row of this host's table
/// ("controller.law = 3 (above the maximum)"): kept in link.parameters,
/// listed in link.rejected_parameters, not used for the summary's figures.
[[nodiscard]] std::vector<std::string> rejected_parameters(const Recording& rec);

/// Missing ticks: the samples' tick gaps beyond the decimation.
[[nodiscard]] std::uint64_t missing_ticks(const Recording& rec);

/// summary.json of a recording (see above).
[[nodiscard]] nlohmann::ordered_json recording_summary_json(const Recording& rec, const RunResult& r,
                                                            const Summary& sm);

/// The keys summary_json() writes that only a simulation can know (removed
/// from a recording's summary).
[[nodiscard]] const std::vector<std::string>& simulation_only_summary_keys();

/// The result kind of a recording (link.json its marker).
[[nodiscard]] const ResultKind& record_result_kind();

/// Writes everything into out, the samples first, and commits it; a figure
/// gnuplot refused is in the outcome (output.hpp), the rest committed.
[[nodiscard]] WriteOutcome write_recording(ResultDirectory& out, const Recording& rec, bool plots, std::ostream* log);

}  // namespace ballwheel::sim
