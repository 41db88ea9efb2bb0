// The measured choice of integrator between ticks (docs/simulator.md).
//
// Workload: the paper's experiment (theta1(0) = -0.08 rad, theta2(0) = 0.08 rad,
// 10 s, 10 000 ticks) under a sampled law: at each 1 ms tick the law (37), (42)
// in double on the exactly sampled state, the voltage held until the next tick.
// No quantization, no float: the closed loop is then a smooth map of the
// integrator's error, so the deviation from a reference measures the
// integrator alone.
//
// Reference: ARKODE ERKStep with Verner's 8(5,6) table at rtol 1e-13,
// atol 1e-15, restarted at every tick. Counters: max_err_theta1_rad and
// max_err_theta2_rad over all ticks, rhs_evals per run.
//
// Run: build/<preset>/host_sim/ballwheel_sim_integrator_bench
#include <arkode/arkode_erkstep.h>
#include <benchmark/benchmark.h>
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel/sim/plant_integrator.hpp"
#include "ballwheel/sim/scenario.hpp"

namespace {

namespace model = ballwheel::model;
namespace control = ballwheel::control;

constexpr double kPeriod_s = 1e-3;
constexpr int kTicks = 10000;

struct Problem {
  model::PlantParameters<double> P = model::table1<double>();
  control::LawConfig<double> law{};
  double u_v = 0.0;
  long rhs_evals = 0;
  Problem() {
    const ballwheel::sim::Scenario s{};
    law.coefficients = model::coefficients(P);
    law.gains = s.feedback_gains();
    law.saturation_v = 20.0;
  }
  void derivative(const double* x, double* dx) {
    ++rhs_evals;
    const model::State<double> s{x[0], x[1], x[2], x[3]};
    const model::State<double> d = model::euler_lagrange_derivative(P, s, u_v);
    std::copy(d.begin(), d.end(), dx);
  }
};

int rhs(double /*t*/, N_Vector y, N_Vector ydot, void* user) {
  static_cast<Problem*>(user)->derivative(N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
  return 0;
}

void ok(int flag, const char* what) {
  if (flag < 0) throw std::runtime_error(what);
}

using StateVector = model::State<double>;
using Trajectory = std::vector<StateVector>;

StateVector initial() { return {-0.08, 0.0, 0.08, 0.0}; }

/// ARKODE ERKStep with a table; restart_each_tick false = stop time only (wrong).
Trajectory run_erk(Problem& pb, ARKODE_ERKTableID table, double rtol, double atol, bool restart) {
  SUNContext ctx = nullptr;
  ok(SUNContext_Create(nullptr, &ctx), "ctx");
  N_Vector y = N_VNew_Serial(4, ctx);
  StateVector x = initial();
  std::copy(x.begin(), x.end(), N_VGetArrayPointer(y));
  void* mem = ERKStepCreate(rhs, 0.0, y, ctx);
  ok(ERKStepSetUserData(mem, &pb), "user");
  ok(ERKStepSetTableNum(mem, table), "table");
  ok(ERKStepSStolerances(mem, rtol, atol), "tol");
  ok(ERKStepSetMaxNumSteps(mem, 100000), "max");
  Trajectory out;
  out.reserve(kTicks + 1);
  double t = 0.0;
  for (int k = 0; k <= kTicks; ++k) {
    const double* d = N_VGetArrayPointer(y);
    x = {d[0], d[1], d[2], d[3]};
    out.push_back(x);
    if (k == kTicks) break;
    pb.u_v = control::evaluate(pb.law, x).voltage_v;
    const double t_next = static_cast<double>(k + 1) * kPeriod_s;
    if (restart) ok(ERKStepReset(mem, t, y), "reset");
    ok(ERKStepSetStopTime(mem, t_next), "stop");
    ok(ERKStepEvolve(mem, t_next, y, &t, ARK_NORMAL), "evolve");
  }
  ERKStepFree(&mem);
  N_VDestroy(y);
  SUNContext_Free(&ctx);
  return out;
}

/// CVODE (Adams with fixed-point iteration, or BDF with dense Newton), CVodeReInit each tick.
Trajectory run_cvode(Problem& pb, int lmm, double rtol, double atol) {
  SUNContext ctx = nullptr;
  ok(SUNContext_Create(nullptr, &ctx), "ctx");
  N_Vector y = N_VNew_Serial(4, ctx);
  StateVector x = initial();
  std::copy(x.begin(), x.end(), N_VGetArrayPointer(y));
  void* mem = CVodeCreate(lmm, ctx);
  ok(CVodeInit(mem, rhs, 0.0, y), "init");
  ok(CVodeSetUserData(mem, &pb), "user");
  ok(CVodeSStolerances(mem, rtol, atol), "tol");
  ok(CVodeSetMaxNumSteps(mem, 100000), "max");
  SUNMatrix A = nullptr;
  SUNLinearSolver LS = nullptr;
  SUNNonlinearSolver NLS = nullptr;
  if (lmm == CV_BDF) {
    A = SUNDenseMatrix(4, 4, ctx);
    LS = SUNLinSol_Dense(y, A, ctx);
    ok(CVodeSetLinearSolver(mem, LS, A), "ls");
  } else {
    NLS = SUNNonlinSol_FixedPoint(y, 0, ctx);
    ok(CVodeSetNonlinearSolver(mem, NLS), "nls");
  }
  Trajectory out;
  out.reserve(kTicks + 1);
  double t = 0.0;
  for (int k = 0; k <= kTicks; ++k) {
    const double* d = N_VGetArrayPointer(y);
    x = {d[0], d[1], d[2], d[3]};
    out.push_back(x);
    if (k == kTicks) break;
    pb.u_v = control::evaluate(pb.law, x).voltage_v;
    const double t_next = static_cast<double>(k + 1) * kPeriod_s;
    ok(CVodeReInit(mem, t, y), "reinit");
    ok(CVodeSetStopTime(mem, t_next), "stop");
    ok(CVode(mem, t_next, y, &t, CV_NORMAL), "cvode");
  }
  CVodeFree(&mem);
  if (LS != nullptr) SUNLinSolFree(LS);
  if (A != nullptr) SUNMatDestroy(A);
  if (NLS != nullptr) SUNNonlinSolFree(NLS);
  N_VDestroy(y);
  SUNContext_Free(&ctx);
  return out;
}

/// The production path: ballwheel::sim::PlantIntegrator (restart + stop time + one evolve).
class SampledPlant final : public ballwheel::sim::OdeSystem {
 public:
  explicit SampledPlant(Problem& pb) : pb_(pb) {}
  [[nodiscard]] std::size_t dimension() const override { return 4; }
  void derivative(double, const ballwheel::sim::StateVector& x, ballwheel::sim::StateVector& dx) override {
    pb_.derivative(x.data(), dx.data());
  }
  double root(double, const ballwheel::sim::StateVector& x) override {
    return model::normal_force_n(pb_.P, x[0], x[1]);
  }

 private:
  Problem& pb_;
};

Trajectory run_plant_integrator(Problem& pb, double rtol, double atol) {
  SampledPlant plant(pb);
  StateVector x = initial();
  ballwheel::sim::StateVector xs{x[0], x[1], x[2], x[3]};
  ballwheel::sim::PlantIntegrator integ(plant, 0.0, xs, {rtol, atol, 100000});
  Trajectory out;
  out.reserve(kTicks + 1);
  for (int k = 0; k <= kTicks; ++k) {
    x = {xs[0], xs[1], xs[2], xs[3]};
    out.push_back(x);
    if (k == kTicks) break;
    pb.u_v = control::evaluate(pb.law, x).voltage_v;
    const double t = static_cast<double>(k) * kPeriod_s;
    integ.restart(t, xs);
    double reached = 0.0;
    (void)integ.advance(static_cast<double>(k + 1) * kPeriod_s, reached, xs);
  }
  return out;
}

const Trajectory& reference() {
  static const Trajectory ref = [] {
    Problem pb;
    return run_erk(pb, ARKODE_VERNER_8_5_6, 1e-13, 1e-15, true);
  }();
  return ref;
}

void report(benchmark::State& state, const Trajectory& tr, long rhs_evals) {
  const Trajectory& ref = reference();
  double e1 = 0.0;
  double e2 = 0.0;
  for (std::size_t i = 0; i < tr.size(); ++i) {
    e1 = std::max(e1, std::fabs(tr[i][0] - ref[i][0]));
    e2 = std::max(e2, std::fabs(tr[i][2] - ref[i][2]));
  }
  state.counters["max_err_theta1_rad"] = e1;
  state.counters["max_err_theta2_rad"] = e2;
  state.counters["rhs_evals"] = static_cast<double>(rhs_evals);
}

double tol(const benchmark::State& state) { return std::pow(10.0, -static_cast<double>(state.range(0))); }

/// Times run(problem, rtol, atol) for the benchmark's tolerance 10^-arg (atol
/// two decades below), then reports its error against the reference.
template <typename Run>
void measure(benchmark::State& state, Run run) {
  Trajectory tr;
  long evals = 0;
  for (auto _ : state) {
    Problem pb;
    tr = run(pb, tol(state), tol(state) * 1e-2);
    evals = pb.rhs_evals;
  }
  report(state, tr, evals);
}

void BM_PlantIntegrator_DP5_Restart(benchmark::State& state) {
  measure(state, [](Problem& pb, double rtol, double atol) {
    return run_plant_integrator(pb, rtol, atol);
  });
}
BENCHMARK(BM_PlantIntegrator_DP5_Restart)->Arg(6)->Arg(8)->Arg(10)->Unit(benchmark::kMillisecond);

void BM_ERK_DP5_StopTimeOnly_NoRestart(benchmark::State& state) {
  measure(state, [](Problem& pb, double rtol, double atol) {
    return run_erk(pb, ARKODE_DORMAND_PRINCE_7_4_5, rtol, atol, false);
  });
}
BENCHMARK(BM_ERK_DP5_StopTimeOnly_NoRestart)->Arg(8)->Unit(benchmark::kMillisecond);

void BM_CVODE_Adams_ReInit(benchmark::State& state) {
  measure(state, [](Problem& pb, double rtol, double atol) { return run_cvode(pb, CV_ADAMS, rtol, atol); });
}
BENCHMARK(BM_CVODE_Adams_ReInit)->Arg(6)->Arg(8)->Arg(10)->Unit(benchmark::kMillisecond);

void BM_CVODE_BDF_ReInit(benchmark::State& state) {
  measure(state, [](Problem& pb, double rtol, double atol) { return run_cvode(pb, CV_BDF, rtol, atol); });
}
BENCHMARK(BM_CVODE_BDF_ReInit)->Arg(8)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
