#include "ballwheel/sim/plant_model.hpp"

#include <algorithm>
#include <cmath>

namespace ballwheel::sim {

namespace {

PlantLayout make_layout(const PlantConfig& c) {
  PlantLayout l{};
  auto next = [&l] { return static_cast<int>(l.dimension++); };
  if (c.rig.has_inductance()) l.current = next();
  if (c.integrate_ball_filter && c.ball_sensor.filtered()) l.ball_filter = next();
  if (c.rig.has_wheel_friction()) l.wheel_work = next();
  if (c.ball_on_wheel && c.rig.has_rolling_resistance()) l.ball_work = next();
  return l;
}

std::size_t at(int index) { return static_cast<std::size_t>(index); }

}  // namespace

Plant::Plant(const PlantConfig& config, const control::LawConfig<double>* ideal_law,
             const control::ReferenceSpec<double>& reference)
    : config_(config), layout_(make_layout(config)), law_(ideal_law), reference_(reference) {
  paper_plant_ = !config_.rig.any() && config_.ball_on_wheel && !config_.power_stage.limits_current() &&
                 layout_.dimension == 4;
  sensor_linear_ = config_.ball_sensor.linear();
  ball_rail_rad_ = hal::host::SimulatedPeripherals::ball_rail_rad(hal::kBoard);
}

void Plant::set_drive(const hal::host::MotorDrive& drive, StateVector& xs) {
  drive_ = drive;
  if (layout_.current >= 0 && !drive.enabled) xs[at(layout_.current)] = 0.0;
}

void Plant::derivative(double t_s, const StateVector& x, StateVector& dx) {
  if (!paper_plant_) {
    rig_derivative(t_s, x, dx);
    return;
  }
  {
    const model::PlantParameters<double>& P = config_.parameters;
    // (14)-(15) with (17): the operations of the simulator before the rig's effects.
    double tau = 0.0;  // amplifier off: no current, no torque
    if (law_ != nullptr) {
      tau = model::motor_torque_n_m(P, ideal_law(t_s, mechanical(x)).voltage_v, x[model::kTheta2Dot]);
    } else if (drive_.enabled) {
      tau = model::motor_torque_n_m(P, drive_.voltage_v, x[model::kTheta2Dot]);
    }
    const auto acc = model::euler_lagrange_accelerations(P, x[model::kTheta1], tau);
    dx[0] = x[model::kTheta1Dot];
    dx[1] = acc[0];
    dx[2] = x[model::kTheta2Dot];
    dx[3] = acc[1];
  }
}

void Plant::rig_derivative(double t_s, const StateVector& x, StateVector& dx) const {
  const model::PlantParameters<double>& P = config_.parameters;
  const model::RigParameters<double>& R = config_.rig;
  const hal::host::MotorDrive d = drive_at(t_s, x);
  const double w1 = x[model::kTheta1Dot];
  const double w2 = x[model::kTheta2Dot];
  const double emf_v = P.motor_constant_n_m_per_a * w2;
  double current_a = 0.0;
  if (layout_.current >= 0) {
    current_a = x[at(layout_.current)];
    dx[at(layout_.current)] =
        d.enabled ? hal::host::inductive_armature_current_rate(config_.power_stage, d.voltage_v, emf_v, current_a,
                                                               P.armature_resistance_ohm, R.armature_inductance_h)
                        .rate_a_s
                  : 0.0;
  } else if (d.enabled) {
    current_a =
        hal::host::resistive_armature_current(config_.power_stage, d.voltage_v, emf_v, P.armature_resistance_ohm)
            .delivered_a;
  }
  const double friction_n_m = R.has_wheel_friction() ? model::wheel_friction_torque_n_m(R, w2) : 0.0;
  const double tau = model::motor_torque_from_current_n_m(P, current_a) - friction_n_m;
  if (config_.ball_on_wheel) {
    model::GeneralizedForces<double> Q{};
    if (R.has_rolling_resistance()) {
      Q = model::rolling_resistance_forces(P, R, model::normal_force_n(P, x[model::kTheta1], w1), w1, w2);
    }
    const auto acc = model::euler_lagrange_accelerations(P, x[model::kTheta1], tau, Q);
    dx[0] = w1;
    dx[1] = acc[0];
    dx[2] = w2;
    dx[3] = acc[1];
    if (layout_.ball_work >= 0) dx[at(layout_.ball_work)] = -(Q.theta1_n_m * w1 + Q.theta2_n_m * w2);
  } else {
    dx[0] = 0.0;
    dx[1] = 0.0;
    dx[2] = w2;
    dx[3] = model::wheel_alone_acceleration(P, tau);
  }
  if (layout_.wheel_work >= 0) dx[at(layout_.wheel_work)] = friction_n_m * w2;
  if (layout_.ball_filter >= 0) {
    const std::size_t f = at(layout_.ball_filter);
    dx[f] = config_.ball_sensor.filter_rate_per_s() * (ball_reading_rad(x) - x[f]);
  }
}

double Plant::root(double /*t_s*/, const StateVector& x) {
  if (!config_.ball_on_wheel) return 1.0;
  return model::normal_force_n(config_.parameters, x[model::kTheta1], x[model::kTheta1Dot]);
}

void Plant::accepted_step(double t_s, const StateVector& x) {
  if (law_ == nullptr) return;
  const control::LawOutput<double> out = ideal_law(t_s, mechanical(x));
  peak_abs_law_v_ = std::max(peak_abs_law_v_, std::fabs(out.unsaturated_v));
}

StateVector Plant::initial_state(const model::State<double>& x0) const {
  StateVector xs{};
  for (std::size_t i = 0; i < 4; ++i) xs[i] = x0[i];
  if (!config_.ball_on_wheel) {
    xs[model::kTheta1] = 0.0;
    xs[model::kTheta1Dot] = 0.0;
  }
  if (layout_.ball_filter >= 0) xs[at(layout_.ball_filter)] = ball_reading_rad(xs);
  return xs;
}

ArmatureState Plant::rig_armature(double t_s, const StateVector& xs) const {
  ArmatureState a{};
  const hal::host::MotorDrive d = drive_at(t_s, xs);
  if (!d.enabled) return a;
  const model::PlantParameters<double>& P = config_.parameters;
  const double emf_v = P.motor_constant_n_m_per_a * xs[model::kTheta2Dot];
  const hal::host::ArmatureCurrent c =
      hal::host::resistive_armature_current(config_.power_stage, d.voltage_v, emf_v, P.armature_resistance_ohm);
  a.demanded_a = c.demanded_a;
  if (layout_.current < 0) {
    a.delivered_a = c.delivered_a;
    a.limited = c.limited;
    a.delivered_v = c.limited ? P.armature_resistance_ohm * c.delivered_a + emf_v : d.voltage_v;
    return a;
  }
  a.delivered_a = xs[at(layout_.current)];
  const hal::host::CurrentRate rate = hal::host::inductive_armature_current_rate(
      config_.power_stage, d.voltage_v, emf_v, a.delivered_a, P.armature_resistance_ohm, config_.rig.armature_inductance_h);
  a.limited = rate.limited;
  a.delivered_v = rate.limited ? P.armature_resistance_ohm * a.delivered_a + emf_v +
                                     config_.rig.armature_inductance_h * rate.rate_a_s
                               : d.voltage_v;
  return a;
}

void Plant::add_to_ball_filter(StateVector& xs, double jump_rad) const {
  if (layout_.ball_filter >= 0) xs[at(layout_.ball_filter)] += jump_rad;
}

FrictionWork Plant::friction_work(const StateVector& xs) const {
  FrictionWork w{};
  if (layout_.wheel_work >= 0) w.wheel_j = xs[at(layout_.wheel_work)];
  if (layout_.ball_work >= 0) w.ball_j = xs[at(layout_.ball_work)];
  return w;
}

}  // namespace ballwheel::sim
