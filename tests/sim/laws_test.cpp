// The selectable laws and tracking (issue 13) in the simulator, through the
// real loop (firmware mode) and the exact law in double (ideal, sampled):
//  - every law balances the paper's experiment in every mode;
//  - (a) and (b) from a start near the top: trajectories that differ by the
//    cubic remainder of (37) only;
//  - a feasible point-to-point move is tracked: in ideal mode to the
//    integrator's tolerance (the reference is an exact trajectory of the
//    model and the run starts on it), through the loop within 0.05 rad (the
//    velocity estimator's 5 ms lag; sampled mode without sensors: 2 mrad);
//    the loop's float reference is the host's;
//  - an infeasible reference is refused before the run, with its numbers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "ballwheel/sim/output.hpp"
#include "ballwheel_test/report.hpp"
#include "sim_helpers.hpp"

namespace {

using namespace ballwheel;
using simtest::max_over;

const char* const kLaws[] = {"linearizing", "pole_placement", "lqr"};
const char* const kModes[] = {"firmware", "ideal", "sampled"};

TEST(Laws, EachBalancesThePapersExperimentInEveryMode) {
  for (const char* law : kLaws) {
    for (const char* mode : kModes) {
      const std::string what = std::string(law) + " " + mode;
      const sim::RunResult r = simtest::run_file(
          "paper_experiment.toml", {std::string("run.mode=") + mode, std::string("controller.law=") + law,
                                    "disturbance.tap_time_s=[]", "disturbance.tap_theta1_dot_rad_s=[]"});
      const sim::Summary sm = sim::summarize(r);
      EXPECT_FALSE(r.fault.has_value()) << what;
      EXPECT_FALSE(r.separation.has_value()) << what;
      EXPECT_TRUE(sm.initial.settled) << what;
      EXPECT_LT(sm.initial.time_s, 6.0) << what;  // the paper's slowest envelope e^-t: about 4.3 s
      EXPECT_FALSE(sm.saturated) << what;
      // Three ADC steps in the last second (paper_experiment_test's bound).
      EXPECT_LT(max_over(r, 9.0, 10.0, [](const sim::Row& row) { return row.x[model::kTheta1]; }), 1.6e-3) << what;
    }
  }
}

// (a) and (b) share their linearization at the top; (37) is odd, so from a
// start 1e-3 rad off the top their trajectories differ by the cubic remainder:
// relative ~1e-6 of the response. Stated tolerance 1e-5 of each signal's peak
// (measured recorded). From the paper's 0.08 rad the difference is still
// small (recorded, not asserted: there the laws are allowed to differ).
TEST(Laws, PolePlacementFollowsTheLinearizingLawNearTheTop) {
  const auto run = [](const char* law, double theta1) {
    return sim::simulate(sim::load_scenario("", {"run.mode=ideal", "run.duration_s=6", std::string("controller.law=") + law,
                                                 "initial.theta1_rad=" + std::to_string(theta1)}));
  };
  for (const double theta1 : {1e-3, 0.08}) {
    const sim::RunResult a = run("linearizing", theta1);
    const sim::RunResult b = run("pole_placement", theta1);
    ASSERT_EQ(a.rows.size(), b.rows.size());
    double d1 = 0.0, d2 = 0.0, du = 0.0, p1 = 0.0, p2 = 0.0, pu = 0.0;
    for (std::size_t i = 0; i < a.rows.size(); ++i) {
      d1 = std::max(d1, std::fabs(a.rows[i].x[model::kTheta1] - b.rows[i].x[model::kTheta1]));
      d2 = std::max(d2, std::fabs(a.rows[i].x[model::kTheta2] - b.rows[i].x[model::kTheta2]));
      du = std::max(du, std::fabs(a.rows[i].u_v - b.rows[i].u_v));
      p1 = std::max(p1, std::fabs(a.rows[i].x[model::kTheta1]));
      p2 = std::max(p2, std::fabs(a.rows[i].x[model::kTheta2]));
      pu = std::max(pu, std::fabs(a.rows[i].u_v));
    }
    const std::string at = theta1 < 0.01 ? "1e-3" : "0.08";
    RecordProperty("relative_theta1_difference_from_" + at, ballwheel::test::sci(d1 / p1));
    RecordProperty("relative_theta2_difference_from_" + at, ballwheel::test::sci(d2 / p2));
    RecordProperty("relative_u_difference_from_" + at, ballwheel::test::sci(du / pu));
    if (theta1 < 0.01) {
      EXPECT_LT(d1, 1e-5 * p1);
      EXPECT_LT(d2, 1e-5 * p2);
      EXPECT_LT(du, 1e-5 * pu);
    }
  }
}

/// v with the digits that read back to the same double (std::to_string keeps 6).
std::string exact(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::vector<std::string> one_turn(const char* law, const char* mode) {
  return {std::string("run.mode=") + mode, std::string("controller.law=") + law, "run.duration_s=4",
          "reference.kind=\"point_to_point\"", "reference.start_s=0.3",
          "reference.theta2_end_rad=" + exact(2.0 * std::numbers::pi), "reference.duration_s=2"};
}

// Ideal mode: the reference is an exact trajectory of the model (tests/control),
// the run starts on it (at rest at 0), so the error is the integrator's: its
// relative tolerance 1e-8 of theta2 ~ 6 rad, 1e-6 rad with margin.
TEST(Tracking, IdealModeFollowsAFeasibleMoveToTheIntegratorsTolerance) {
  for (const char* law : kLaws) {
    const sim::RunResult r = sim::simulate(sim::load_scenario("", one_turn(law, "ideal")));
    const sim::Summary sm = sim::summarize(r);
    ASSERT_TRUE(sm.tracking.active);
    EXPECT_LT(sm.tracking.max_abs_err_theta2_rad, 1e-6) << law;
    EXPECT_NEAR(r.rows.back().x[model::kTheta2], 2.0 * std::numbers::pi, 1e-6) << law;
    EXPECT_NEAR(r.rows.back().ref_theta2_rad, 2.0 * std::numbers::pi, 1e-12) << law;
    EXPECT_FALSE(r.fault.has_value());
  }
}

// Through the loop at 1 kHz (firmware mode, the rig's sensors): one turn in
// 2 s. The loop's velocity estimates lag the true rates by 5 ms (backward
// difference and 50 Hz filter, docs/velocity-estimation.md), which the
// feedback reads as an error of about 5 ms x the reference's acceleration
// (12 rad/s^2 peak): the wheel trails by up to 0.035 rad (2 deg; the same
// without quantization), and catches up once the move ends. Stated: within
// 0.05 rad during the move, 0.01 rad at its end + 1.7 s; the ball within
// 0.06 rad of the top (the reference asks for 0.045 rad) and N above 0.9 m_b g.
// Sampled mode (the law on the exact state, no sensors) is within 2 mrad.
TEST(Tracking, FirmwareModeFollowsAFeasibleMoveWithinTheEstimatorsLag) {
  for (const char* law : kLaws) {
    const sim::RunResult r = sim::simulate(sim::load_scenario("", one_turn(law, "firmware")));
    const sim::Summary sm = sim::summarize(r);
    EXPECT_FALSE(r.fault.has_value()) << law;
    EXPECT_EQ(r.arm, firmware::ArmResult::kArmed);
    EXPECT_LT(sm.tracking.max_abs_err_theta2_rad, 0.05) << law;
    EXPECT_LT(sm.tracking.final_abs_err_theta2_rad, 0.01) << law;
    RecordProperty(std::string("max_abs_err_theta2_rad_") + law, ballwheel::test::sci(sm.tracking.max_abs_err_theta2_rad));
    EXPECT_LT(max_over(r, 0.0, 4.0, [](const sim::Row& row) { return row.x[model::kTheta1]; }), 0.06) << law;
    for (const sim::Row& row : r.rows) EXPECT_GT(row.normal_force_n, 0.9 * 0.042 * 9.81) << row.t_s;
    // The loop's own reference (float, its tick clock) is the host's (double, t_s).
    double worst = 0.0;
    for (const sim::Row& row : r.rows) {
      if (row.mode == static_cast<std::uint8_t>(firmware::Mode::kBalancing)) {
        worst = std::max(worst, std::fabs(row.loop_ref_theta2_rad - row.ref_theta2_rad));
      }
    }
    EXPECT_LT(worst, 1e-5) << law;  // float's 6e-8 of 6.3 rad, and its clock's rounding
    const sim::Summary sampled = sim::summarize(sim::simulate(sim::load_scenario("", one_turn(law, "sampled"))));
    EXPECT_LT(sampled.tracking.max_abs_err_theta2_rad, 2e-3) << law;
  }
}

// The shipped example, host_sim/scenarios/tracking_move.toml: half a turn in
// 3 s through the loop, with the rig's sensor noise, for each law. Its peak
// reference acceleration (max |s''| = 9.37 of the 9th-order rest-to-rest
// polynomial, times pi / 3^2: 3.3 rad/s^2) is a quarter of one_turn's, so the
// same 0.05 rad bound of the estimator's lag holds with room (measured
// 0.009-0.013 rad); the wheel ends at pi within 0.01 rad.
TEST(Tracking, TheShippedExampleFollowsHalfATurnWithEveryLaw) {
  for (const char* law : kLaws) {
    const sim::RunResult r = simtest::run_file("tracking_move.toml", {std::string("controller.law=") + law});
    const sim::Summary sm = sim::summarize(r);
    EXPECT_FALSE(r.fault.has_value()) << law;
    ASSERT_TRUE(sm.tracking.active) << law;
    EXPECT_LT(sm.tracking.max_abs_err_theta2_rad, 0.05) << law;
    EXPECT_NEAR(r.rows.back().x[model::kTheta2], std::numbers::pi, 0.01) << law;
    RecordProperty(std::string("example_max_abs_err_theta2_rad_") + law,
                   ballwheel::test::sci(sm.tracking.max_abs_err_theta2_rad));
  }
}

TEST(Tracking, AnInfeasibleReferenceIsRefusedBeforeTheRunWithItsNumbers) {
  // 1 rad in 0.3 s asks for 20.03 V nominally (tests/control), over 0.8 x 20 V.
  try {
    (void)sim::load_scenario("", {"reference.kind=\"point_to_point\"", "reference.theta2_end_rad=1",
                                  "reference.duration_s=0.3"});
    ADD_FAILURE() << "accepted";
  } catch (const sim::ScenarioError& e) {
    EXPECT_EQ(e.key(), "reference.kind");
    const std::string what = e.what();
    EXPECT_NE(what.find("20.03"), std::string::npos) << what;
    EXPECT_NE(what.find("above 16 V"), std::string::npos) << what;
  }
  // A sinusoid too fast for the wheel to keep the ball on top.
  try {
    (void)sim::load_scenario("", {"reference.kind=\"sinusoid\"", "reference.amplitude_rad=1",
                                  "reference.frequency_hz=5", "reference.ramp_s=1"});
    ADD_FAILURE() << "accepted";
  } catch (const sim::ScenarioError& e) {
    EXPECT_EQ(e.key(), "reference.kind");
    EXPECT_NE(std::string(e.what()).find("cannot hold the ball"), std::string::npos) << e.what();
  }
  // 1 rad in 0.31 s asks for 17.6 V: refused with the default headroom (16 V), accepted with none
  // (20 V) on an amplifier rated for the current it needs (26 A: the default 2.75 A refuses it too).
  const std::vector<std::string> move{"reference.kind=\"point_to_point\"", "reference.theta2_end_rad=1",
                                      "reference.duration_s=0.31", "controller.amplifier_current_limit_a=100"};
  EXPECT_THROW((void)sim::load_scenario("", move), sim::ScenarioError);
  std::vector<std::string> no_headroom = move;
  no_headroom.push_back("reference.headroom=0");
  EXPECT_NO_THROW((void)sim::load_scenario("", no_headroom));
}

// The check uses the amplifier's rating, controller.amplifier_current_limit_a (the paper's
// 2.75 A by default), whether or not the simulated plant clamps its current
// (actuator.current_limit_a): one turn in 1 s needs 2.69 V but 2.91 A nominally
// (docs/model-and-controller.md, from (u - K_m theta2_dot) / R_a along the reference) and half a
// turn in 0.5 s 14.2 A, so both are refused (over 0.8 x 2.75 = 2.2 A), naming the current and
// the limit, with and without the plant's clamp; in 2 s (0.48 A) accepted; on a 4 A amplifier
// (3.2 A with the headroom) the turn in 1 s is accepted.
TEST(Tracking, TheFeasibilityCheckUsesTheAmplifiersRatingWhateverThePlantModels) {
  const auto move = [](double end_rad, const char* duration_s, std::vector<std::string> extra) {
    std::vector<std::string> v{"reference.kind=\"point_to_point\"", "reference.theta2_end_rad=" + exact(end_rad),
                               std::string("reference.duration_s=") + duration_s};
    v.insert(v.end(), extra.begin(), extra.end());
    return v;
  };
  const double turn = 2.0 * std::numbers::pi;
  for (const std::vector<std::string>& plant : {std::vector<std::string>{}, std::vector<std::string>{"actuator.current_limit_a=2.75"}}) {
    for (const auto& [end, duration, current] : {std::tuple{turn, "1", "2.9"}, std::tuple{turn / 2, "0.5", "14."}}) {
      SCOPED_TRACE(std::string(plant.empty() ? "no clamp" : "clamp") + " " + duration);
      try {
        (void)sim::load_scenario("", move(end, duration, plant));
        ADD_FAILURE() << "accepted";
      } catch (const sim::ScenarioError& e) {
        EXPECT_EQ(e.key(), "reference.kind");
        const std::string what = e.what();
        EXPECT_NE(what.find(std::string("nominal |i| reaches ") + current), std::string::npos) << what;
        EXPECT_NE(what.find("above 2.2 A (of controller.amplifier_current_limit_a = 2.75 A)"), std::string::npos) << what;
      }
    }
    EXPECT_NO_THROW((void)sim::load_scenario("", move(turn, "2", plant)));
  }
  EXPECT_NO_THROW((void)sim::load_scenario("", move(turn, "1", {"controller.amplifier_current_limit_a=4"})));
}

// Ideal and sampled mode: law_V is the exact law's double as computed (the
// row's state through the same law), not a float of it; the CSV reads back
// to it exactly, and summary.json's peak is the rows' (and between them).
TEST(Laws, TheExactLawsVoltageIsRecordedInDouble) {
  for (const char* mode : {"ideal", "sampled"}) {
    SCOPED_TRACE(mode);
    const sim::RunResult r = simtest::run_file("paper_experiment.toml", {std::string("run.mode=") + mode, "run.duration_s=0.5"});
    const control::LawConfig<double> law = sim::ideal_law_config(r.scenario);
    std::size_t not_a_float = 0;
    double peak = 0.0;
    for (const sim::Row& row : r.rows) {
      if (row.event != sim::RowEvent::kTick) continue;
      EXPECT_EQ(row.law_v, control::evaluate(law, row.x).unsaturated_v) << row.t_s;
      not_a_float += static_cast<double>(static_cast<float>(row.law_v)) != row.law_v ? 1U : 0U;
      peak = std::max(peak, std::fabs(row.law_v));
    }
    EXPECT_GT(not_a_float, r.rows.size() / 2);
    const sim::Summary sm = sim::summarize(r);
    EXPECT_EQ(sm.peak_abs_law_v, std::max(peak, r.peak_abs_law_between_rows_v));
    std::ostringstream csv;
    sim::write_csv(csv, r);
    std::istringstream in(csv.str());
    std::string line;
    std::getline(in, line);
    const std::vector<std::string> cols = sim::csv_columns(sim::ColumnSet::kSimulation);
    const auto at = static_cast<std::size_t>(std::find(cols.begin(), cols.end(), "law_V") - cols.begin());
    for (std::size_t i = 0; std::getline(in, line); ++i) {
      std::istringstream cells(line);
      std::string cell;
      for (std::size_t k = 0; k <= at; ++k) std::getline(cells, cell, ',');
      EXPECT_EQ(std::stod(cell), r.rows[i].law_v) << i;
    }
  }
}

}  // namespace
