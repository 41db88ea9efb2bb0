// Scenario parsing: the documented key table is true (every default it states is
// the one the simulator uses), the paper's scenario file says what the paper
// says, the loop a scenario configures is the one the image's parameters
// configure, and bad input is one line naming the key.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel_test/loop_config.hpp"

namespace {

using ballwheel::sim::load_scenario;
using ballwheel::sim::Mode;
using ballwheel::sim::Scenario;
using ballwheel::sim::ScenarioError;
using ballwheel::sim::scenario_json;
using ballwheel::sim::scenario_keys;

const std::string kScenarios = BALLWHEEL_SCENARIO_DIR;

/// The error message of loading, or "" if it loads.
std::string error_of(const std::string& path, const std::vector<std::string>& sets) {
  try {
    (void)load_scenario(path, sets);
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}

std::string write_temp(const std::string& name, const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / "ballwheel_scenario_test";
  std::filesystem::create_directories(dir);
  const auto path = dir / name;
  std::ofstream(path) << text;
  return path.string();
}

TEST(ScenarioKeys, EveryDocumentedDefaultIsTheDefault) {
  const std::string defaults = scenario_json(load_scenario("", {})).dump();
  for (const auto& k : scenario_keys()) {
    std::string value(k.default_value);
    const auto paren = value.find(" (");
    if (paren != std::string::npos) value.resize(paren);  // "[] (from the poles)" -> "[]"
    const Scenario s = load_scenario("", {std::string(k.key) + "=" + value});
    EXPECT_EQ(scenario_json(s).dump(), defaults) << k.key << " = " << value;
  }
}

// The simulator's defaults are the image's: the loop a default scenario (and
// the paper's file, which states the defaults) configures is
// default_loop_config(), field by field, bit for bit, and the parameter-set
// hash the host computes from the scenario is the one the image computes
// from its defaults (and reports in Hello).
TEST(ScenarioLoop, TheDefaultScenarioConfiguresTheImagesDefaultLoop) {
  namespace fw = ballwheel::firmware;
  for (const std::string& path : {std::string(), kScenarios + "/paper_experiment.toml"}) {
    SCOPED_TRACE(path);
    const Scenario s = load_scenario(path, {});
    ballwheel::test::expect_same_config(ballwheel::sim::loop_config(s), fw::default_loop_config());
    EXPECT_EQ(fw::parameter_set_hash(fw::settings_cast<float>(s.loop)), fw::parameter_set_hash(fw::LoopSettings<float>{}));
  }
}

// Every controller.* key is its table row: set through the scenario, it gives
// the loop the image would derive with that parameter set over the link.
TEST(ScenarioLoop, EveryLoopKeyReachesTheLoopAsTheImagesParameterWould) {
  namespace fw = ballwheel::firmware;
  int keys = 0;
  for (std::size_t i = 0; i < fw::kParamCount; ++i) {
    const auto& row = fw::kParameterTable<double>[i];
    if (!row.scenario_key) continue;
    ++keys;
    // A bound other than the default (valid for every row that is a key of its own).
    const double v = row.default_value() == row.maximum ? row.minimum : row.maximum;
    SCOPED_TRACE(std::string(row.name) + " = " + std::to_string(v));
    // An enumeration (controller.law, reference.kind) is written by its value's name.
    const std::string text = row.type == fw::ParamType::kFloat  ? std::to_string(v)
                             : row.type == fw::ParamType::kEnum ? std::string(row.choices[static_cast<int>(v)])
                                                                : std::to_string(static_cast<long>(v));
    const Scenario s = load_scenario("", {std::string(row.name) + "=" + text});
    fw::LoopSettings<float> board{};
    fw::kParameterTable<float>[i].set(board, static_cast<float>(row.get(s.loop)));
    EXPECT_EQ(static_cast<float>(row.get(s.loop)), static_cast<float>(v));
    ballwheel::test::expect_same_config(ballwheel::sim::loop_config(s), fw::make_loop_config(board));
    EXPECT_NE(fw::parameter_set_hash(fw::settings_cast<float>(s.loop)), fw::parameter_set_hash(fw::LoopSettings<float>{}));
  }
  // All but K1..K4 (controller.gains), the index's angle (the rig's
  // sensors.encoder_index_rad) and the LQR gains (from controller.lqr.q and .r).
  EXPECT_EQ(keys, static_cast<int>(fw::kParamCount) - 9);
}

TEST(ScenarioKeys, EveryKeyHasAUnitAndAMeaning) {
  for (const auto& k : scenario_keys()) {
    EXPECT_FALSE(k.unit.empty()) << k.key;
    EXPECT_FALSE(k.meaning.empty()) << k.key;
  }
}

TEST(Scenario, PaperExperimentFileIsThePapersExperiment) {
  const Scenario s = load_scenario(kScenarios + "/paper_experiment.toml", {});
  EXPECT_EQ(s.mode, Mode::kFirmware);
  EXPECT_EQ(s.initial[0], -0.08);  // theta1(0), Fig. 6
  EXPECT_EQ(s.initial[1], 0.0);
  EXPECT_EQ(s.initial[2], 0.08);  // theta2(0)
  EXPECT_EQ(s.initial[3], 0.0);
  EXPECT_EQ(s.duration_s, 10.0);
  ASSERT_EQ(s.taps.size(), 1U);
  EXPECT_EQ(s.taps[0].time_s, 7.6);  // the tap of Fig. 6
  // The paper: poles {-1 +- 14j, -2 +- 2.5j} correspond to K = [2019.25 808.5 215.25 6].
  const auto K = s.feedback_gains();
  EXPECT_NEAR(K[0], 2019.25, 1e-9);
  EXPECT_NEAR(K[1], 808.5, 1e-9);
  EXPECT_NEAR(K[2], 215.25, 1e-9);
  EXPECT_NEAR(K[3], 6.0, 1e-12);
}

TEST(Scenario, Fig10AndSaturationFilesStartWhereThePaperSays) {
  EXPECT_EQ(load_scenario(kScenarios + "/fig10_ball_leaves.toml", {}).initial[0], 0.8);
  EXPECT_EQ(load_scenario(kScenarios + "/saturation_boundary.toml", {}).initial[0], 0.7505);
}

TEST(Scenario, SetOverridesTheFileInOrder) {
  const Scenario s = load_scenario(kScenarios + "/paper_experiment.toml",
                                   {"initial.theta1_rad=0.1", "run.mode=ideal", "initial.theta1_rad=0",
                                    "controller.poles=-3,-4,-5+1j,-5-1j", "sensors.seed=99",
                                    "disturbance.tap_time_s=[]", "disturbance.tap_theta1_dot_rad_s=[]"});
  EXPECT_EQ(s.initial[0], 0.0);  // the later --set wins; an integer is a number
  EXPECT_EQ(s.mode, Mode::kIdeal);  // a bare word is a string
  EXPECT_EQ(s.poles[2], std::complex<double>(-5.0, 1.0));
  EXPECT_EQ(s.sensors.seed, 99U);
  EXPECT_TRUE(s.taps.empty());
}

TEST(Scenario, GainsCanReplaceThePoles) {
  const Scenario s = load_scenario("", {"controller.gains=[2019.25, 808.5, 215.25, 6]"});
  ASSERT_TRUE(s.gains_given);
  EXPECT_EQ(s.feedback_gains()[1], 808.5);
  // An unstable quartic (K4 K3 K2 < K2^2 + K4^2 K1) is refused.
  EXPECT_NE(error_of("", {"controller.gains=[1e6, 1, 1, 1]"}).find("controller.gains:"), std::string::npos);
  EXPECT_NE(error_of("", {"controller.gains=[1, 2, 3, 4]", "controller.poles=-1,-2,-3,-4"})
                .find("not both"),
            std::string::npos);
}

TEST(ScenarioErrors, NameTheKeyAndTheReasonOnOneLine) {
  struct Case {
    std::vector<std::string> sets;
    std::string key;
    std::string reason;
  };
  const std::vector<Case> cases = {
      {{"initial.theta_1_rad=0.1"}, "initial.theta_1_rad", "unknown key"},
      {{"initial.theta1_rad=1.5708"}, "initial.theta1_rad", "pi/2"},
      {{"initial.theta1_rad=-2"}, "initial.theta1_rad", "pi/2"},
      {{"controller.poles=0.5+1j,0.5-1j,-2,-3"}, "controller.poles", "negative real part"},
      {{"controller.poles=-1+1j,-1+1j,-2,-3"}, "controller.poles", "conjugate"},
      {{"controller.poles=-1,-2,-3"}, "controller.poles", "expected 4 poles"},
      {{"controller.poles=-1,-2,-3,x"}, "controller.poles", "not a complex number"},
      {{"run.duration_s=-1"}, "run.duration_s", "positive"},
      {{"run.duration_s=0"}, "run.duration_s", "positive"},
      {{"run.duration_s=abc"}, "run.duration_s", "expected a number, got a string"},
      {{"run.duration_s=true"}, "run.duration_s", "expected a number, got a boolean"},
      {{"run.mode=simulink"}, "run.mode", "\"firmware\" or \"ideal\""},
      {{"sensors.seed=1.5"}, "sensors.seed", "expected an integer"},
      {{"sensors.seed=-1"}, "sensors.seed", ">= 0"},
      {{"sensors.ball_noise_std_rad=-0.1"}, "sensors.ball_noise_std_rad", ">= 0"},
      {{"actuator.output_delay_ticks=2"}, "actuator.output_delay_ticks", "0 or 1"},
      {{"timing.tick_jitter_s=0.0006"}, "timing.tick_jitter_s", "half the 1 ms period"},
      {{"plant.ball_mass_kg=0"}, "plant.ball_mass_kg", "below the minimum 0.001 kg"},
      {{"controller.model.gravity_m_s2=-9.81"}, "controller.model.gravity_m_s2", "below the minimum 9.7 m/s^2"},
      {{"controller.velocity_filter_cutoff_hz=600"}, "controller.velocity_filter_cutoff_hz",
       "above the maximum 450 Hz"},
      // Issue 9, item 10: values no rig has would overflow the loop's integer bounds.
      {{"controller.model.motor_constant_n_m_per_a=1e-8"}, "controller.model.motor_constant_n_m_per_a",
       "below the minimum 0.005 N m/A"},
      {{"controller.model.gravity_m_s2=1e20"}, "controller.model.gravity_m_s2", "above the maximum 9.9 m/s^2"},
      {{"controller.velocity_filter_order=5"}, "controller.velocity_filter_order", "range 1..4, whole"},
      {{"controller.encoder_sign=0"}, "controller.encoder_sign", "-1 or +1"},
      {{"controller.poles=-1e200,-1e200,-1,-1"}, "controller.poles", "every pole must be at most"},
      {{"initial.theta1_rad=0.5", "initial.theta1_dot_rad_s=12"}, "initial.theta1_dot_rad_s",
       "normal force"},
      {{"disturbance.tap_time_s=[1.0, 2.0]", "disturbance.tap_theta1_dot_rad_s=[0.1]"},
       "disturbance.tap_theta1_dot_rad_s", "one value per tap"},
      {{"disturbance.tap_time_s=[-1.0]", "disturbance.tap_theta1_dot_rad_s=[0.1]"},
       "disturbance.tap_time_s", "before the start"},
      {{"integrator.relative_tolerance=0.5"}, "integrator.relative_tolerance", "1e-14..1e-3"},
      {{"novalue"}, "--set", "KEY=VALUE"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of("", c.sets);
    EXPECT_EQ(e.rfind(c.key + ": ", 0), 0U) << "'" << e << "' should start with " << c.key;
    EXPECT_NE(e.find(c.reason), std::string::npos) << "'" << e << "' should say " << c.reason;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
}

TEST(ScenarioErrors, FileErrorsNameTheKeyOrTheLine) {
  const std::string unknown = write_temp("unknown.toml", "[initial]\ntheta1_rad = 0.1\ntheta3_rad = 2\n");
  std::string e = error_of(unknown, {});
  EXPECT_EQ(e.rfind("initial.theta3_rad: unknown key", 0), 0U) << e;
  EXPECT_NE(e.find("unknown.toml:3"), std::string::npos) << e;

  const std::string section = write_temp("section.toml", "[intial]\ntheta1_rad = 0.1\n");
  e = error_of(section, {});
  EXPECT_EQ(e.rfind("intial: unknown table", 0), 0U) << e;

  const std::string typed = write_temp("typed.toml", "[run]\nduration_s = \"10\"\n");
  e = error_of(typed, {});
  EXPECT_EQ(e.rfind("run.duration_s: expected a number, got a string", 0), 0U) << e;

  const std::string malformed = write_temp("malformed.toml", "[run\nduration_s = 10\n");
  e = error_of(malformed, {});
  EXPECT_NE(e.find("malformed.toml:1:"), std::string::npos) << e;
  EXPECT_NE(e.find("not valid TOML"), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;

  e = error_of("/nonexistent/scenario.toml", {});
  EXPECT_NE(e.find("no such file"), std::string::npos) << e;
}

TEST(ComplexParsing, AcceptsTheUsualForms) {
  using ballwheel::sim::parse_complex;
  EXPECT_EQ(parse_complex("-1+14j"), std::complex<double>(-1.0, 14.0));
  EXPECT_EQ(parse_complex(" -2 - 2.5j "), std::complex<double>(-2.0, -2.5));
  EXPECT_EQ(parse_complex("-3"), std::complex<double>(-3.0, 0.0));
  EXPECT_EQ(parse_complex("4i"), std::complex<double>(0.0, 4.0));
  EXPECT_EQ(parse_complex("-1e1-1e-1j"), std::complex<double>(-10.0, -0.1));
  EXPECT_EQ(parse_complex("-1+j"), std::complex<double>(-1.0, 1.0));
  EXPECT_FALSE(parse_complex("").has_value());
  EXPECT_FALSE(parse_complex("one").has_value());
  EXPECT_FALSE(parse_complex("1+2k").has_value());
  EXPECT_FALSE(parse_complex("nan").has_value());
}

// A shard's sweep.json carries its scenario as scenario_json() wrote it; merge
// reads it back through the parser (scenario_from_json). So every key must
// survive the round trip, and a key added to the table without a field in
// scenario_json() fails here (as it would fail every merge).
TEST(ScenarioJson, EveryKeyIsWrittenAndReadsBackToTheSameScenario) {
  const nlohmann::ordered_json defaults = scenario_json(Scenario{});
  for (const auto& k : scenario_keys()) {
    nlohmann::ordered_json::json_pointer ptr("/" + [&] {
      std::string p(k.key);
      std::replace(p.begin(), p.end(), '.', '/');
      return p;
    }());
    EXPECT_TRUE(defaults.contains(ptr)) << k.key << " is a key but not in scenario_json()";
  }
  for (const char* f : {"paper_experiment.toml", "fig10_ball_leaves.toml", "saturation_boundary.toml"}) {
    const Scenario p = load_scenario(kScenarios + "/" + f, {});
    EXPECT_EQ(scenario_json(ballwheel::sim::scenario_from_json(scenario_json(p))), scenario_json(p)) << f;
  }
  // Gains instead of poles (poles: null), taps, faults, mismatch, every kind of value.
  const Scenario g = load_scenario("", {"controller.gains=[24, 50, 35, 10]", "disturbance.tap_time_s=[1, 2]",
                                        "disturbance.tap_theta1_dot_rad_s=[0.1, -0.2]", "faults.adc_rail_time_s=0.5",
                                        "mismatch.ball_mass_fraction=0.1", "sensors.seed=123456789012",
                                        "sensors.quantize=false", "run.mode=sampled"});
  EXPECT_EQ(scenario_json(ballwheel::sim::scenario_from_json(scenario_json(g))), scenario_json(g));
}

TEST(ScenarioJson, AJsonScenarioIsValidatedAsAFileIs) {
  const auto error = [](nlohmann::ordered_json j) {
    try {
      (void)ballwheel::sim::scenario_from_json(j);
    } catch (const ScenarioError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  nlohmann::ordered_json j = scenario_json(Scenario{});
  j["run"]["mode"] = "ideal'\nsystem \"id > /tmp/PWNED\"\nset title '";  // issue 9's payload
  EXPECT_NE(error(j).find("run.mode: must be \"firmware\" or \"ideal\" or \"sampled\""), std::string::npos) << error(j);
  EXPECT_EQ(error(j).find('\n'), std::string::npos);
  j = scenario_json(Scenario{});
  j["controller"]["model"]["gravity_m_s2"] = 1e20;
  EXPECT_NE(error(j).find("controller.model.gravity_m_s2: 1e+20 m/s^2 is above the maximum 9.9 m/s^2"), std::string::npos) << error(j);
  j = scenario_json(Scenario{});
  j["integrator"]["nonsense"] = 1;
  EXPECT_NE(error(j).find("integrator.nonsense: unknown key"), std::string::npos) << error(j);
  j = scenario_json(Scenario{});
  j["sensors"]["seed"] = 1.5;
  EXPECT_NE(error(j).find("sensors.seed: expected an integer"), std::string::npos) << error(j);
  j = scenario_json(Scenario{});
  j["run"]["duration_s"] = nullptr;
  EXPECT_NE(error(j).find("run.duration_s: must not be null"), std::string::npos) << error(j);
}

// Issue 9's reproducers of float-to-int undefined behaviour (silently wrong
// results before): each is now a key outside its range, one line, before any run.
TEST(ScenarioErrors, ReproducersOfFloatToIntOverflowAreOutOfRange) {
  EXPECT_NE(error_of("", {"controller.model.motor_constant_n_m_per_a=1e-8"})
                .find("controller.model.motor_constant_n_m_per_a: 1e-08 N m/A is below the minimum 0.005 N m/A"),
            std::string::npos);
  EXPECT_NE(error_of("", {"controller.model.gravity_m_s2=1e20"}).find("controller.model.gravity_m_s2: 1e+20 m/s^2 is above the maximum 9.9 m/s^2"),
            std::string::npos);
  EXPECT_NE(error_of("", {"initial.theta2_rad=1e300"}).find("initial.theta2_rad: must be in -1000..1000 rad"),
            std::string::npos);
  // Pole sets whose gains overflow (K = [inf inf inf 2e200] was printed and run).
  EXPECT_NE(error_of("", {"controller.poles=-1e200,-1e200,-1,-1"}).find("controller.poles: every pole must be at most"),
            std::string::npos);
  EXPECT_NE(error_of("", {"controller.gains=[1e300, 1, 1, 1]"}).find("controller.gains: K1 = 1e+300 1/s^4 is above the maximum 1e+08 1/s^4"),
            std::string::npos);
  EXPECT_NE(error_of("", {"integrator.absolute_tolerance=1e-300"}).find("integrator.absolute_tolerance: must be in 1e-14"),
            std::string::npos);
  // The range's ends are runs a rig can be: they load (and the fuzz test runs such values).
  // (Poles of 100 1/s give K1 = 1e8, the parameter table's largest K1.)
  EXPECT_EQ(error_of("", {"controller.model.motor_constant_n_m_per_a=0.005", "controller.model.gravity_m_s2=9.9",
                          "initial.theta2_rad=1000", "integrator.absolute_tolerance=1e-14",
                          "controller.poles=-100,-100,-100,-100"}),
            "");
}

// Every physical parameter, of the plant and of the controller's model: Table 1
// lies well inside its range (the parameter table's rig ranges: a factor of at
// least 3 either way for the rig's own parameters, g within 1 % of 9.81), the
// ends load, beyond them and negative values are refused naming the key.
TEST(ScenarioErrors, EveryPhysicalParameterHasARigsRange) {
  const ballwheel::model::PlantParameters<double> table1 = ballwheel::model::table1<double>();
  const auto text = [](double v) {
    std::ostringstream os;
    os.precision(17);
    os << v;
    return os.str();
  };
  for (const auto& r : ballwheel::sim::plant_parameter_ranges()) {
    const double nominal = table1.*r.member;
    const bool is_g = std::string(r.name) == "gravity_m_s2";
    EXPECT_LE(r.min, nominal / (is_g ? 1.01 : 3.0)) << r.name;
    EXPECT_GE(r.max, nominal * (is_g ? 1.009 : 3.0)) << r.name;
    for (const char* prefix : {"controller.model.", "plant."}) {
      const std::string key = std::string(prefix) + r.name;
      for (const double ok : {r.min, r.max}) {
        EXPECT_EQ(error_of("", {key + "=" + text(ok)}).find(key), std::string::npos) << key << "=" << ok;
      }
      for (const double bad : {r.min / 2.0, r.max * 2.0, -1.0, 1e20}) {
        const std::string e = error_of("", {key + "=" + text(bad)});
        EXPECT_EQ(e.rfind(key + ": ", 0), 0U) << key << "=" << bad << ": " << e;
        EXPECT_NE(e.find(bad < r.min ? "is below the minimum" : "is above the maximum"), std::string::npos) << e;
      }
    }
  }
}

}  // namespace
