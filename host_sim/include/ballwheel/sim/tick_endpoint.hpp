#pragma once
// What happens at a tick: the simulator (simulator.hpp) integrates the plant
// between the ticks and, at every tick t_k, hands the plant's state to one
// TickEndpoint, which decides the drive held until the next tick and fills
// the row's loop columns. The integration knows no mode; each mode is one
// endpoint:
//
//   local loop    firmware::ControlLoop on hal/host's SimulatedPeripherals
//                 (Mode::kFirmware: SIL)
//   remote loop   the same simulated sensors and faults, the loop elsewhere
//                 behind a RemoteLoop (processor in the loop: the board image
//                 under QEMU or on a board, docs/pil.md)
//   ideal law     the continuous law inside the plant's right-hand side (Mode::kIdeal)
//   sampled law   that law on the exact state at the tick, held (Mode::kSampled)
//   open loop     the scenario's voltage profile (Mode::kOpenLoop)
//
// Host only; single-threaded (one endpoint per run).

#include <cstdint>
#include <memory>

#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/sim/plant_model.hpp"
#include "ballwheel/sim/scenario.hpp"

namespace ballwheel::sim {

struct Row;
struct RunResult;
class RemoteLoop;  // pil.hpp

/// The plant at a tick, as the integration hands it to the endpoint.
struct TickContext {
  std::uint32_t k = 0;  ///< tick number
  double t_s = 0.0;     ///< t_k [s]
  model::State<double> x{};  ///< the mechanical state at t_k
  const model::PlantParameters<double>* plant_now = nullptr;  ///< the plant's parameters now (mismatch.*)
};

/// One tick's decision and its row. Implementations: make_tick_endpoint().
class TickEndpoint {
 public:
  TickEndpoint() = default;
  TickEndpoint(const TickEndpoint&) = delete;
  TickEndpoint& operator=(const TickEndpoint&) = delete;
  virtual ~TickEndpoint() = default;

  /// The law inside the plant's right-hand side (the ideal mode), or nullptr.
  /// Asked once, before the plant is made; it must outlive the run.
  [[nodiscard]] virtual const control::LawConfig<double>* continuous_law() const { return nullptr; }
  /// Whether the run has simulated sensors (the plant then integrates the ball
  /// sensor's filter state, and the tick instants take the timer's jitter).
  [[nodiscard]] virtual bool sensed() const { return false; }

  /// The tick at c.t_s: fills row's loop columns (row.tick, t_s, x and
  /// normal_force_n are set) and, if the drive changes, sets it on the plant.
  /// Returns whether it set the drive (the integrator then restarts).
  /// Throws std::runtime_error when the loop cannot be reached (remote).
  virtual bool tick(const TickContext& c, Plant& plant, StateVector& xs, Row& row, RunResult& r) = 0;
  /// After the tick's row, before the period [t_k, t_k + period_s] is
  /// integrated: a jump of the plant's state the sensors cause (the slip
  /// ring's dropouts into the conditioning filter). Default: nothing.
  virtual void begin_period(Plant& /*plant*/, StateVector& /*xs*/, double /*period_s*/) {}
  /// The separation row's loop columns at the instant N reached 0 (end.x is
  /// that instant's state). Default: the last tick's columns stay.
  virtual void separation_row(Row& /*end*/) const {}
  /// At the end of the run: what the endpoint counted (completed ticks).
  virtual void finish(RunResult& /*r*/) const {}
};

/// The endpoint of a scenario: its mode's, or with remote != nullptr
/// (firmware mode only) the remote loop's. remote must outlive the endpoint.
/// Throws ScenarioError for a scenario the remote loop cannot run (exact
/// sensors, skipped ticks: docs/pil.md).
[[nodiscard]] std::unique_ptr<TickEndpoint> make_tick_endpoint(const Scenario& s, RemoteLoop* remote);

}  // namespace ballwheel::sim
