#include "ballwheel/sim/plant_integrator.hpp"

#include <arkode/arkode_erkstep.h>
#include <sundials/sundials_context.h>

#include <cstdlib>
#include <stdexcept>

#include "state_nvector.hpp"

namespace ballwheel::sim {

struct PlantIntegrator::Impl {
  OdeSystem* system = nullptr;
  SUNContext context = nullptr;
  N_Vector y = nullptr;
  void* arkode = nullptr;
  long restarts = 0;
  long root_evals = 0;
  double t_s = 0.0;  ///< where the integrator is (its y holds the state there)
  std::string last_error;
};

namespace {

// The vectors are state_nvector.hpp's (the system's states, operations compiled
// here, not in Debian's -O0 libsundials): read and written without a library call.
static_assert(detail::kMaxStates == kMaxOdeStates);
StateVector to_state(N_Vector v) { return detail::state_data(v); }

void from_state(const StateVector& x, N_Vector v) { detail::state_data(v) = x; }

int rhs(double t, N_Vector y, N_Vector ydot, void* user) {
  auto* impl = static_cast<PlantIntegrator::Impl*>(user);
  impl->system->derivative(t, detail::state_data(y), detail::state_data(ydot));  // y and ydot never alias
  return 0;
}

int after_step(double t, N_Vector y, void* user) {
  auto* impl = static_cast<PlantIntegrator::Impl*>(user);
  impl->system->accepted_step(t, detail::state_data(y));
  return 0;
}

void capture_error(int /*code*/, const char* module, const char* function, char* msg, void* user) {
  auto* impl = static_cast<PlantIntegrator::Impl*>(user);
  impl->last_error = std::string(module) + "/" + function + ": " + msg;
}

}  // namespace

PlantIntegrator::PlantIntegrator(OdeSystem& system, double t0_s, const StateVector& x0,
                                 const IntegratorOptions& options)
    : impl_(new Impl) {
  impl_->system = &system;
  impl_->t_s = t0_s;
  try {
    check(SUNContext_Create(nullptr, &impl_->context), "SUNContext_Create");
    impl_->y = detail::new_state_nvector(impl_->context, system.dimension());
    if (impl_->y == nullptr) {
      throw std::runtime_error("new_state_nvector failed (" + std::to_string(system.dimension()) +
                               " states; 4.." + std::to_string(kMaxOdeStates) + " possible)");
    }
    from_state(x0, impl_->y);
    impl_->arkode = ERKStepCreate(rhs, t0_s, impl_->y, impl_->context);
    if (impl_->arkode == nullptr) throw std::runtime_error("ERKStepCreate failed");
    check(ERKStepSetErrHandlerFn(impl_->arkode, capture_error, impl_), "ERKStepSetErrHandlerFn");
    check(ERKStepSetUserData(impl_->arkode, impl_), "ERKStepSetUserData");
    check(ERKStepSetTableNum(impl_->arkode, ARKODE_DORMAND_PRINCE_7_4_5), "ERKStepSetTableNum");
    check(ERKStepSStolerances(impl_->arkode, options.relative_tolerance,
                              options.absolute_tolerance),
          "ERKStepSStolerances");
    check(ERKStepSetMaxNumSteps(impl_->arkode, options.max_steps_per_advance),
          "ERKStepSetMaxNumSteps");
    // No ERKStepRootInit: advance() watches the root function itself (below),
    // which spares ARKODE's per-step root checks (arkRootCheck1 at every reset,
    // arkRootCheck3 after every step: 6.6 % of a firmware-mode run at -O0). With
    // no root finding the interpolant is only ever evaluated where a step ends
    // (the stop time), where it returns that step's solution whatever its kind;
    // the cheapest is Lagrange of degree 0 (no f evaluation, one history
    // vector; Hermite evaluates f once more per tick). Measured bit-identical.
    check(ERKStepSetInterpolantType(impl_->arkode, ARK_INTERP_LAGRANGE), "ERKStepSetInterpolantType");
    check(ERKStepSetInterpolantDegree(impl_->arkode, 0), "ERKStepSetInterpolantDegree");
    check(ERKStepSetPostprocessStepFn(impl_->arkode, after_step), "ERKStepSetPostprocessStepFn");
  } catch (...) {
    release();
    throw;
  }
}

PlantIntegrator::~PlantIntegrator() { release(); }

void PlantIntegrator::release() {
  if (impl_ == nullptr) return;
  if (impl_->arkode != nullptr) ERKStepFree(&impl_->arkode);
  if (impl_->y != nullptr) N_VDestroy(impl_->y);
  if (impl_->context != nullptr) SUNContext_Free(&impl_->context);
  delete impl_;
  impl_ = nullptr;
}

void PlantIntegrator::check(int flag, const char* call) const {
  if (flag >= 0) return;
  // ERKStepGetReturnFlagName returns a string it malloc()ed: the caller frees it.
  char* name = ERKStepGetReturnFlagName(flag);
  std::string what = std::string(call) + " failed: " + (name != nullptr ? name : "unknown flag");
  std::free(name);
  if (!impl_->last_error.empty()) what += " (" + impl_->last_error + ")";
  throw std::runtime_error(what);
}

void PlantIntegrator::restart(double t_s, const StateVector& x) {
  from_state(x, impl_->y);
  check(ERKStepReset(impl_->arkode, t_s, impl_->y), "ERKStepReset");
  ++impl_->restarts;
  impl_->t_s = t_s;
}

void PlantIntegrator::evolve_to(double t_stop_s) {
  check(ERKStepSetStopTime(impl_->arkode, t_stop_s), "ERKStepSetStopTime");
  double t_ret = 0.0;
  check(ERKStepEvolve(impl_->arkode, t_stop_s, impl_->y, &t_ret, ARK_NORMAL), "ERKStepEvolve");
  impl_->t_s = t_ret;
}

AdvanceStatus PlantIntegrator::advance(double t_stop_s, double& t_reached_s, StateVector& x) {
  // The root function is looked at where the integration stops: at every tick
  // (and tap), as ARKODE's root finding would at the end of each step (one
  // 1 ms step per tick). A sign change is then located by re-integrating the
  // interval from its start to each trial time, so the time and state of the
  // root are the integrator's own, not an interpolant's.
  const double t0 = impl_->t_s;
  const StateVector x0 = to_state(impl_->y);
  const double g0 = impl_->system->root(t0, x0);
  evolve_to(t_stop_s);
  x = to_state(impl_->y);
  t_reached_s = impl_->t_s;
  const double g1 = impl_->system->root(t_reached_s, x);
  impl_->root_evals += 2;
  if (!(g0 > 0.0 && g1 <= 0.0)) return AdvanceStatus::kReachedStopTime;

  // Illinois (regula falsi that halves the stale end's value): g(lo) > 0 >= g(hi).
  double lo = t0;
  double g_lo = g0;
  double hi = t_reached_s;
  double g_hi = g1;
  StateVector x_hi = x;
  int side = 0;
  const double tolerance_s = 1e-14;
  for (int i = 0; i < 200 && hi - lo > tolerance_s; ++i) {
    const double w = hi - lo;
    double t = hi - g_hi * w / (g_hi - g_lo);
    if (!(t > lo + 1e-6 * w && t < hi - 1e-6 * w)) t = lo + 0.5 * w;
    restart(t0, x0);
    evolve_to(t);
    const StateVector xt = to_state(impl_->y);
    const double gt = impl_->system->root(t, xt);
    ++impl_->root_evals;
    if (gt <= 0.0) {
      hi = t;
      g_hi = gt;
      x_hi = xt;
      if (side == -1) g_lo *= 0.5;
      side = -1;
    } else {
      lo = t;
      g_lo = gt;
      if (side == +1) g_hi *= 0.5;
      side = +1;
    }
  }
  restart(hi, x_hi);  // the integrator stays at the root
  t_reached_s = hi;
  x = x_hi;
  return AdvanceStatus::kRoot;
}

IntegratorStats PlantIntegrator::stats() const {
  IntegratorStats s{};
  long evals = 0;
  ERKStepGetNumSteps(impl_->arkode, &s.steps);
  ERKStepGetNumStepAttempts(impl_->arkode, &s.attempts);
  ERKStepGetNumRhsEvals(impl_->arkode, &evals);
  s.root_evals = impl_->root_evals;
  s.rhs_evals = evals;
  s.restarts = impl_->restarts;
  return s;
}

}  // namespace ballwheel::sim
