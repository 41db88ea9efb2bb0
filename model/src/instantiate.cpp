// Instantiates the model's templates for float (the board) and double (the
// simulator) with the target's flags (-Wdouble-promotion -fno-exceptions
// -fno-rtti -Werror), so a stray double in float code fails the build.
#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"

namespace ballwheel::model {

template <typename T>
State<T> exercise(const State<T>& x, T u) {
  const PlantParameters<T> P = table1<T>();
  const Coefficients<T> k = coefficients(P);
  State<T> a = state_derivative(k, x, u);
  const State<T> b = euler_lagrange_derivative(P, x, u);
  for (unsigned i = 0; i < 4; ++i) a[i] += b[i];
  a[0] += normal_force_n(P, x[0], x[1]) + input_field(k, x)[1] + drift(k, x)[1];
  return a;
}

template State<float> exercise<float>(const State<float>&, float);
template State<double> exercise<double>(const State<double>&, double);

}  // namespace ballwheel::model
