#include "ballwheel/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

#include "ballwheel/hal/host/seeded_noise.hpp"
#include "ballwheel/hal/host/simulated_peripherals.hpp"
#include "ballwheel/sim/tick_endpoint.hpp"

namespace ballwheel::sim {

namespace {

/// A tap closer than this to a tick is applied right after that tick's sample.
constexpr double kSnap_s = 1e-9;
/// Stream tag that separates the jitter stream from the sensor-noise stream.
constexpr std::uint64_t kJitterStream = 0x6A17E5ULL;

/// The plant's configuration for a scenario.
PlantConfig plant_config(const Scenario& s, bool sensed) {
  PlantConfig c{};
  c.parameters = s.plant;
  c.rig = s.rig;
  c.ball_on_wheel = s.ball_on_wheel;
  c.power_stage = s.sensors.power_stage;
  c.ball_sensor = s.sensors.ball_sensor;
  c.integrate_ball_filter = sensed;  // the exact-state modes have no sensors
  return c;
}

void record_armature(const Plant& plant, const StateVector& xs, Row& row) {
  if (!row.amplifier_on) return;  // open circuit: no current
  const ArmatureState a = plant.armature(row.t_s, xs);
  row.current_a = a.delivered_a;
  row.current_demand_a = a.demanded_a;
  row.current_limited = a.limited;
  row.delivered_v = a.delivered_v;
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

RunResult simulate(const Scenario& s, const RowSink& sink) { return simulate(s, sink, nullptr); }

RunResult simulate(const Scenario& s, const RowSink& sink, RemoteLoop* remote) { return simulate(s, sink, remote, nullptr); }

RunResult simulate(const Scenario& s, const RowSink& sink, RemoteLoop* remote, PlantHand* hand) {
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
  const double T = tick_period_s(loop_config(s).board);
  r.tick_period_s = T;
  const auto last_tick = static_cast<std::uint32_t>(std::llround(s.duration_s / T));
  if (!sink) r.rows.reserve(static_cast<std::size_t>(last_tick) + 2U);

  // What happens at the ticks (tick_endpoint.hpp): the loop, local or remote, or the law.
  const std::unique_ptr<TickEndpoint> endpoint = make_tick_endpoint(s, remote);
  // The law's coefficients and the scenario's reference, for the rows' ref_* columns
  // (every mode); the ideal law tracks the same reference inside the plant.
  const control::LawConfig<double> law = ideal_law_config(s);
  const control::ReferenceSpec<double> reference = reference_spec(s);
  Plant plant(plant_config(s, endpoint->sensed()), endpoint->continuous_law(), reference);
  r.layout = plant.layout();
  StateVector xs = plant.initial_state(s.initial);  // (18), then the rig's states
  model::State<double> x = Plant::mechanical(xs);
  PlantIntegrator integrator(plant, 0.0, xs,
                             IntegratorOptions{s.relative_tolerance, s.absolute_tolerance, 100000});
  const bool jitter_on = endpoint->sensed() && s.tick_jitter_s > 0.0;  // the board's timer
  hal::host::SeededNoise jitter(hal::host::splitmix64(s.sensors.seed ^ kJitterStream));

  std::size_t next_tap = 0;
  double t_k = 0.0;
  bool restart = false;  // the constructor initialised the integrator at t = 0
  double t_now = 0.0;    // where the integrator is
  model::PlantParameters<double> plant_now = s.plant;  // mismatch.* changes it
  bool mismatch_applied = !s.mismatch.any();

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
    row.normal_force_n = plant.normal_force_n(x);
    const TickContext context{k, t_k, x, &plant_now};
    if (endpoint->tick(context, plant, xs, row, r)) restart = true;
    record_armature(plant, xs, row);
    set_reference(row, law.coefficients, reference);
    emit(row);
    if (k == last_tick) break;
    if (hand != nullptr && hand->after_row(row, plant, xs)) {
      x = Plant::mechanical(xs);
      restart = true;
    }

    double t_next = static_cast<double>(k + 1U) * T;
    if (jitter_on) t_next += jitter.uniform(-s.tick_jitter_s, s.tick_jitter_s);
    endpoint->begin_period(plant, xs, t_next - t_k);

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
      endpoint->separation_row(end);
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
  endpoint->finish(r);
  r.integrator = integrator.stats();
  return r;
}

}  // namespace ballwheel::sim
