#pragma once
// The simulator: the plant integrated between ticks, and at every tick one
// tick endpoint (tick_endpoint.hpp): the real firmware loop, local
// (Mode::kFirmware) or remote (processor in the loop), a row of the exact law
// (Mode::kIdeal), the exact law evaluated and held for the coming period
// (Mode::kSampled), or the open-loop profile's voltage held (Mode::kOpenLoop).
// One call, one run, no global state: runs on separate threads
// are independent (each owns its SUNDIALS context and integrator).
//
// The plant between the ticks, its right-hand side and what is read off its
// state, is plant_model.hpp's Plant (with the rig's effects); this file only
// runs it from tick to tick.
//
// Time line of a firmware-mode tick k at t_k = k T (+ jitter), T = 1 ms:
//   1. the simulated sensors latch the true x(t_k) (hal/host);
//   2. ControlLoop::tick() reads them and writes the DAC;
//   3. the row for t_k is recorded (true state, applied voltage, telemetry);
//   4. the plant is integrated from t_k to t_k+1 with that voltage held, after
//      a restart of the integrator (the input has just changed), with a stop
//      time at t_k+1 and root finding on the normal force N (16).
// A tap inside (t_k, t_k+1) splits step 4 at the tap; a tap within 1 ns of a
// tick is applied right after that tick's sample. When N reaches 0 the run
// ends there: the rolling model (14)-(15) no longer holds.
//
// Deterministic: the same scenario gives bit-identical rows.
//
// Host only. Throws std::runtime_error if the integrator fails.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/sim/plant_integrator.hpp"
#include "ballwheel/sim/plant_model.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/tick_endpoint.hpp"

namespace ballwheel::sim {

/// The row kinds of the trajectory.
enum class RowEvent : std::uint8_t {
  kTick = 0,        ///< a tick (the loop ran at t_s)
  kSeparation = 1,  ///< the last row: the instant N reached 0 (not a tick)
  kSkipped = 2,     ///< a timer period whose tick did not run (faults.skip_ticks_*): the
                    ///< loop's columns repeat its last tick, u_V is what the amplifier held
};

/// One row of trajectory.csv.
struct Row {
  std::uint32_t tick = 0;  ///< k
  RowEvent event = RowEvent::kTick;
  double t_s = 0.0;
  model::State<double> x{};   ///< true plant state [rad, rad/s, rad, rad/s]
  double u_v = 0.0;           ///< voltage asked of the amplifier from t_s to the next row [V] (its setpoint)
  double delivered_v = 0.0;   ///< voltage the amplifier delivered at t_s [V]: u_v unless its current limit
                              ///< acts (ArmatureState::delivered_v); 0 when off
  bool amplifier_on = false;  ///< false: open circuit, zero torque
  double normal_force_n = 0.0;  ///< true N of (16) [N]
  double current_a = 0.0;       ///< armature current delivered at t_s [A] ((u - K_m theta2_dot) / R_a
                                ///< of (17) unless the current limit or inductance is on); 0 when off
  double current_demand_a = 0.0;  ///< (u - K_m theta2_dot) / R_a: what the setpoint asks at t_s [A]
  bool current_limited = false;   ///< the amplifier's current limit acts at t_s
  double ball_noise_rad = 0.0;  ///< the noise drawn for this sample [rad]
  // What the loop measured, estimated and commanded (ideal mode: the exact law's values).
  float meas_theta1_rad = 0.0F;
  float meas_theta2_rad = 0.0F;
  float est_theta1_dot_rad_s = 0.0F;
  float est_theta2_dot_rad_s = 0.0F;
  float est_normal_force_n = 0.0F;
  double law_v = 0.0;         ///< the law's output before saturation [V], as it was computed:
                              ///< a float from the loop (firmware mode), a double (ideal, sampled)
  bool law_in_double = false; ///< law_v is the exact law's double (ideal, sampled modes)
  float commanded_v = 0.0F;   ///< after saturation and the mode
  std::uint16_t dac_code = 0;
  std::uint16_t encoder_count = 0;
  std::uint16_t adc_code = 0;
  std::uint8_t mode = 0;       ///< firmware::Mode
  std::uint8_t fault = 0;      ///< firmware::FaultReason
  std::uint8_t law_flags = 0;  ///< control::LawFlags
  // The reference (reference.*; zeros without one), from the scenario in
  // double at t_s (the loop arms at t = 0, so its clock is t_s too).
  control::Xi<double> ref_xi{};  ///< xi_ref of (33)-(36)
  double ref_theta1_rad = 0.0;   ///< x1_ref: the ball angle the reference asks for [rad]
  double ref_theta2_rad = 0.0;   ///< x3_ref: the wheel angle [rad]
  double ref_u_v = 0.0;          ///< u_ref: the nominal voltage [V]
  double err_theta2_rad = 0.0;   ///< the tracking error, true theta2 - x3_ref [rad]
  float loop_ref_theta2_rad = 0.0F;  ///< firmware mode: the loop's own x3_ref this tick (its float clock)
};

struct Separation {
  double time_s = 0.0;
  model::State<double> x{};
};

struct FaultEvent {
  firmware::FaultReason reason = firmware::FaultReason::kNone;
  double time_s = 0.0;
  std::uint32_t tick = 0;
};

/// The simulated watchdog expired (ticks did not complete for longer than its
/// period): the board reset, the amplifier went off, and the loop restarted in idle.
struct WatchdogReset {
  double time_s = 0.0;
  std::uint32_t tick = 0;
};

/// Where the loop ran (summary.json's "loop"; pil_run.hpp).
struct LoopLocation {
  std::string where = "host";  ///< host (SIL), pil (--port), qemu, in_process
  std::string port;            ///< the link's port (pil, qemu)
  std::string image;           ///< the image QEMU ran (qemu)
  std::string board_image;     ///< the image's name from its Hello (remote)
  std::string clock = "lockstep";  ///< remote: lockstep or real_time
  std::uint64_t ticks = 0;     ///< ticks run
  double wall_s = 0.0;         ///< wall time of the run [s]
  double wait_s = 0.0;         ///< remote: of which waiting for the board's answers [s]
  std::uint16_t late_frames = 0;      ///< remote, real-time clock: ticks the board ran without a new frame
  std::uint64_t board_timeouts = 0;   ///< remote: the board's own link time-outs
  std::uint64_t bytes_sent = 0;
  std::uint64_t bytes_received = 0;
  /// Remote: the board's cost figures from its answers [its core cycles; 0:
  /// not measured]: the tick interrupt's (mean, largest) and thread mode's
  /// frame work per exchange (mean, largest); PilStats.
  double board_tick_cycles_mean = 0.0;
  std::uint32_t board_tick_cycles_max = 0;
  double board_frame_cycles_mean = 0.0;
  std::uint32_t board_frame_cycles_max = 0;
  int qemu_icount_shift = -1;  ///< qemu: -icount shift=S (-1: none); then instructions = cycles / (0.168 * 2^S)
};

struct RunResult {
  Scenario scenario;
  LoopLocation loop{};
  double tick_period_s = 0.001;
  std::vector<Row> rows;
  std::optional<Separation> separation;  ///< the ball left the wheel (N = 0)
  std::optional<FaultEvent> fault;       ///< the loop latched a fault (firmware mode)
  std::optional<WatchdogReset> watchdog_reset;  ///< the board's watchdog reset it (firmware mode)
  /// Firmware mode: what became of the arm request made before the first tick
  /// (refused_*: the loop stayed idle, 0 V, and the ball was left to itself).
  firmware::ArmResult arm = firmware::ArmResult::kNone;
  std::uint32_t completed_ticks = 0;     ///< ticks that completed (watchdog refreshes, firmware mode)
  /// Ideal mode: the largest |(37)| at any accepted internal step (between
  /// rows); firmware mode: 0.
  double peak_abs_law_between_rows_v = 0.0;
  /// The work of friction and rolling resistance over the run [J] (0 when they are off).
  FrictionWork friction_work{};
  /// The plant's states (PlantLayout: which rig states were integrated).
  PlantLayout layout{};
  IntegratorStats integrator{};
};

/// The simulated timer period: the board's tick_period_s (a float, 1e-3F)
/// rounded to the nanosecond, so that 1 ms is exactly the double 0.001.
[[nodiscard]] double tick_period_s(const hal::BoardDescription& board);

/// The loop's configuration for a scenario: firmware::make_loop_config() of
/// the float conversion of its loop settings, as the board derives it from its
/// parameters (the controller's model, K, saturation, checks, the filter).
[[nodiscard]] firmware::LoopConfig loop_config(const Scenario& s);

/// The ideal and sampled modes' law, in double: the one the loop's settings
/// select (firmware::make_law_config), with the scenario's reference.
[[nodiscard]] control::LawConfig<double> ideal_law_config(const Scenario& s);
[[nodiscard]] control::ReferenceSpec<double> reference_spec(const Scenario& s);

/// A hand on the plant from outside (the virtual rig, rig/rig.hpp): called
/// after each tick's row, before the period that follows it is integrated.
/// It may change the plant's state (hold the ball, place it, tap it).
class PlantHand {
 public:
  PlantHand() = default;
  PlantHand(const PlantHand&) = delete;
  PlantHand& operator=(const PlantHand&) = delete;
  virtual ~PlantHand() = default;
  /// Returns whether it changed xs (the integrator then restarts from it).
  virtual bool after_row(const Row& row, const Plant& plant, StateVector& xs) = 0;
};

/// Runs a validated scenario.
[[nodiscard]] RunResult simulate(const Scenario& s);

/// Receives each row as it is made (on the calling thread).
using RowSink = std::function<void(const Row&)>;
/// The same run, each row handed to sink (if it is set) instead of kept:
/// rows stays empty, so memory does not grow with the duration (the batch
/// commands keep only the summary, SummaryBuilder). Bit-identical rows.
[[nodiscard]] RunResult simulate(const Scenario& s, const RowSink& sink);

/// The same run with the loop elsewhere (processor in the loop, pil.hpp):
/// remote != nullptr takes the local loop's place at every tick, on the same
/// simulated sensors, faults and plant (firmware mode only). nullptr: the
/// scenario's mode. Throws std::runtime_error when the remote loop fails.
[[nodiscard]] RunResult simulate(const Scenario& s, const RowSink& sink, RemoteLoop* remote);
/// The same, with a hand on the plant (nullptr: none, as above).
[[nodiscard]] RunResult simulate(const Scenario& s, const RowSink& sink, RemoteLoop* remote, PlantHand* hand);

}  // namespace ballwheel::sim
