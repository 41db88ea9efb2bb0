// The control law alone, in float (the board's type) and double (the simulator's).
#include <benchmark/benchmark.h>

#include <array>
#include <cstddef>

#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/control/pole_placement.hpp"
#include "ballwheel/model/parameters.hpp"

namespace {

template <typename T>
ballwheel::control::LawConfig<T> paper_config() {
  using C = std::complex<T>;
  const ballwheel::control::Poles<T> poles{C(-1, 14), C(-1, -14), C(-2, T(2.5)), C(-2, T(-2.5))};
  return {ballwheel::model::coefficients(ballwheel::model::table1<T>()),
          ballwheel::control::place_chain_of_integrators(poles).gains};
}

template <typename T>
void BM_Law(benchmark::State& state) {
  const auto cfg = paper_config<T>();
  // A handful of states along the paper's experiment, cycled so the branch
  // predictor does not see one input only.
  const std::array<ballwheel::model::State<T>, 4> xs{{{T(-0.08), T(0), T(0.08), T(0)},
                                                       {T(0.02), T(0.3), T(-0.5), T(2)},
                                                       {T(0.7505), T(0), T(0), T(0)},
                                                       {T(-0.001), T(-0.01), T(0.2), T(-0.4)}}};
  std::size_t i = 0;
  for (auto _ : state) {
    auto out = ballwheel::control::evaluate(cfg, xs[i++ & 3U]);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_Law<float>)->Name("law/float");
BENCHMARK(BM_Law<double>)->Name("law/double");

}  // namespace
