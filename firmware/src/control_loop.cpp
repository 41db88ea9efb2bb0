#include "ballwheel/firmware/control_loop.hpp"

#include <cmath>
#include <complex>

#include "ballwheel/control/pole_placement.hpp"
#include "ballwheel/model/plant.hpp"

namespace ballwheel::firmware {

const char* to_string(Mode m) {
  switch (m) {
    case Mode::kIdle: return "idle";
    case Mode::kBalancing: return "balancing";
    case Mode::kFault: return "fault";
  }
  return "unknown";
}

const char* to_string(FaultReason r) {
  switch (r) {
    case FaultReason::kNone: return "none";
    case FaultReason::kNormalForceLow: return "normal_force_low";
    case FaultReason::kTheta1OutOfRange: return "theta1_out_of_range";
    case FaultReason::kNonFinite: return "non_finite";
    case FaultReason::kLawOutsideDomain: return "law_outside_domain";
  }
  return "unknown";
}

LoopConfig default_loop_config() {
  LoopConfig cfg{};
  cfg.plant = model::table1<float>();
  cfg.law.coefficients = model::coefficients(cfg.plant);
  // The paper's poles {-1 +- 14j, -2 +- 2.5j} -> K = [2019.25 808.5 215.25 6].
  const control::Poles<float> poles{std::complex<float>(-1.0F, 14.0F),
                                    std::complex<float>(-1.0F, -14.0F),
                                    std::complex<float>(-2.0F, 2.5F),
                                    std::complex<float>(-2.0F, -2.5F)};
  cfg.law.gains = control::place_chain_of_integrators(poles).gains;
  cfg.law.saturation_v = cfg.board.amplifier_limit_v;
  cfg.velocity_filter.sample_period_s = cfg.board.tick_period_s;
  return cfg;
}

ControlLoop::ControlLoop(hal::Peripherals& hw, const LoopConfig& cfg) : hw_(hw), cfg_(cfg) {
  // A bad filter design leaves a pass-through filter: the estimate is then the
  // raw backward difference, noisier but still finite.
  (void)ball_rate_.configure(cfg_.velocity_filter);
  (void)wheel_rate_.configure(cfg_.velocity_filter);
}

void ControlLoop::arm() {
  if (telemetry_.mode == Mode::kIdle) telemetry_.mode = Mode::kBalancing;
}

void ControlLoop::disarm() {
  if (telemetry_.mode == Mode::kBalancing) telemetry_.mode = Mode::kIdle;
}

void ControlLoop::reset_fault() {
  if (telemetry_.mode == Mode::kFault) {
    telemetry_.mode = Mode::kIdle;
    telemetry_.fault = FaultReason::kNone;
  }
}

void ControlLoop::latch_fault(FaultReason reason) {
  if (telemetry_.mode != Mode::kFault) {
    telemetry_.mode = Mode::kFault;
    telemetry_.fault = reason;
  }
}

FaultReason ControlLoop::check(const model::State<float>& x) const {
  for (const float v : x) {
    if (!std::isfinite(v)) return FaultReason::kNonFinite;
  }
  if (std::fabs(x[model::kTheta1]) > cfg_.max_abs_theta1_rad) return FaultReason::kTheta1OutOfRange;
  if (telemetry_.normal_force_n < cfg_.normal_force_margin_n) return FaultReason::kNormalForceLow;
  return FaultReason::kNone;
}

void ControlLoop::tick() {
  const hal::BoardDescription& board = cfg_.board;

  // 1. Sample. The encoder first: its count is latched, the ADC converts now.
  const std::uint16_t enc = hw_.encoder_count();
  const std::uint16_t adc = hw_.ball_adc_code();

  // 2. Angles. The 16-bit count is unwrapped by its signed difference: correct
  // while the wheel turns less than half the counter (32768 counts, 4 rev) per
  // tick. The first sample sets the origin at the counter's signed value.
  if (!primed_) {
    wheel_counts_ = static_cast<std::int16_t>(enc);
  } else {
    wheel_counts_ += static_cast<std::int16_t>(static_cast<std::uint16_t>(enc - last_encoder_));
  }
  last_encoder_ = enc;
  float theta1 = board.ball_angle_rad(adc);  // sensor zero removed
  float theta2 = static_cast<float>(board.encoder_sign * wheel_counts_) *
                 board.encoder_rad_per_count();
  // Test seam (hal/host quantization-free runs only): exact angles replace the codes'.
  float exact_theta1 = 0.0F;
  float exact_theta2 = 0.0F;
  if (hw_.exact_angles(exact_theta1, exact_theta2)) {
    theta1 = exact_theta1 - board.ball_zero_offset_rad;
    theta2 = exact_theta2;
  }

  // 3. Rates.
  if (!primed_) {
    ball_rate_.reset(theta1);
    wheel_rate_.reset(theta2);
    primed_ = true;
  }
  const float theta1_dot = ball_rate_.update(theta1);
  const float theta2_dot = wheel_rate_.update(theta2);
  const model::State<float> x{theta1, theta1_dot, theta2, theta2_dot};

  Telemetry& t = telemetry_;
  t.tick += 1U;
  t.theta1_rad = theta1;
  t.theta2_rad = theta2;
  t.theta1_dot_rad_s = theta1_dot;
  t.theta2_dot_rad_s = theta2_dot;
  t.normal_force_n = model::normal_force_n(cfg_.plant, theta1, theta1_dot);
  t.law_v = 0.0F;
  t.law_flags = control::kLawOk;

  // 4. Checks, then 5. the law: only while balancing.
  float u_v = 0.0F;
  if (t.mode == Mode::kBalancing) {
    const FaultReason reason = check(x);
    if (reason != FaultReason::kNone) {
      latch_fault(reason);
    } else {
      const control::LawOutput<float> out = control::evaluate(cfg_.law, x);
      t.law_flags = out.flags;
      t.law_v = out.unsaturated_v;
      if ((out.flags & control::kLawNonFinite) != 0U) {
        latch_fault(FaultReason::kNonFinite);
      } else if ((out.flags & control::kLawOutsideDomain) != 0U) {
        latch_fault(FaultReason::kLawOutsideDomain);
      } else {
        u_v = out.voltage_v;
      }
    }
  }

  // 6. Output: 0 V and the amplifier off unless balancing.
  const bool drive = t.mode == Mode::kBalancing;
  if (!drive) u_v = 0.0F;
  t.commanded_v = u_v;
  t.dac_code = board.dac_code_for_voltage(u_v);
  hw_.write_motor_dac(t.dac_code);
  hw_.set_amplifier_enabled(drive);
}

}  // namespace ballwheel::firmware
