// Instantiates the law's templates for float (the board) and double (the
// simulator) with the target's flags (-Wdouble-promotion -fno-exceptions
// -fno-rtti -Werror), so a stray double in float code fails the build.
#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/control/pole_placement.hpp"
#include "ballwheel/control/velocity_estimator.hpp"

namespace ballwheel::control {

template <typename T>
T exercise(const State<T>& x, const Poles<T>& poles) {
  LawConfig<T> cfg{model::coefficients(model::table1<T>()), place_chain_of_integrators(poles).gains};
  const LawOutput<T> out = evaluate(cfg, x);
  VelocityEstimator<T> est;
  (void)est.configure(LowPassDesign<T>{});
  return out.voltage_v + est.update(x[0]);
}

template float exercise<float>(const State<float>&, const Poles<float>&);
template double exercise<double>(const State<double>&, const Poles<double>&);

}  // namespace ballwheel::control
