// A fuzz test of ballwheel-sim's input (issue 9): the shipped scenarios and a
// sweep's shard files, mutated (bytes flipped, inserted, cut; numbers and
// strings replaced by extreme and hostile values; keys and nesting added;
// JSON fields of sweep.json replaced), through the library and through the
// executable. The contract asserted for every case:
//   - bad input is exit 2 (ScenarioError in the library) with one printable
//     line under 800 characters that starts "ballwheel-sim: error: ", and
//     nothing is written: no --out, no temporary, no lock;
//   - good input runs (exit 0; a valid scenario is simulated for 20 ticks in
//     the library, so the loop's configuration of extreme values runs under
//     UBSan's float checks too) and writes only --out;
//   - a merge either refuses or gives exactly the unsharded sweep;
//   - nothing outside --out is touched (the sandbox is compared before and
//     after: names, sizes, contents).
// Deterministic (a fixed seed; BALLWHEEL_FUZZ_SEED changes it,
// BALLWHEEL_FUZZ_SCALE multiplies the cases); a failure prints the case's
// seed and input. Bounded to seconds (docs/simulator.md has the figures).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"
#include "ballwheel/sim/sweep.hpp"
#include "cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
namespace sim = ballwheel::sim;

using simtest::cli::Outcome;
using simtest::cli::run;
using simtest::cli::slurp;
using simtest::cli::work_dir;

const std::string kScenarios = BALLWHEEL_SCENARIO_DIR;

std::uint64_t base_seed() {
  const char* s = std::getenv("BALLWHEEL_FUZZ_SEED");
  return s != nullptr ? std::strtoull(s, nullptr, 10) : 20240915ULL;
}

std::size_t cases(std::size_t n) {
  const char* s = std::getenv("BALLWHEEL_FUZZ_SCALE");
  return n * (s != nullptr ? std::max<std::size_t>(1, std::strtoull(s, nullptr, 10)) : 1U);
}

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

void write(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
}

std::string shown(const std::string& s) {  // an input in a failure message
  std::string out;
  for (const char c : s.substr(0, 400)) {
    const auto u = static_cast<unsigned char>(c);
    if (u >= 0x20 && u < 0x7F) {
      out += c;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", u);
      out += buf;
    }
  }
  return out + (s.size() > 400 ? "..." : "");
}

/// A message is one printable line of reasonable length.
::testing::AssertionResult one_printable_line(const std::string& msg, bool with_newline) {
  const std::string body = with_newline ? msg.substr(0, msg.empty() ? 0 : msg.size() - 1) : msg;
  if (with_newline && (msg.empty() || msg.back() != '\n')) return ::testing::AssertionFailure() << "no final newline";
  if (body.size() >= 800) return ::testing::AssertionFailure() << body.size() << " characters";
  for (const char c : body) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u >= 0x7F) return ::testing::AssertionFailure() << "byte " << int(u) << " in " << shown(msg);
  }
  return ::testing::AssertionSuccess();
}

// ---------------------------------------------------------------------------
// Mutations

const std::vector<std::string>& extreme_numbers() {
  static const std::vector<std::string> v = {
      "0", "-0.0", "-1", "1", "1e308", "-1e308", "1.7976931348623157e308", "4.9e-324", "1e-300", "1e20", "-1e20",
      "1e-20", "nan", "inf", "-inf", "+inf", "3600", "3601", "65535", "65536", "4095", "4096", "2147483648",
      "9223372036854775807", "-9223372036854775808", "9223372036854775808", "18446744073709551616", "0x7fffffff",
      "1_000", "1e", ".5", "5.", "01", "1e-14", "1e-15", "3141", "3142", "-3141.6", "1000", "1001", "0.5", "50",
      "0.0001", "1e-8", "10", "11", "0.15", "1.5707963", "1.5708", "-1.5707963", "100", "-100"};
  return v;
}

const std::vector<std::string>& hostile_strings() {
  static const std::vector<std::string> v = {
      "\"ideal'\\nsystem \\\"id > PWNED\\\"\\nset title '\"",
      "\"\\u001b[31mred\\u001b]0;title\\u0007\"",
      "\"a\\u0000b\"",
      "\"" + std::string(5000, 'x') + "\"",
      "\"-1+14j,-1-14j,-2+2.5j,-2-2.5j\"",
      "\"-1e200,-1e200,-1,-1\"",
      "\"ideal\"",
      "\"sampled\"",
      "\"firmware\"",
      "'''multi\nline'''",
      "\"\"",
      "[]",
      "[[[[[[[[[[1]]]]]]]]]]",
      "{ a = 1 }",
      "true",
      "1979-05-27T07:32:00Z",
      "[\"-1+14j\", \"-1-14j\", \"-2+2.5j\", \"-2-2.5j\"]",
      "[1e300, 1, 1, 1]",
      "[0.1, 0.2, 0.3]",
  };
  return v;
}

using Rng = std::mt19937_64;

std::size_t pick(Rng& rng, std::size_t n) { return n == 0 ? 0 : static_cast<std::size_t>(rng() % n); }

/// Positions of number-like tokens in text (outside quotes, roughly).
std::vector<std::pair<std::size_t, std::size_t>> number_tokens(const std::string& t) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  for (std::size_t i = 0; i < t.size();) {
    const char c = t[i];
    const bool start = (c >= '0' && c <= '9') || ((c == '-' || c == '+') && i + 1 < t.size() && t[i + 1] >= '0' &&
                                                   t[i + 1] <= '9');
    if (start && (i == 0 || !std::isalnum(static_cast<unsigned char>(t[i - 1])))) {
      std::size_t j = i + 1;
      while (j < t.size() && (std::isalnum(static_cast<unsigned char>(t[j])) || t[j] == '.' || t[j] == '-' ||
                              t[j] == '+' || t[j] == '_')) {
        ++j;
      }
      out.emplace_back(i, j - i);
      i = j;
    } else {
      ++i;
    }
  }
  return out;
}

/// Values after '=' (to the end of the line).
std::vector<std::pair<std::size_t, std::size_t>> values(const std::string& t) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  for (std::size_t i = t.find('='); i != std::string::npos; i = t.find('=', i + 1)) {
    std::size_t a = i + 1;
    while (a < t.size() && t[a] == ' ') ++a;
    const std::size_t e = t.find('\n', a);
    out.emplace_back(a, (e == std::string::npos ? t.size() : e) - a);
  }
  return out;
}

std::string mutate_text(std::string t, Rng& rng, const std::vector<std::string>& keys) {
  const std::size_t rounds = 1 + pick(rng, 3);
  for (std::size_t r = 0; r < rounds; ++r) {
    switch (pick(rng, 12)) {
      case 0:  // flip a bit
        if (!t.empty()) t[pick(rng, t.size())] ^= static_cast<char>(1U << pick(rng, 8));
        break;
      case 1:  // a random byte, control characters and NUL included
        if (!t.empty()) t[pick(rng, t.size())] = static_cast<char>(pick(rng, 256));
        break;
      case 2: {  // insert random bytes
        std::string ins;
        for (std::size_t i = 0, n = 1 + pick(rng, 16); i < n; ++i) ins.push_back(static_cast<char>(pick(rng, 256)));
        t.insert(pick(rng, t.size() + 1), ins);
        break;
      }
      case 3:  // cut a range
        if (!t.empty()) {
          const std::size_t a = pick(rng, t.size());
          t.erase(a, 1 + pick(rng, 64));
        }
        break;
      case 4:  // truncate
        t.resize(pick(rng, t.size() + 1));
        break;
      case 5:
      case 6: {  // a number token -> an extreme number
        const auto toks = number_tokens(t);
        if (!toks.empty()) {
          const auto [a, n] = toks[pick(rng, toks.size())];
          t.replace(a, n, extreme_numbers()[pick(rng, extreme_numbers().size())]);
        }
        break;
      }
      case 7: {  // a value -> a hostile string or structure
        const auto vals = values(t);
        if (!vals.empty()) {
          const auto [a, n] = vals[pick(rng, vals.size())];
          t.replace(a, n, hostile_strings()[pick(rng, hostile_strings().size())]);
        }
        break;
      }
      case 8: {  // a known key with an extreme value, as a dotted key at the top
        const std::string& k = keys[pick(rng, keys.size())];
        const std::string v = pick(rng, 2) == 0 ? extreme_numbers()[pick(rng, extreme_numbers().size())]
                                                : hostile_strings()[pick(rng, hostile_strings().size())];
        t = k + " = " + v + "\n" + t;
        break;
      }
      case 9: {  // deep nesting
        std::string h = "[a";
        for (std::size_t i = 0, n = 1 + pick(rng, 3000); i < n; ++i) h += ".a";
        t.insert(pick(rng, 2) == 0 ? 0 : t.size(), h + "]\nx = 1\n");
        break;
      }
      case 10: {  // duplicate a line (a key given twice)
        const std::size_t a = t.rfind('\n', pick(rng, t.size() + 1));
        const std::size_t s = a == std::string::npos ? 0 : a + 1;
        const std::size_t e = t.find('\n', s);
        const std::string line = t.substr(s, e == std::string::npos ? std::string::npos : e - s + 1);
        t.insert(s, line);
        break;
      }
      default: {  // an unknown key or table
        t.insert(pick(rng, 2) == 0 ? 0 : t.size(), pick(rng, 2) == 0 ? "\n[nonsense]\nx = 1\n" : "\nrun.nope = 2\n");
        break;
      }
    }
  }
  return t;
}

std::vector<std::string> scenario_texts() {
  std::vector<std::string> t;
  for (const char* f : {"paper_experiment.toml", "fig10_ball_leaves.toml", "saturation_boundary.toml"}) {
    t.push_back(slurp(kScenarios + "/" + std::string(f)));
  }
  return t;
}

std::vector<std::string> key_names() {
  std::vector<std::string> k;
  for (const auto& info : sim::scenario_keys()) k.emplace_back(info.key);
  return k;
}

/// Every entry under root but `except` (name -> contents or "dir").
std::map<std::string, std::string> snapshot(const fs::path& root, const fs::path& except) {
  std::map<std::string, std::string> m;
  for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator(); ++it) {
    if (it->path() == except) {
      it.disable_recursion_pending();
      continue;
    }
    m[fs::relative(it->path(), root).string()] = it->is_directory() ? "dir" : slurp(it->path());
  }
  return m;
}

// ---------------------------------------------------------------------------

// In the library: many cases, each loaded; a valid one runs 20 ticks.
TEST(Fuzz, MutatedScenariosLoadOrFailWithOneLineAndRunWhenValid) {
  const auto texts = scenario_texts();
  const auto keys = key_names();
  const fs::path file = work_dir() / "fuzz.toml";
  std::size_t valid = 0;
  const std::size_t n = cases(2000);
  for (std::size_t c = 0; c < n; ++c) {
    Rng rng(base_seed() * 1000003ULL + c);
    const std::string text = mutate_text(texts[pick(rng, texts.size())], rng, keys);
    write(file, text);
    try {
      sim::Scenario s = sim::load_scenario(file.string(), {});
      ++valid;
      s.duration_s = std::min(s.duration_s, 0.02);
      const sim::RunResult r = sim::simulate(s);
      (void)sim::summarize(r);
    } catch (const sim::ScenarioError& e) {
      EXPECT_TRUE(one_printable_line(e.what(), false)) << "case " << c << ": " << shown(text);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "case " << c << ": not a ScenarioError: " << shown(e.what()) << "\ninput: " << shown(text);
    }
  }
  // Both sides are exercised (a mutator that only broke files would test little).
  EXPECT_GT(valid, n / 20);
  EXPECT_LT(valid, n - n / 4);
}

// --set values: every key with extreme and hostile values, in the library.
TEST(Fuzz, ExtremeSetValuesLoadOrFailWithOneLine) {
  const auto keys = key_names();
  Rng rng(base_seed());
  for (const std::string& k : keys) {
    std::vector<std::string> vals = extreme_numbers();
    for (const std::string& h : hostile_strings()) vals.push_back(h);
    for (const std::string& v : vals) {
      try {
        sim::Scenario s = sim::load_scenario("", {k + "=" + v});
        s.duration_s = std::min(s.duration_s, 0.005);
        (void)sim::simulate(s);
      } catch (const sim::ScenarioError& e) {
        EXPECT_TRUE(one_printable_line(e.what(), false)) << k << "=" << shown(v);
      } catch (const std::exception& e) {
        ADD_FAILURE() << k << "=" << shown(v) << ": not a ScenarioError: " << shown(e.what());
      }
    }
  }
}

// Through the executable, in a sandbox with a previous result and a bystander.
TEST(Fuzz, MutatedScenariosThroughTheCliKeepTheContract) {
  const auto texts = scenario_texts();
  const auto keys = key_names();
  const fs::path box = work_dir() / "fuzz_cli";
  fs::remove_all(box);
  fs::create_directories(box / "bystander");
  write(box / "bystander" / "thesis.txt", "precious");
  const fs::path out = box / "out";
  std::size_t good = 0;
  const std::size_t n = cases(16);
  for (std::size_t c = 0; c < n; ++c) {
    Rng rng(base_seed() * 7919ULL + c);
    const std::string text = mutate_text(texts[pick(rng, texts.size())], rng, keys);
    write(box / "s.toml", text);
    fs::remove_all(out);
    const auto before = snapshot(box, out);
    const Outcome o =
        run("run " + q(box / "s.toml") + " --set run.duration_s=0.002 --no-plots --quiet --out " + q(out));
    SCOPED_TRACE("case " + std::to_string(c) + ": " + shown(text));
    EXPECT_EQ(snapshot(box, out), before);  // nothing but --out touched
    if (o.exit_code == 0) {
      ++good;
      EXPECT_TRUE(fs::exists(out / "summary.json"));
    } else {
      EXPECT_EQ(o.exit_code, 2) << o.err;
      EXPECT_TRUE(one_printable_line(o.err, true));
      EXPECT_EQ(o.err.rfind("ballwheel-sim: error: ", 0), 0U) << o.err;
      EXPECT_FALSE(fs::exists(out));
    }
  }
  EXPECT_GT(good, 0U);
}

/// A sweep in three shards (made once) and its unsharded CSV.
struct ShardSet {
  fs::path dir;
  std::vector<std::string> names{"s0", "s1", "s2"};
  std::string whole;
};

const ShardSet& shard_set() {
  static const ShardSet s = [] {
    ShardSet r;
    r.dir = work_dir() / "fuzz_shards";
    fs::remove_all(r.dir);
    fs::create_directories(r.dir);
    const std::string grid = " --x theta1:-0.3:0.3:4 --y theta1dot:-0.4:0.4:3 --set run.duration_s=0.05 "
                             "--set disturbance.tap_time_s=[0.02] --set disturbance.tap_theta1_dot_rad_s=[0.1] "
                             "--no-plots --quiet ";
    EXPECT_EQ(run("sweep" + grid + "--out " + q(r.dir / "whole")).exit_code, 0);
    r.whole = slurp(r.dir / "whole" / "sweep.csv");
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(run("sweep" + grid + "--threads 1 --shard " + std::to_string(i) + "/3 --out " +
                    q(r.dir / ("s" + std::to_string(i))))
                    .exit_code,
                0);
    }
    return r;
  }();
  return s;
}

/// No lock or temporary of `out` beside it.
::testing::AssertionResult nothing_beside(const fs::path& out) {
  const std::string prefix = "." + out.filename().string() + ".";
  for (const auto& e : fs::directory_iterator(out.parent_path())) {
    if (e.path().filename().string().rfind(prefix, 0) == 0) {
      return ::testing::AssertionFailure() << e.path() << " left beside --out";
    }
  }
  return ::testing::AssertionSuccess();
}

/// A JSON leaf replaced by an extreme value of another or the same type.
std::string mutate_json(const std::string& text, Rng& rng) {
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(text);
  std::vector<nlohmann::ordered_json::json_pointer> leaves;
  const nlohmann::json flat = nlohmann::json(j).flatten();
  for (const auto& [path, v] : flat.items()) leaves.emplace_back(path);
  const auto& ptr = leaves[pick(rng, leaves.size())];
  static const std::vector<nlohmann::ordered_json> replacements = {
      0, -1, 1, 1.5, 1e30, -1e30, 1e300, nullptr, true, "", "x", "ideal'\nsystem \"id\"\n'", "firmware", "ideal",
      nlohmann::ordered_json::array(), nlohmann::ordered_json::object(), 18446744073709551615ULL, 4.9e-324, 3600.0,
      3601.0, 100000, 100001, 16, 3, 2};
  j[ptr] = replacements[pick(rng, replacements.size())];
  if (pick(rng, 4) == 0) j[ptr] = j[ptr].is_number() ? nlohmann::ordered_json(j[ptr].get<double>() * 1.0000001) : j[ptr];
  return j.dump(pick(rng, 2) == 0 ? 2 : -1);
}

/// Copies the shard set into box, mutates one file. Returns the shard directories.
std::vector<std::string> mutated_copy(const fs::path& box, Rng& rng, std::string& what) {
  const ShardSet& set = shard_set();
  fs::remove_all(box);
  fs::create_directories(box);
  std::vector<std::string> dirs;
  for (const std::string& s : set.names) {
    fs::copy(set.dir / s, box / s);
    dirs.push_back((box / s).string());
  }
  const fs::path victim = box / set.names[pick(rng, set.names.size())] / (pick(rng, 2) == 0 ? "sweep.json" : "sweep.csv");
  const std::string original = slurp(victim);
  std::string text;
  if (victim.filename() == "sweep.json" && pick(rng, 3) != 0) {
    text = mutate_json(original, rng);
  } else {
    text = mutate_text(original, rng, {"spec.seed"});
  }
  write(victim, text);
  what = victim.string() + ": " + shown(text);
  if (pick(rng, 8) == 0) std::shuffle(dirs.begin(), dirs.end(), rng);  // the order does not matter
  if (pick(rng, 10) == 0) dirs.push_back(dirs.front());                // a shard twice
  return dirs;
}

// In the library: a merge refuses (one line) or is exactly the unsharded sweep.
TEST(Fuzz, MutatedShardsMergeExactlyOrAreRefused) {
  const fs::path box = work_dir() / "fuzz_merge";
  std::size_t refused = 0;
  const std::size_t n = cases(200);
  for (std::size_t c = 0; c < n; ++c) {
    Rng rng(base_seed() * 104729ULL + c);
    std::string what;
    const std::vector<std::string> dirs = mutated_copy(box, rng, what);
    try {
      const sim::MergedSweep m = sim::merge_sweeps(dirs);
      std::ostringstream csv;
      (void)sim::write_sweep_csv(csv, m.spec.grid, m.points);
      EXPECT_EQ(csv.str(), shard_set().whole) << "case " << c << " merged into something else: " << what;
    } catch (const sim::ScenarioError& e) {
      ++refused;
      EXPECT_TRUE(one_printable_line(e.what(), false)) << "case " << c << ": " << what;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "case " << c << ": not a ScenarioError: " << shown(e.what()) << "\n" << what;
    }
  }
  EXPECT_GT(refused, n / 2);
}

// Through the executable: the contract.
TEST(Fuzz, MutatedShardsThroughTheCliKeepTheContract) {
  const fs::path box = work_dir() / "fuzz_merge_cli";
  const fs::path out = work_dir() / "fuzz_merge_out";
  const std::size_t n = cases(8);
  for (std::size_t c = 0; c < n; ++c) {
    Rng rng(base_seed() * 15485863ULL + c);
    std::string what;
    const std::vector<std::string> dirs = mutated_copy(box, rng, what);
    fs::remove_all(out);
    const auto before = snapshot(box, out);
    std::string args = "merge";
    for (const std::string& d : dirs) args += " " + q(d);
    // Every fourth with plots (gnuplot would run a crafted script; it costs 0.3 s a merge).
    const Outcome o = run(args + (c % 4 == 0 ? "" : " --no-plots") + " --quiet --out " + q(out));
    SCOPED_TRACE("case " + std::to_string(c) + ": " + what);
    EXPECT_EQ(snapshot(box, out), before);
    if (o.exit_code == 0) {
      EXPECT_EQ(slurp(out / "sweep.csv"), shard_set().whole);
    } else {
      EXPECT_EQ(o.exit_code, 2) << o.err;
      EXPECT_TRUE(one_printable_line(o.err, true));
      EXPECT_FALSE(fs::exists(out));
    }
    EXPECT_TRUE(nothing_beside(out));
  }
}

}  // namespace
