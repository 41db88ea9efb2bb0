// The output contract (docs/simulator.md, "What --out replaces, when, and what
// survives"), through the real executable, with issue 9's reproducers: a
// command never removes anything outside --out, replaces only a previous
// result, decides about --out before simulating, swaps the result in whole,
// leaves nothing behind when it fails or is killed, refuses a second writer,
// and reports a full disk or a full stdout as a failure.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "ballwheel/sim/output.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "ballwheel/sim/simulator.hpp"
#include "ballwheel/sim/summary.hpp"
#include "cli_runner.hpp"

extern char** environ;

namespace {

namespace fs = std::filesystem;
namespace sim = ballwheel::sim;

using simtest::cli::kExe;
using simtest::cli::Outcome;
using simtest::cli::run;
using simtest::cli::slurp;
using simtest::cli::work_dir;

const std::string kScenarios = BALLWHEEL_SCENARIO_DIR;
const std::string kShort = " --set run.duration_s=0.01 --no-plots ";

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

/// A fresh directory for one test.
fs::path fresh(const std::string& name) {
  const fs::path d = work_dir() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// Every entry under root (relative path -> size, kind): what "untouched" compares.
std::map<std::string, std::string> tree(const fs::path& root) {
  std::map<std::string, std::string> t;
  for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator(); ++it) {
    const fs::path rel = fs::relative(it->path(), root);
    std::string what = it->is_symlink() ? "link:" + fs::read_symlink(it->path()).string()
                       : it->is_directory() ? "dir"
                                            : "file:" + slurp(it->path());
    t[rel.string()] = what;
    if (it->is_symlink()) it.disable_recursion_pending();
  }
  return t;
}

void expect_refused(const Outcome& o, const std::string& says) {
  EXPECT_EQ(o.exit_code, 2) << o.err;
  EXPECT_EQ(o.err.find('\n'), o.err.size() - 1) << o.err;
  EXPECT_NE(o.err.find(says), std::string::npos) << o.err;
}

bool have_gnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

/// Whether `unshare -rm` (a private mount namespace) works here: mounts for
/// the tests that need a small disk or a mount point, seen by nobody else.
bool have_private_mounts() {
  static const bool ok = std::system("unshare -rm true >/dev/null 2>&1") == 0;
  return ok;
}

/// A child ballwheel-sim (no shell), stdout and stderr to files.
struct Child {
  pid_t pid = 0;
  fs::path err;
};

Child start(const std::vector<std::string>& args, const std::string& tag) {
  Child c;
  c.err = work_dir() / (tag + ".err");
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, c.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<std::string> all = {kExe};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  EXPECT_EQ(posix_spawn(&c.pid, kExe.c_str(), &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  return c;
}

int wait_for(const Child& c) {
  int status = 0;
  ::waitpid(c.pid, &status, 0);
  return status;
}

/// Waits (up to 60 s) until a file named with `prefix` appears in dir.
bool appears(const fs::path& dir, const std::string& prefix) {
  for (int i = 0; i < 6000; ++i) {
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.path().filename().string().rfind(prefix, 0) == 0) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

/// Names in dir that start with '.' (locks, temporaries).
std::vector<std::string> hidden(const fs::path& dir) {
  std::vector<std::string> h;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().filename().string().front() == '.') h.push_back(e.path().filename().string());
  }
  return h;
}

// Issue 9, critical: `--out /tmp/d/keep/typo/..` deleted /tmp/d/keep (the
// check saw a missing typo/, the replacement a normalised path). The last
// component is never "." or ".."; the parent is resolved by the kernel.
TEST(OutputContract, DotDotInOutNeverDeletesADirectory) {
  const fs::path d = fresh("dotdot");
  fs::create_directories(d / "keep");
  std::ofstream(d / "keep" / "thesis.txt") << "precious";
  fs::create_directory_symlink("keep", d / "link");
  const auto before = tree(d);
  expect_refused(run("run" + kShort + "--out " + q(d / "keep" / "typo" / "..")), "does not name a directory of its own");
  expect_refused(run("run" + kShort + "--out " + q(d / "keep" / ".")), "does not name a directory of its own");
  // x/../../home/user: x does not exist, so the '..' after it means nothing.
  expect_refused(run("run" + kShort + "--out " + q(d / "x" / ".." / ".." / "keep")), "'x' does not exist");
  // typo/.. : the current directory.
  const Outcome cwd = run("run" + kShort + "--out typo/..", "cd " + q(d / "keep") + " &&");
  expect_refused(cwd, "does not name a directory of its own");
  EXPECT_EQ(tree(d), before);
  // link/../data: the kernel's meaning (keep's parent, d) is the one checked and written.
  fs::create_directories(d / "data");
  std::ofstream(d / "data" / "raw.bin") << "measurements";
  expect_refused(run("run" + kShort + "--out " + q(d / "link" / ".." / "data")), "holds 'raw.bin'");
  EXPECT_EQ(slurp(d / "data" / "raw.bin"), "measurements");
  const Outcome fresh_name = run("run" + kShort + "--quiet --out " + q(d / "link" / ".." / "r1"));
  ASSERT_EQ(fresh_name.exit_code, 0) << fresh_name.err;
  EXPECT_TRUE(fs::exists(d / "r1" / "summary.json"));
  EXPECT_EQ(slurp(d / "keep" / "thesis.txt"), "precious");
  EXPECT_TRUE(hidden(d).empty());
}

// Issue 9, item 8: a symlink or a mount point as --out passed the check and
// failed after the whole simulation ("cannot rename: Is a directory"),
// leaving an empty .old directory. Both are refused before simulating: a
// 3600 s run is refused at once.
TEST(OutputContract, ASymlinkOrAMountPointIsRefusedBeforeSimulating) {
  const fs::path d = fresh("links");
  ASSERT_EQ(run("run" + kShort + "--quiet --out " + q(d / "result")).exit_code, 0);
  fs::create_directory_symlink("result", d / "alias");
  const auto before = tree(d);
  // Bad input, exit 2, from the check made before the run (the old failure was
  // exit 1 from the rename after it).
  expect_refused(run("run --set run.duration_s=3600 --no-plots --out " + q(d / "alias")), "is a symbolic link");
  EXPECT_EQ(tree(d), before);
  if (!have_private_mounts()) GTEST_SKIP() << "no private mount namespace (unshare -rm) for the mount-point case";
  const fs::path mnt = d / "mnt";
  fs::create_directories(mnt);
  const std::string cmd = "unshare -rm sh -c \"mount -t tmpfs tmpfs " + q(mnt) + " && '" + kExe +
                          "' run --set run.duration_s=3600 --no-plots --out " + q(mnt) + "\" 2>" +
                          q(work_dir() / "mnt.err");
  const int status = std::system(cmd.c_str());
  const std::string err = slurp(work_dir() / "mnt.err");
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 2) << err;
  EXPECT_NE(err.find("is a mount point"), std::string::npos) << err;
  EXPECT_TRUE(hidden(d).empty());
}

// Issue 9, item 5: on a 2 MB tmpfs `run --out r` exited 0 with a 0-byte PNG
// and had replaced the previous result. A plot that is not a whole PNG fails
// the result (exit 1); the previous result is kept and nothing is left over.
TEST(OutputContract, AFullDiskFailsTheResultAndKeepsThePreviousOne) {
  if (!have_gnuplot()) GTEST_SKIP() << "gnuplot is not on PATH";
  const std::string paper = q(kScenarios + "/paper_experiment.toml");
  // A file size limit (RLIMIT_FSIZE): the CSV and JSON fit, a PNG does not.
  const fs::path d = fresh("fsize");
  ASSERT_EQ(run("run " + paper + " --set run.duration_s=0.01 --quiet --out " + q(d / "r")).exit_code, 0);
  const std::string previous = slurp(d / "r" / "summary.json");
  // 24 blocks: 12 KB in dash's 512-byte blocks (24 KB in bash's): a 0.02 s
  // CSV is 5 KB, summary.json 4 KB, the PNGs 18 to 31 KB.
  const Outcome limited = run("run " + paper + " --set run.duration_s=0.02 --out " + q(d / "r"), "ulimit -f 24;");
  EXPECT_EQ(limited.exit_code, 1) << limited.err;
  EXPECT_NE(limited.err.find("gnuplot failed on plot.gp"), std::string::npos) << limited.err;
  EXPECT_NE(limited.err.find("the previous result, if any, is kept"), std::string::npos) << limited.err;
  EXPECT_EQ(slurp(d / "r" / "summary.json"), previous);
  EXPECT_TRUE(hidden(d).empty());
  // The case: a small tmpfs that the PNGs do not fit (gnuplot exits 0 there).
  if (!have_private_mounts()) GTEST_SKIP() << "no private mount namespace (unshare -rm) for the tmpfs case";
  const fs::path m = fresh("tmpfs");
  // The script runs in a private mount namespace: a file, so that no outer shell expands it.
  const fs::path script = work_dir() / "tmpfs.sh";
  std::ofstream(script) << "set -e\nmount -t tmpfs -o size=2m tmpfs " << q(m) << "\ncd " << q(m) << "\n'" << kExe
                        << "' run " << paper << " --set run.duration_s=1 --quiet --out r\n"
                        << "cp r/summary.json ../tmpfs_previous.json\n"
                        << "avail=$(df -k --output=avail . | tail -1)\n"
                        << "head -c $(( (avail - 120) * 1024 )) /dev/zero > filler\n"
                        << "set +e\n'" << kExe << "' run " << paper << " --set run.duration_s=0.2 --out r\n"
                        << "echo $? > ../tmpfs_rc\n"
                        << "cmp r/summary.json ../tmpfs_previous.json && echo kept > ../tmpfs_kept\n"
                        << "ls -a > ../tmpfs_ls\n";
  const std::string cmd = "unshare -rm sh " + q(script) + " >/dev/null 2>" + q(work_dir() / "tmpfs.err");
  (void)std::system(cmd.c_str());
  const std::string err = slurp(work_dir() / "tmpfs.err");
  EXPECT_EQ(slurp(work_dir() / "tmpfs_rc"), "1\n") << err;
  EXPECT_NE(err.find("missing, empty or cut short"), std::string::npos) << err;
  EXPECT_EQ(slurp(work_dir() / "tmpfs_kept"), "kept\n") << err;
  EXPECT_EQ(slurp(work_dir() / "tmpfs_ls"), ".\n..\nfiller\nr\n");  // no temporary, no lock
}

// Issue 9, item 7: a kill between two renames left --out missing; SIGINT or
// SIGTERM left .NAME.tmp-* behind for ever; two runs to one --out raced. Now:
// one renameat2(RENAME_EXCHANGE) (--out is never absent), clean-up on the
// signals, stale temporaries of a killed run removed by the next one, a lock.
TEST(OutputContract, ASignalLeavesNothingAndTheNextRunRemovesWhatAKillLeft) {
  const fs::path d = fresh("signals");
  ASSERT_EQ(run("run" + kShort + "--quiet --out " + q(d / "r")).exit_code, 0);
  const std::string previous = slurp(d / "r" / "summary.json");
  for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
    SCOPED_TRACE(sig);
    const Child c = start({"run", "--set", "run.duration_s=3600", "--no-plots", "--quiet", "--out", (d / "r").string()},
                          "sig");
    ASSERT_TRUE(appears(d, ".r.tmp-"));
    ::kill(c.pid, sig);
    const int status = wait_for(c);
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == sig) << status;
    EXPECT_TRUE(hidden(d).empty()) << hidden(d).front();
    EXPECT_EQ(slurp(d / "r" / "summary.json"), previous);
  }
  // SIGKILL cannot be caught: the temporary and the lock stay ...
  const Child k = start({"run", "--set", "run.duration_s=3600", "--no-plots", "--quiet", "--out", (d / "r").string()},
                        "kill");
  ASSERT_TRUE(appears(d, ".r.tmp-"));
  ::kill(k.pid, SIGKILL);
  (void)wait_for(k);
  EXPECT_EQ(hidden(d).size(), 2U);
  // ... and a temporary that is not ours (a stranger's file in it) is never removed.
  fs::create_directories(d / ".r.tmp-abcdef");
  std::ofstream(d / ".r.tmp-abcdef" / "notes.txt") << "not ours";
  const Outcome next = run("run" + kShort + "--quiet --out " + q(d / "r"));
  ASSERT_EQ(next.exit_code, 0) << next.err;
  EXPECT_NE(next.err.find("left '.r.tmp-abcdef'"), std::string::npos) << next.err;
  EXPECT_EQ(hidden(d), std::vector<std::string>{".r.tmp-abcdef"});
  EXPECT_EQ(slurp(d / ".r.tmp-abcdef" / "notes.txt"), "not ours");
}

TEST(OutputContract, ASecondRunToTheSameOutIsRefusedAtOnce) {
  const fs::path d = fresh("lock");
  ASSERT_EQ(run("run" + kShort + "--quiet --out " + q(d / "r")).exit_code, 0);
  const Child a = start({"run", "--set", "run.duration_s=3600", "--no-plots", "--quiet", "--out", (d / "r").string()},
                        "first");
  ASSERT_TRUE(appears(d, ".r.tmp-"));  // it holds the lock from before its staging directory
  ::kill(a.pid, SIGSTOP);              // (held there, whatever the machine's speed)
  const Outcome b = run("run" + kShort + "--out " + q(d / "r"));
  expect_refused(b, "is being written by another run (ballwheel-sim pid " + std::to_string(a.pid) + ")");
  const Outcome sweep = run("sweep --x theta1:-0.1:0.1:2 --y theta2:0:1:2" + kShort + "--out " + q(d / "r"));
  EXPECT_EQ(sweep.exit_code, 2) << sweep.err;  // (a run result is no sweep result either way)
  ::kill(a.pid, SIGCONT);
  ::kill(a.pid, SIGTERM);
  (void)wait_for(a);
  EXPECT_TRUE(hidden(d).empty());
  EXPECT_EQ(run("run" + kShort + "--quiet --out " + q(d / "r")).exit_code, 0);  // free again
}

// The swap: while results replace each other, --out is always there, always
// a whole result (in-process, a watcher thread stats it all the while).
TEST(OutputContract, OutIsNeverAbsentWhileItIsReplaced) {
  const fs::path d = fresh("swap");
  const sim::Scenario s = sim::load_scenario("", {"run.duration_s=0.01"});
  const sim::RunResult r = sim::simulate(s);
  const sim::Summary sm = sim::summarize(r);
  sim::write_result_directory((d / "r").string(), r, sm, sim::WriteOptions{false, nullptr});
  std::atomic<bool> done{false};
  std::atomic<int> missing{0};
  std::atomic<long> looks{0};
  std::thread watcher([&] {
    while (!done) {
      struct stat st {};
      if (::stat((d / "r" / "summary.json").c_str(), &st) != 0) ++missing;
      ++looks;
    }
  });
  for (int i = 0; i < 100; ++i) sim::write_result_directory((d / "r").string(), r, sm, sim::WriteOptions{false, nullptr});
  done = true;
  watcher.join();
  EXPECT_EQ(missing.load(), 0) << "of " << looks.load() << " looks";
  EXPECT_GT(looks.load(), 10);  // (it did look while they were replaced)
  EXPECT_TRUE(hidden(d).empty());
}

// Issue 9, small ones: the result directory was forced to 0755 whatever the
// umask; `> /dev/full` on stdout exited 0.
TEST(OutputContract, TheUmaskAppliesAndAFullStdoutIsAFailure) {
  const fs::path d = fresh("umask");
  ASSERT_EQ(run("run" + kShort + "--quiet --out " + q(d / "r"), "umask 027;").exit_code, 0);
  EXPECT_EQ(fs::status(d / "r").permissions() & fs::perms::all,
            fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec);
  EXPECT_EQ(fs::status(d / "r" / "summary.json").permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  for (const std::string& args : std::vector<std::string>{"keys", "design", "run" + kShort + "--out " + q(d / "full")}) {
    SCOPED_TRACE(args);
    const std::string cmd = "'" + kExe + "' " + args + " >/dev/full 2>" + q(work_dir() / "full.err");
    const int status = std::system(cmd.c_str());
    const std::string err = slurp(work_dir() / "full.err");
    EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 1) << err;
    EXPECT_NE(err.find("ballwheel-sim: failed: cannot write to standard output"), std::string::npos) << err;
  }
}

}  // namespace
