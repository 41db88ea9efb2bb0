// Instantiates the model's templates for float (the board) and double (the
// simulator) with the target's flags (-Wdouble-promotion -fno-exceptions
// -fno-rtti -Werror), so a stray double in float code fails the build.
#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel/model/rig.hpp"

namespace ballwheel::model {

template <typename T>
State<T> exercise(const State<T>& x, T u) {
  const PlantParameters<T> P = table1<T>();
  const Coefficients<T> k = coefficients(P);
  State<T> a = state_derivative(k, x, u);
  const State<T> b = euler_lagrange_derivative(P, x, u);
  for (unsigned i = 0; i < 4; ++i) a[i] += b[i];
  a[0] += normal_force_n(P, x[0], x[1]) + input_field(k, x)[1] + drift(k, x)[1];
  // The rig's effects (rig.hpp).
  RigParameters<T> R{};
  R.wheel_coulomb_friction_n_m = T(0.01);
  const T n = normal_force_n(P, x[0], x[1]);
  const GeneralizedForces<T> Q = rolling_resistance_forces(P, R, n, x[1], x[3]);
  const T tau = motor_torque_from_current_n_m(P, u) - wheel_friction_torque_n_m(R, x[3]);
  const auto acc = euler_lagrange_accelerations(P, x[0], tau, Q);
  a[1] += acc[0] + ball_relative_spin_rad_s(P, x[1], x[3]) + wheel_alone_acceleration(P, tau);
  a[3] += acc[1] + armature_current_rate_a_s(P, T(5e-4), u, x[2], x[3]);
  return a;
}

template State<float> exercise<float>(const State<float>&, float);
template State<double> exercise<double>(const State<double>&, double);

}  // namespace ballwheel::model
