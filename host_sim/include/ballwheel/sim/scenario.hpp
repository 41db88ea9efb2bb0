#pragma once
// A simulation scenario: everything one run of the simulator needs, read from a
// TOML file whose every key a `--set KEY=VALUE` can override.
//
// The keys, their units, defaults, ranges and meanings are listed once:
// the loop's controller.* keys are the rows of firmware's parameter table
// (firmware/include/ballwheel/firmware/parameters.hpp, the very table the
// board serves over the link; plant.* reuse its model rows), the others are in
// scenario_keys() (scenario.cpp); `ballwheel-sim keys` prints them all and
// docs/simulator.md reproduces that. Bad input throws ScenarioError, whose
// message is one line that starts with the key.
//
// Host only.

#include <array>
#include <complex>
#include <nlohmann/json.hpp>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ballwheel/control/flat_reference.hpp"
#include "ballwheel/control/linearizing_law.hpp"
#include "ballwheel/control/lqr.hpp"
#include "ballwheel/control/pole_placement.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/hal/host/simulated_peripherals.hpp"
#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel/model/rig.hpp"
#include "ballwheel/sim/input_checks.hpp"  // ScenarioError

namespace ballwheel::sim {

/// firmware: the real loop (firmware/) at 1 kHz through hal/host's simulated
/// sensors and DAC, the voltage held between ticks.
/// ideal: the continuous-time law that controller.law selects ((37), (42) by
/// default) in double on the exact state inside the right-hand side, with
/// saturation and the reference; no sensors, no sampling (the paper's
/// Simulink figures).
/// sampled: that law in double on the exact state at each 1 kHz tick,
/// with saturation, held until the next tick; no sensors, no estimator, no
/// checks (a sampled-data loop as a textbook simulation writes it: the peer
/// comparison with SciPy, tests/peer/).
/// open_loop: no controller; the amplifier follows a voltage profile (the
/// [openloop] keys), sampled at each tick and held: the excitation of a system-
/// identification experiment (ballwheel-sim identify, docs/identification.md).
enum class Mode { kFirmware, kIdeal, kSampled, kOpenLoop };

[[nodiscard]] const char* to_string(Mode m);

/// An impulsive tap: a jump in the velocities at a given time.
struct Tap {
  double time_s = 0.0;
  double theta1_dot_jump_rad_s = 0.0;
  double theta2_dot_jump_rad_s = 0.0;
};

/// Faults injected at given times (firmware mode; [faults] keys). A time < 0
/// means never. Sensor, actuator and timing faults are applied by hal/host
/// (InjectedFaults), scheduled here by time; each lasts to the end of the run
/// unless said otherwise.
struct FaultSchedule {
  double adc_rail_time_s = -1.0;       ///< the ADC reads adc_rail_code from then on
  unsigned adc_rail_code = 4095;       ///< 0..4095 (4095: open sensor pulled up; 0: shorted)
  double adc_stuck_time_s = -1.0;      ///< the ADC repeats its last code
  double adc_timeout_time_s = -1.0;    ///< the ADC stops converting: every sample is stale (not fresh)
  double ball_jump_time_s = -1.0;      ///< the sensor's angle steps by ball_jump_rad
  double ball_jump_rad = 0.05;
  double noise_burst_time_s = -1.0;    ///< extra sensor noise for noise_burst_duration_s
  double noise_burst_duration_s = 0.1;
  double noise_burst_std_rad = 0.02;
  double encoder_jump_time_s = -1.0;   ///< the counter jumps by encoder_jump_counts
  std::int32_t encoder_jump_counts = 1000;
  double encoder_missed_time_s = -1.0;  ///< the counter misses encoder_missed_counts, one per moving tick
  std::int32_t encoder_missed_counts = 100;
  double dac_stuck_time_s = -1.0;      ///< the amplifier keeps the DAC code it has then
  double weak_amplifier_time_s = -1.0;  ///< the amplifier clips at weak_amplifier_limit_v
  double weak_amplifier_limit_v = 10.0;
  double skip_ticks_time_s = -1.0;     ///< skip_ticks_count ticks do not run
  unsigned skip_ticks_count = 3;
  double overrun_time_s = -1.0;        ///< the tick at that time runs into the next period
};

/// The simulated plant's parameters off by a fraction from plant.* ([mismatch]
/// keys): value = plant.* x (1 + fraction) from time_s on.
struct Mismatch {
  double time_s = 0.0;
  double wheel_inertia_fraction = 0.0;
  double motor_constant_fraction = 0.0;
  double armature_resistance_fraction = 0.0;
  double ball_mass_fraction = 0.0;
  double ball_radius_fraction = 0.0;
  [[nodiscard]] bool any() const {
    return wheel_inertia_fraction != 0.0 || motor_constant_fraction != 0.0 ||
           armature_resistance_fraction != 0.0 || ball_mass_fraction != 0.0 || ball_radius_fraction != 0.0;
  }
  /// plant with the fractions applied.
  [[nodiscard]] model::PlantParameters<double> apply(const model::PlantParameters<double>& plant) const;
};

/// The open-loop drive ([openloop] keys): the voltage setpoint, linear between
/// the points (time_s[i], voltage_v[i]) and held after the last (two points at
/// one time make a step). The amplifier is off before the first point.
struct OpenLoopProfile {
  std::vector<double> time_s;     ///< nondecreasing, >= 0
  std::vector<double> voltage_v;  ///< one per time, within the amplifier's +-20 V
  /// The setpoint at t [V] and whether the amplifier is on.
  [[nodiscard]] double voltage_at(double t_s) const;
  [[nodiscard]] bool enabled_at(double t_s) const { return !time_s.empty() && t_s >= time_s.front(); }
};

struct Scenario {
  // [run]
  Mode mode = Mode::kFirmware;
  double duration_s = 10.0;

  // [initial]  the plant's state at t = 0, (18)
  model::State<double> initial{0.0, 0.0, 0.0, 0.0};

  // [controller]
  /// The loop's settings, one per row of firmware's parameter table (the
  /// controller.* keys; loop.model is the controller's model, Table 1 by
  /// default). Kept in double for the ideal and sampled modes; the loop gets
  /// their float conversion, as the board does. loop.gains (K of (42)) are
  /// controller.gains when given, else the gains that place `poles`
  /// (load_scenario computes them).
  firmware::LoopSettings<double> loop{};
  control::Poles<double> poles{std::complex<double>(-1.0, 14.0), std::complex<double>(-1.0, -14.0),
                               std::complex<double>(-2.0, 2.5), std::complex<double>(-2.0, -2.5)};
  bool gains_given = false;  ///< controller.gains was set (else loop.gains come from the poles)
  /// controller.lqr.q and .r: the LQR weights; load_scenario puts the gains
  /// they give on the controller's model into loop.lqr_gains.
  control::LqrWeights lqr{};

  // [plant]  the simulated plant (differs from loop.model: model mismatch)
  model::PlantParameters<double> plant = model::table1<double>();
  /// The rig's effects beyond (14)-(17) (model/rig.hpp): inductance, friction,
  /// rolling resistance; all off by default. The amplifier's current limit and the
  /// ball sensor's effects are in sensors (hal/host: power_stage, ball_sensor).
  model::RigParameters<double> rig{};
  bool ball_on_wheel = true;  ///< false: the wheel alone (the ball removed)

  // [sensors], [actuator], [timing]
  hal::host::SensorOptions sensors{};
  double tick_jitter_s = 0.0;  ///< each tick instant moves by U(-j, j); 0: off

  // [disturbance]
  std::vector<Tap> taps;  ///< sorted by time

  // [faults], [mismatch]
  FaultSchedule faults{};
  Mismatch mismatch{};

  // [integrator]
  double relative_tolerance = 1e-8;
  double absolute_tolerance = 1e-10;

  // [settling]
  double settling_fraction = 0.02;
  double settling_min_band_rad = 1e-3;
  double settling_hold_s = 1.0;

  // [output]
  bool plots = true;

  // [openloop]  (run.mode = "open_loop")
  OpenLoopProfile open_loop{};

  /// K of (42): loop.gains.
  [[nodiscard]] const control::Gains<double>& feedback_gains() const { return loop.gains; }
};

/// The range of a physical parameter (plant.* and controller.model.*): what a
/// rig can have. validate() applies it to both; montecarlo checks that its
/// draws stay inside.
struct ParameterRange {
  const char* name;  ///< as in the keys: "ball_mass_kg", ...
  const char* unit;
  double min;
  double max;
  double model::PlantParameters<double>::*member;
};
/// In the order of model::PlantParameters (and of montecarlo's draws).
[[nodiscard]] const std::array<ParameterRange, 7>& plant_parameter_ranges();

/// One row of the key table.
struct KeyInfo {
  std::string_view key;
  std::string_view unit;
  std::string_view default_value;
  std::string_view meaning;
  std::string_view range{};  ///< the accepted values ("": the meaning says)
};
[[nodiscard]] const std::vector<KeyInfo>& scenario_keys();

/// Reads a scenario: the defaults, then the file (if path is non-empty), then
/// each "KEY=VALUE" override in order (VALUE is a TOML value; a bare word is
/// taken as a string), then validation. Throws ScenarioError.
[[nodiscard]] Scenario load_scenario(const std::string& path,
                                     const std::vector<std::string>& overrides);

/// A scenario from what output.hpp's scenario_json() wrote (e.g. the spec of a
/// shard's sweep.json, read on another machine): every key through the same
/// setters, assembly and validate() as a scenario file's; the derived
/// controller.gains_used is skipped (a caller compares scenario_json() of the
/// result with its input to refuse anything else). Throws ScenarioError
/// naming the key.
[[nodiscard]] Scenario scenario_from_json(const nlohmann::ordered_json& j);

/// Validation alone (load_scenario calls it; tests that build a Scenario in
/// code call it too). Throws ScenarioError naming the offending key; an
/// infeasible reference (reference.*) names reference.kind and gives the
/// nominal peaks it would reach and the limits.
void validate(const Scenario& s);

/// The LQR design for the scenario's weights on its controller's model.
[[nodiscard]] control::LqrDesign lqr_design(const Scenario& s);

/// The numbers of an infeasible reference, as validate() reports them.
[[nodiscard]] std::string infeasibility_text(const Scenario& s, const control::FeasibilityReport<double>& rep);

/// Checks a value of the initial state (index model::kTheta1 ..
/// model::kTheta2Dot) against its initial.* key's range, naming `key` (the
/// sweep's axes use it). Throws ScenarioError.
void check_initial_value(std::size_t state_index, double v, const std::string& key);

/// Parses a complex number written as "a", "bj", "a+bj" or "a-bj" ('i' also
/// accepted). Returns nullopt on anything else.
[[nodiscard]] std::optional<std::complex<double>> parse_complex(std::string_view text);

/// Parses four comma-separated poles ("-1+14j,-1-14j,-2+2.5j,-2-2.5j").
/// Throws ScenarioError naming `key`.
[[nodiscard]] control::Poles<double> parse_pole_list(std::string_view text, const std::string& key);

/// "-1+14j" etc.: the text form used above.
[[nodiscard]] std::string format_complex(std::complex<double> z);

}  // namespace ballwheel::sim
