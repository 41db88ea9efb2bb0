// ballwheel-sim compare (host_sim/compare.hpp): a run against itself differs by
// nothing; against a copy with a known offset or a known time shift by exactly
// that; the side-by-side figures are those of each side's summary.json, or
// computed from its CSV with the same definitions; and directories that cannot
// be compared are refused with one line.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <sstream>
#include <string>

#include "ballwheel/sim/compare.hpp"
#include "ballwheel/sim/csv_table.hpp"
#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/summary.hpp"
#include "sim_helpers.hpp"

namespace {

namespace fs = std::filesystem;
using ballwheel::sim::CompareError;
using ballwheel::sim::Comparison;

fs::path scratch() {
  static const fs::path d = [] {
    const fs::path p = fs::temp_directory_path() / ("ballwheel_compare_test_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

/// A simulated run's result directory (no plots), made once per name.
fs::path run_dir(const std::string& name, const std::vector<std::string>& sets) {
  const fs::path d = scratch() / name;
  if (fs::exists(d / "summary.json")) return d;
  const ballwheel::sim::RunResult r = ballwheel::simtest::run_file("paper_experiment.toml", sets);
  ballwheel::sim::write_result_directory(d.string(), r, ballwheel::sim::summarize(r),
                                         ballwheel::sim::WriteOptions{false, nullptr});
  return d;
}

fs::path paper() { return run_dir("paper", {"run.duration_s=3"}); }

/// A copy of dir's trajectory.csv (without summary.json) with edit(column, t, value) applied.
fs::path edited_copy(const fs::path& dir, const std::string& name,
                     const std::function<double(const std::string&, double, double)>& edit) {
  const ballwheel::sim::CsvTable t = ballwheel::sim::CsvTable::read((dir / "trajectory.csv").string());
  const fs::path out = scratch() / name;
  fs::create_directories(out);
  std::ofstream f(out / "trajectory.csv");
  f << std::setprecision(17);
  for (std::size_t j = 0; j < t.columns().size(); ++j) f << (j ? "," : "") << t.columns()[j];
  f << "\n";
  std::vector<std::vector<double>> cols;
  for (const std::string& c : t.columns()) cols.push_back(t.number(c));
  const std::vector<double> time = t.number("t_s");
  for (std::size_t i = 0; i < t.rows(); ++i) {
    for (std::size_t j = 0; j < cols.size(); ++j) {
      f << (j ? "," : "") << edit(t.columns()[j], time[i], cols[j][i]);
    }
    f << "\n";
  }
  return out;
}

const ballwheel::sim::SignalDifference& signal(const Comparison& c, const std::string& name) {
  for (const auto& s : c.signals) {
    if (s.name == name) return s;
  }
  ADD_FAILURE() << "no signal " << name;
  return c.signals.front();
}

TEST(Compare, ARunAgainstItselfDiffersByNothing) {
  const Comparison c = ballwheel::sim::compare_runs(paper().string(), paper().string(), {});
  EXPECT_EQ(c.t_s.size(), 3001U);
  EXPECT_FALSE(c.interpolated);
  EXPECT_EQ(c.signals.size(), ballwheel::sim::comparable_signals().size());  // the simulator has them all
  for (const auto& s : c.signals) {
    EXPECT_EQ(s.rms_diff, 0.0) << s.name;
    EXPECT_EQ(s.max_abs_diff, 0.0) << s.name;
    EXPECT_EQ(s.rms_a, s.rms_b) << s.name;
  }
  EXPECT_EQ(c.figures_a.source, "summary.json");
  EXPECT_EQ(c.figures_a.settling_time_s, c.figures_b.settling_time_s);
  EXPECT_EQ(c.figures_a.peak_abs_u_v, c.figures_b.peak_abs_u_v);
}

TEST(Compare, AnOffsetOfOneSignalIsItsDifferenceAndNoOtherSignalChanges) {
  const fs::path b = edited_copy(paper(), "offset", [](const std::string& col, double, double v) {
    return col == "theta1_rad" ? v + 0.01 : v;
  });
  const Comparison c = ballwheel::sim::compare_runs(paper().string(), b.string(), {});
  EXPECT_NEAR(signal(c, "theta1_rad").rms_diff, 0.01, 1e-12);
  EXPECT_NEAR(signal(c, "theta1_rad").max_abs_diff, 0.01, 1e-12);
  EXPECT_EQ(signal(c, "theta2_rad").max_abs_diff, 0.0);
  EXPECT_EQ(signal(c, "u_V").max_abs_diff, 0.0);
  // B has no summary.json: its figures come from its CSV, with summary.json's definitions.
  EXPECT_EQ(c.figures_b.source, "trajectory.csv");
  EXPECT_NEAR(c.figures_b.peak_abs_u_v, c.figures_a.peak_abs_u_v, 1e-12);
  ASSERT_TRUE(c.figures_b.min_normal_force_n.has_value());
  EXPECT_NEAR(*c.figures_b.min_normal_force_n, *c.figures_a.min_normal_force_n, 1e-12);
}

// B = A delayed by 0.4 ms: at A's times B is interpolated, and B(t) - A(t) ~ -0.4 ms A'(t): for
// theta2 the RMS difference is 0.4 ms times the RMS of theta2_dot.
TEST(Compare, AKnownTimeShiftGivesTheExpectedDifference) {
  const double d = 4e-4;
  const fs::path b = edited_copy(paper(), "shift", [d](const std::string& col, double, double v) {
    return col == "t_s" ? v + d : v;
  });
  const Comparison c = ballwheel::sim::compare_runs(paper().string(), b.string(), {});
  EXPECT_TRUE(c.interpolated);
  EXPECT_NEAR(c.from_s, d, 1e-12);
  const auto& th2 = signal(c, "theta2_rad");
  const auto& w2 = signal(c, "theta2dot_rad_s");
  EXPECT_NEAR(th2.rms_diff, d * w2.rms_a, 0.03 * d * w2.rms_a);
}

TEST(Compare, TheChosenSignalsOnly) {
  ballwheel::sim::CompareOptions o;
  o.signals = {"theta1_rad", "u_V"};
  const Comparison c = ballwheel::sim::compare_runs(paper().string(), paper().string(), o);
  ASSERT_EQ(c.signals.size(), 2U);
  EXPECT_EQ(c.signals[1].name, "u_V");
}

TEST(Compare, WritesItsDirectoryAndReplacesOnlyItsOwn) {
  const Comparison c = ballwheel::sim::compare_runs(paper().string(), paper().string(), {});
  const fs::path out = scratch() / "cmp";
  using ballwheel::sim::compare_result_kind;
  using ballwheel::sim::ResultDirectory;
  {
    ResultDirectory dir(out.string(), compare_result_kind());
    ballwheel::sim::write_compare_directory(dir, c, false, nullptr);
  }
  EXPECT_TRUE(fs::exists(out / "compare.json"));
  EXPECT_TRUE(fs::exists(out / "compare.dat"));
  {
    ResultDirectory dir(out.string(), compare_result_kind());  // its own: replaced
    ballwheel::sim::write_compare_directory(dir, c, false, nullptr);
  }
  EXPECT_TRUE(fs::exists(out / "compare.json"));
  // A run's directory is not a comparison: refused before any work.
  EXPECT_THROW(ResultDirectory(paper().string(), compare_result_kind()), ballwheel::sim::OutputDirError);
}

std::string error_of(const std::string& a, const std::string& b, const ballwheel::sim::CompareOptions& o = {}) {
  try {
    (void)ballwheel::sim::compare_runs(a, b, o);
  } catch (const CompareError& e) {
    return e.what();
  } catch (const ballwheel::sim::CsvError& e) {
    return e.what();
  }
  ADD_FAILURE() << "compared " << a << " and " << b;
  return "";
}

TEST(Compare, DirectoriesThatCannotBeComparedAreRefusedWithOneLine) {
  const std::string a = paper().string();
  EXPECT_NE(error_of(a, "/nonexistent/dir").find("is not a directory"), std::string::npos);
  const fs::path empty = scratch() / "empty";
  fs::create_directories(empty);
  EXPECT_NE(error_of(a, empty.string()).find("has no trajectory.csv"), std::string::npos);
  const auto write = [](const std::string& name, const std::string& csv) {
    const fs::path d = scratch() / name;
    fs::create_directories(d);
    std::ofstream(d / "trajectory.csv") << csv;
    return d.string();
  };
  EXPECT_NE(error_of(a, write("notime", "x,theta1_rad\n0,0\n")).find("no t_s"), std::string::npos);
  EXPECT_NE(error_of(a, write("backwards", "t_s,theta1_rad\n0,0\n0.002,0\n0.001,0\n")).find("does not increase"),
            std::string::npos);
  EXPECT_NE(error_of(a, write("nocommon", "t_s,foo\n0,0\n0.001,0\n")).find("no signal in common"), std::string::npos);
  EXPECT_NE(error_of(a, write("later", "t_s,theta1_rad\n100,0\n101,0\n")).find("share no time span"), std::string::npos);
  EXPECT_NE(error_of(a, write("badnum", "t_s,theta1_rad\n0,zero\n0.001,0\n")).find("not a finite number"),
            std::string::npos);
  ballwheel::sim::CompareOptions o;
  o.signals = {"theta9"};
  EXPECT_NE(error_of(a, a, o).find("unknown signal 'theta9'"), std::string::npos);
  const std::string bad_summary = write("badsummary", "t_s,theta1_rad\n0,0\n0.001,0\n");
  std::ofstream(fs::path(bad_summary) / "summary.json") << "{ not json";
  EXPECT_NE(error_of(a, bad_summary).find("not a JSON object"), std::string::npos);
}

}  // namespace
