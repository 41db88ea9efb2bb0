#include "ballwheel/firmware/control_loop.hpp"

#include <cmath>
#include <cstdlib>
#include <numbers>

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
    case FaultReason::kBallSensorRail: return "ball_sensor_rail";
    case FaultReason::kBallSensorJump: return "ball_sensor_jump";
    case FaultReason::kBallSensorFrozen: return "ball_sensor_frozen";
    case FaultReason::kEncoderJump: return "encoder_jump";
    case FaultReason::kTickSkipped: return "tick_skipped";
    case FaultReason::kTickOverrun: return "tick_overrun";
    case FaultReason::kSaturationTooLong: return "saturation_too_long";
    case FaultReason::kSensorTimeout: return "sensor_timeout";
    case FaultReason::kMainLoopStalled: return "main_loop_stalled";
    case FaultReason::kLinkTimeout: return "link_timeout";
    case FaultReason::kLinkCorrupt: return "link_corrupt";
    case FaultReason::kSupplyLow: return "supply_low";
  }
  return "unknown";
}

const char* to_string(ArmResult a) {
  switch (a) {
    case ArmResult::kNone: return "none";
    case ArmResult::kArmed: return "armed";
    case ArmResult::kRefusedFault: return "refused_fault";
    case ArmResult::kRefusedTheta1: return "refused_theta1";
    case ArmResult::kRefusedRate: return "refused_rate";
    case ArmResult::kRefusedSupplyLow: return "refused_supply_low";
    case ArmResult::kRefusedClock: return "refused_clock";
  }
  return "unknown";
}

const char* to_string(WheelOrigin o) {
  switch (o) {
    case WheelOrigin::kCounter: return "counter";
    case WheelOrigin::kZeroed: return "zeroed";
    case WheelOrigin::kReference: return "reference";
    case WheelOrigin::kIndex: return "index";
  }
  return "unknown";
}

namespace {

/// The velocity estimator's lag behind the true rate for a constant
/// acceleration [s]: half a period for the backward difference plus the
/// filter's DC group delay, sum over its sections of (b1 + 2 b2) / (b0 + b1 + b2)
/// - (a1 + 2 a2) / (1 + a1 + a2) samples (-z dH/dz / H at z = 1).
float estimator_ramp_lag_s(const control::LowPassDesign<float>& design) {
  control::ButterworthLowPass<float> filter{};
  float samples = 0.5F;
  if (filter.configure(design) == control::FilterError::kNone) {
    for (std::size_t i = 0; i < filter.section_count(); ++i) {
      const control::FilterSection<float>& s = filter.section(i);
      samples += (s.b1 + 2.0F * s.b2) / (s.b0 + s.b1 + s.b2) - (s.a1 + 2.0F * s.a2) / (1.0F + s.a1 + s.a2);
    }
  }
  return samples * design.sample_period_s;
}

/// Ball angle per ADC code [rad].
float ball_rad_per_code(const hal::BoardDescription& board) {
  return board.adc_volts_per_code() * board.ball_rad_per_adc_volt();
}

/// ceil(v) as an integer of type I, clamped to 0..max (also for NaN and
/// infinities): no float-to-integer conversion outside the type's range.
template <typename I>
I ceil_clamped(float v, I max) {
  const float c = std::ceil(v);
  if (!(c > 0.0F)) return I{0};
  if (!(c < static_cast<float>(max))) return max;
  return static_cast<I>(c);
}

}  // namespace

void derive_physical_limits(LoopConfig& cfg) {
  const hal::BoardDescription& board = cfg.board;
  const model::PlantParameters<float>& P = cfg.plant;
  const float T = board.tick_period_s;
  // N > 0 in (16) needs (r_w + r_b) theta1_dot^2 < g cos theta1 <= g.
  const float max_ball_rate_rad_s = std::sqrt(P.gravity_m_s2 / (P.wheel_radius_m + P.ball_radius_m));
  // +2 codes for quantization and noise; the sum stays below 0xFFFF.
  const std::uint16_t codes = ceil_clamped<std::uint16_t>(max_ball_rate_rad_s * T / ball_rad_per_code(board), 0xFFFDU);
  cfg.max_adc_step_codes = static_cast<std::uint16_t>(codes + 2U);
  // The motor's no-load speed at the amplifier's limit, u / K_m, + 25 %.
  const float no_load_rad_s = board.amplifier_limit_v / P.motor_constant_n_m_per_a;
  const float counts_per_rad =
      static_cast<float>(board.encoder_counts_per_rev) / (2.0F * std::numbers::pi_v<float>);
  cfg.max_encoder_step_counts = ceil_clamped<std::int32_t>(1.25F * no_load_rad_s * T * counts_per_rad, 0x7FFF'FF00);
  cfg.normal_force_lead_s = estimator_ramp_lag_s(cfg.velocity_filter);
}

PreparedConfig prepare(const LoopConfig& cfg) {
  PreparedConfig p{};
  p.config = cfg;
  // A bad filter design leaves a pass-through filter: the estimate is then the
  // raw backward difference, noisier but still finite.
  p.filter_error = p.velocity_filter.configure(cfg.velocity_filter);

  // Frozen ball sensor, check (a). While the code stays the same the ball
  // stays within one code q. If the wheel's acceleration A is about constant
  // over the window W (its fastest closed-loop mode has a 0.45 s period), so
  // is the ball's by (14), 7 R theta1'' = 5 g sin theta1 + 2 r_w theta2'', and
  // a constant acceleration keeps the ball within q for W only if it is at
  // most 8 q / W^2 (the least excursion of a parabola over W is a W^2 / 8).
  // So over W the wheel's rate may change by at most
  //   (7 R / 2 r_w) 8 q / W + (5 g W / 2 r_w)(|theta1| + q)   (+ a margin for the estimate).
  const model::PlantParameters<float>& P = cfg.plant;
  const float R = P.wheel_radius_m + P.ball_radius_m;
  const float q = ball_rad_per_code(cfg.board);
  const float window_s = static_cast<float>(cfg.frozen_window_ticks) * cfg.board.tick_period_s;
  p.frozen_bound_per_rad = 5.0F * P.gravity_m_s2 * window_s / (2.0F * P.wheel_radius_m);
  p.frozen_bound_0_rad_s = cfg.frozen_wheel_rate_margin_rad_s + p.frozen_bound_per_rad * q;
  if (window_s > 0.0F) p.frozen_bound_0_rad_s += 7.0F * R / (2.0F * P.wheel_radius_m) * 8.0F * q / window_s;
  return p;
}

ControlLoop::ControlLoop(hal::Peripherals& hw, const LoopConfig& cfg) : ControlLoop(hw, prepare(cfg)) {}

ControlLoop::ControlLoop(hal::Peripherals& hw, const PreparedConfig& prepared)
    : hw_(hw),
      cfg_(prepared.config),
      frozen_bound_0_rad_s_(prepared.frozen_bound_0_rad_s),
      frozen_bound_per_rad_(prepared.frozen_bound_per_rad) {
  ball_rate_.configure(prepared.velocity_filter, cfg_.velocity_filter.sample_period_s);
  wheel_rate_.configure(prepared.velocity_filter, cfg_.velocity_filter.sample_period_s);
  index_counts_ = counts_for_angle(cfg_.encoder_index_theta2_rad);
}

bool ControlLoop::reconfigure(const PreparedConfig& prepared) {
  if (telemetry_.mode == Mode::kBalancing) return false;
  const hal::BoardDescription old = cfg_.board;
  cfg_ = prepared.config;
  const hal::BoardDescription& now = cfg_.board;
  ball_rate_.replace_filter(prepared.velocity_filter, cfg_.velocity_filter.sample_period_s);
  wheel_rate_.replace_filter(prepared.velocity_filter, cfg_.velocity_filter.sample_period_s);
  frozen_bound_0_rad_s_ = prepared.frozen_bound_0_rad_s;
  frozen_bound_per_rad_ = prepared.frozen_bound_per_rad;
  index_counts_ = counts_for_angle(cfg_.encoder_index_theta2_rad);
  if (primed_) {
    // A new calibration: the last samples and the estimates in its terms, so
    // that the next difference compares like with like (a jump of the origin
    // between two samples would be a rate pulse that can pass through zero).
    const float theta1_now = last_exact_ ? last_theta1_ + old.ball_zero_offset_rad - now.ball_zero_offset_rad
                                         : now.ball_angle_rad(last_adc_);
    ball_rate_.shift_origin(last_theta1_ - theta1_now);
    if (!last_exact_) {
      // theta1 = sign (v - offset) / (gain_stage sensor_gain) - zero: its scale.
      const float old_scale = static_cast<float>(old.ball_sign) * old.ball_rad_per_adc_volt();
      const float new_scale = static_cast<float>(now.ball_sign) * now.ball_rad_per_adc_volt();
      ball_rate_.rescale(new_scale / old_scale);
      if (now.encoder_sign != old.encoder_sign) {
        const float counts_rad = static_cast<float>(wheel_counts_) * now.encoder_rad_per_count();
        wheel_rate_.shift_origin(static_cast<float>(old.encoder_sign - now.encoder_sign) * counts_rad);
        wheel_rate_.rescale(-1.0F);
      }
    }
    last_theta1_ = theta1_now;
  }
  return true;
}

std::int32_t ControlLoop::counts_for_angle(float theta2_rad) const {
  // The counter's units: theta2 = encoder_sign * counts * rad_per_count.
  const float counts = theta2_rad / cfg_.board.encoder_rad_per_count();
  if (!std::isfinite(counts) || std::fabs(counts) > 1.0e9F) return 0;
  return cfg_.board.encoder_sign * static_cast<std::int32_t>(std::lround(counts));
}

void ControlLoop::arm() { arm_requested_ = true; }

void ControlLoop::disarm() {
  arm_requested_ = false;
  if (telemetry_.mode == Mode::kBalancing) telemetry_.mode = Mode::kIdle;
}

bool ControlLoop::zero_wheel() {
  if (telemetry_.mode == Mode::kBalancing) return false;
  zero_requested_ = true;
  return true;
}

bool ControlLoop::set_wheel_reference(std::uint16_t count, float theta2_rad) {
  if (telemetry_.mode == Mode::kBalancing) return false;
  reference_count_ = count;
  reference_counts_ = counts_for_angle(theta2_rad);
  reference_requested_ = true;
  return true;
}

void ControlLoop::move_wheel_origin(std::uint16_t enc, std::uint16_t ref_count, std::int32_t ref_counts,
                                    bool exact, float exact_theta2, float& theta2) {
  // The reference reading is within half the counter (4 revolutions) of this
  // one: its signed 16-bit difference is the motion since.
  const auto since = static_cast<std::int16_t>(static_cast<std::uint16_t>(enc - ref_count));
  wheel_counts_ = static_cast<std::int32_t>(since) + ref_counts;
  const hal::BoardDescription& board = cfg_.board;
  float moved = static_cast<float>(board.encoder_sign * wheel_counts_) * board.encoder_rad_per_count();
  if (exact) {
    // The seam's angle is continuous in the counter's signed frame (hal/host):
    // the reference count sits at the edge `since` counts below this sample's.
    const float step = board.encoder_rad_per_count();
    const float k_now = static_cast<float>(board.encoder_sign) * exact_theta2 / step;
    const auto k_ref = static_cast<std::int32_t>(std::floor(k_now)) - static_cast<std::int32_t>(since);
    exact_wheel_origin_rad_ = static_cast<float>(board.encoder_sign * k_ref) * step -
                              static_cast<float>(board.encoder_sign * ref_counts) * step;
    moved = exact_theta2 - exact_wheel_origin_rad_;
  }
  // The rate estimator's previous sample moves with the origin.
  if (primed_) wheel_rate_.shift_origin(theta2 - moved);
  theta2 = moved;
}

void ControlLoop::reset_fault() {
  if (telemetry_.mode == Mode::kFault) {
    telemetry_.mode = Mode::kIdle;
    telemetry_.fault = FaultReason::kNone;
  }
}

void ControlLoop::report_fault(FaultReason reason) {
  if (reason != FaultReason::kNone) reported_fault_ = reason;
}

void ControlLoop::latch_fault(FaultReason reason) {
  if (telemetry_.mode != Mode::kFault) {
    telemetry_.mode = Mode::kFault;
    telemetry_.fault = reason;
  }
}

void ControlLoop::update_arming(float theta1, float theta1_dot) {
  arm_requested_ = false;
  Telemetry& t = telemetry_;
  if (t.mode == Mode::kFault) {
    t.arm = ArmResult::kRefusedFault;
  } else if (t.mode == Mode::kIdle) {
    // The board first: its supply and its clock. Then the measurement,
    // written so that a NaN is refused too.
    if (hw_.supply_low()) {
      t.arm = ArmResult::kRefusedSupplyLow;
    } else if (!hw_.clock_as_planned()) {
      t.arm = ArmResult::kRefusedClock;
    } else if (!(std::fabs(theta1) <= cfg_.arm_max_abs_theta1_rad)) {
      t.arm = ArmResult::kRefusedTheta1;
    } else if (!(std::fabs(theta1_dot) <= cfg_.arm_max_abs_theta1_dot_rad_s)) {
      t.arm = ArmResult::kRefusedRate;
    } else {
      t.mode = Mode::kBalancing;
      t.arm = ArmResult::kArmed;
      t.saturated_ticks = 0;
      // The frozen-sensor checks count while balancing: a ball held still
      // before the arm (a hand, a quiet sensor) is not a frozen reading.
      t.adc_unchanged_ticks = 0;
      reference_ticks_ = 0;  // the reference starts at this tick
    }
  }
}

bool ControlLoop::frozen_reading(float theta1, float theta2_dot) {
  // The reading the loop uses: a function of the ADC code (or, in the host's
  // quantization-free seam, the exact angle), compared bit for bit.
  std::uint32_t& n = telemetry_.adc_unchanged_ticks;
  if (!primed_ || !(theta1 == last_theta1_)) {
    n = 0;
    return false;
  }
  if (n < 0xFFFF'FFFFU) ++n;
  // (b) unchanged for too long while balancing (0: off).
  bool frozen = cfg_.max_frozen_ticks != 0U && n >= cfg_.max_frozen_ticks;
  // (a) the wheel's rate changed more than the ball's staying within one code allows.
  const std::uint32_t lead_in = cfg_.frozen_lead_in_ticks;
  const std::uint32_t window = cfg_.frozen_window_ticks;
  if (window != 0U) {
    if (n == lead_in) {
      frozen_reference_rate_ = theta2_dot;
    } else if (n > lead_in && (n - lead_in) % window == 0U) {
      const float bound = frozen_bound_0_rad_s_ + frozen_bound_per_rad_ * std::fabs(theta1);
      if (std::fabs(theta2_dot - frozen_reference_rate_) > bound) frozen = true;
      frozen_reference_rate_ = theta2_dot;
    }
  }
  return frozen;
}

FaultReason ControlLoop::check_sensors(std::uint16_t adc, std::int32_t encoder_step, bool frozen) const {
  const std::uint32_t code = adc;
  const std::uint32_t top = cfg_.board.adc_codes - 1U;
  const std::uint32_t margin = cfg_.adc_rail_margin_codes;
  if (code < margin || code + margin > top) return FaultReason::kBallSensorRail;
  // The first sample has no predecessor (primed_ is set after the checks).
  const int adc_step = primed_ ? std::abs(static_cast<int>(adc) - static_cast<int>(last_adc_)) : 0;
  if (adc_step > static_cast<int>(cfg_.max_adc_step_codes)) return FaultReason::kBallSensorJump;
  if (frozen) return FaultReason::kBallSensorFrozen;
  if (std::abs(encoder_step) > cfg_.max_encoder_step_counts) return FaultReason::kEncoderJump;
  return FaultReason::kNone;
}

FaultReason ControlLoop::check_state(const model::State<float>& x) const {
  for (const float v : x) {
    if (!std::isfinite(v)) return FaultReason::kNonFinite;
  }
  if (!std::isfinite(telemetry_.normal_force_check_n)) return FaultReason::kNonFinite;
  if (std::fabs(x[model::kTheta1]) > cfg_.max_abs_theta1_rad) return FaultReason::kTheta1OutOfRange;
  if (telemetry_.normal_force_check_n < cfg_.normal_force_margin_n) return FaultReason::kNormalForceLow;
  return FaultReason::kNone;
}

// The law on the reference's setpoint at the time since arming: the flat
// parametrisation of y_ref (control/flat_reference.hpp), about 40 flops and
// four sin/cos for a sinusoid. Balancing ticks only, from tick(), in its
// time budget (target.tick_cost measures the tracking kinds).
[[gnu::noinline]] control::LawOutput<float> ControlLoop::evaluate_tracking(const model::State<float>& x,
                                                                            float tick_period_s) {
  const float t_ref_s = static_cast<float>(reference_ticks_) * tick_period_s;
  if (reference_ticks_ < 0xFFFF'FFFFU) ++reference_ticks_;
  const control::Setpoint<float> setpoint =
      control::setpoint(cfg_.law.coefficients, control::flat_output(cfg_.reference, t_ref_s));
  telemetry_.ref_theta1_rad = setpoint.x[model::kTheta1];
  telemetry_.ref_theta2_rad = setpoint.x[model::kTheta2];
  return control::evaluate(cfg_.law, x, &setpoint);
}

void ControlLoop::tick() {
  const hal::BoardDescription& board = cfg_.board;
  Telemetry& t = telemetry_;

  // 0. Timing: the hardware's count of elapsed periods at the start of the
  // tick. Exactly one period since the previous tick's start is normal.
  const std::uint16_t period = hw_.tick_period_count();
  const auto elapsed = static_cast<std::uint16_t>(period - last_period_);
  last_period_ = period;
  const bool timing_ok = !primed_ || elapsed == 1U;
  t.skipped_periods = primed_ && elapsed > 1U ? static_cast<std::uint16_t>(elapsed - 1U) : std::uint16_t{0};

  // 1. Sample: the encoder count now, the ball's conversion (started by the
  // hardware before the period began) and whether it arrived in time, an
  // index capture, and whether the thread-mode loop ran since the last tick.
  const std::uint16_t enc = hw_.encoder_count();
  const std::uint16_t adc = hw_.ball_adc_code();
  const bool sample_fresh = hw_.ball_sample_fresh();
  std::uint16_t index_count = 0;
  const bool index_seen = hw_.encoder_index(index_count);
  if (hw_.main_loop_ran()) {
    t.main_loop_silent_ticks = 0;
  } else if (t.main_loop_silent_ticks < 0xFFFF'FFFFU) {
    ++t.main_loop_silent_ticks;
  }

  // 2. Angles. The 16-bit count is unwrapped by its signed difference: correct
  // while the wheel turns less than half the counter (32768 counts, 4 rev) per
  // tick. The first sample sets the origin at the counter's signed value.
  std::int32_t encoder_step = 0;
  if (!primed_) {
    wheel_counts_ = static_cast<std::int16_t>(enc);
  } else {
    encoder_step = static_cast<std::int16_t>(static_cast<std::uint16_t>(enc - last_encoder_));
    wheel_counts_ += encoder_step;
  }
  last_encoder_ = enc;
  float theta1 = board.ball_angle_rad(adc);  // sensor zero removed
  float theta2 = static_cast<float>(board.encoder_sign * wheel_counts_) *
                 board.encoder_rad_per_count();
  // Test seam (hal/host quantization-free runs only): exact angles replace the codes'.
  float exact_theta1 = 0.0F;
  float exact_theta2 = 0.0F;
  const bool exact = hw_.exact_angles(exact_theta1, exact_theta2);
  last_exact_ = exact;
  if (exact) {
    theta1 = exact_theta1 - board.ball_zero_offset_rad;
    theta2 = exact_theta2 - exact_wheel_origin_rad_;
  }
  // Wheel origin, never while balancing (a jump of theta2 is a step in xi1 of
  // (33)): an index capture, unless the origin was set explicitly since boot;
  // then a requested reference or zero, which win. zero_wheel() and
  // set_wheel_reference() never leave one pending while balancing.
  if (t.mode != Mode::kBalancing) {
    if (index_seen && (t.wheel_origin == WheelOrigin::kCounter || t.wheel_origin == WheelOrigin::kIndex)) {
      move_wheel_origin(enc, index_count, index_counts_, exact, exact_theta2, theta2);
      t.wheel_origin = WheelOrigin::kIndex;
    }
    if (reference_requested_) {
      move_wheel_origin(enc, reference_count_, reference_counts_, exact, exact_theta2, theta2);
      t.wheel_origin = WheelOrigin::kReference;
    }
    // Zero: this sample is theta2 = 0, and the rate estimator's previous
    // sample moves with it.
    if (zero_requested_) {
      if (primed_) wheel_rate_.shift_origin(theta2);
      wheel_counts_ = 0;
      if (exact) exact_wheel_origin_rad_ = exact_theta2;
      theta2 = 0.0F;
      t.wheel_origin = WheelOrigin::kZeroed;
    }
  }
  zero_requested_ = false;
  reference_requested_ = false;

  // 3. Rates.
  if (!primed_) {
    ball_rate_.reset(theta1);
    wheel_rate_.reset(theta2);
  }
  const float theta1_dot = ball_rate_.update(theta1);
  const float theta2_dot = wheel_rate_.update(theta2);
  const model::State<float> x{theta1, theta1_dot, theta2, theta2_dot};
  // The N check's rate: the estimate plus its lag times its own rate of
  // change, which cancels the lag for a constant acceleration.
  const float theta1_ddot = primed_ ? (theta1_dot - last_theta1_dot_) / board.tick_period_s : 0.0F;
  last_theta1_dot_ = theta1_dot;
  const float check_rate = theta1_dot + cfg_.normal_force_lead_s * theta1_ddot;

  t.tick += 1U;
  t.encoder_count = enc;
  t.adc_code = adc;
  t.theta1_rad = theta1;
  t.theta2_rad = theta2;
  t.theta1_dot_rad_s = theta1_dot;
  t.theta2_dot_rad_s = theta2_dot;
  {
    const model::PlantParameters<float>& P = cfg_.plant;
    const float gravity_n = P.ball_mass_kg * P.gravity_m_s2 * std::cos(theta1);
    const float centripetal = P.ball_mass_kg * (P.wheel_radius_m + P.ball_radius_m);
    t.normal_force_n = gravity_n - centripetal * theta1_dot * theta1_dot;  // (16)
    t.normal_force_check_n = gravity_n - centripetal * check_rate * check_rate;
  }
  t.law_v = 0.0F;
  t.law_flags = control::kLawOk;
  t.ref_theta1_rad = 0.0F;
  t.ref_theta2_rad = 0.0F;

  // 4. Arming: a pending request is decided on this tick's measurements.
  if (arm_requested_) update_arming(theta1, theta1_dot);
  const bool frozen = frozen_reading(theta1, theta2_dot);  // after arming: its count starts there

  // A fault reported from outside (the PIL link), in any mode.
  if (reported_fault_ != FaultReason::kNone) {
    latch_fault(reported_fault_);
    reported_fault_ = FaultReason::kNone;
  }

  // 5. Checks, then the law: only while balancing. The first failing check
  // latches its reason; the output below is then 0 V, amplifier off.
  float u_v = 0.0F;
  if (t.mode == Mode::kBalancing) {
    FaultReason reason = FaultReason::kNone;
    if (cfg_.supervise_tick_timing && !timing_ok) reason = FaultReason::kTickSkipped;
    if (reason == FaultReason::kNone && cfg_.max_main_loop_silence_ticks != 0U &&
        t.main_loop_silent_ticks > cfg_.max_main_loop_silence_ticks) {
      reason = FaultReason::kMainLoopStalled;
    }
    if (reason == FaultReason::kNone && hw_.supply_low()) reason = FaultReason::kSupplyLow;
    // A stale code says nothing about this tick: no check on it can be trusted.
    if (reason == FaultReason::kNone && !sample_fresh) reason = FaultReason::kSensorTimeout;
    if (reason == FaultReason::kNone) reason = check_sensors(adc, encoder_step, frozen);
    if (reason == FaultReason::kNone) reason = check_state(x);
    if (reason == FaultReason::kNone) {
      // Regulation to x = 0 (the paper's (42)) or the reference's setpoint.
      // The tracking path is out of line so that regulation costs what it
      // cost before references existed (target.tick_cost).
      const control::LawOutput<float> out = cfg_.reference.kind == control::ReferenceKind::kNone
                                                ? control::evaluate(cfg_.law, x)
                                                : evaluate_tracking(x, board.tick_period_s);
      t.law_flags = out.flags;
      t.law_v = out.unsaturated_v;
      t.saturated_ticks = (out.flags & control::kLawSaturated) != 0U ? t.saturated_ticks + 1U : 0U;
      if ((out.flags & control::kLawNonFinite) != 0U) {
        reason = FaultReason::kNonFinite;
      } else if ((out.flags & control::kLawOutsideDomain) != 0U) {
        reason = FaultReason::kLawOutsideDomain;
      } else if (t.saturated_ticks > cfg_.max_saturated_ticks) {
        reason = FaultReason::kSaturationTooLong;
      } else {
        u_v = out.voltage_v;
      }
    }
    if (reason != FaultReason::kNone) latch_fault(reason);
  } else {
    t.saturated_ticks = 0;
  }
  primed_ = true;
  last_adc_ = adc;
  last_theta1_ = theta1;

  // 6. Output: 0 V and the amplifier off unless balancing.
  const bool drive = t.mode == Mode::kBalancing;
  if (!drive) u_v = 0.0F;
  t.commanded_v = u_v;
  t.dac_code = board.dac_code_for_voltage(u_v);
  hw_.write_motor_dac(t.dac_code);
  hw_.set_amplifier_enabled(drive);

  // 7. Overrun: the next period began before this tick finished. Its output
  // is replaced by 0 V, amplifier off, at once.
  if (drive && cfg_.supervise_tick_timing && hw_.tick_period_count() != period) {
    latch_fault(FaultReason::kTickOverrun);
    t.commanded_v = 0.0F;
    t.dac_code = board.dac_code_for_voltage(0.0F);
    hw_.write_motor_dac(t.dac_code);
    hw_.set_amplifier_enabled(false);
  }
  hw_.tick_completed();
}

}  // namespace ballwheel::firmware
