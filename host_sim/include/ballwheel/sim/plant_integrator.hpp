#pragma once
// The integrator between ticks: SUNDIALS ARKODE's explicit Runge-Kutta stepper
// (ERKStep) with the Dormand-Prince 5(4) table, an N_Vector of the plant's
// states (the four of (18), and the rig's extra states when they are on) whose
// operations are compiled with the project (state_nvector.hpp), and a watch on
// one root function (the normal force (16)).
//
// Every instance owns its SUNContext, vector and integrator memory: no global
// state, so simulators may run on several threads at once (one per thread).
//
// Per tick the simulator calls restart() (ERKStepReset: the held voltage has
// just changed, so no step may reuse derivative information from before) and
// advance() (one ERKStepSetStopTime and one ERKStepEvolve in ARK_NORMAL mode):
// the integrator never steps across a tick. docs/simulator.md has the measured
// reasons for this choice.
//
// Host only. Errors (an integrator failure) are thrown as std::runtime_error.

#include <array>
#include <cstddef>
#include <string>

namespace ballwheel::sim {

/// The most states a system may have.
inline constexpr std::size_t kMaxOdeStates = 8;

/// A state; only the first OdeSystem::dimension() entries are used (the four
/// of (18) first).
using StateVector = std::array<double, kMaxOdeStates>;

/// What is integrated: x' = f(t, x), one root function, and an optional hook
/// after every accepted internal step.
class OdeSystem {
 public:
  /// The number of states, 4..kMaxOdeStates; fixed for the system's lifetime.
  [[nodiscard]] virtual std::size_t dimension() const = 0;
  /// dx[0..dimension()) from x[0..dimension()); the rest of dx is not read.
  virtual void derivative(double t_s, const StateVector& x, StateVector& dx) = 0;
  /// The root function; the integrator stops where it decreases through zero.
  virtual double root(double t_s, const StateVector& x) = 0;
  /// Called after every accepted internal step (for peaks between ticks).
  virtual void accepted_step(double /*t_s*/, const StateVector& /*x*/) {}

 protected:
  OdeSystem() = default;
  OdeSystem(const OdeSystem&) = default;
  OdeSystem& operator=(const OdeSystem&) = default;
  ~OdeSystem() = default;
};

struct IntegratorOptions {
  double relative_tolerance = 1e-8;
  double absolute_tolerance = 1e-10;  ///< on every state [rad, rad/s; A, J for the rig's states]
  long max_steps_per_advance = 100000;
};

struct IntegratorStats {
  long steps = 0;        ///< accepted internal steps
  long attempts = 0;     ///< step attempts (accepted + rejected)
  long rhs_evals = 0;    ///< evaluations of f
  long restarts = 0;     ///< ERKStepReset calls
  long root_evals = 0;   ///< evaluations of the root function
};

enum class AdvanceStatus { kReachedStopTime, kRoot };

class PlantIntegrator {
 public:
  PlantIntegrator(OdeSystem& system, double t0_s, const StateVector& x0,
                  const IntegratorOptions& options);
  ~PlantIntegrator();
  PlantIntegrator(const PlantIntegrator&) = delete;
  PlantIntegrator& operator=(const PlantIntegrator&) = delete;

  /// Restarts at (t, x): no step history survives (ERKStepReset).
  void restart(double t_s, const StateVector& x);

  /// Integrates to t_stop without passing it (ERKStepSetStopTime + one
  /// ERKStepEvolve). If OdeSystem::root() is positive at the start and <= 0 at
  /// t_stop, the crossing is located (Illinois, to 1e-14 s, each trial time
  /// integrated afresh from the start of the interval) and the integrator stops
  /// there: t_reached is the root's time and x the state at it. The root is
  /// looked at only where advance() stops (a sign change that reverts within
  /// one call is not seen; the simulator calls it once per 1 ms tick).
  AdvanceStatus advance(double t_stop_s, double& t_reached_s, StateVector& x);

  [[nodiscard]] IntegratorStats stats() const;
  [[nodiscard]] static const char* method_name() {
    return "ARKODE ERKStep, Dormand-Prince 5(4) (ARKODE_DORMAND_PRINCE_7_4_5)";
  }

  struct Impl;  ///< SUNDIALS handles (opaque C types); defined in the .cpp only

 private:
  void check(int flag, const char* call) const;
  void release();
  void evolve_to(double t_stop_s);  ///< one ERKStepSetStopTime + ERKStepEvolve

  Impl* impl_;
};

}  // namespace ballwheel::sim
