// `ballwheel-sim identify` and `ballwheel-sim compare` as a user runs them: a log that
// cannot give an estimate, a malformed CSV, directories that cannot be compared and a
// destination that is not theirs give exit code 2, one line on stderr, and nothing
// written; a good log gives the estimates and a TOML block that `run` accepts; a good
// comparison writes compare.json (and the plots, when gnuplot is there).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>

#include "cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using simtest::cli::Outcome;
using simtest::cli::run;
using simtest::cli::slurp;
using simtest::cli::work_dir;
const std::string kScenarios = BALLWHEEL_SCENARIO_DIR;

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

fs::path file(const std::string& name, const std::string& text) {
  const fs::path p = work_dir() / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

void expect_bad(const Outcome& o, const std::string& what) {
  EXPECT_EQ(o.exit_code, 2) << o.err << o.out;
  ASSERT_FALSE(o.err.empty());
  EXPECT_EQ(o.err.find('\n'), o.err.size() - 1) << o.err;  // one line
  EXPECT_EQ(o.err.rfind("ballwheel-sim: error: ", 0), 0U) << o.err;
  EXPECT_NE(o.err.find(what), std::string::npos) << o.err;
}

/// Fig. 3 as a CSV: 15 (angle, voltage) pairs, 9.2 V/rad with a +-10 mV pattern.
fs::path fig3() {
  std::string csv = "angle_rad,v_b\n";
  for (int i = 0; i < 15; ++i) {
    const double th = -0.4 + 0.8 * i / 14.0;
    std::ostringstream row;
    row.precision(17);
    row << th << "," << 9.2 * th + 0.01 * ((i % 3) - 1) << "\n";
    csv += row.str();
  }
  return file("fig3.csv", csv);
}

TEST(IdentifyCli, Fig3GivesTheSensitivityAndABlockThatRunAccepts) {
  const fs::path out = work_dir() / "cal.toml";
  fs::remove(out);
  const Outcome o = run("identify sensor " + q(fig3()) + " --angle angle_rad --voltage v_b --out " + q(out));
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_NE(o.out.find("sensitivity (c1)"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("residual per sample:"), std::string::npos) << o.out;  // 15 pairs: each shown
  const std::string toml = slurp(out);
  EXPECT_EQ(toml.rfind("# ballwheel-sim identify", 0), 0U) << toml;
  EXPECT_NE(toml.find("[sensors]\nball_polynomial = ["), std::string::npos) << toml;
  const Outcome r = run("run " + q(out) + " --set run.duration_s=0.05 --no-plots --quiet --out " +
                        q(work_dir() / "cal_run"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(IdentifyCli, LogsThatCannotGiveAnEstimateAreRefused) {
  expect_bad(run("identify sensor " + q(file("three.csv", "a,v\n0.1,0.92\n0.2,1.84\n0.3,2.76\n")) +
                 " --angle a --voltage v"),
             "too few samples: 3");
  std::string constant = "t_s,u_V,theta2dot_rad_s,i_A\n";
  std::string prop = constant;
  for (int k = 0; k < 50; ++k) {
    constant += std::to_string(k * 1e-3) + ",5,20,5.6\n";
    const double w = 10.0 + k;
    prop += std::to_string(k * 1e-3) + "," + std::to_string(0.07 * w) + "," + std::to_string(w) + "," +
            std::to_string((0.07 - 0.0662) * w / 0.6558) + "\n";
  }
  expect_bad(run("identify motor " + q(file("constant.csv", constant))), "constant input");
  expect_bad(run("identify motor " + q(file("prop.csv", prop))), "rank deficient");
  expect_bad(run("identify sensor " + q(work_dir() / "missing.csv")), "no such file");
  expect_bad(run("identify sensor " + q(file("badnum.csv", "a,v\n0.1,0.92\n0.2,oops\n")) + " --angle a --voltage v"),
             "badnum.csv:3: column 'v': 'oops' is not a finite number");
  expect_bad(run("identify sensor " + q(fig3()) + " --voltage v_b"), "no angle column (theta1_rad)");
  expect_bad(run("identify friction " + q(fig3()) + " --method spin --speed v_b --time angle_rad"), "coastdown or ramp");
  expect_bad(run("identify motor " + q(fig3()) + " --no-current --coulomb nan"), "--coulomb must be >= 0");
  expect_bad(run("identify friction " + q(fig3()) + " --inertia -1"), "--inertia must be positive");
  expect_bad(run("identify sensor " + q(fig3()) + " --angle angle_rad --voltage v_b --confidence 1.5"), "--confidence");
  expect_bad(run("identify guess " + q(fig3())), "unknown subcommand 'guess' of identify (one of: sensor, motor, friction");
  // A destination identify did not write is left alone.
  const fs::path mine = file("mine.toml", "[run]\nduration_s = 2\n");
  expect_bad(run("identify sensor " + q(fig3()) + " --angle angle_rad --voltage v_b --out " + q(mine)),
             "not a file ballwheel-sim identify wrote");
  EXPECT_EQ(slurp(mine), "[run]\nduration_s = 2\n");
}

// Where identify writes: the file gets the umask's permissions (as any new
// file does), an empty --out is refused instead of ignored, and a directory
// it cannot write in (sysfs takes no new file, even from root) is named with
// the reason.
TEST(IdentifyCli, TheTomlFileFollowsTheUmaskAndAnUnwritableDestinationSaysWhy) {
  const std::string args = "identify sensor " + q(fig3()) + " --angle angle_rad --voltage v_b --quiet --out ";
  for (const auto& [mask, perms] : {std::pair{"077", fs::perms::owner_read | fs::perms::owner_write},
                                    std::pair{"022", fs::perms::owner_read | fs::perms::owner_write |
                                                          fs::perms::group_read | fs::perms::others_read},
                                    std::pair{"002", fs::perms::owner_read | fs::perms::owner_write |
                                                          fs::perms::group_read | fs::perms::group_write |
                                                          fs::perms::others_read}}) {
    SCOPED_TRACE(mask);
    const fs::path out = work_dir() / (std::string("mask") + mask + ".toml");
    fs::remove(out);
    const Outcome o = run(args + q(out), std::string("umask ") + mask + ";");
    ASSERT_EQ(o.exit_code, 0) << o.err;
    EXPECT_EQ(fs::status(out).permissions() & fs::perms::all, perms);
  }
  expect_bad(run(args + "''"), "--out: the file name must not be empty");
  const Outcome ro = run(args + "/sys/ballwheel_cal.toml");
  EXPECT_EQ(ro.exit_code, 1) << ro.err;
  EXPECT_NE(ro.err.find("cannot create a temporary file next to /sys/ballwheel_cal.toml: Permission denied"),
            std::string::npos)
      << ro.err;
}

// A log of more than 10^7 rows is refused before any row is read: the
// count comes first, so the malformed fifth row of this one is never reached.
TEST(IdentifyCli, TooManyRowsAreRefusedBeforeAnyIsRead) {
  const fs::path big = work_dir() / "big.csv";
  {
    std::ofstream f(big, std::ios::binary);
    f << "a,v\n0,0\n0,0\n0,0\noops\n";
    const std::string block = [] {
      std::string b;
      for (int i = 0; i < 100000; ++i) b += "0,0\n";
      return b;
    }();
    for (int i = 0; i < 100; ++i) f << block;  // 10^7 + 4 rows in all
  }
  expect_bad(run("identify sensor " + q(big) + " --angle a --voltage v"),
             "big.csv:10000002: more than 10000000 rows (refused before reading them)");
  fs::remove(big);
}

fs::path sim_run(const std::string& name, const std::string& sets) {
  const fs::path d = work_dir() / name;
  const Outcome o = run("run " + q(fs::path(kScenarios) / "paper_experiment.toml") +
                        " --set run.duration_s=1 --no-plots --quiet " + sets + " --out " + q(d));
  EXPECT_EQ(o.exit_code, 0) << o.err;
  return d;
}

TEST(CompareCli, TwoRunsSideBySide) {
  const fs::path a = sim_run("a", "");
  const fs::path b = sim_run("b", "--set actuator.current_limit_a=2.75");
  const fs::path out = work_dir() / "ab";
  const Outcome o = run("compare " + q(a) + " " + q(b) + " --out " + q(out));
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_NE(o.out.find("settling time"), std::string::npos) << o.out;
  const nlohmann::json j = nlohmann::json::parse(slurp(out / "compare.json"));
  ASSERT_TRUE(j.at("signals").is_array());
  bool saw_current = false;
  for (const auto& s : j.at("signals")) {
    if (s.at("name") == "i_A") {
      saw_current = true;
      EXPECT_GT(s.at("max_abs_diff").get<double>(), 0.05);  // B is held at 2.75 A where A asks 2.86
    }
  }
  EXPECT_TRUE(saw_current);
  EXPECT_TRUE(fs::exists(out / "compare.gp"));
  if (std::system("command -v gnuplot >/dev/null 2>&1") == 0) {  // with gnuplot: one PNG per signal
    EXPECT_TRUE(fs::exists(out / "compare_theta1_rad.png"));
  }
  // Again over its own result: replaced; over a run's directory: refused, untouched.
  EXPECT_EQ(run("compare " + q(a) + " " + q(b) + " --no-plots --out " + q(out)).exit_code, 0);
  expect_bad(run("compare " + q(a) + " " + q(b) + " --no-plots --out " + q(a)), "not a compare result");
  EXPECT_TRUE(fs::exists(a / "trajectory.csv"));
}

TEST(CompareCli, RunsThatCannotBeComparedAreRefusedWithNothingWritten) {
  const fs::path a = sim_run("a2", "");
  const fs::path out = work_dir() / "never";
  expect_bad(run("compare " + q(a) + " " + q(work_dir() / "nowhere") + " --out " + q(out)), "is not a directory");
  expect_bad(run("compare " + q(a) + " " + q(a) + " --signals theta1_rad,bogus --out " + q(out)), "unknown signal 'bogus'");
  expect_bad(run("compare " + q(a) + " --out " + q(out)), "dirs");
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
