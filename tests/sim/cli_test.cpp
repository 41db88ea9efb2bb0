// The command-line tool as a user runs it: bad input gives exit code 2, one
// line on stderr naming the key and the reason, and no result directory; a good
// run writes the CSV with its unit-named header, summary.json and the plots, or
// says on stderr that gnuplot is missing and still writes the CSV.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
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
const std::string kScenarios = BALLWHEEL_SCENARIO_DIR;

std::string scenario_file(const std::string& name, const std::string& text) {
  const fs::path p = work_dir() / name;
  std::ofstream(p) << text;
  return p.string();
}

/// No result and no temporary sibling left next to where it would have gone.
void expect_nothing_written(const fs::path& out) {
  EXPECT_FALSE(fs::exists(out)) << out;
  for (const auto& e : fs::directory_iterator(out.parent_path())) {
    EXPECT_EQ(e.path().filename().string().find("." + out.filename().string() + ".tmp"), std::string::npos)
        << e.path();
  }
}

void expect_bad_input(const Outcome& o, const std::string& key, const std::string& reason) {
  EXPECT_EQ(o.exit_code, 2) << o.err;
  // One line: exactly one newline, at the end.
  ASSERT_FALSE(o.err.empty());
  EXPECT_EQ(o.err.find('\n'), o.err.size() - 1) << o.err;
  EXPECT_NE(o.err.find(key), std::string::npos) << o.err;
  EXPECT_NE(o.err.find(reason), std::string::npos) << o.err;
}

struct BadCase {
  std::string name;
  std::string args;  ///< before --out
  std::string key;
  std::string reason;
};

TEST(CliBadInput, ExitTwoWithOneLineNamingTheKeyAndNoResult) {
  const std::string unknown = scenario_file("unknown.toml", "[initial]\ntheta1_rad = 0.1\nomega_rad_s = 1\n");
  const std::string malformed = scenario_file("malformed.toml", "[initial]\ntheta1_rad = = 0.1\n");
  const std::string typed = scenario_file("typed.toml", "[run]\nduration_s = \"ten\"\n");
  const std::string paper = kScenarios + "/paper_experiment.toml";
  const BadCase cases[] = {
      {"unknown_key_in_file", "run '" + unknown + "'", "initial.omega_rad_s", "unknown key"},
      {"unknown_key_in_set", "run '" + paper + "' --set initial.omega_rad_s=1", "initial.omega_rad_s",
       "unknown key"},
      {"malformed_file", "run '" + malformed + "'", "malformed.toml:2", "not valid TOML"},
      {"theta1_at_pi_over_2", "run '" + paper + "' --set initial.theta1_rad=1.5708", "initial.theta1_rad",
       "pi/2"},
      {"pole_in_right_half_plane", "run '" + paper + "' --set controller.poles=0.5+1j,0.5-1j,-2,-3",
       "controller.poles", "negative real part"},
      {"pole_on_imaginary_axis", "run '" + paper + "' --set 'controller.poles=[\"1j\",\"-1j\",\"-2\",\"-3\"]'",
       "controller.poles", "negative real part"},
      {"negative_duration", "run '" + paper + "' --set run.duration_s=-1", "run.duration_s", "positive"},
      {"wrong_type_in_set", "run '" + paper + "' --set run.duration_s=ten", "run.duration_s",
       "expected a number, got a string"},
      {"wrong_type_in_file", "run '" + typed + "'", "run.duration_s", "expected a number, got a string"},
      {"missing_file", "run /nonexistent/x.toml", "/nonexistent/x.toml", "no such file"},
      // Where the loop runs (docs/pil.md): options that belong to another --loop, out of range, unknown.
      {"pil_without_port", "run '" + paper + "' --loop pil", "--port", "--loop pil needs it"},
      {"port_without_pil", "run '" + paper + "' --port tcp:127.0.0.1:1", "--port", "is for --loop pil"},
      {"icount_without_qemu", "run '" + paper + "' --qemu-icount 3", "--qemu-icount", "is for --loop qemu"},
      {"icount_out_of_range", "run '" + paper + "' --loop qemu --qemu-icount 11", "--qemu-icount", "0..10"},
      {"transport_without_qemu", "run '" + paper + "' --qemu-transport usart", "--qemu-transport",
       "is for --loop qemu"},
      {"unknown_qemu_transport", "run '" + paper + "' --loop qemu --qemu-transport pty", "--qemu-transport",
       "semihost,usart"},
  };
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path out = work_dir() / ("out_" + c.name);
    const Outcome o = run(c.args + " --out '" + out.string() + "'");
    expect_bad_input(o, c.key, c.reason);
    EXPECT_EQ(o.err.rfind("ballwheel-sim: error: ", 0), 0U) << o.err;
    expect_nothing_written(out);
  }
}

TEST(CliBadInput, UnknownOptionAndMissingOutAreBadInputToo) {
  expect_bad_input(run("run --frobnicate --out '" + (work_dir() / "x").string() + "'"), "--frobnicate",
                   "ballwheel-sim --help");
  expect_bad_input(run("run '" + kScenarios + "/paper_experiment.toml'"), "--out", "required");
}

TEST(CliBadInput, RefusesToReplaceADirectoryThatIsNotAResult) {
  const fs::path out = work_dir() / "someones_files";
  fs::create_directories(out);
  std::ofstream(out / "thesis.tex") << "precious";
  const Outcome o = run("run '" + kScenarios + "/fig10_ball_leaves.toml' --no-plots --out '" + out.string() + "'");
  expect_bad_input(o, "--out", "not a ballwheel-sim result");
  EXPECT_EQ(slurp(out / "thesis.tex"), "precious");
}

TEST(CliBadInput, ADirectoryWithOnlyResultFileNamesButNoSummaryIsNotReplaced) {
  // A user's own trajectory.csv (a rig log, say) in a directory of its own:
  // the names are a result's, but without summary.json (the marker) it is not
  // a previous result, so --out refuses it and the file stays. An empty
  // existing directory holds nothing to lose: it is used.
  const fs::path out = work_dir() / "own_csv";
  fs::remove_all(out);
  fs::create_directories(out);
  std::ofstream(out / "trajectory.csv") << "t_s,theta1_rad\n0,0.1\n";
  const std::string paper = "run '" + kScenarios + "/paper_experiment.toml' --set run.duration_s=0.01 --no-plots --quiet";
  const Outcome o = run(paper + " --out '" + out.string() + "'");
  expect_bad_input(o, "--out", "has no summary.json");
  EXPECT_EQ(slurp(out / "trajectory.csv"), "t_s,theta1_rad\n0,0.1\n");
  EXPECT_FALSE(fs::exists(out / "summary.json"));

  const fs::path empty = work_dir() / "empty_out";
  fs::remove_all(empty);
  fs::create_directories(empty);
  const Outcome e = run(paper + " --out '" + empty.string() + "'");
  EXPECT_EQ(e.exit_code, 0) << e.err;
  EXPECT_TRUE(fs::exists(empty / "summary.json"));
}

TEST(CliRun, OnlyAStagingNameOfExactlyOurFormIsRemovedAsAKilledRunsLeftover) {
  // A killed run leaves .NAME.tmp-XXXXXX (six characters) beside --out, which
  // the next run removes. A user's directory that merely starts so (a backup,
  // say), even one holding only result files, is not ours: it stays.
  const fs::path out = work_dir() / "r_stale";
  const std::vector<fs::path> strangers = {work_dir() / ".r_stale.tmp-backup1", work_dir() / ".r_stale.tmp-abc"};
  for (const fs::path& d : strangers) {
    fs::remove_all(d);
    fs::create_directories(d);
    std::ofstream(d / "trajectory.csv") << "t_s\n0\n";
  }
  const Outcome o = run("run '" + kScenarios + "/paper_experiment.toml' --set run.duration_s=0.01 --no-plots --quiet --out '" +
                        out.string() + "'");
  EXPECT_EQ(o.exit_code, 0) << o.err;
  for (const fs::path& d : strangers) {
    EXPECT_EQ(slurp(d / "trajectory.csv"), "t_s\n0\n") << d;
    fs::remove_all(d);
  }
}

TEST(CliRun, WritesTrajectorySummaryAndPlots) {
  const fs::path out = work_dir() / "fig10";
  const Outcome o = run("run '" + kScenarios + "/fig10_ball_leaves.toml' --out '" + out.string() + "'");
  ASSERT_EQ(o.exit_code, 0) << o.err;
  const std::string csv = slurp(out / "trajectory.csv");
  // The header names every column with its unit, the required ones first.
  EXPECT_EQ(csv.rfind("t_s,theta1_rad,theta1dot_rad_s,theta2_rad,theta2dot_rad_s,u_V,N_N,", 0), 0U);
  EXPECT_NE(csv.find(",mode,fault,"), std::string::npos);
  const auto summary = nlohmann::json::parse(slurp(out / "summary.json"));
  EXPECT_TRUE(summary.at("ball_left_wheel").get<bool>());
  EXPECT_NEAR(summary.at("separation").at("time_s").get<double>(), 0.0975892, 1e-6);  // see separation_test
  EXPECT_TRUE(summary.at("saturated").get<bool>());
  for (const char* key : {"settling", "peak_abs_u_v", "min_normal_force_n", "fault", "scenario"}) {
    EXPECT_TRUE(summary.contains(key)) << key;
  }
  if (std::system("command -v gnuplot >/dev/null 2>&1") == 0) {
    for (const char* png : {"theta1.png", "theta2.png", "voltage.png", "normal_force.png"}) {
      EXPECT_GT(fs::file_size(out / png), 1000U) << png;
      EXPECT_EQ(slurp(out / png).substr(1, 3), "PNG") << png;
    }
  }
  // A second run replaces the previous result.
  const Outcome again = run("run '" + kScenarios + "/fig10_ball_leaves.toml' --set run.duration_s=0.05 --no-plots "
                            "--out '" + out.string() + "'");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_FALSE(fs::exists(out / "theta1.png"));
  EXPECT_FALSE(nlohmann::json::parse(slurp(out / "summary.json")).at("ball_left_wheel").get<bool>());
}

TEST(CliRun, WithoutGnuplotSaysSoAndStillWritesTheCsv) {
  const fs::path out = work_dir() / "no_gnuplot";
  const Outcome o =
      run("run '" + kScenarios + "/fig10_ball_leaves.toml' --out '" + out.string() + "'", "env PATH=/nonexistent");
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_NE(o.err.find("gnuplot not found"), std::string::npos) << o.err;
  EXPECT_TRUE(fs::exists(out / "trajectory.csv"));
  EXPECT_TRUE(fs::exists(out / "summary.json"));
  EXPECT_FALSE(fs::exists(out / "theta1.png"));
}

// A figure gnuplot refuses (its exit status 1 with a complaint; a gnuplot that
// always complains stands in for a script it disagrees with): the run is
// written without the figures from that one on, says which, and exits 4.
TEST(CliRun, AFigureGnuplotRefusesLeavesTheRestWrittenAndExitsFour) {
  const fs::path bin = work_dir() / "complaining_gnuplot";
  fs::create_directories(bin);
  std::ofstream(bin / "gnuplot") << "#!/bin/sh\necho '\"plot.gp\" line 20: undefined variable: x' >&2\nexit 1\n";
  fs::permissions(bin / "gnuplot", fs::perms::owner_all);
  const fs::path out = work_dir() / "refused_figure";
  const Outcome o = run("run '" + kScenarios + "/fig10_ball_leaves.toml' --out '" + out.string() + "'",
                        "env PATH=" + bin.string() + ":/usr/bin:/bin");
  EXPECT_EQ(o.exit_code, 4) << o.err;
  EXPECT_NE(o.err.find("a plot failed: gnuplot stopped on plot.gp at theta1.png"), std::string::npos) << o.err;
  for (const char* f : {"trajectory.csv", "summary.json", "plot.gp"}) EXPECT_TRUE(fs::exists(out / f)) << f;
  EXPECT_FALSE(fs::exists(out / "theta1.png"));
}

TEST(CliDesign, PrintsThePapersGainsAndPoles) {
  const Outcome o = run("design");
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_NE(o.out.find("K = [2019.25 808.5 215.25 6]"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("-1+14j -1-14j -2+2.5j -2-2.5j"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("a = -0.93676"), std::string::npos) << o.out;
  const Outcome other = run("design --poles=-1,-2,-3,-4");
  ASSERT_EQ(other.exit_code, 0) << other.err;
  // prod (s + i), i = 1..4 = s^4 + 10 s^3 + 35 s^2 + 50 s + 24.
  EXPECT_NE(other.out.find("K = [24 50 35 10]"), std::string::npos) << other.out;
  expect_bad_input(run("design --poles=1,-2,-3,-4"), "controller.poles", "negative real part");
  // Issue 9: these printed K = [inf inf inf 2e+200] (and `run` ran them).
  expect_bad_input(run("design --poles=-1e200,-1e200,-1,-1"), "controller.poles",
                   "every pole must be at most 3141.59 1/s in magnitude");
  // Just beyond pi / T (the gains would fail their ranges too, but the reason is the pole's).
  expect_bad_input(run("design --poles=-4000,-1,-2,-3"), "controller.poles",
                   "every pole must be at most 3141.59 1/s in magnitude");
  expect_bad_input(run("design --set 'controller.gains=[1e300, 1, 1, 1]'"), "controller.gains", "is above the maximum 1e+08");
}

}  // namespace
