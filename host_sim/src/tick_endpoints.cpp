// The tick endpoints (tick_endpoint.hpp): what each mode does at a tick.
#include <optional>
#include <stdexcept>

#include "ballwheel/hal/host/simulated_peripherals.hpp"
#include "ballwheel/sim/pil.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/tick_endpoint.hpp"

namespace ballwheel::sim {

namespace {

/// A tap closer than this to a tick is applied right after that tick's sample
/// (the same snap as simulator.cpp's for the fault schedule).
constexpr double kSnap_s = 1e-9;

/// Whether a fault scheduled at time_s (< 0: never) is on at the tick at t_s.
bool fault_on(double time_s, double t_s) { return time_s >= 0.0 && t_s >= time_s - kSnap_s; }

/// The sensor and actuator faults of the schedule that are on at t_s.
hal::host::InjectedFaults faults_at(const FaultSchedule& f, double t_s) {
  hal::host::InjectedFaults a{};
  if (fault_on(f.adc_rail_time_s, t_s)) a.adc_forced_code = static_cast<std::int32_t>(f.adc_rail_code);
  a.adc_stuck = fault_on(f.adc_stuck_time_s, t_s);
  a.adc_timeout = fault_on(f.adc_timeout_time_s, t_s);
  if (fault_on(f.ball_jump_time_s, t_s)) a.ball_offset_rad = f.ball_jump_rad;
  if (fault_on(f.noise_burst_time_s, t_s) &&
      t_s < f.noise_burst_time_s + f.noise_burst_duration_s - kSnap_s) {
    a.ball_noise_burst_std_rad = f.noise_burst_std_rad;
  }
  if (fault_on(f.encoder_jump_time_s, t_s)) a.encoder_jump_counts = f.encoder_jump_counts;
  if (fault_on(f.encoder_missed_time_s, t_s)) a.encoder_missed_counts = f.encoder_missed_counts;
  a.dac_stuck = fault_on(f.dac_stuck_time_s, t_s);
  if (fault_on(f.weak_amplifier_time_s, t_s)) a.amplifier_limit_v = f.weak_amplifier_limit_v;
  return a;
}

/// The law in double at time t on state x: tracking the scenario's reference
/// when it has one (its setpoint at t since the start, the loop arming at t = 0).
control::LawOutput<double> exact_law(const control::LawConfig<double>& law, const control::ReferenceSpec<double>& ref,
                                     double t_s, const model::State<double>& x) {
  if (ref.kind == control::ReferenceKind::kNone) return control::evaluate(law, x);
  const control::Setpoint<double> sp = control::setpoint(law.coefficients, control::flat_output(ref, t_s));
  return control::evaluate(law, x, &sp);
}

/// The loop's columns of a row from the exact state (the modes without sensors).
void exact_measurements(const model::State<double>& x, Row& row) {
  row.meas_theta1_rad = static_cast<float>(x[model::kTheta1]);
  row.meas_theta2_rad = static_cast<float>(x[model::kTheta2]);
  row.est_theta1_dot_rad_s = static_cast<float>(x[model::kTheta1Dot]);
  row.est_theta2_dot_rad_s = static_cast<float>(x[model::kTheta2Dot]);
  row.est_normal_force_n = static_cast<float>(row.normal_force_n);
}

// ------------------------------------------------------------------ open loop

/// No controller: the profile's setpoint at the tick, held for the period.
class OpenLoop final : public TickEndpoint {
 public:
  explicit OpenLoop(const Scenario& s) : profile_(s.open_loop), board_(loop_config(s).board) {}
  bool tick(const TickContext& c, Plant& plant, StateVector& xs, Row& row, RunResult& /*r*/) override {
    const hal::host::MotorDrive drive{profile_.voltage_at(c.t_s), profile_.enabled_at(c.t_s)};
    plant.set_drive(drive, xs);
    row.u_v = drive.enabled ? drive.voltage_v : 0.0;
    row.amplifier_on = drive.enabled;
    exact_measurements(c.x, row);
    row.commanded_v = static_cast<float>(row.u_v);
    row.dac_code = board_.dac_code_for_voltage(row.commanded_v);
    row.mode = static_cast<std::uint8_t>(firmware::Mode::kIdle);
    return true;
  }

 private:
  OpenLoopProfile profile_;
  hal::BoardDescription board_;
};

// ------------------------------------------------- the exact law: ideal, sampled

/// The law controller.law selects, in double on the exact state, tracking the
/// scenario's reference (reference.*) if it has one: inside the right-hand side
/// (ideal, the row shows its value at the tick) or evaluated at the tick and held (sampled).
class ExactLaw final : public TickEndpoint {
 public:
  ExactLaw(const Scenario& s, bool held)
      : law_(ideal_law_config(s)),
        reference_(reference_spec(s)),
        board_(loop_config(s).board), held_(held), ball_on_wheel_(s.ball_on_wheel) {}

  const control::LawConfig<double>* continuous_law() const override { return held_ ? nullptr : &law_; }

  bool tick(const TickContext& c, Plant& plant, StateVector& xs, Row& row, RunResult& /*r*/) override {
    // N again, unconditionally (cleared without the ball): GCC then computes its cos with the
    // law's sin in one sincos.
    const double n = model::normal_force_n(*c.plant_now, c.x[model::kTheta1], c.x[model::kTheta1Dot]);
    row.normal_force_n = ball_on_wheel_ ? n : 0.0;
    const control::LawOutput<double> out = exact_law(law_, reference_, c.t_s, c.x);
    if (held_) plant.set_drive(hal::host::MotorDrive{out.voltage_v, true}, xs);
    row.u_v = out.voltage_v;
    row.amplifier_on = true;
    exact_measurements(c.x, row);
    row.law_v = out.unsaturated_v;
    row.law_in_double = true;
    row.commanded_v = static_cast<float>(out.voltage_v);
    row.dac_code = board_.dac_code_for_voltage(static_cast<float>(out.voltage_v));
    row.mode = static_cast<std::uint8_t>(firmware::Mode::kBalancing);
    row.law_flags = out.flags;
    return held_;  // the held voltage changes here; the ideal law's input never jumps
  }

  void separation_row(Row& end) const override {
    if (held_) return;  // the held voltage of the last tick stays in the row
    const control::LawOutput<double> out = exact_law(law_, reference_, end.t_s, end.x);
    end.u_v = out.voltage_v;
    end.law_v = out.unsaturated_v;
    end.law_in_double = true;
    end.commanded_v = static_cast<float>(out.voltage_v);
  }

 private:
  control::LawConfig<double> law_;
  control::ReferenceSpec<double> reference_;
  hal::BoardDescription board_;
  bool held_;
  bool ball_on_wheel_;
};

// ------------------------------------------------------- the loop on sensors

/// Where a sensed run's loop runs: against the simulated peripherals, it
/// reads the latched sensors and writes the DAC and the amplifier's enable.
class LoopBackend {
 public:
  LoopBackend() = default;
  LoopBackend(const LoopBackend&) = delete;
  LoopBackend& operator=(const LoopBackend&) = delete;
  virtual ~LoopBackend() = default;
  /// Before the first tick: the wheel's reference (if the rig was zeroed) and arm.
  virtual void start(hal::host::SimulatedPeripherals& hw, const Scenario& s) = 0;
  /// The board reset (watchdog): a new loop in idle.
  virtual void reboot(hal::host::SimulatedPeripherals& hw) = 0;
  /// One tick on the latched sensors.
  virtual void tick(hal::host::SimulatedPeripherals& hw) = 0;
  /// The latest tick's telemetry.
  [[nodiscard]] virtual const firmware::Telemetry& telemetry() const = 0;
};

/// SIL: the firmware's ControlLoop itself, on the simulated peripherals.
class LocalLoop final : public LoopBackend {
 public:
  explicit LocalLoop(const Scenario& s) : cfg_(loop_config(s)) {}
  void start(hal::host::SimulatedPeripherals& hw, const Scenario& s) override {
    loop_.emplace(hw, cfg_);
    // The wheel's origin (sensors.wheel_origin): zeroed at theta2 = 0 before the
    // run, so the loop has the count there; the index comes through hal/host.
    if (s.sensors.wheel_origin == hal::host::WheelOrigin::kZeroed) {
      (void)loop_->set_wheel_reference(hw.encoder_count_at(0.0), 0.0F);
    }
    loop_->arm();
  }
  void reboot(hal::host::SimulatedPeripherals& hw) override { loop_.emplace(hw, cfg_); }
  void tick(hal::host::SimulatedPeripherals& /*hw*/) override { loop_->tick(); }
  const firmware::Telemetry& telemetry() const override { return loop_->telemetry(); }

 private:
  firmware::LoopConfig cfg_;
  std::optional<firmware::ControlLoop> loop_;  // optional: a watchdog reset boots a new one
};

/// Processor in the loop: the loop is the board's, behind a RemoteLoop. The
/// sensors it would read from the rig go out as a PilSensor, the DAC code and
/// the amplifier's enable it wrote come back and drive the simulated rig.
class RemoteBackend final : public LoopBackend {
 public:
  explicit RemoteBackend(RemoteLoop& remote) : remote_(remote) {}
  void start(hal::host::SimulatedPeripherals& hw, const Scenario& s) override {
    link::PilStart m{};
    m.flags = link::kPilArm;
    if (s.sensors.wheel_origin == hal::host::WheelOrigin::kZeroed) {
      m.flags = static_cast<std::uint8_t>(m.flags | link::kPilWheelReference);
      m.reference_count = hw.encoder_count_at(0.0);
      m.reference_theta2_rad = 0.0F;
    }
    remote_.start(m);
  }
  void reboot(hal::host::SimulatedPeripherals& /*hw*/) override {
    throw std::runtime_error("processor in the loop: the board's watchdog would reset it (not simulated over the link)");
  }
  void tick(hal::host::SimulatedPeripherals& hw) override {
    // What the loop's hal::Peripherals calls would return on the rig, in one frame.
    link::PilSensor in{};
    in.tick = tick_++;
    in.period_count = hw.tick_period_count();  // the loop's first read; kPilOverrun gives the second
    in.encoder_count = hw.encoder_count();
    in.adc_code = hw.ball_adc_code();
    std::uint8_t flags = 0;
    if (hw.ball_sample_fresh()) flags |= link::kPilSampleFresh;
    std::uint16_t index_count = 0;
    if (hw.encoder_index(index_count)) {
      flags |= link::kPilIndexEdge;
      in.index_count = index_count;
    }
    if (hw.main_loop_ran()) flags |= link::kPilMainLoopRan;
    if (hw.faults().overrun) flags |= link::kPilOverrun;
    in.flags = flags;
    const link::PilActuator out = remote_.exchange(in);
    hw.write_motor_dac(out.dac_code);
    hw.set_amplifier_enabled(out.amplifier_enabled);
    if ((out.flags & link::kPilTickCompleted) != 0U) hw.tick_completed();
    const link::Telemetry& w = out.telemetry;
    firmware::Telemetry& t = telemetry_;
    t.tick = w.tick;
    t.mode = static_cast<firmware::Mode>(w.mode);
    t.fault = static_cast<firmware::FaultReason>(w.fault);
    t.arm = static_cast<firmware::ArmResult>(w.arm);
    t.law_flags = w.law_flags;
    t.encoder_count = w.encoder_count;
    t.adc_code = w.adc_code;
    t.theta1_rad = w.theta1_rad;
    t.theta2_rad = w.theta2_rad;
    t.theta1_dot_rad_s = w.theta1_dot_rad_s;
    t.theta2_dot_rad_s = w.theta2_dot_rad_s;
    t.normal_force_n = w.normal_force_n;
    t.normal_force_check_n = w.normal_force_check_n;
    t.law_v = w.law_v;
    t.commanded_v = w.commanded_v;
    t.dac_code = w.dac_code;
    t.skipped_periods = w.skipped_periods;
  }
  const firmware::Telemetry& telemetry() const override { return telemetry_; }

 private:
  RemoteLoop& remote_;
  std::uint32_t tick_ = 0;
  firmware::Telemetry telemetry_{};
};

/// The loop on the simulated rig's sensors and actuator: the scenario's
/// faults, skipped ticks and overrun are the rig's; the loop is a LoopBackend.
class SensedLoop final : public TickEndpoint {
 public:
  SensedLoop(const Scenario& s, std::unique_ptr<LoopBackend> backend)
      : s_(s),
        hw_(hal::kBoard, s.sensors),  // the simulated rig is hal::kBoard's; the loop converts with its own calibration
        backend_(std::move(backend)),
        glitches_into_filter_(s.sensors.ball_sensor.filtered() && s.sensors.ball_sensor.glitches()) {
    backend_->start(hw_, s_);
  }

  bool sensed() const override { return true; }

  bool tick(const TickContext& c, Plant& plant, StateVector& xs, Row& row, RunResult& r) override {
    const double t_k = c.t_s;
    // Faults: the schedule's sensor and actuator faults, skipped ticks, an overrun.
    const hal::host::InjectedFaults now = faults_at(s_.faults, t_k);
    if (!(now == faults_)) {
      hw_.set_faults(now);
      faults_ = now;
    }
    if (!skip_done_ && fault_on(s_.faults.skip_ticks_time_s, t_k)) {
      skip_left_ = s_.faults.skip_ticks_count;
      skip_done_ = true;
    }
    if (hw_.watchdog_expired()) {  // the board reset in the previous period: it boots into idle
      hw_.reboot();
      backend_->reboot(hw_);
    }
    const bool skipped = skip_left_ > 0U;
    if (skipped) {
      --skip_left_;
      hw_.skip_tick();
      row.event = RowEvent::kSkipped;
      if (hw_.watchdog_expired()) {
        if (!r.watchdog_reset) r.watchdog_reset = WatchdogReset{t_k, c.k};
        skip_left_ = 0;  // the reset ends whatever stopped the ticks
      }
    } else {
      hw_.begin_tick(plant.ball_signal_rad(xs), c.x[model::kTheta2]);
      if (!overrun_done_ && fault_on(s_.faults.overrun_time_s, t_k)) {
        hal::host::InjectedFaults late = faults_;
        late.overrun = true;  // this tick only (the next begin_tick clears it)
        hw_.set_faults(late);
        overrun_done_ = true;
      }
      backend_->tick(hw_);
    }
    const firmware::Telemetry& tel = backend_->telemetry();
    if (!skipped) hw_.use_exact_command(tel.commanded_v);
    const hal::host::MotorDrive drive = hw_.motor_drive();
    plant.set_drive(drive, xs);
    row.u_v = drive.enabled ? drive.voltage_v : 0.0;
    row.amplifier_on = drive.enabled;
    row.ball_noise_rad = hw_.latched_ball_noise_rad();
    row.meas_theta1_rad = tel.theta1_rad;
    row.meas_theta2_rad = tel.theta2_rad;
    row.est_theta1_dot_rad_s = tel.theta1_dot_rad_s;
    row.est_theta2_dot_rad_s = tel.theta2_dot_rad_s;
    row.est_normal_force_n = tel.normal_force_n;
    row.law_v = tel.law_v;
    row.commanded_v = tel.commanded_v;
    row.dac_code = tel.dac_code;
    row.encoder_count = hw_.latched_encoder_count();
    row.adc_code = hw_.latched_adc_code();
    row.mode = static_cast<std::uint8_t>(tel.mode);
    row.fault = static_cast<std::uint8_t>(tel.fault);
    row.law_flags = tel.law_flags;
    row.loop_ref_theta2_rad = tel.ref_theta2_rad;
    if (tel.mode == firmware::Mode::kFault && !r.fault) r.fault = FaultEvent{tel.fault, t_k, c.k};
    if (c.k == 0) r.arm = tel.arm;
    return true;  // the held voltage changes here
  }

  void begin_period(Plant& plant, StateVector& xs, double period_s) override {
    if (!glitches_into_filter_) return;
    // The slip ring's dropouts of the coming period, as one jump of the filter's
    // state after the sample (ball_sensor.hpp); the drive was just written.
    plant.add_to_ball_filter(xs, hw_.filter_glitch_input_rad(plant.ball_reading_rad(xs), period_s));
  }

  void finish(RunResult& r) const override { r.completed_ticks = hw_.completed_ticks(); }

 private:
  const Scenario& s_;
  hal::host::SimulatedPeripherals hw_;
  std::unique_ptr<LoopBackend> backend_;
  bool glitches_into_filter_;
  hal::host::InjectedFaults faults_{};
  unsigned skip_left_ = 0;
  bool skip_done_ = false;
  bool overrun_done_ = false;
};

}  // namespace

std::unique_ptr<TickEndpoint> make_tick_endpoint(const Scenario& s, RemoteLoop* remote) {
  switch (s.mode) {
    case Mode::kIdeal: return std::make_unique<ExactLaw>(s, false);
    case Mode::kSampled: return std::make_unique<ExactLaw>(s, true);
    case Mode::kOpenLoop: return std::make_unique<OpenLoop>(s);
    case Mode::kFirmware: break;
  }
  if (remote != nullptr) {
    // What the link cannot carry (docs/pil.md): the exact-angle test seam, and
    // the watchdog reset that skipped ticks may cause.
    if (!s.sensors.quantize) throw ScenarioError("sensors.quantize", "processor in the loop needs quantized sensors (the link carries codes)");
    if (s.faults.skip_ticks_time_s >= 0.0) {
      throw ScenarioError("faults.skip_ticks_time_s", "not supported in processor in the loop (the board's watchdog reset is not simulated over the link)");
    }
    return std::make_unique<SensedLoop>(s, std::make_unique<RemoteBackend>(*remote));
  }
  return std::make_unique<SensedLoop>(s, std::make_unique<LocalLoop>(s));
}

}  // namespace ballwheel::sim
