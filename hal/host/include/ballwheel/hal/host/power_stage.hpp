#pragma once
// The motor's power amplifier as the rig has it: a voltage-mode stage (the DAC's
// voltage times 16, clipped at the board's +-20 V rails: SimulatedPeripherals) that
// also limits its output current, as the paper's op-amp stage does ("set to operate
// at up to +-20 V and 2.75 A").
//
// While the current is inside the limit the stage applies its voltage setpoint u; at
// the limit it lowers (or raises) its output voltage so that the current does not pass
// +-I_max:
//  - armature without inductance (the reduced model (17)): i = clamp((u - e) / R_a, -I, I)
//    with e = K_m theta2_dot the back-EMF; the stage's terminal voltage is then R_a i + e;
//  - with inductance L_a: di/dt = (u - R_a i - e) / L_a while that keeps |i| < I_max; the
//    limiter bounds the rate to (I_max - i) / tau_c from above and (-I_max - i) / tau_c from
//    below (a current loop of response time tau_c = 20 us, fast against the 1 ms tick and the
//    armature's L_a / R_a), so i approaches the limit without passing it.
// "Demanded" is the current the setpoint would drive at the present speed without the limit,
// (u - e) / R_a (with L_a > 0: its steady state).
//
// Pure functions, host only (double), no heap, no exceptions.

#include <algorithm>

namespace ballwheel::hal::host {

/// Response time of the stage's current limiter [s] (with armature inductance).
inline constexpr double kCurrentLimiterResponse_s = 20e-6;

struct PowerStage {
  double current_limit_a = 0.0;  ///< I_max [A]; 0: no current limit (an ideal voltage source)
  [[nodiscard]] constexpr bool limits_current() const { return current_limit_a > 0.0; }
};

/// The armature current with the stage driving a resistive armature (L_a = 0).
struct ArmatureCurrent {
  double demanded_a = 0.0;   ///< (u - e) / R_a
  double delivered_a = 0.0;  ///< the demand, clamped to +-I_max
  bool limited = false;      ///< the clamp acts
};

[[nodiscard]] inline ArmatureCurrent resistive_armature_current(const PowerStage& stage, double setpoint_v,
                                                                double back_emf_v, double resistance_ohm) {
  ArmatureCurrent c{};
  c.demanded_a = (setpoint_v - back_emf_v) / resistance_ohm;
  c.delivered_a = c.demanded_a;
  if (stage.limits_current()) {
    c.delivered_a = std::clamp(c.demanded_a, -stage.current_limit_a, stage.current_limit_a);
    c.limited = c.delivered_a != c.demanded_a;
  }
  return c;
}

/// The current's rate [A/s] with an inductive armature (L_a > 0), and whether the limiter holds it.
struct CurrentRate {
  double rate_a_s = 0.0;
  bool limited = false;
};

[[nodiscard]] inline CurrentRate inductive_armature_current_rate(const PowerStage& stage, double setpoint_v,
                                                                 double back_emf_v, double current_a,
                                                                 double resistance_ohm, double inductance_h) {
  CurrentRate r{};
  r.rate_a_s = (setpoint_v - resistance_ohm * current_a - back_emf_v) / inductance_h;
  if (stage.limits_current()) {
    const double up = (stage.current_limit_a - current_a) / kCurrentLimiterResponse_s;
    const double down = (-stage.current_limit_a - current_a) / kCurrentLimiterResponse_s;
    const double held = std::clamp(r.rate_a_s, down, up);
    r.limited = held != r.rate_a_s;
    r.rate_a_s = held;
  }
  return r;
}

}  // namespace ballwheel::hal::host
