// Shards come from other machines (docs/sweeps.md's batch workflow): `merge`
// treats them as untrusted input. Issue 9's reproducers: a crafted
// spec.scenario.run.mode ran commands through the gnuplot script; a shard
// count of 0 or 1e30 raised SIGFPE, 10^9 shards grew a list to 2.7 GB; a CSV
// cut inside its last field, values off the grid, wrong seeds and altered
// metrics merged with exit 0. Each is refused (exit 2, one line naming the
// shard and what is wrong, nothing written); an untouched set still merges
// into exactly the unsharded sweep.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_runner.hpp"

namespace {

namespace fs = std::filesystem;

using simtest::cli::Outcome;
using simtest::cli::run;
using simtest::cli::slurp;
using simtest::cli::work_dir;

const std::string kGrid = " --x theta1:-0.2:0.2:5 --y theta2dot:-0.5:0.5:3 --set run.duration_s=0.3 ";

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

/// Three shards and the unsharded CSV, made once per test process.
struct Shards {
  fs::path dir;
  std::string whole_csv;
};

const Shards& shards() {
  static const Shards s = [] {
    Shards r;
    r.dir = work_dir() / "clean";
    fs::remove_all(r.dir);
    fs::create_directories(r.dir);
    EXPECT_EQ(run("sweep" + kGrid + "--no-plots --quiet --out " + q(r.dir / "whole")).exit_code, 0);
    r.whole_csv = slurp(r.dir / "whole" / "sweep.csv");
    for (int i = 0; i < 3; ++i) {
      const Outcome o = run("sweep" + kGrid + "--threads 1 --quiet --no-plots --shard " + std::to_string(i) +
                            "/3 --out " + q(r.dir / ("s" + std::to_string(i))));
      EXPECT_EQ(o.exit_code, 0) << o.err;
    }
    return r;
  }();
  return s;
}

/// A copy of the clean shards, one file edited, merged (with plots: gnuplot
/// would run a crafted script). Returns the outcome; `out` is the result.
Outcome merge_edited(const std::string& name, const std::string& file,
                     const std::function<std::string(std::string)>& edit, const fs::path& out) {
  const fs::path d = work_dir() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  std::string dirs;
  for (int i = 0; i < 3; ++i) {
    const std::string s = "s" + std::to_string(i);
    fs::copy(shards().dir / s, d / s);
    dirs += " " + q(d / s);
  }
  const fs::path f = d / "s2" / file;
  const std::string edited = edit(slurp(f));
  std::ofstream(f, std::ios::binary | std::ios::trunc) << edited;
  fs::remove_all(out);
  return run("merge" + dirs + " --quiet --out " + q(out));
}

void expect_refused(const Outcome& o, const fs::path& out, const std::string& says) {
  EXPECT_EQ(o.exit_code, 2) << o.err;
  ASSERT_FALSE(o.err.empty());
  EXPECT_EQ(o.err.find('\n'), o.err.size() - 1) << o.err;
  EXPECT_EQ(o.err.rfind("ballwheel-sim: error: merge: ", 0), 0U) << o.err;
  EXPECT_NE(o.err.find(says), std::string::npos) << o.err;
  EXPECT_FALSE(fs::exists(out));
}

std::string json_edit(const std::string& text, const std::function<void(nlohmann::ordered_json&)>& f) {
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(text);
  f(j);
  return j.dump(2);
}

TEST(UntrustedShard, ACraftedModeNeverReachesGnuplot) {
  const fs::path pwned = work_dir() / "PWNED";
  const fs::path out = work_dir() / "crafted_out";
  const std::string payload = "ideal'\nsystem \"id > " + pwned.string() + "\"\nset title '";
  const Outcome o = merge_edited("crafted", "sweep.json", [&](std::string t) {
    return json_edit(t, [&](auto& j) { j["spec"]["scenario"]["run"]["mode"] = payload; });
  }, out);
  expect_refused(o, out, "spec.scenario: run.mode: must be \"firmware\" or \"ideal\" or \"sampled\" or \"open_loop\", got 'ideal'\\x0asystem");
  EXPECT_FALSE(fs::exists(pwned));
  // The same payload in the one shard everyone shares (all three edited alike)
  // and in the other strings a spec holds.
  for (const auto& [name, path] : std::vector<std::pair<std::string, std::vector<std::string>>>{
           {"pole", {"scenario", "controller", "poles"}}, {"var", {"grid", "x", "variable"}},
           {"column", {"grid", "x", "column"}}}) {
    SCOPED_TRACE(name);
    const Outcome p = merge_edited("crafted_" + name, "sweep.json", [&](std::string t) {
      return json_edit(t, [&](auto& j) {
        auto* node = &j["spec"];
        for (const std::string& k : path) node = &(*node)[k];
        if (node->is_array()) (*node)[0] = payload;
        else *node = payload;
      });
    }, out);
    EXPECT_EQ(p.exit_code, 2) << p.err;
    EXPECT_EQ(p.err.find('\n'), p.err.size() - 1) << p.err;
    EXPECT_FALSE(fs::exists(pwned));
    EXPECT_FALSE(fs::exists(out));
  }
}

TEST(UntrustedShard, ShardCountsAreIntegersBoundedByTheGrid) {
  const fs::path out = work_dir() / "count_out";
  // `sweep --shard 0/1000000000` was accepted (each of 15 points a shard of its own and 10^9 - 15 empty ones).
  const Outcome s = run("sweep" + kGrid + "--shard 0/1000000000 --out " + q(out));
  EXPECT_EQ(s.exit_code, 2) << s.err;
  EXPECT_NE(s.err.find("--shard: N = 1000000000 shards of a grid of 15 points"), std::string::npos) << s.err;
  // A sweep.json with "count": 0 or 1e30 raised SIGFPE in shard_indices.
  for (const auto& [what, count] : std::vector<std::pair<std::string, nlohmann::ordered_json>>{
           {"zero", 0}, {"huge", 1e30}, {"negative", -3}, {"fraction", 1.5}, {"text", "3"}, {"too many", 16},
           {"null", nullptr}, {"billion", 1000000000}}) {
    SCOPED_TRACE(what);
    const Outcome o = merge_edited("count", "sweep.json", [&](std::string t) {
      return json_edit(t, [&](auto& j) { j["shard"]["count"] = count; });
    }, out);
    expect_refused(o, out, "shard");  // (before: SIGFPE, or a list of 10^9 missing shards)
  }
  // A missing shard of many is named without listing the world.
  const Outcome m = run("merge " + q(shards().dir / "s0") + " --out " + q(out));
  expect_refused(m, out, "shards 1, 2 of 3 are missing");
}

TEST(UntrustedShard, CorruptedRowsAreRefusedNamingTheLine) {
  const fs::path out = work_dir() / "rows_out";
  struct Case {
    const char* what;
    std::function<std::string(std::string)> edit;
    const char* says;
  };
  // s2 holds the points 2, 5, 8, 11, 14: rows 2..6 of its file.
  const auto replace_field = [](std::string t, int row, int field, const std::string& value) {
    std::size_t pos = 0;
    for (int r = 0; r < row; ++r) pos = t.find('\n', pos) + 1;
    for (int f = 0; f < field; ++f) pos = t.find(',', pos) + 1;
    const std::size_t end = t.find_first_of(",\n", pos);
    return t.replace(pos, end - pos, value);
  };
  const std::vector<Case> cases = {
      {"cut inside the last field", [](std::string t) { return t.substr(0, t.size() - 3); },
       "ends inside this line"},
      {"cut at a line end", [](std::string t) { return t.substr(0, t.rfind('\n', t.size() - 2) + 1); },
       "holds 4 of the shard's 5 points"},
      {"x off the grid", [&](std::string t) { return replace_field(t, 2, 3, "0.15"); }, "not the grid's"},
      {"y off the grid by one ulp", [&](std::string t) { return replace_field(t, 2, 4, "-0.49999999999999994"); },
       "not the grid's"},
      {"a wrong seed", [&](std::string t) { return replace_field(t, 4, 14, "12345"); }, "seed rule"},
      {"a point of another shard", [&](std::string t) { return replace_field(t, 2, 0, "3"); }, "point 3 where"},
      {"an outcome code off", [&](std::string t) { return replace_field(t, 2, 6, "9"); },
       "outcome_code does not match"},
      {"a time beyond the run", [&](std::string t) { return replace_field(t, 2, 7, "7"); }, "outside the run"},
      {"a negative peak", [&](std::string t) { return replace_field(t, 2, 10, "-1"); }, "negative"},
      {"text for a number", [&](std::string t) { return replace_field(t, 2, 11, "high"); }, "type"},
      {"an extra row", [](std::string t) { return t + t.substr(t.rfind('\n', t.size() - 2) + 1); },
       "more rows than the shard has"},
      {"an altered metric", [&](std::string t) { return replace_field(t, 2, 12, "0.5"); },
       "checksum is not sweep.json's"},
      {"a line of a megabyte", [](std::string t) { return t + std::string(1 << 20, '1') + "\n"; },
       "longer than 1024 bytes"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    expect_refused(merge_edited("rows", "sweep.csv", c.edit, out), out, c.says);
  }
  // sweep.json's own fields.
  const std::vector<std::pair<std::string, std::function<void(nlohmann::ordered_json&)>>> json_cases = {
      {"points", [](auto& j) { j["points"] = 4; }},
      {"csv_fnv1a64", [](auto& j) { j.erase("csv_fnv1a64"); }},
      {"spec.scenario.run.duration_s is not what ballwheel-sim writes",
       [](auto& j) { j["spec"]["scenario"]["controller"]["gains_used"][0] = 1.0; }},
      {"initial.theta2_rad: must be in -1000..1000", [](auto& j) { j["spec"]["scenario"]["initial"]["theta2_rad"] = 1e300; }},
      {"grid.x: count must be an integer", [](auto& j) { j["spec"]["grid"]["x"]["count"] = 5.5; }},
      {"not a sweep result", [](auto& j) { j["kind"] = "ballwheel-sim montecarlo"; }},
  };
  for (const auto& [says, f] : json_cases) {
    SCOPED_TRACE(says);
    const Outcome o = merge_edited("json", "sweep.json", [&](std::string t) { return json_edit(t, f); }, out);
    EXPECT_EQ(o.exit_code, 2) << o.err;
    EXPECT_FALSE(fs::exists(out));
  }
  // Nested 10^5 deep (nlohmann compares and prints by recursion): refused on reading.
  expect_refused(merge_edited("deepjson", "sweep.json",
                              [](std::string) { return std::string(100000, '[') + std::string(100000, ']'); }, out),
                 out, "nested deeper than 16 levels");
  // Untouched, the copies merge into exactly the unsharded sweep.
  const Outcome ok = merge_edited("untouched", "sweep.json", [](std::string t) { return t; }, out);
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_EQ(slurp(out / "sweep.csv"), shards().whole_csv);
  // And --out may not be one of the shards it reads.
  const fs::path s0 = work_dir() / "untouched" / "s0";
  const Outcome self = run("merge " + q(s0) + " " + q(work_dir() / "untouched" / "s1") + " " +
                           q(work_dir() / "untouched" / "s2") + " --out " + q(s0));
  EXPECT_EQ(self.exit_code, 2) << self.err;
  EXPECT_NE(self.err.find("is one of the shards to merge"), std::string::npos) << self.err;
}

}  // namespace
