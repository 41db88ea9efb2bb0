// ballwheel-sim identify (host_sim/identify*.hpp) on logs made with known parameters
// and known noise: the estimates fall inside the confidence intervals they report, as
// often as the confidence says (a coverage test over many noise draws), from logs of
// the closed-form systems and from the simulator's own trajectory.csv; the TOML block
// is a scenario `run` accepts; and a log that cannot give an estimate (too few samples,
// an input that does not vary, parameters it cannot tell apart, a malformed CSV) is
// refused with one line, not answered with a number.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <sstream>
#include <string>
#include <vector>

#include "ballwheel/hal/host/seeded_noise.hpp"
#include "ballwheel/sim/csv_table.hpp"
#include "ballwheel/sim/identify.hpp"
#include "ballwheel/sim/identify_log.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "sim_helpers.hpp"

namespace {

namespace fs = std::filesystem;
namespace id = ballwheel::sim::identify;
using ballwheel::hal::host::SeededNoise;
using ballwheel::simtest::Table1;

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

bool covers(const id::Estimate& e, double truth) { return e.ci_low <= truth && truth <= e.ci_high; }

const id::Estimate& named(const id::Fit& f, const std::string& name) {
  for (const id::Estimate& e : f.estimates) {
    if (e.name == name) return e;
  }
  ADD_FAILURE() << "no estimate " << name;
  return f.estimates.front();
}

/// Debug builds (the asan preset) run a third of the trials: the calibration is checked in
/// Release, memory safety in both.
#ifdef NDEBUG
constexpr int kTrialShare = 3;
#else
constexpr int kTrialShare = 1;
#endif

/// Runs trials and checks that the 95 % intervals of each named estimate cover the truth as
/// often as they claim: at least 95 % less 3.2 binomial standard deviations (88.8 % for 100
/// trials, 91.0 % for 300), and, with 100 trials or more, at most 99.5 % (every one of 100 95 %
/// intervals covering happens 6 times in 1000). A biased estimator or a wrong standard error fails.
void expect_coverage(int full_trials, const std::function<id::Fit(SeededNoise&)>& trial,
                     const std::vector<std::pair<std::string, double>>& truths) {
  const int trials = std::max(20, full_trials * kTrialShare / 3);
  const double lower = 0.95 - 3.2 * std::sqrt(0.95 * 0.05 / trials);
  const double upper = trials >= 100 ? 0.995 : 1.0;
  std::vector<int> hits(truths.size(), 0);
  std::vector<double> se(truths.size(), 0.0);
  std::vector<double> err2(truths.size(), 0.0);
  SeededNoise noise(2024);
  for (int i = 0; i < trials; ++i) {
    const id::Fit f = trial(noise);
    for (std::size_t k = 0; k < truths.size(); ++k) {
      const id::Estimate& e = named(f, truths[k].first);
      hits[k] += covers(e, truths[k].second) ? 1 : 0;
      se[k] += e.std_error / trials;
      err2[k] += (e.value - truths[k].second) * (e.value - truths[k].second) / trials;
    }
  }
  for (std::size_t k = 0; k < truths.size(); ++k) {
    const double rate = static_cast<double>(hits[k]) / trials;
    // For docs/identification.md: the reported standard error against the actual scatter.
    std::printf("  %-22s true %-10.6g mean reported s.e. %-10.3g rms error %-10.3g 95 %% intervals cover: %.1f %%\n",
                truths[k].first.c_str(), truths[k].second, se[k], std::sqrt(err2[k]), 100.0 * rate);
    EXPECT_GE(rate, lower) << truths[k].first;
    EXPECT_LE(rate, upper) << truths[k].first;
  }
}

// Fig. 3: 15 protractor readings in [-0.4, 0.4] rad, a voltmeter with 20 mV of noise.
TEST(IdentifySensor, TheIntervalsCoverTheTrueSensitivityAndZeroAsOftenAsTheySay) {
  const double S = 9.2;
  const double v0 = 0.05;
  expect_coverage(
      300,
      [&](SeededNoise& n) {
        std::vector<double> th;
        std::vector<double> v;
        for (int i = 0; i < 15; ++i) {
          th.push_back(-0.4 + 0.8 * i / 14.0);
          v.push_back(S * th.back() + v0 + 0.02 * n.standard_normal());
        }
        return id::fit_sensor(th, v, 1, 0.95, 9.2);
      },
      {{"sensitivity (c1)", S}, {"zero (c0)", v0}, {"zero angle (-c0/c1)", -v0 / S}});
}

TEST(IdentifySensor, ACubicTermIsFoundAndTheResidualsAreReported) {
  SeededNoise n(5);
  std::vector<double> th;
  std::vector<double> v;
  for (int i = 0; i < 31; ++i) {
    th.push_back(-0.6 + 1.2 * i / 30.0);
    v.push_back(9.2 * th.back() - 1.5 * std::pow(th.back(), 3) + 0.005 * n.standard_normal());
  }
  const id::Fit linear = id::fit_sensor(th, v, 1, 0.95, 9.2);
  const id::Fit cubic = id::fit_sensor(th, v, 3, 0.95, 9.2);
  ASSERT_EQ(cubic.residuals.size(), 31U);
  EXPECT_GT(linear.residual_rms, 5.0 * cubic.residual_rms);  // the straight line misses the cubic
  EXPECT_TRUE(covers(named(cubic, "c3"), -1.5));
  EXPECT_NEAR(cubic.residual_rms, 0.005, 0.002);
  ASSERT_EQ(cubic.keys.size(), 1U);
  EXPECT_EQ(cubic.keys[0].first, "ball_polynomial");
}

/// A first-order wheel response (ball removed) sampled at 1 ms: exact for u held between samples.
struct WheelLog {
  std::vector<double> t, u, w, th;
};
WheelLog wheel_log(double K, double R, double I, double seconds, const std::function<double(double)>& u_of_t) {
  WheelLog L;
  const double a = K * K / (R * I);
  double w = 0.0;
  double th = 0.0;
  const int n = static_cast<int>(seconds * 1000.0);
  for (int k = 0; k <= n; ++k) {
    const double t = k * 1e-3;
    const double u = u_of_t(t);
    L.t.push_back(t);
    L.u.push_back(u);
    L.w.push_back(w);
    L.th.push_back(th);
    const double e = std::exp(-a * 1e-3);
    const double ss = u / K;
    th += ss * 1e-3 + (w - ss) * (1.0 - e) / a;
    w = ss + (w - ss) * e;
  }
  return L;
}

double steps(double t) { return t < 0.5 ? 6.0 : (t < 1.2 ? -4.0 : (t < 2.0 ? 10.0 : 2.0)); }

TEST(IdentifyMotor, WithCurrentTheIntervalsCoverRaAndKm) {
  const WheelLog L = wheel_log(Table1::Km, Table1::Ra, Table1::Iw, 3.0, steps);
  expect_coverage(
      200,
      [&](SeededNoise& n) {
        std::vector<double> i;
        for (std::size_t k = 0; k < L.t.size(); ++k) {
          i.push_back((L.u[k] - Table1::Km * L.w[k]) / Table1::Ra + 0.05 * n.standard_normal());
        }
        return id::fit_motor_with_current(L.u, L.w, i, 0.95);
      },
      {{"R_a", Table1::Ra}, {"K_m", Table1::Km}});
}

TEST(IdentifyMotor, FromVoltageAndSpeedTheIntervalsCoverRaAndKm) {
  const WheelLog L = wheel_log(Table1::Km, Table1::Ra, Table1::Iw, 2.5, steps);
  expect_coverage(
      100,
      [&](SeededNoise& n) {
        id::WheelSignal s{L.t, L.w, false};
        for (double& v : s.value) v += 0.2 * n.standard_normal();  // rad/s
        return id::fit_motor_response(s, L.u, id::WheelKnowns{}, 0.95);
      },
      {{"R_a", Table1::Ra}, {"K_m", Table1::Km}});
}

TEST(IdentifyMotor, FromVoltageAndAngleTheIntervalsCoverRaAndKm) {
  const WheelLog L = wheel_log(Table1::Km, Table1::Ra, Table1::Iw, 2.5, steps);
  expect_coverage(
      100,
      [&](SeededNoise& n) {
        id::WheelSignal s{L.t, L.th, true};
        for (double& v : s.value) v += 2e-3 * n.standard_normal();  // rad, a few encoder counts
        return id::fit_motor_response(s, L.u, id::WheelKnowns{}, 0.95);
      },
      {{"R_a", Table1::Ra}, {"K_m", Table1::Km}});
}

/// A coast-down of the wheel alone in closed form: I w' = -T_c - b w while w > 0.
WheelLog coastdown_log(double tc, double b, double I, double w0, double seconds) {
  WheelLog L;
  const double beta = b / I;
  const double c = tc / b;
  const int n = static_cast<int>(seconds * 1000.0);
  for (int k = 0; k <= n; ++k) {
    const double t = k * 1e-3;
    L.t.push_back(t);
    L.u.push_back(0.0);
    L.w.push_back((w0 + c) * std::exp(-beta * t) - c);
    L.th.push_back((w0 + c) * (1.0 - std::exp(-beta * t)) / beta - c * t);
  }
  return L;
}

TEST(IdentifyFriction, CoastDownIntervalsCoverCoulombAndViscous) {
  const double tc = 0.004;
  const double b = 3e-5;
  const WheelLog L = coastdown_log(tc, b, Table1::Iw, 40.0, 4.0);
  ASSERT_GT(L.w.back(), 1.0);
  expect_coverage(
      100,
      [&](SeededNoise& n) {
        id::WheelSignal s{L.t, L.w, false};
        for (double& v : s.value) v += 0.1 * n.standard_normal();
        return id::fit_friction_coastdown(s, Table1::Iw, 0.95);
      },
      {{"T_c", tc}, {"b", b}});
}

TEST(IdentifyFriction, SlowRampIntervalsCoverCoulombAndViscous) {
  const double tc = 0.004;
  const double b = 3e-5;
  expect_coverage(
      100,
      [&](SeededNoise& n) {
        std::vector<double> t;
        std::vector<double> w;
        std::vector<double> torque;
        for (int k = 0; k <= 10000; ++k) {
          t.push_back(k * 1e-3);
          // A slow sine of speed, +-60 rad/s with a 10 s period.
          const double om = 2.0 * std::acos(-1.0) / 10.0;
          w.push_back(60.0 * std::sin(om * t.back()));
          const double wdot = 60.0 * om * std::cos(om * t.back());
          torque.push_back(tc * (w.back() > 0 ? 1.0 : -1.0) + b * w.back() + Table1::Iw * wdot +
                           2e-4 * n.standard_normal());
        }
        return id::fit_friction_ramp(t, w, torque, Table1::Iw, 1.0, 0.95);
      },
      {{"T_c", tc}, {"b", b}});
}

// ---------------------------------------------------------------------------
// From the simulator's own logs (trajectory.csv), through the command's CSV path.

fs::path scratch() {
  static const fs::path d = [] {
    const fs::path p = fs::temp_directory_path() / ("ballwheel_identify_test_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

/// Simulates a scenario and writes its trajectory.csv with Gaussian noise added to some columns.
fs::path simulated_log(const std::string& name, const std::vector<std::string>& sets,
                       const std::vector<std::pair<std::string, double>>& noise, std::uint64_t seed) {
  const ballwheel::sim::RunResult r = ballwheel::sim::simulate(ballwheel::sim::load_scenario("", sets));
  std::ostringstream csv;
  ballwheel::sim::write_csv(csv, r);
  const ballwheel::sim::CsvTable t = ballwheel::sim::CsvTable::parse(csv.str(), name);
  SeededNoise n(seed);
  std::vector<std::vector<double>> cols;
  for (const std::string& c : t.columns()) cols.push_back(t.number(c));
  for (const auto& [column, sd] : noise) {
    const auto it = std::find(t.columns().begin(), t.columns().end(), column);
    for (double& v : cols[static_cast<std::size_t>(it - t.columns().begin())]) v += sd * n.standard_normal();
  }
  const fs::path p = scratch() / name;
  std::ofstream f(p);
  for (std::size_t j = 0; j < t.columns().size(); ++j) f << (j ? "," : "") << t.columns()[j];
  f << "\n" << std::setprecision(17);
  for (std::size_t i = 0; i < t.rows(); ++i) {
    for (std::size_t j = 0; j < cols.size(); ++j) f << (j ? "," : "") << cols[j][i];
    f << "\n";
  }
  return p;
}

// One log, one noise draw: its 99.9 % interval (the coverage tests above check the intervals'
// calibration; a single 95 % interval misses one seed in twenty).
constexpr double kOneLog = 0.999;

TEST(IdentifyFromSimulatorLogs, MotorFromThePaperExperimentWithANoisyCurrent) {
  const fs::path log = simulated_log("paper.csv", {"run.duration_s=5", "initial.theta1_rad=-0.08", "initial.theta2_rad=0.08"},
                                     {{"i_A", 0.01}}, 7);
  id::LogRequest q;
  q.kind = "motor";
  q.log_path = log.string();
  q.confidence = kOneLog;
  const id::LogResult r = id::identify_log(q);
  EXPECT_TRUE(covers(named(r.fit, "R_a"), Table1::Ra)) << id::report(r.fit);
  EXPECT_TRUE(covers(named(r.fit, "K_m"), Table1::Km)) << id::report(r.fit);
  EXPECT_NE(r.source.find("current i_A"), std::string::npos);
}

TEST(IdentifyFromSimulatorLogs, MotorFromAnOpenLoopStepOfTheWheelAloneWithoutCurrent) {
  // Another motor than Table 1's, so that the fit cannot be right by default.
  const fs::path log = simulated_log(
      "open.csv",
      {"run.mode=open_loop", "plant.ball_on_wheel=false", "openloop.time_s=[0, 0.6, 0.6, 1.4, 1.4]",
       "openloop.voltage_v=[5, 5, -8, -8, 3]", "run.duration_s=2.5", "plant.armature_resistance_ohm=0.8",
       "plant.motor_constant_n_m_per_a=0.07"},
      {{"theta2dot_rad_s", 0.1}}, 8);
  id::LogRequest q;
  q.kind = "motor";
  q.log_path = log.string();
  q.no_current = true;
  q.confidence = kOneLog;
  const id::LogResult r = id::identify_log(q);
  EXPECT_TRUE(covers(named(r.fit, "R_a"), 0.8)) << id::report(r.fit);
  EXPECT_TRUE(covers(named(r.fit, "K_m"), 0.07)) << id::report(r.fit);
  EXPECT_LT(named(r.fit, "R_a").std_error, 0.01);
}

TEST(IdentifyFromSimulatorLogs, FrictionFromTheSimulatedCoastDown) {
  const fs::path log = simulated_log(
      "coast.csv",
      {"plant.ball_on_wheel=false", "initial.theta2_dot_rad_s=60", "plant.wheel_coulomb_friction_n_m=0.005",
       "plant.wheel_viscous_friction_n_m_s=4e-5", "run.duration_s=12"},
      {{"theta2dot_rad_s", 0.05}}, 9);
  id::LogRequest q;
  q.kind = "friction";
  q.log_path = log.string();
  q.confidence = kOneLog;
  const id::LogResult r = id::identify_log(q);
  EXPECT_TRUE(covers(named(r.fit, "T_c"), 0.005)) << id::report(r.fit);
  EXPECT_TRUE(covers(named(r.fit, "b"), 4e-5)) << id::report(r.fit);
  // The block `run` accepts, with the estimates in it.
  const fs::path toml = scratch() / "friction.toml";
  id::write_identify_file(toml.string(), r.toml);
  const ballwheel::sim::Scenario s = ballwheel::sim::load_scenario(toml.string(), {});
  EXPECT_EQ(s.rig.wheel_coulomb_friction_n_m, named(r.fit, "T_c").value);
  EXPECT_EQ(s.rig.wheel_viscous_friction_n_m_s, named(r.fit, "b").value);
  // Written again over its own file: allowed; over a file identify did not write: refused.
  EXPECT_NO_THROW(id::write_identify_file(toml.string(), r.toml));
  const fs::path other = scratch() / "notes.toml";
  std::ofstream(other) << "[run]\nduration_s = 1\n";
  EXPECT_THROW(id::write_identify_file(other.string(), r.toml), ballwheel::sim::OutputDirError);
  EXPECT_EQ(slurp(other), "[run]\nduration_s = 1\n");
}

// ---------------------------------------------------------------------------
// Logs that cannot give an estimate: one line, no number.

/// The error's message (one line), or "" if f did not throw the expected type.
template <typename E, typename F>
std::string error_of(F f) {
  try {
    (void)f();
  } catch (const E& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    return m;
  }
  ADD_FAILURE() << "no error";
  return "";
}

TEST(IdentifyErrors, TooFewSamples) {
  const std::string m = error_of<id::IdentifyError>([] { return id::fit_sensor({0.1, 0.2, 0.3}, {0.9, 1.8, 2.8}, 1, 0.95, 9.2); });
  EXPECT_NE(m.find("too few samples: 3"), std::string::npos) << m;
  const std::string c = error_of<id::IdentifyError>([] { return id::fit_motor_with_current({1.0, 2.0, 3.0}, {1, 2, 4}, {1, 1, 1}, 0.95); });
  EXPECT_NE(c.find("too few samples"), std::string::npos) << c;
}

TEST(IdentifyErrors, ConstantInput) {
  const std::vector<double> same(15, 0.2);
  const std::vector<double> v(15, 1.84);
  EXPECT_NE(error_of<id::IdentifyError>([&] { return id::fit_sensor(same, v, 1, 0.95, 9.2); }).find("constant input"),
            std::string::npos);
  const std::vector<double> u(100, 5.0);
  const std::vector<double> w(100, 20.0);
  const std::vector<double> i(100, 5.6);
  EXPECT_NE(error_of<id::IdentifyError>([&] { return id::fit_motor_with_current(u, w, i, 0.95); }).find("constant input"),
            std::string::npos);
  // A coast-down log of a wheel at rest, and a response log without any voltage.
  std::vector<double> t;
  for (int k = 0; k < 100; ++k) t.push_back(k * 1e-3);
  const id::WheelSignal still{t, std::vector<double>(100, 0.0), false};
  EXPECT_NE(error_of<id::IdentifyError>([&] { return id::fit_friction_coastdown(still, 1.71e-3, 0.95); }).find("constant input"),
            std::string::npos);
  EXPECT_NE(error_of<id::IdentifyError>([&] {
              return id::fit_motor_response(still, std::vector<double>(100, 0.0), id::WheelKnowns{}, 0.95);
            }).find("constant input"),
            std::string::npos);
}

TEST(IdentifyErrors, RankDeficiency) {
  // The voltage always proportional to the speed (the wheel at its no-load speed throughout):
  // R_a and K_m cannot be told apart.
  std::vector<double> u;
  std::vector<double> w;
  std::vector<double> i;
  for (int k = 0; k < 200; ++k) {
    w.push_back(10.0 + 0.1 * k);
    u.push_back(0.07 * w.back());
    i.push_back((u.back() - Table1::Km * w.back()) / Table1::Ra);
  }
  const std::string m = error_of<id::IdentifyError>([&] { return id::fit_motor_with_current(u, w, i, 0.95); });
  EXPECT_NE(m.find("rank deficient"), std::string::npos) << m;
  EXPECT_NE(m.find("R_a"), std::string::npos) << m;
  EXPECT_NE(m.find("K_m"), std::string::npos) << m;
}

TEST(IdentifyErrors, AMalformedLogIsRefusedNamingTheLine) {
  const auto parse = [](const std::string& text) { return ballwheel::sim::CsvTable::parse(text, "log.csv"); };
  using ballwheel::sim::CsvError;
  EXPECT_NE(error_of<CsvError>([&] { return parse(""); }).find("no header"), std::string::npos);
  EXPECT_NE(error_of<CsvError>([&] { return parse("a,b\n1,2\n3\n"); }).find("log.csv:3: 1 fields where the header has 2"),
            std::string::npos);
  EXPECT_NE(error_of<CsvError>([&] { return parse("a,a\n1,2\n"); }).find("appears twice"), std::string::npos);
  EXPECT_NE(error_of<CsvError>([&] { return parse("a,b c\n1,2\n"); }).find("not letters"), std::string::npos);
  EXPECT_NE(error_of<CsvError>([&] { return parse(std::string("a\n1\x01\n")); }).find("not printable"), std::string::npos);
  EXPECT_NE(error_of<CsvError>([&] { return parse("a,b\n1,\"2\n"); }).find("not closed"), std::string::npos);
  const ballwheel::sim::CsvTable t = parse("# a comment\nt_s,u_V,x\n0,1,hello\n0.001,nan,\"w\"\n0.002,1e400,3\n");
  EXPECT_EQ(t.rows(), 3U);
  EXPECT_NE(error_of<CsvError>([&] { return t.number("u_V"); }).find("log.csv:4: column 'u_V': 'nan' is not a finite number"),
            std::string::npos);
  EXPECT_NE(error_of<CsvError>([&] { return t.number("x"); }).find("'hello'"), std::string::npos);
  EXPECT_NE(error_of<CsvError>([&] { return t.number("i_A"); }).find("no column 'i_A'"), std::string::npos);
  EXPECT_EQ(t.number("t_s")[2], 0.002);  // the columns a fit does not use need not be numbers
  // A log whose times go backwards.
  const std::vector<double> t_back = {0.0, 0.002, 0.001};
  const id::WheelSignal s{t_back, {1.0, 2.0, 3.0}, false};
  EXPECT_NE(error_of<id::IdentifyError>([&] { return id::fit_friction_coastdown(s, 1.71e-3, 0.95); }).find("must increase"),
            std::string::npos);
}

}  // namespace
