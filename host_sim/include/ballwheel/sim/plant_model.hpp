#pragma once
// The simulated plant between two ticks: the right-hand side the integrator
// (plant_integrator.hpp) steps, and what the simulator reads off its state.
//
// The state is (18), [theta1, theta1_dot, theta2, theta2_dot], followed by the
// rig's states that are on (PlantLayout):
//  - the armature current i [A], with armature inductance (model/rig.hpp);
//  - the ball sensor's anti-aliasing filter output y [rad] (hal/host/ball_sensor.hpp),
//    firmware mode only (the other modes have no sensors);
//  - the friction work on the wheel and on the ball [J] (quadratures, for summary.json).
//
// The input is held between ticks: the amplifier's drive (its voltage setpoint,
// enable and current limit, hal/host/power_stage.hpp), or in ideal mode the law
// (37), (42) evaluated on the exact state inside the right-hand side. With the
// amplifier off the armature is an open circuit: zero current, zero torque (with
// inductance the current stops at the switch-off: the flyback through the
// stage's diodes lasts L_a i / 20 V, 75 us at 0.5 mH and 3 A).
//
// With every rig effect off (the default) derivative() is the paper's plant
// (14)-(15) with (17), computed exactly as before the rig's effects existed:
// the same operations, bit-identical trajectories.
//
// Host only. No heap after construction; derivative() is a few dozen flops (plus
// one tanh per friction effect) and is called 8 times per 1 ms tick.

#include <cstddef>

#include "ballwheel/control/flat_reference.hpp"
#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/hal/host/ball_sensor.hpp"
#include "ballwheel/hal/host/power_stage.hpp"
#include "ballwheel/hal/host/simulated_peripherals.hpp"
#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel/model/rig.hpp"
#include "ballwheel/sim/plant_integrator.hpp"

namespace ballwheel::sim {

/// Where each state is; -1: not in this plant.
struct PlantLayout {
  std::size_t dimension = 4;
  int current = -1;      ///< armature current [A] (armature inductance on)
  int ball_filter = -1;  ///< anti-aliasing filter's output, as an angle [rad]
  int wheel_work = -1;   ///< work of the wheel's friction [J], >= 0
  int ball_work = -1;    ///< work of the ball's rolling resistance [J], >= 0
};

struct PlantConfig {
  model::PlantParameters<double> parameters = model::table1<double>();
  model::RigParameters<double> rig{};
  bool ball_on_wheel = true;              ///< false: the wheel alone (the ball removed)
  hal::host::PowerStage power_stage{};    ///< the amplifier's current limit
  hal::host::BallSensorModel ball_sensor{};
  bool integrate_ball_filter = false;     ///< the filter's state is integrated (firmware mode, filter on)
};

/// The armature at a state under the held drive.
struct ArmatureState {
  double demanded_a = 0.0;   ///< (u - K_m theta2_dot) / R_a: what the setpoint drives without a limit
  double delivered_a = 0.0;  ///< the current that flows
  bool limited = false;      ///< the stage's current limit acts
  /// The voltage the stage puts across the armature [V]: its setpoint u,
  /// unless the current limit holds it lower (R_a i + K_m theta2_dot, + L_a
  /// di/dt with inductance); 0 with the amplifier off.
  double delivered_v = 0.0;
};

struct FrictionWork {
  double wheel_j = 0.0;  ///< dissipated by the wheel's Coulomb and viscous friction
  double ball_j = 0.0;   ///< dissipated by the ball's rolling resistance
};

class Plant final : public OdeSystem {
 public:
  /// ideal_law: the law evaluated inside the right-hand side (ideal mode), or
  /// null; reference: what it tracks there (issue 13; the loop arms at t = 0).
  Plant(const PlantConfig& config, const control::LawConfig<double>* ideal_law,
        const control::ReferenceSpec<double>& reference = {});

  [[nodiscard]] std::size_t dimension() const override { return layout_.dimension; }
  void derivative(double t_s, const StateVector& x, StateVector& dx) override;
  /// N of (16) with the plant's parameters (+1 without the ball: never a root).
  double root(double t_s, const StateVector& x) override;
  void accepted_step(double t_s, const StateVector& x) override;

  [[nodiscard]] const PlantLayout& layout() const { return layout_; }
  /// Every rig effect off: the paper's plant.
  [[nodiscard]] bool paper_plant() const { return paper_plant_; }

  /// The drive held from now on; with armature inductance and the amplifier
  /// off, the current in xs drops to 0 (an open circuit).
  void set_drive(const hal::host::MotorDrive& drive, StateVector& xs);
  /// The plant's parameters from now on (mismatch.*).
  void set_parameters(const model::PlantParameters<double>& P) { config_.parameters = P; }

  /// The full state for (18)'s x0: no current, the filter settled at p(theta1(0)),
  /// no work done. Without the ball, theta1 and theta1_dot are 0.
  [[nodiscard]] StateVector initial_state(const model::State<double>& x0) const;
  /// (18) out of the full state.
  [[nodiscard]] static model::State<double> mechanical(const StateVector& xs) {
    return {xs[0], xs[1], xs[2], xs[3]};
  }
  /// ... at time t_s (ideal mode's law tracks the reference in time).
  [[nodiscard]] ArmatureState armature(double t_s, const StateVector& xs) const {
    if (!paper_plant_) return rig_armature(t_s, xs);
    // (17), as the simulator always computed i_A.
    ArmatureState a{};
    const hal::host::MotorDrive d = drive_at(t_s, xs);
    if (!d.enabled) return a;
    const model::PlantParameters<double>& P = config_.parameters;
    a.demanded_a = (d.voltage_v - P.motor_constant_n_m_per_a * xs[model::kTheta2Dot]) / P.armature_resistance_ohm;
    a.delivered_a = a.demanded_a;
    a.delivered_v = d.voltage_v;
    return a;
  }
  /// N of (16) [N] (0 without the ball), of the full state or of its (18).
  [[nodiscard]] double normal_force_n(const StateVector& xs) const { return normal_force_n(mechanical(xs)); }
  [[nodiscard]] double normal_force_n(const model::State<double>& x) const {
    if (!config_.ball_on_wheel) return 0.0;
    return model::normal_force_n(config_.parameters, x[model::kTheta1], x[model::kTheta1Dot]);
  }
  /// The ball sensor's reading p(theta1) [rad] (the top rail without the ball).
  [[nodiscard]] double ball_reading_rad(const StateVector& xs) const {
    if (!config_.ball_on_wheel) return ball_rail_rad_;
    return sensor_linear_ ? xs[model::kTheta1] : config_.ball_sensor.reading_rad(xs[model::kTheta1]);
  }
  /// The conditioning stage's output at the ADC, as an angle [rad]: the filter's
  /// state, or p(theta1) without the filter.
  [[nodiscard]] double ball_signal_rad(const StateVector& xs) const {
    if (layout_.ball_filter >= 0) return xs[static_cast<std::size_t>(layout_.ball_filter)];
    return ball_reading_rad(xs);
  }
  /// Adds to the filter's state (a glitch's spike); nothing without the filter.
  void add_to_ball_filter(StateVector& xs, double jump_rad) const;
  [[nodiscard]] FrictionWork friction_work(const StateVector& xs) const;
  /// Ideal mode: the largest |(37)| at any accepted internal step.
  [[nodiscard]] double peak_abs_law_v() const { return peak_abs_law_v_; }

 private:
  /// The held setpoint and whether the amplifier drives (ideal mode: the law's voltage, on).
  [[nodiscard]] hal::host::MotorDrive drive_at(double t_s, const StateVector& x) const {
    if (law_ == nullptr) return drive_;
    return hal::host::MotorDrive{ideal_law(t_s, mechanical(x)).voltage_v, true};
  }
  /// The ideal law at time t_s on x, tracking the reference when there is one.
  [[nodiscard]] control::LawOutput<double> ideal_law(double t_s, const model::State<double>& x) const {
    if (reference_.kind == control::ReferenceKind::kNone) return control::evaluate(*law_, x);
    const control::Setpoint<double> sp = control::setpoint(law_->coefficients, control::flat_output(reference_, t_s));
    return control::evaluate(*law_, x, &sp);
  }
  /// derivative() with any rig effect on (out of line: the paper's path stays small).
  void rig_derivative(double t_s, const StateVector& x, StateVector& dx) const;
  [[nodiscard]] ArmatureState rig_armature(double t_s, const StateVector& xs) const;

  PlantConfig config_;
  PlantLayout layout_;
  bool paper_plant_ = true;
  bool sensor_linear_ = true;
  double ball_rail_rad_ = 0.0;
  const control::LawConfig<double>* law_;
  control::ReferenceSpec<double> reference_;
  hal::host::MotorDrive drive_{};
  double peak_abs_law_v_ = 0.0;
};

}  // namespace ballwheel::sim
