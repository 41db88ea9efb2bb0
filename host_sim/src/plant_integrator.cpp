#include "ballwheel/sim/plant_integrator.hpp"

#include <arkode/arkode_erkstep.h>
#include <sundials/sundials_context.h>

#include <stdexcept>

#include "state_nvector.hpp"

namespace ballwheel::sim {

struct PlantIntegrator::Impl {
  OdeSystem* system = nullptr;
  SUNContext context = nullptr;
  N_Vector y = nullptr;
  void* arkode = nullptr;
  long restarts = 0;
  std::string last_error;
};

namespace {

// The vectors are state_nvector.hpp's (four doubles, operations compiled here,
// not in Debian's -O0 libsundials): read and written without a library call.
StateVector to_state(N_Vector v) { return detail::state_data(v); }

void from_state(const StateVector& x, N_Vector v) { detail::state_data(v) = x; }

int rhs(double t, N_Vector y, N_Vector ydot, void* user) {
  auto* impl = static_cast<PlantIntegrator::Impl*>(user);
  impl->system->derivative(t, detail::state_data(y), detail::state_data(ydot));  // y and ydot never alias
  return 0;
}

int roots(double t, N_Vector y, double* g, void* user) {
  auto* impl = static_cast<PlantIntegrator::Impl*>(user);
  g[0] = impl->system->root(t, to_state(y));
  return 0;
}

int after_step(double t, N_Vector y, void* user) {
  auto* impl = static_cast<PlantIntegrator::Impl*>(user);
  impl->system->accepted_step(t, to_state(y));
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
  try {
    check(SUNContext_Create(nullptr, &impl_->context), "SUNContext_Create");
    impl_->y = detail::new_state_nvector(impl_->context);
    if (impl_->y == nullptr) throw std::runtime_error("new_state_nvector failed");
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
    check(ERKStepRootInit(impl_->arkode, 1, roots), "ERKStepRootInit");
    int direction = -1;  // only a decreasing crossing: N falling through zero
    check(ERKStepSetRootDirection(impl_->arkode, &direction), "ERKStepSetRootDirection");
    check(ERKStepSetNoInactiveRootWarn(impl_->arkode), "ERKStepSetNoInactiveRootWarn");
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
  std::string what = std::string(call) + " failed: " + ERKStepGetReturnFlagName(flag);
  if (!impl_->last_error.empty()) what += " (" + impl_->last_error + ")";
  throw std::runtime_error(what);
}

void PlantIntegrator::restart(double t_s, const StateVector& x) {
  from_state(x, impl_->y);
  check(ERKStepReset(impl_->arkode, t_s, impl_->y), "ERKStepReset");
  ++impl_->restarts;
}

AdvanceStatus PlantIntegrator::advance(double t_stop_s, double& t_reached_s, StateVector& x) {
  check(ERKStepSetStopTime(impl_->arkode, t_stop_s), "ERKStepSetStopTime");
  double t_ret = 0.0;
  const int flag = ERKStepEvolve(impl_->arkode, t_stop_s, impl_->y, &t_ret, ARK_NORMAL);
  check(flag, "ERKStepEvolve");
  t_reached_s = t_ret;
  x = to_state(impl_->y);
  return flag == ARK_ROOT_RETURN ? AdvanceStatus::kRoot : AdvanceStatus::kReachedStopTime;
}

IntegratorStats PlantIntegrator::stats() const {
  IntegratorStats s{};
  long evals = 0;
  ERKStepGetNumSteps(impl_->arkode, &s.steps);
  ERKStepGetNumStepAttempts(impl_->arkode, &s.attempts);
  ERKStepGetNumRhsEvals(impl_->arkode, &evals);
  ERKStepGetNumGEvals(impl_->arkode, &s.root_evals);
  s.rhs_evals = evals;
  s.restarts = impl_->restarts;
  return s;
}

}  // namespace ballwheel::sim
