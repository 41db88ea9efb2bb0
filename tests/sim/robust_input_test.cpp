// Robust input, table-driven: every key that `ballwheel-sim keys` lists is
// given a value of the wrong type (on the command line and in a file), an
// empty value, a non-finite number where it takes numbers, and values out of
// its range; and the CLI gets unknown keys and tables, malformed --set
// arguments, an empty file, a file of comments only, and binary files. Every
// one must exit with code 2, print exactly one line on stderr that starts with
// "ballwheel-sim: error: " and names the key (or the file), and write nothing.
//
// The expected kind and the out-of-range values of each key are written out
// below, independently of host_sim/'s table: a key that `keys` lists and this
// table does not know fails the test until it gets a row.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cli_runner.hpp"

namespace {

namespace fs = std::filesystem;

using simtest::cli::kExe;
using simtest::cli::Outcome;
using simtest::cli::run;
using simtest::cli::slurp;
using simtest::cli::work_dir;

std::string quoted(const std::string& s) { return "'" + s + "'"; }  // values hold no single quote

fs::path write_file(const std::string& name, const std::string& bytes) {
  const fs::path p = work_dir() / name;
  std::ofstream(p, std::ios::binary) << bytes;
  return p;
}

/// Exit 2, one line naming `names`, nothing written. ARGS get `--out DIR`
/// appended, or, with out_first, inserted after the subcommand.
void expect_rejected(const std::string& args, const std::string& names, const std::string& what,
                     bool out_first = false) {
  SCOPED_TRACE(what);
  const fs::path out = work_dir() / "out";
  fs::remove_all(out);
  const std::string out_arg = " --out " + quoted(out.string());
  const auto sub = args.find(' ');
  const Outcome o = out_first && sub != std::string::npos
                        ? run(args.substr(0, sub) + out_arg + args.substr(sub))
                        : run(args + out_arg);
  EXPECT_EQ(o.exit_code, 2) << o.err;
  ASSERT_FALSE(o.err.empty());
  EXPECT_EQ(o.err.find('\n'), o.err.size() - 1) << o.err;  // one line
  EXPECT_EQ(o.err.find('\r'), std::string::npos) << o.err;
  EXPECT_EQ(o.err.rfind("ballwheel-sim: error: ", 0), 0U) << o.err;
  EXPECT_NE(o.err.find(names), std::string::npos) << o.err;
  for (const char ch : o.err) {  // printable ASCII
    const auto c = static_cast<unsigned char>(ch);
    EXPECT_TRUE(c == '\n' || (c >= 0x20 && c < 0x7F)) << o.err;
  }
  EXPECT_LT(o.err.size(), 800U) << "a message this long quotes too much input";
  EXPECT_FALSE(fs::exists(out));
}

enum class Kind { kNumber, kInteger, kBoolean, kString, kPoles, kNumbers };

struct KeySpec {
  Kind kind;
  /// Sets that must be rejected naming the key (each entry: one or more KEY=VALUE).
  std::vector<std::vector<std::string>> out_of_range;
};

/// Values of the wrong type for each kind (TOML values; a bare word is a string).
std::vector<std::string> wrong_types(Kind k) {
  switch (k) {
    case Kind::kNumber: return {"\"ten\"", "true", "[1.0]", "{ a = 1 }"};
    case Kind::kInteger: return {"1.5", "\"3\"", "false"};
    case Kind::kBoolean: return {"1", "\"yes\""};
    case Kind::kString: return {"1", "true", "[\"firmware\"]"};
    case Kind::kPoles: return {"true", "1", "[1, 2, 3, 4]"};
    case Kind::kNumbers: return {"\"x\"", "1.0", "[\"a\"]"};
  }
  return {};
}

std::vector<std::vector<std::string>> each(const std::string& key, const std::vector<std::string>& values) {
  std::vector<std::vector<std::string>> out;
  for (const std::string& v : values) out.push_back({key + "=" + v});
  return out;
}

std::map<std::string, KeySpec> make_expected_keys() {
  std::map<std::string, KeySpec> m;
  const auto number = [&](const std::string& key, const std::vector<std::string>& bad) {
    m[key] = {Kind::kNumber, each(key, bad)};
  };
  const auto integer = [&](const std::string& key, const std::vector<std::string>& bad) {
    m[key] = {Kind::kInteger, each(key, bad)};
  };
  m["run.mode"] = {Kind::kString, each("run.mode", {"\"simulink\"", "FIRMWARE"})};
  number("run.duration_s", {"0", "-1", "3601"});
  number("initial.theta1_rad", {"1.5708", "-2"});
  number("initial.theta1_dot_rad_s", {"12", "101"});  // 12: N of (16) < 0 at t = 0; 101: beyond any rig
  // Issue 9's reproducer: 1e300 rad made the encoder count's float-to-int conversion undefined.
  number("initial.theta2_rad", {"1001", "-1001", "1e300"});
  number("initial.theta2_dot_rad_s", {"1001", "-1e10"});
  // -1e200: gains of inf (issue 9); -4000: beyond the 1 kHz loop's Nyquist frequency.
  m["controller.poles"] = {Kind::kPoles, each("controller.poles", {"0.5+1j,0.5-1j,-2,-3", "-1,-2,-3", "-1,-2,-3,x",
                                                                   "-1+1j,-1+1j,-2,-3", "-1e200,-1e200,-1,-1",
                                                                   "-4000,-1,-2,-3"})};
  m["controller.gains"] = {Kind::kNumbers, each("controller.gains", {"[1e6, 1, 1, 1]", "[1, 2]", "[-1, 2, 3, 4]",
                                                                     "[1e300, 1e200, 1e100, 1e50]"})};
  // The laws (issue 13): a name; LQR weights that leave the wheel's angle unseen are refused.
  m["controller.law"] = {Kind::kString, each("controller.law", {"\"pid\"", "LQR"})};
  m["controller.lqr.q"] = {Kind::kNumbers,
                           each("controller.lqr.q", {"[1, 2]", "[-1, 0, 1, 0]", "[1, 1, 0, 1]", "[1e10, 0, 1, 0]"})};
  number("controller.lqr.r", {"0", "-1", "1e10"});
  // The reference: its ranges, and a move the loop could not make (20 V nominally).
  m["reference.kind"] = {Kind::kString,
                         {{"reference.kind=\"step\""},
                          {"reference.kind=\"point_to_point\"", "reference.theta2_end_rad=1", "reference.duration_s=0.3"}}};
  number("reference.start_s", {"-1", "3601"});
  number("reference.theta2_start_rad", {"-101", "101"});
  number("reference.theta2_end_rad", {"101"});
  number("reference.duration_s", {"0", "0.01", "601"});
  number("reference.amplitude_rad", {"-1", "101"});
  number("reference.frequency_hz", {"0", "51"});
  number("reference.ramp_s", {"0", "601"});
  number("reference.headroom", {"-0.1", "0.95"});
  number("controller.amplifier_current_limit_a", {"0", "0.05", "101", "-2.75"});
  // The loop's keys (firmware's parameter table): the ranges docs/link.md states.
  number("controller.saturation_v", {"0", "-1", "20.5"});
  number("controller.normal_force_margin_n", {"-1.5", "2"});
  number("controller.max_abs_theta1_rad", {"0", "-1", "1.6"});
  number("controller.velocity_filter_cutoff_hz", {"0", "500", "600", "1e-20"});  // 1e-20: its float filter underflowed
  integer("controller.velocity_filter_order", {"0", "5"});
  number("controller.arm_max_abs_theta1_rad", {"-0.1", "1.6"});
  number("controller.arm_max_abs_theta1_dot_rad_s", {"-1", "21"});
  number("controller.max_saturation_s", {"-1", "61"});
  number("controller.normal_force_lead_s", {"0.2", "-2", "-1001"});
  integer("controller.adc_rail_margin_codes", {"-1", "201"});
  integer("controller.frozen_lead_in_ticks", {"-1", "1001"});
  integer("controller.frozen_window_ticks", {"-1", "1001"});
  number("controller.frozen_wheel_rate_margin_rad_s", {"-0.1", "11"});
  integer("controller.max_frozen_ticks", {"-1", "60001"});
  number("controller.ball_zero_offset_rad", {"-0.3", "0.3"});
  number("controller.ball_sensor_v_per_rad", {"0", "51"});
  integer("controller.ball_sign", {"0", "2", "-2"});
  integer("controller.encoder_sign", {"0", "2"});
  integer("controller.max_main_loop_silence_ticks", {"-1", "10001"});
  // A real rig's parameters (issue 9, item 10: 1e-8 N m/A and 1e20 m/s^2 once
  // overflowed the loop's integer bounds).
  for (const char* prefix : {"controller.model.", "plant."}) {
    for (const char* p : {"wheel_inertia_kg_m2", "wheel_radius_m", "ball_mass_kg", "ball_radius_m",
                          "armature_resistance_ohm", "motor_constant_n_m_per_a", "gravity_m_s2"}) {
      number(std::string(prefix) + p, {"0", "1e20"});
    }
    number(std::string(prefix) + "motor_constant_n_m_per_a", {"0", "1e20", "1e-8"});
  }
  m["sensors.quantize"] = {Kind::kBoolean, {}};
  number("sensors.ball_noise_std_rad", {"-0.1", "2"});
  integer("sensors.seed", {"-1"});
  integer("sensors.encoder_offset_counts", {"-1", "65536"});
  m["sensors.wheel_origin"] = {Kind::kString, each("sensors.wheel_origin", {"\"home\"", "ZEROED"})};
  number("sensors.encoder_index_rad", {"3.2", "-3.2"});
  integer("actuator.output_delay_ticks", {"2", "-1"});
  number("timing.tick_jitter_s", {"-1e-4", "0.0005"});
  m["disturbance.tap_time_s"] = {
      Kind::kNumbers,
      {{"disturbance.tap_time_s=[-1.0]", "disturbance.tap_theta1_dot_rad_s=[0.1]"},
       {"disturbance.tap_time_s=[3601]", "disturbance.tap_theta1_dot_rad_s=[0.1]"}}};
  m["disturbance.tap_theta1_dot_rad_s"] = {
      Kind::kNumbers,
      {{"disturbance.tap_theta1_dot_rad_s=[1.0]"},
       {"disturbance.tap_time_s=[1.0]", "disturbance.tap_theta1_dot_rad_s=[101]"}}};
  m["disturbance.tap_theta2_dot_rad_s"] = {
      Kind::kNumbers,
      {{"disturbance.tap_time_s=[1.0]", "disturbance.tap_theta1_dot_rad_s=[0.1]", "disturbance.tap_theta2_dot_rad_s=[1, 2]"},
       {"disturbance.tap_time_s=[1.0]", "disturbance.tap_theta1_dot_rad_s=[0.1]", "disturbance.tap_theta2_dot_rad_s=[1001]"}}};
  for (const char* t : {"adc_rail", "adc_stuck", "adc_timeout", "ball_jump", "noise_burst", "encoder_jump", "encoder_missed",
                        "dac_stuck", "weak_amplifier", "skip_ticks", "overrun"}) {
    number(std::string("faults.") + t + "_time_s", {"3601"});
  }
  integer("faults.adc_rail_code", {"-1", "4096"});
  number("faults.ball_jump_rad", {"0", "4"});
  number("faults.noise_burst_duration_s", {"0", "-1"});
  number("faults.noise_burst_std_rad", {"0", "11"});
  integer("faults.encoder_jump_counts", {"0", "40000"});
  integer("faults.encoder_missed_counts", {"0", "-5"});
  number("faults.weak_amplifier_limit_v", {"0", "20"});
  integer("faults.skip_ticks_count", {"0", "1001"});
  number("mismatch.time_s", {"-1", "3601"});
  for (const char* p : {"wheel_inertia", "motor_constant", "armature_resistance", "ball_mass", "ball_radius"}) {
    // -0.9999: the changed plant is no rig any more (named by the fraction, not by plant.*).
    number(std::string("mismatch.") + p + "_fraction", {"-1", "11", "-0.9999"});
  }
  number("integrator.relative_tolerance", {"0.5", "1e-15"});
  // 1e-300 passed validation and failed in ERKStep's error test (issue 9).
  number("integrator.absolute_tolerance", {"0", "-1", "1e-300", "1e-15", "0.01"});
  number("settling.fraction", {"0", "1"});
  number("settling.min_band_rad", {"-1", "2"});
  number("settling.hold_s", {"-1", "3601"});
  m["output.plots"] = {Kind::kBoolean, {}};
  // The rig's effects (issue 12): 0 is "off" where the range starts above it.
  number("plant.armature_inductance_h", {"-1e-3", "1e-6", "0.2"});
  number("plant.wheel_coulomb_friction_n_m", {"-0.01", "0.6"});
  number("plant.wheel_viscous_friction_n_m_s", {"-1e-4", "0.2"});
  number("plant.ball_rolling_resistance_m", {"-1e-5", "2e-3"});
  number("plant.friction_smoothing_rad_s", {"0", "5e-5", "2"});
  m["plant.ball_on_wheel"] = {Kind::kBoolean, {}};
  number("actuator.current_limit_a", {"-2.75", "0.05", "101"});
  m["sensors.ball_polynomial"] = {
      Kind::kNumbers,
      each("sensors.ball_polynomial", {"[]", "[0, 1, 0, 0, 0, 0, 0]", "[0.3, 1]", "[0, 3]", "[0, 1, 11]", "[0, 1, 0, -2]"})};
  number("sensors.ball_filter_cutoff_hz", {"-1", "0.5", "20000"});
  number("sensors.ball_glitch_rate_hz", {"-1", "1001"});
  number("sensors.ball_glitch_duration_s", {"0", "2e-3"});
  m["openloop.time_s"] = {Kind::kNumbers,
                          {{"openloop.time_s=[1, 0]", "openloop.voltage_v=[1, 1]"},
                           {"openloop.time_s=[-1]", "openloop.voltage_v=[1]"},
                           {"run.mode=open_loop"}}};
  m["openloop.voltage_v"] = {Kind::kNumbers,
                             {{"openloop.time_s=[0]", "openloop.voltage_v=[21]"}, {"openloop.voltage_v=[1, 2]"}}};
  return m;
}

const std::map<std::string, KeySpec>& expected_keys() {
  static const std::map<std::string, KeySpec> m = make_expected_keys();
  return m;
}

/// The keys `ballwheel-sim keys` prints (its markdown table's first column).
std::vector<std::string> listed_keys() {
  const Outcome o = run("keys");
  EXPECT_EQ(o.exit_code, 0);
  std::vector<std::string> keys;
  std::istringstream lines(o.out);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind("| `", 0) != 0) continue;
    const auto end = line.find('`', 3);
    keys.push_back(line.substr(3, end - 3));
  }
  return keys;
}

std::string set_args(const std::vector<std::string>& sets) {
  std::string a = "run";
  for (const std::string& s : sets) a += " --set " + quoted(s);
  return a;
}

/// A file that sets key = value in its table ("a.b.c" -> [a.b] c = value).
fs::path file_setting(const std::string& key, const std::string& value) {
  const auto dot = key.rfind('.');
  return write_file("key.toml", "[" + key.substr(0, dot) + "]\n" + key.substr(dot + 1) + " = " + value + "\n");
}

TEST(RobustInput, EveryListedKeyIsInTheTableAndViceVersa) {
  const std::vector<std::string> keys = listed_keys();
  const std::map<std::string, KeySpec> table = expected_keys();
  ASSERT_GE(keys.size(), 60U);
  std::set<std::string> listed(keys.begin(), keys.end());
  for (const std::string& k : keys) EXPECT_EQ(table.count(k), 1U) << k << ": listed by `keys`, no row here";
  for (const auto& [k, spec] : table) EXPECT_EQ(listed.count(k), 1U) << k << ": a row here, not listed by `keys`";
}

TEST(RobustInput, EveryKeyRejectsTheWrongTypeOnTheCommandLineAndInAFile) {
  for (const std::string& key : listed_keys()) {
    const auto it = expected_keys().find(key);
    if (it == expected_keys().end()) continue;  // reported by the test above
    // Every wrong type through --set, the first also through a file (the same
    // setter behind both; the file path adds the table walk and the source line).
    const std::vector<std::string> values = wrong_types(it->second.kind);
    for (const std::string& v : values) expect_rejected(set_args({key + "=" + v}), key, key + " = " + v + " (--set)");
    expect_rejected("run " + quoted(file_setting(key, values.front()).string()), key,
                    key + " = " + values.front() + " (file)");
  }
}

TEST(RobustInput, EveryKeyRejectsAnEmptyValue) {
  // --set KEY= : the value is empty. (In a file, `key =` is not TOML: the
  // file test below covers it.)
  for (const std::string& key : listed_keys()) expect_rejected(set_args({key + "="}), key, key + "= (empty)");
  expect_rejected("run " + quoted(write_file("novalue.toml", "[run]\nduration_s =\n").string()), "novalue.toml:2",
                  "a key without a value in a file");
}

TEST(RobustInput, EveryNumberKeyRejectsNonFiniteValues) {
  for (const std::string& key : listed_keys()) {
    const auto it = expected_keys().find(key);
    if (it == expected_keys().end() || it->second.kind != Kind::kNumber) continue;
    for (const char* v : {"nan", "inf", "-inf"}) expect_rejected(set_args({key + "=" + v}), key, key + " = " + v);
  }
}

TEST(RobustInput, EveryKeyWithARangeRejectsValuesOutsideIt) {
  int cases = 0;
  for (const std::string& key : listed_keys()) {
    const auto it = expected_keys().find(key);
    if (it == expected_keys().end()) continue;
    for (const auto& sets : it->second.out_of_range) {
      std::string what;
      for (const std::string& s : sets) what += s + " ";
      expect_rejected(set_args(sets), key, what);
      ++cases;
    }
  }
  EXPECT_GT(cases, 140);
}

TEST(RobustInput, UnknownKeysAndTablesAreNamed) {
  expect_rejected(set_args({"run.nope=1"}), "run.nope", "unknown key in a known table");
  expect_rejected(set_args({"nosuch=1"}), "nosuch", "unknown top-level key");
  expect_rejected(set_args({"faults.adc_rail=1"}), "faults.adc_rail", "a prefix of a key");
  expect_rejected("run " + quoted(write_file("k.toml", "[initial]\nomega = 1\n").string()), "initial.omega",
                  "unknown key in a file");
  expect_rejected("run " + quoted(write_file("t.toml", "[fault]\nadc_rail_time_s = 1\n").string()), "fault",
                  "unknown table in a file");
  expect_rejected("run " + quoted(write_file("kt.toml", "[run.duration_s]\nx = 1\n").string()), "run.duration_s",
                  "a key used as a table");
  expect_rejected("run " + quoted(write_file("tk.toml", "run = 5\n").string()), "run", "a table used as a key");
}

TEST(RobustInput, MalformedArgumentsAreBadInput) {
  expect_rejected("run --set novalue", "--set", "--set without '='");
  expect_rejected("run --set =1", "--set", "--set without a key");
  expect_rejected("run --set", "--set", "--set without an argument", true);
  expect_rejected("run --bogus", "--bogus", "an unknown flag");
  // A misspelt subcommand is named, with the ones there are.
  expect_rejected("frobnicate", "unknown subcommand 'frobnicate'", "an unknown subcommand");
  expect_rejected("rnu", "unknown subcommand 'rnu' (one of: run,", "a misspelt subcommand");
  expect_rejected("run /nonexistent/s.toml", "/nonexistent/s.toml", "a missing file");
  expect_rejected("run " + quoted(work_dir().string()), work_dir().string(), "a directory as the scenario");
}

TEST(RobustInput, EmptyAndBinaryFilesAreBadInput) {
  expect_rejected("run " + quoted(write_file("empty.toml", "").string()), "empty.toml", "an empty file");
  expect_rejected("run " + quoted(write_file("comments.toml", "# nothing\n\n").string()), "comments.toml",
                  "a file of comments only");
  std::string bytes;
  for (int i = 0; i < 512; ++i) bytes.push_back(static_cast<char>((i * 131 + 7) % 256));  // all 256 values, NUL too
  expect_rejected("run " + quoted(write_file("binary.toml", bytes).string()), "binary.toml", "binary bytes");
  expect_rejected("run " + quoted(write_file("zip.toml", std::string("PK\x03\x04\0\0\x14\0", 8) + "[run]").string()),
                  "zip.toml", "a zip header");
  expect_rejected("run " + quoted(write_file("utf16.toml", std::string("\xff\xfe[\0r\0u\0n\0]\0", 12)).string()),
                  "utf16.toml", "UTF-16 text");
  expect_rejected("run " + quoted(write_file("crlf.toml", "[run]\r\nduration_s = = 1\r\n").string()), "crlf.toml",
                  "a malformed file with CRLF line ends");
}

// Issue 9: a header of 40,000 dotted keys (an 80 KB file) overflowed toml++'s
// stack (SIGSEGV). Nesting and length are bounded before any parser sees the
// text, in a file and in a --set value, by the real scenarios' needs
// (controller.model.ball_mass_kg: 3 levels).
TEST(RobustInput, DeepOrLongInputIsRefusedBeforeParsing) {
  std::string header = "[a";
  for (int i = 0; i < 40000; ++i) header += ".a";
  expect_rejected("run " + quoted(write_file("deep.toml", header + "]\nx = 1\n").string()), "deep.toml:1",
                  "the issue's 40,000 dotted keys");
  expect_rejected("run " + quoted(write_file("deepkey.toml", "[run]\n" + header.substr(1) + " = 1\n").string()),
                  "deepkey.toml:2", "a dotted key 40,000 deep");
  expect_rejected("run " + quoted(write_file("deeparray.toml", "[disturbance]\ntap_time_s = " + std::string(200, '[') +
                                                                   std::string(200, ']') + "\n").string()),
                  "deeparray.toml:2", "arrays nested 200 deep");
  std::string inline_tables = "x = ";
  for (int i = 0; i < 200; ++i) inline_tables += "{ a = ";
  inline_tables += "1" + std::string(200, '}');
  expect_rejected("run " + quoted(write_file("deepinline.toml", "[run]\n" + inline_tables + "\n").string()),
                  "deepinline.toml:2", "inline tables nested 200 deep");
  expect_rejected(set_args({"disturbance.tap_time_s=" + std::string(2000, '[') + std::string(2000, ']')}),
                  "disturbance.tap_time_s", "a --set value nested 2000 deep");
  expect_rejected(set_args({"run.mode={" + header.substr(1) + " = 1}"}), "run.mode", "dotted keys in a --set value");
  expect_rejected(set_args({"run.mode=" + std::string(20000, 'a')}), "run.mode", "a 20 KB --set value");
  expect_rejected("run " + quoted(write_file("long.toml", "[run]\n" + std::string(300 * 1024, '#') + "\n").string()),
                  "long.toml", "a 300 KB file");
  // The shipped scenarios are 3 levels deep and pass: nothing real is refused.
  const std::string scenarios = BALLWHEEL_SCENARIO_DIR;
  for (const char* f : {"paper_experiment.toml", "fig10_ball_leaves.toml", "saturation_boundary.toml"}) {
    EXPECT_EQ(run("design " + quoted(scenarios + "/" + f) + " --set controller.model.ball_mass_kg=0.042").exit_code, 0)
        << f;
  }
}

// Issue 9: error messages echoed raw input: newlines, ANSI and OSC escapes,
// megabytes on one line, a key cut at a NUL. What is echoed is quoted,
// escaped (\xNN) and cut short; expect_rejected() checks one printable line
// under 800 characters.
TEST(RobustInput, EchoedInputIsEscapedAndCutShort) {
  const std::string hostile = "a\nb\r\x1b[31mred\x1b]0;title\x07 \x7f end";
  expect_rejected(set_args({"run.mode=" + hostile}), "run.mode", "control characters in a value");
  expect_rejected(set_args({hostile + "=1"}), "a\\x0ab\\x0d\\x1b[31mred", "control characters in a key");
  expect_rejected(set_args({"controller.poles=" + hostile + ",-1,-2,-3"}), "controller.poles", "in a pole");
  expect_rejected("run " + quoted(write_file("nul.toml", "[run]\n\"x\\u0000y\" = 1\n").string()), "run.x\\x00y",
                  "a key with a NUL in a file (what() used to end at it)");
  expect_rejected("run " + quoted(write_file("bigvalue.toml", "[run]\nmode = \"" + std::string(200000, 'a') + "\"\n")
                                      .string()),
                  "run.mode", "a 200 KB string in a file");
  expect_rejected("sweep --x " + quoted("theta1:" + hostile + ":1:3") + " --y theta2:0:1:2", "--x",
                  "control characters in an option", true);
  // The --out path itself is echoed the same way.
  const fs::path odd = work_dir() / "odd\x1b[2Jname";
  fs::create_directories(odd);
  std::ofstream(odd / "notes.txt") << "x";
  const Outcome o = run("run --set run.duration_s=0.01 --no-plots --out " + quoted(odd.string()));
  EXPECT_EQ(o.exit_code, 2) << o.err;
  EXPECT_NE(o.err.find("odd\\x1b[2Jname"), std::string::npos) << o.err;
  EXPECT_EQ(o.err.find('\x1b'), std::string::npos) << o.err;
}

// Issue 9, small ones: an unreadable file was "not valid TOML at 0:0";
// "--seed -1" wrapped to 2^64 - 1; "--runs -1" was reported as
// 18446744073709551615.
TEST(RobustInput, UnreadableFilesAndNegativeCountsAreNamedAsSuch) {
  const fs::path locked = write_file("locked.toml", "[run]\nduration_s = 1\n");
  fs::permissions(locked, fs::perms::none);
  // root reads any file: drop to nobody for this one (setpriv, util-linux).
  const std::string as_user = ::geteuid() == 0 ? "setpriv --reuid=65534 --regid=65534 --clear-groups " : "";
  const fs::path out = work_dir() / "locked_out";
  const std::string cmd = as_user + "'" + kExe + "' run " + quoted(locked.string()) + " --out " + quoted(out.string()) +
                          " 2>" + quoted((work_dir() / "locked.err").string()) + " </dev/null";
  const int status = std::system(cmd.c_str());
  const std::string err = slurp(work_dir() / "locked.err");
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 2) << err;
  EXPECT_NE(err.find("locked.toml: cannot read the scenario file: permission denied"), std::string::npos) << err;
  EXPECT_EQ(err.find("TOML"), std::string::npos) << err;
  expect_rejected("run /proc/self/mem", "/proc/self/mem: cannot read the scenario file", "a read error");
  const std::string fifo = (work_dir() / "fifo.toml").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  expect_rejected("run " + quoted(fifo), "not a regular file", "a FIFO (no writer: must not hang)");

  const std::string grid = " --x theta1:-0.1:0.1:2 --y theta2:0:1:2 --set run.duration_s=0.01";
  expect_rejected("sweep" + grid + " --seed -1", "--seed: must be an integer in 0..18446744073709551615 (got '-1')",
                  "a negative seed", true);
  expect_rejected("sweep" + grid + " --seed 18446744073709551616", "--seed", "2^64", true);
  expect_rejected("sweep" + grid + " --seed 1e3", "--seed", "an exponent", true);
  expect_rejected("sweep" + grid + " --threads 0", "--threads: must be an integer in 1..1024", "no threads", true);
  expect_rejected("sweep" + grid + " --threads 5000", "--threads", "more than 1024 threads", true);
  expect_rejected("montecarlo --spread all=0.1 --runs -1", "--runs: must be an integer in 1..10000000 (got '-1')",
                  "negative runs", true);
  expect_rejected("montecarlo --spread all=0.1 --runs 10 --bins -3", "--bins", "negative bins", true);
}

}  // namespace
