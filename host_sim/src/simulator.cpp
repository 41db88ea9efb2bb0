#include "ballwheel/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "ballwheel/hal/host/seeded_noise.hpp"
#include "ballwheel/hal/host/simulated_peripherals.hpp"

namespace ballwheel::sim {

namespace {

/// A tap closer than this to a tick is applied right after that tick's sample.
constexpr double kSnap_s = 1e-9;
/// Stream tag that separates the jitter stream from the sensor-noise stream.
constexpr std::uint64_t kJitterStream = 0x6A17E5ULL;

/// The law in double at time t on state x: tracking the scenario's reference
/// when it has one (its setpoint at t since the start, the loop arming at t = 0).
control::LawOutput<double> exact_law(const control::LawConfig<double>& law, const control::ReferenceSpec<double>& ref,
                                     double t_s, const model::State<double>& x) {
  if (ref.kind == control::ReferenceKind::kNone) return control::evaluate(law, x);
  const control::Setpoint<double> sp = control::setpoint(law.coefficients, control::flat_output(ref, t_s));
  return control::evaluate(law, x, &sp);
}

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

/// The plant's configuration for a scenario.
PlantConfig plant_config(const Scenario& s) {
  PlantConfig c{};
  c.parameters = s.plant;
  c.rig = s.rig;
  c.ball_on_wheel = s.ball_on_wheel;
  c.power_stage = s.sensors.power_stage;
  c.ball_sensor = s.sensors.ball_sensor;
  c.integrate_ball_filter = s.mode == Mode::kFirmware;  // the other modes have no sensors
  return c;
}

void record_armature(const Plant& plant, const StateVector& xs, Row& row) {
  if (!row.amplifier_on) return;  // open circuit: no current
  const ArmatureState a = plant.armature(row.t_s, xs);
  row.current_a = a.delivered_a;
  row.current_demand_a = a.demanded_a;
  row.current_limited = a.limited;
}

}  // namespace

double tick_period_s(const hal::BoardDescription& board) {
  return std::round(static_cast<double>(board.tick_period_s) * 1e9) / 1e9;
}

firmware::LoopConfig loop_config(const Scenario& s) {
  // As the board derives it from its parameters (firmware/parameters.hpp),
  // from the float conversion of the scenario's values; the loop is
  // calibrated to the simulated rig's index (sensors.encoder_index_rad).
  firmware::LoopSettings<double> settings = s.loop;
  settings.encoder_index_theta2_rad = s.sensors.encoder_index_rad;
  return firmware::make_loop_config(firmware::settings_cast<float>(settings));
}

control::LawConfig<double> ideal_law_config(const Scenario& s) {
  // The law the loop's settings select, in double (firmware's make_law_config).
  return firmware::make_law_config(s.loop);
}

control::ReferenceSpec<double> reference_spec(const Scenario& s) { return firmware::make_reference_spec(s.loop); }

namespace {

/// The row's reference columns.
void set_reference(Row& row, const control::Coefficients<double>& k, const control::ReferenceSpec<double>& ref) {
  if (ref.kind == control::ReferenceKind::kNone) return;
  const control::Setpoint<double> sp = control::setpoint(k, control::flat_output(ref, row.t_s));
  row.ref_xi = sp.xi;
  row.ref_theta1_rad = sp.x[model::kTheta1];
  row.ref_theta2_rad = sp.x[model::kTheta2];
  row.ref_u_v = sp.u_v;
  row.err_theta2_rad = row.x[model::kTheta2] - sp.x[model::kTheta2];
}

}  // namespace

RunResult simulate(const Scenario& s) { return simulate(s, RowSink{}); }

RunResult simulate(const Scenario& s, const RowSink& sink) {
  RunResult r;
  r.scenario = s;
  Row last_row{};  // the latest row (a separation row repeats its loop columns)
  const auto emit = [&](const Row& row) {
    last_row = row;
    if (sink) {
      sink(row);
    } else {
      r.rows.push_back(row);
    }
  };
  const firmware::LoopConfig cfg = loop_config(s);
  const hal::BoardDescription& board = cfg.board;
  const double T = tick_period_s(board);
  r.tick_period_s = T;
  const auto last_tick = static_cast<std::uint32_t>(std::llround(s.duration_s / T));
  if (!sink) r.rows.reserve(static_cast<std::size_t>(last_tick) + 2U);

  const bool ideal = s.mode == Mode::kIdeal;
  const bool sampled = s.mode == Mode::kSampled;  // the same law, held from tick to tick
  const bool open_loop = s.mode == Mode::kOpenLoop;
  const control::LawConfig<double> law = ideal_law_config(s);
  const control::ReferenceSpec<double> reference = reference_spec(s);
  Plant plant(plant_config(s), ideal ? &law : nullptr, reference);
  r.layout = plant.layout();
  StateVector xs = plant.initial_state(s.initial);  // (18), then the rig's states
  model::State<double> x = Plant::mechanical(xs);
  PlantIntegrator integrator(plant, 0.0, xs,
                             IntegratorOptions{s.relative_tolerance, s.absolute_tolerance, 100000});
  const bool glitches_into_filter = s.mode == Mode::kFirmware && s.sensors.ball_sensor.filtered() &&
                                    s.sensors.ball_sensor.glitches();

  // The simulated rig is hal::kBoard's; the loop converts with its own
  // calibration (cfg.board: the controller.ball_* and *_sign keys).
  hal::host::SimulatedPeripherals hw(hal::kBoard, s.sensors);
  std::optional<firmware::ControlLoop> loop;  // optional: a watchdog reset boots a new one
  loop.emplace(hw, cfg);
  // The wheel's origin (sensors.wheel_origin): zeroed at theta2 = 0 before the
  // run, so the loop has the count there; the index comes through hal/host.
  if (s.sensors.wheel_origin == hal::host::WheelOrigin::kZeroed) {
    (void)loop->set_wheel_reference(hw.encoder_count_at(0.0), 0.0F);
  }
  loop->arm();
  hal::host::SeededNoise jitter(hal::host::splitmix64(s.sensors.seed ^ kJitterStream));

  std::size_t next_tap = 0;
  double t_k = 0.0;
  bool restart = false;  // the constructor initialised the integrator at t = 0
  double t_now = 0.0;    // where the integrator is
  model::PlantParameters<double> plant_now = s.plant;  // mismatch.* changes it
  bool mismatch_applied = !s.mismatch.any();
  hal::host::InjectedFaults faults{};
  unsigned skip_left = 0;
  bool skip_done = false;
  bool overrun_done = false;

  for (std::uint32_t k = 0;; ++k) {
    if (!mismatch_applied && t_k >= s.mismatch.time_s - kSnap_s) {
      plant_now = s.mismatch.apply(s.plant);
      plant.set_parameters(plant_now);
      mismatch_applied = true;
      restart = true;
    }
    Row row{};
    row.tick = k;
    row.t_s = t_k;
    row.x = x;
    if (open_loop) {
      row.normal_force_n = plant.normal_force_n(x);
      // No controller: the profile's setpoint at the tick, held for the period.
      const hal::host::MotorDrive drive{s.open_loop.voltage_at(t_k), s.open_loop.enabled_at(t_k)};
      plant.set_drive(drive, xs);
      restart = true;
      row.u_v = drive.enabled ? drive.voltage_v : 0.0;
      row.amplifier_on = drive.enabled;
      row.meas_theta1_rad = static_cast<float>(x[model::kTheta1]);
      row.meas_theta2_rad = static_cast<float>(x[model::kTheta2]);
      row.est_theta1_dot_rad_s = static_cast<float>(x[model::kTheta1Dot]);
      row.est_theta2_dot_rad_s = static_cast<float>(x[model::kTheta2Dot]);
      row.est_normal_force_n = static_cast<float>(row.normal_force_n);
      row.commanded_v = static_cast<float>(row.u_v);
      row.dac_code = board.dac_code_for_voltage(row.commanded_v);
      row.mode = static_cast<std::uint8_t>(firmware::Mode::kIdle);
    } else if (ideal || sampled) {
      // N again, unconditionally (cleared without the ball): GCC then computes its cos with the
      // law's sin in one sincos.
      const double n = model::normal_force_n(plant_now, x[model::kTheta1], x[model::kTheta1Dot]);
      row.normal_force_n = s.ball_on_wheel ? n : 0.0;
      const control::LawOutput<double> out = exact_law(law, reference, t_k, x);
      if (sampled) {
        plant.set_drive(hal::host::MotorDrive{out.voltage_v, true}, xs);
        restart = true;  // the held voltage changes here
      }
      row.u_v = out.voltage_v;
      row.amplifier_on = true;
      row.meas_theta1_rad = static_cast<float>(x[model::kTheta1]);
      row.meas_theta2_rad = static_cast<float>(x[model::kTheta2]);
      row.est_theta1_dot_rad_s = static_cast<float>(x[model::kTheta1Dot]);
      row.est_theta2_dot_rad_s = static_cast<float>(x[model::kTheta2Dot]);
      row.est_normal_force_n = static_cast<float>(row.normal_force_n);
      row.law_v = static_cast<float>(out.unsaturated_v);
      row.commanded_v = static_cast<float>(out.voltage_v);
      row.dac_code = board.dac_code_for_voltage(static_cast<float>(out.voltage_v));
      row.mode = static_cast<std::uint8_t>(firmware::Mode::kBalancing);
      row.law_flags = out.flags;
    } else {
      row.normal_force_n = plant.normal_force_n(x);
      // Faults: the schedule's sensor and actuator faults, skipped ticks, an overrun.
      const hal::host::InjectedFaults now = faults_at(s.faults, t_k);
      if (!(now == faults)) {
        hw.set_faults(now);
        faults = now;
      }
      if (!skip_done && fault_on(s.faults.skip_ticks_time_s, t_k)) {
        skip_left = s.faults.skip_ticks_count;
        skip_done = true;
      }
      if (hw.watchdog_expired()) {  // the board reset in the previous period: it boots into idle
        hw.reboot();
        loop.emplace(hw, cfg);
      }
      const bool skipped = skip_left > 0U;
      if (skipped) {
        --skip_left;
        hw.skip_tick();
        row.event = RowEvent::kSkipped;
        if (hw.watchdog_expired()) {
          if (!r.watchdog_reset) r.watchdog_reset = WatchdogReset{t_k, k};
          skip_left = 0;  // the reset ends whatever stopped the ticks
        }
      } else {
        hw.begin_tick(plant.ball_signal_rad(xs), x[model::kTheta2]);
        if (!overrun_done && fault_on(s.faults.overrun_time_s, t_k)) {
          hal::host::InjectedFaults late = faults;
          late.overrun = true;  // this tick only (the next begin_tick clears it)
          hw.set_faults(late);
          overrun_done = true;
        }
        loop->tick();
      }
      const firmware::Telemetry& tel = loop->telemetry();
      if (!skipped) hw.use_exact_command(tel.commanded_v);
      const hal::host::MotorDrive drive = hw.motor_drive();
      plant.set_drive(drive, xs);
      row.u_v = drive.enabled ? drive.voltage_v : 0.0;
      row.amplifier_on = drive.enabled;
      row.ball_noise_rad = hw.latched_ball_noise_rad();
      row.meas_theta1_rad = tel.theta1_rad;
      row.meas_theta2_rad = tel.theta2_rad;
      row.est_theta1_dot_rad_s = tel.theta1_dot_rad_s;
      row.est_theta2_dot_rad_s = tel.theta2_dot_rad_s;
      row.est_normal_force_n = tel.normal_force_n;
      row.law_v = tel.law_v;
      row.commanded_v = tel.commanded_v;
      row.dac_code = tel.dac_code;
      row.encoder_count = hw.latched_encoder_count();
      row.adc_code = hw.latched_adc_code();
      row.mode = static_cast<std::uint8_t>(tel.mode);
      row.fault = static_cast<std::uint8_t>(tel.fault);
      row.law_flags = tel.law_flags;
      row.loop_ref_theta2_rad = tel.ref_theta2_rad;
      if (tel.mode == firmware::Mode::kFault && !r.fault) r.fault = FaultEvent{tel.fault, t_k, k};
      if (k == 0) r.arm = tel.arm;
      restart = true;  // the held voltage changes here
    }
    record_armature(plant, xs, row);
    set_reference(row, law.coefficients, reference);
    emit(row);
    if (k == last_tick) break;

    double t_next = static_cast<double>(k + 1U) * T;
    if (s.mode == Mode::kFirmware && s.tick_jitter_s > 0.0) t_next += jitter.uniform(-s.tick_jitter_s, s.tick_jitter_s);
    if (glitches_into_filter) {
      // The slip ring's dropouts of the coming period, as one jump of the filter's
      // state after the sample (ball_sensor.hpp); restart is set: the drive was just written.
      plant.add_to_ball_filter(xs, hw.filter_glitch_input_rad(plant.ball_reading_rad(xs), t_next - t_k));
    }

    // Integrate [t_k, t_next], split at taps. Returns false when N reached 0.
    auto integrate_to = [&](double t_end) {
      if (t_end <= t_now) return true;
      if (restart) {
        integrator.restart(t_now, xs);
        restart = false;
      }
      double t_reached = t_end;
      const AdvanceStatus status = integrator.advance(t_end, t_reached, xs);
      x = Plant::mechanical(xs);
      if (status == AdvanceStatus::kRoot) {
        r.separation = Separation{t_reached, x};
        t_now = t_reached;
        return false;
      }
      t_now = t_end;
      return true;
    };

    bool on_wheel = true;
    while (on_wheel && next_tap < s.taps.size() && s.taps[next_tap].time_s < t_next - kSnap_s) {
      const Tap& tap = s.taps[next_tap++];
      const double t_tap = std::max(tap.time_s, t_now);
      if (t_tap > t_now + kSnap_s) on_wheel = integrate_to(t_tap);
      if (!on_wheel) break;
      xs[model::kTheta1Dot] += tap.theta1_dot_jump_rad_s;
      xs[model::kTheta2Dot] += tap.theta2_dot_jump_rad_s;
      x = Plant::mechanical(xs);
      restart = true;  // the state jumped
      if (s.ball_on_wheel && !(plant.normal_force_n(xs) > 0.0)) {
        r.separation = Separation{t_now, x};  // the tap itself threw the ball off
        on_wheel = false;
      }
    }
    if (on_wheel) on_wheel = integrate_to(t_next);

    if (!on_wheel) {
      Row end = last_row;
      end.event = RowEvent::kSeparation;
      end.t_s = r.separation->time_s;
      end.x = r.separation->x;
      end.normal_force_n = plant.normal_force_n(xs);
      if (ideal) {
        const control::LawOutput<double> out = exact_law(law, reference, end.t_s, end.x);
        end.u_v = out.voltage_v;
        end.law_v = static_cast<float>(out.unsaturated_v);
        end.commanded_v = static_cast<float>(out.voltage_v);
      }
      end.current_a = 0.0;
      end.current_demand_a = 0.0;
      end.current_limited = false;
      record_armature(plant, xs, end);
      set_reference(end, law.coefficients, reference);
      emit(end);
      break;
    }
    t_k = t_next;
  }
  r.peak_abs_law_between_rows_v = plant.peak_abs_law_v();
  r.friction_work = plant.friction_work(xs);
  r.completed_ticks = hw.completed_ticks();
  r.integrator = integrator.stats();
  return r;
}

}  // namespace ballwheel::sim
