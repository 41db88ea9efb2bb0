// The rig's effects (issue 12) through the simulator, against closed-form
// solutions of the simpler systems they reduce to and the energy balance:
//  - the wheel alone (plant.ball_on_wheel = false) driven open loop: the first-order motor of
//    (17), the second-order one with armature inductance, the current limit's constant
//    acceleration K_m I_max / I_w, and the friction coast-down, each in closed form;
//  - with the ball: the energy the paper's Lagrangian loses while coasting is the friction work
//    summary.json reports;
//  - the amplifier's current limit: never passed, and the time limited is the time the demand
//    exceeded it;
//  - the ball sensor: the loop reads p(theta1); the anti-aliasing filter's samples are those of
//    the exact discretisation of a first-order lag;
//  - a Coulomb torque turns the settled state into a limit cycle that does not decay;
//  - a limit that never acts changes nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/plant_model.hpp"
#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;
using simtest::Table1;

sim::RunResult run(const std::vector<std::string>& sets) { return sim::simulate(sim::load_scenario("", sets)); }

std::vector<std::string> wheel_alone_step(double u_v, double duration_s) {
  return {"run.mode=open_loop", "plant.ball_on_wheel=false", "openloop.time_s=[0.0]",
          "openloop.voltage_v=[" + std::to_string(u_v) + "]", "run.duration_s=" + std::to_string(duration_s)};
}

std::vector<std::string> with(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

TEST(RigEffects, EveryDefaultIsThePapersPlant) {
  const sim::Scenario s = sim::load_scenario("", {});
  sim::PlantConfig c{};
  c.parameters = s.plant;
  c.rig = s.rig;
  c.ball_on_wheel = s.ball_on_wheel;
  c.power_stage = s.sensors.power_stage;
  c.ball_sensor = s.sensors.ball_sensor;
  c.integrate_ball_filter = true;
  const sim::Plant plant(c, nullptr);
  EXPECT_TRUE(plant.paper_plant());
  EXPECT_EQ(plant.layout().dimension, 4U);
  EXPECT_TRUE(s.sensors.ball_sensor.linear());
  EXPECT_FALSE(s.sensors.ball_sensor.filtered());
  EXPECT_FALSE(s.sensors.power_stage.limits_current());
}

// (17) on the wheel alone: I_w w' = K_m (u - K_m w) / R_a, so w = (u / K_m)(1 - e^{-t / tau_m}),
// tau_m = R_a I_w / K_m^2 = 0.256 s.
TEST(RigEffects, WheelAloneFollowsTheFirstOrderMotor) {
  const double u = 6.0;
  const sim::RunResult r = run(wheel_alone_step(u, 1.0));
  const double tau_m = Table1::Ra * Table1::Iw / (Table1::Km * Table1::Km);
  ASSERT_EQ(r.rows.size(), 1001U);
  for (const sim::Row& row : r.rows) {
    const double w = u / Table1::Km * (1.0 - std::exp(-row.t_s / tau_m));
    EXPECT_NEAR(row.x[model::kTheta2Dot], w, 1e-7 * u / Table1::Km) << row.t_s;
    EXPECT_NEAR(row.current_a, (u - Table1::Km * w) / Table1::Ra, 1e-6) << row.t_s;
    EXPECT_EQ(row.x[model::kTheta1], 0.0);
    EXPECT_EQ(row.normal_force_n, 0.0);  // no ball
  }
  EXPECT_FALSE(r.separation.has_value());
}

// With inductance: L i' = u - R i - K w, I_w w' = K i. From rest, w(t) = (u / K)(1 + (l2 e^{l1 t} -
// l1 e^{l2 t}) / (l1 - l2)) with l1,2 the roots of L I s^2 + R I s + K^2 (real: overdamped), and
// i = I_w w' / K.
TEST(RigEffects, WheelAloneWithInductanceFollowsTheSecondOrderMotor) {
  const double u = 6.0;
  const double L = 5e-4;
  const sim::RunResult r = run(with(wheel_alone_step(u, 0.05), {"plant.armature_inductance_h=5e-4"}));
  const double a = L * Table1::Iw;
  const double b = Table1::Ra * Table1::Iw;
  const double c = Table1::Km * Table1::Km;
  const double d = std::sqrt(b * b - 4.0 * a * c);
  const double l1 = (-b + d) / (2.0 * a);
  const double l2 = (-b - d) / (2.0 * a);
  double worst_i = 0.0;
  for (const sim::Row& row : r.rows) {
    const double t = row.t_s;
    const double w = u / Table1::Km * (1.0 + (l2 * std::exp(l1 * t) - l1 * std::exp(l2 * t)) / (l1 - l2));
    const double wdot = u / Table1::Km * l1 * l2 * (std::exp(l1 * t) - std::exp(l2 * t)) / (l1 - l2);
    const double i = Table1::Iw * wdot / Table1::Km;
    EXPECT_NEAR(row.x[model::kTheta2Dot], w, 1e-8 * u / Table1::Km) << t;
    EXPECT_NEAR(row.current_a, i, 1e-6 * u / Table1::Ra) << t;
    worst_i = std::max(worst_i, std::fabs(row.current_a - (u - Table1::Km * w) / Table1::Ra));
  }
  // The inductance matters: the current lags (17)'s by up to u / R_a at the step.
  EXPECT_GT(worst_i, 0.5 * u / Table1::Ra);
  EXPECT_EQ(r.layout.dimension, 5U);
}

// At 20 V the demand (20 - K_m w) / R_a is 30 A: the stage delivers 2.75 A, the wheel accelerates
// at K_m I_max / I_w = 106 rad/s^2 until the demand falls below the limit (at w = 275 rad/s, 2.6 s).
TEST(RigEffects, TheCurrentLimitHoldsTheCurrentAndTheWheelAcceleratesUniformly) {
  const double limit = 2.75;
  const sim::RunResult r = run(with(wheel_alone_step(20.0, 1.0), {"actuator.current_limit_a=2.75"}));
  const double accel = Table1::Km * limit / Table1::Iw;
  for (const sim::Row& row : r.rows) {
    EXPECT_NEAR(row.x[model::kTheta2Dot], accel * row.t_s, 1e-9 * accel) << row.t_s;
    EXPECT_EQ(row.current_a, limit) << row.t_s;
    EXPECT_TRUE(row.current_limited);
    EXPECT_NEAR(row.current_demand_a, (20.0 - Table1::Km * accel * row.t_s) / Table1::Ra, 1e-9);
  }
  const sim::Summary sm = sim::summarize(r);
  EXPECT_NEAR(sm.time_current_limited_s, 1.001, 1e-12);  // every row, 1 ms each
  EXPECT_NEAR(sm.peak_abs_current_demand_a, 20.0 / Table1::Ra, 1e-9);
  EXPECT_EQ(sm.peak_abs_current_a, limit);
}

// With inductance the limiter bounds the rate: the current rises at u / L until it meets the
// limit (10 us at 20 V / 0.5 mH), is held there to within its 20 us response, never above it.
TEST(RigEffects, WithInductanceTheCurrentRisesToTheLimitAndStaysBelowIt) {
  const double limit = 2.75;
  const sim::RunResult r = run(with(wheel_alone_step(20.0, 0.2), {"actuator.current_limit_a=2.75",
                                                                  "plant.armature_inductance_h=5e-4"}));
  const double accel = Table1::Km * limit / Table1::Iw;
  for (const sim::Row& row : r.rows) {
    EXPECT_LE(row.current_a, limit) << row.t_s;
    if (row.t_s >= 0.001) {
      EXPECT_NEAR(row.current_a, limit, 1e-6) << row.t_s;
      EXPECT_TRUE(row.current_limited) << row.t_s;
      // The wheel: K_m I_max / I_w, less the ~0.1 ms the current took to reach the limit.
      EXPECT_NEAR(row.x[model::kTheta2Dot], accel * row.t_s, accel * 1e-4) << row.t_s;
    }
  }
}

// The wheel coasting with friction: I w' = -T_c - b w (w > 0, well above v_s: tanh = 1 to 1e-17),
// w(t) = (w0 + T_c / b) e^{-b t / I} - T_c / b; the work is the kinetic energy lost.
TEST(RigEffects, TheWheelCoastsDownAsCoulombAndViscousFrictionSay) {
  const double tc = 0.004;
  const double bv = 2e-5;
  const double w0 = 20.0;
  const sim::RunResult r = run({"plant.ball_on_wheel=false", "initial.theta2_dot_rad_s=20",
                                "plant.wheel_coulomb_friction_n_m=0.004", "plant.wheel_viscous_friction_n_m_s=2e-5",
                                "run.duration_s=3"});
  EXPECT_NE(r.arm, firmware::ArmResult::kArmed);  // the sensor reads the rail: the loop does not arm
  for (const sim::Row& row : r.rows) {
    ASSERT_FALSE(row.amplifier_on);
    const double w = (w0 + tc / bv) * std::exp(-bv * row.t_s / Table1::Iw) - tc / bv;
    EXPECT_NEAR(row.x[model::kTheta2Dot], w, 1e-8 * w0) << row.t_s;
  }
  const double w_end = r.rows.back().x[model::kTheta2Dot];
  ASSERT_GT(w_end, 1.0);  // still turning: the closed form holds throughout
  const double lost = 0.5 * Table1::Iw * (w0 * w0 - w_end * w_end);
  EXPECT_NEAR(r.friction_work.wheel_j, lost, 1e-8 * lost);
  EXPECT_EQ(r.friction_work.ball_j, 0.0);
}

// With the ball on the wheel, coasting (the loop refuses to arm at 0.3 rad): the paper's energy
// falls by exactly the work of the wheel's friction and the ball's rolling resistance.
TEST(RigEffects, TheEnergyLostWhileCoastingIsTheFrictionWork) {
  const sim::RunResult r =
      run({"initial.theta1_rad=0.3", "initial.theta2_dot_rad_s=5", "plant.wheel_coulomb_friction_n_m=0.003",
           "plant.wheel_viscous_friction_n_m_s=1e-5", "plant.ball_rolling_resistance_m=1e-4", "run.duration_s=0.5"});
  ASSERT_NE(r.arm, firmware::ArmResult::kArmed);
  const double lost = simtest::energy_j(r.rows.front().x) - simtest::energy_j(r.rows.back().x);
  const double work = r.friction_work.wheel_j + r.friction_work.ball_j;
  EXPECT_GT(r.friction_work.wheel_j, 0.0);
  EXPECT_GT(r.friction_work.ball_j, 0.0);
  EXPECT_NEAR(lost, work, 1e-7 * work);
}

// paper_rig.toml: the paper's experiment with the rig's 2.75 A. The limit is never passed, and the
// rows counted as limited are exactly those whose demand (u - K_m theta2_dot) / R_a, from the
// CSV's own columns, exceeds it.
TEST(RigEffects, ThePaperRigIsCurrentLimitedWhereTheDemandExceedsTheLimit) {
  const sim::RunResult r = simtest::run_file("paper_rig.toml");
  EXPECT_EQ(r.scenario.sensors.power_stage.current_limit_a, 2.75);
  EXPECT_EQ(r.scenario.initial, (model::State<double>{-0.08, 0.0, 0.08, 0.0}));  // the paper's experiment
  std::size_t over = 0;
  for (const sim::Row& row : r.rows) {
    EXPECT_LE(std::fabs(row.current_a), 2.75);
    if (!row.amplifier_on) continue;
    const double demand = (row.u_v - Table1::Km * row.x[model::kTheta2Dot]) / Table1::Ra;
    EXPECT_NEAR(row.current_demand_a, demand, 1e-12);
    EXPECT_EQ(row.current_limited, std::fabs(demand) > 2.75) << row.t_s;
    over += std::fabs(demand) > 2.75 ? 1U : 0U;
  }
  const sim::Summary sm = sim::summarize(r);
  EXPECT_GT(over, 0U);  // the paper's experiment asks for more than 2.75 A at the start
  EXPECT_EQ(sm.current_limited_rows, over);
  EXPECT_NEAR(sm.time_current_limited_s, static_cast<double>(over) * 1e-3, 1e-12);
  EXPECT_TRUE(sm.initial.settled);
}

// Asked and delivered: with the 2.75 A limit, u_V is the voltage the loop asked of the
// amplifier and u_delivered_V what the stage put across the armature. LQR from the paper's
// start (ideal mode) asks 2.81 V at t = 0, where theta2_dot = 0: the clamped current makes the
// terminal voltage R_a I_max = 1.80 V. Wherever the limit acts, the delivered voltage is
// R_a i + K_m theta2_dot of (17), below the asked one; elsewhere the two are one. The CSV and
// summary.json carry both, the summary's peaks are the rows'.
TEST(RigEffects, WithTheCurrentLimitTheAskedAndTheDeliveredVoltageAreBothReported) {
  const sim::RunResult r = simtest::run_file("paper_rig.toml", {"run.mode=ideal", "controller.law=lqr",
                                                                "run.duration_s=2"});
  ASSERT_FALSE(r.rows.empty());
  const sim::Row& first = r.rows.front();
  EXPECT_NEAR(first.u_v, 2.81, 0.005);
  EXPECT_TRUE(first.current_limited);
  EXPECT_NEAR(first.delivered_v, Table1::Ra * 2.75, 1e-12);  // 1.803 V
  std::size_t limited = 0;
  double peak_asked = 0.0;
  double peak_delivered = 0.0;
  for (const sim::Row& row : r.rows) {
    if (row.event != sim::RowEvent::kTick) continue;
    peak_asked = std::max(peak_asked, std::fabs(row.u_v));
    peak_delivered = std::max(peak_delivered, std::fabs(row.delivered_v));
    if (row.current_limited) {
      ++limited;
      EXPECT_NEAR(row.delivered_v, Table1::Ra * row.current_a + Table1::Km * row.x[model::kTheta2Dot], 1e-12);
      EXPECT_LT(std::fabs(row.delivered_v), std::fabs(row.u_v)) << row.t_s;
    } else {
      EXPECT_EQ(row.delivered_v, row.u_v) << row.t_s;
    }
  }
  EXPECT_GT(limited, 10U);
  const sim::Summary sm = sim::summarize(r);
  EXPECT_EQ(sm.peak_abs_u_v, std::max(peak_asked, r.peak_abs_law_between_rows_v));  // ideal: peaks between rows count
  EXPECT_EQ(sm.peak_abs_delivered_v, peak_delivered);
  EXPECT_LT(sm.peak_abs_delivered_v, sm.peak_abs_u_v);
  const nlohmann::ordered_json j = sim::summary_json(r, sm);
  EXPECT_EQ(j["peak_abs_u_delivered_v"].get<double>(), peak_delivered);
  EXPECT_EQ(j["peak_abs_u_v"].get<double>(), sm.peak_abs_u_v);
  const std::vector<std::string> cols = sim::csv_columns(sim::ColumnSet::kSimulation);
  EXPECT_NE(std::find(cols.begin(), cols.end(), "u_delivered_V"), cols.end());
  EXPECT_NE(std::find(cols.begin(), cols.end(), "u_V"), cols.end());
}

// A limit far above every demand changes only rounding (sampled mode: no quantization to amplify it).
TEST(RigEffects, ALimitThatNeverActsChangesNothing) {
  const std::vector<std::string> base = {"run.mode=sampled", "run.duration_s=3"};
  const sim::RunResult a = simtest::run_file("paper_experiment.toml", base);
  const sim::RunResult b = simtest::run_file("paper_experiment.toml", with(base, {"actuator.current_limit_a=100"}));
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (std::size_t i = 0; i < a.rows.size(); ++i) {
    EXPECT_NEAR(a.rows[i].x[model::kTheta1], b.rows[i].x[model::kTheta1], 1e-12);
    EXPECT_NEAR(a.rows[i].x[model::kTheta2], b.rows[i].x[model::kTheta2], 1e-11);
  }
  EXPECT_EQ(sim::summarize(b).current_limited_rows, 0U);
}

// The loop reads the sensor's polynomial (quantization-free seam: float of p(theta1)).
TEST(RigEffects, TheLoopReadsTheSensorsPolynomial) {
  const sim::RunResult r = simtest::run_file(
      "paper_experiment.toml",
      {"sensors.quantize=false", "sensors.ball_polynomial=[0.01, 1.05, 0.2, -0.1]", "run.duration_s=1"});
  for (const sim::Row& row : r.rows) {
    const double th = row.x[model::kTheta1];
    const double p = 0.01 + 1.05 * th + 0.2 * th * th - 0.1 * th * th * th;
    EXPECT_NEAR(row.meas_theta1_rad, p, 1e-7) << row.t_s;
  }
}

// The filter's samples against the exact discretisation of y' = (theta1 - y) / tau with the input
// linear between the samples (first-order hold): y+ = a y + b0 theta1 + b1 theta1+, a = e^{-h/tau},
// b1 = 1 - tau (1 - a) / h, b0 = tau (1 - a) / h - a. The true theta1 is within ~2e-6 rad of
// linear over 1 ms here, so the two agree to that.
TEST(RigEffects, TheAntiAliasingFilterIsAFirstOrderLagOfTheSensor) {
  const double fc = 30.0;
  const sim::RunResult r = simtest::run_file(
      "paper_experiment.toml", {"sensors.quantize=false", "sensors.ball_filter_cutoff_hz=30", "run.duration_s=3"});
  EXPECT_EQ(r.layout.dimension, 5U);
  const double tau = 1.0 / (2.0 * std::acos(-1.0) * fc);
  double y = r.rows.front().x[model::kTheta1];  // settled at theta1(0)
  double lag = 0.0;
  for (std::size_t k = 0; k < r.rows.size(); ++k) {
    const sim::Row& row = r.rows[k];
    if (k > 0) {
      const double h = row.t_s - r.rows[k - 1].t_s;
      const double a = std::exp(-h / tau);
      const double b1 = 1.0 - tau * (1.0 - a) / h;
      const double b0 = tau * (1.0 - a) / h - a;
      y = a * y + b0 * r.rows[k - 1].x[model::kTheta1] + b1 * row.x[model::kTheta1];
    }
    EXPECT_NEAR(row.meas_theta1_rad, y, 5e-6) << row.t_s;
    lag = std::max(lag, std::fabs(y - row.x[model::kTheta1]));
  }
  EXPECT_GT(lag, 1e-3);  // the filter visibly lags (tau = 5.3 ms against a ~2 Hz motion)
}

// Sampled mode, no tap: without friction the residual decays to nothing (e^-t); a Coulomb torque of
// 1 mN m keeps the ball oscillating at ~1e-3 rad, as large at 18-20 s as at 8-10 s.
TEST(RigEffects, ACoulombTorqueTurnsTheSettledStateIntoALimitCycle) {
  const std::vector<std::string> base = {"run.mode=sampled", "disturbance.tap_time_s=[]",
                                         "disturbance.tap_theta1_dot_rad_s=[]", "run.duration_s=20"};
  const auto theta1 = [](const sim::Row& row) { return row.x[model::kTheta1]; };
  const sim::RunResult smooth = simtest::run_file("paper_experiment.toml", base);
  EXPECT_LT(simtest::max_over(smooth, 18.0, 20.0, theta1), 1e-7);
  const sim::RunResult dry =
      simtest::run_file("paper_experiment.toml", with(base, {"plant.wheel_coulomb_friction_n_m=0.001"}));
  const double early = simtest::max_over(dry, 8.0, 10.0, theta1);
  const double late = simtest::max_over(dry, 18.0, 20.0, theta1);
  EXPECT_GT(late, 5e-4);
  EXPECT_NEAR(late, early, 0.05 * early);
  EXPECT_GT(dry.friction_work.wheel_j, 0.0);
}

}  // namespace
