// `ballwheel-sim run --loop qemu` as a user runs it (docs/pil.md), with the
// images the target.build fixture made: the README's line without --image
// finds that image; --image is checked before QEMU starts (a file that is not
// an ARM ELF, a truncated image, the board's image, the other transport's
// PIL image: exit 2 with the reason); a $TMPDIR too long for the image's
// 256-byte command line is refused, the longest that fits works; SIGINT,
// SIGTERM and SIGHUP during a run remove the semihosting files, their
// directory and the result's staging directory before the process dies.
// About 10 s (QEMU starts five times).
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "ballwheel/sim/pil_run.hpp"
#include "ballwheel_test/process.hpp"
#include "ballwheel_test/scratch.hpp"

namespace {

namespace fs = std::filesystem;
using ballwheel::test::Process;
using ballwheel::test::ProcessResult;
using ballwheel::test::run_process;
using std::chrono::milliseconds;

const std::string kSim = BALLWHEEL_SIM_EXE;
const std::string kScenario = std::string(BALLWHEEL_SCENARIO_DIR) + "/paper_experiment.toml";

std::string image_dir() {
  const char* e = std::getenv("BALLWHEEL_IMAGE_DIR");
  return e != nullptr ? e : "";
}

fs::path scratch() {
  static const ballwheel::test::ScratchDir d("ballwheel_pil_cli_");
  return d.path();
}

std::vector<std::string> run_args(const std::string& out, std::vector<std::string> extra = {}) {
  std::vector<std::string> a{kSim, "run", kScenario, "--set", "run.duration_s=0.05", "--no-plots", "--quiet",
                             "--loop", "qemu", "--out", out};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

// README: after `cmake --workflow --preset test`, `ballwheel-sim run ... --loop
// qemu --out DIR` with no --image. The test tree's image is a default place.
TEST(PilCli, TheReadmesLineFindsTheImageTheTestTreeBuilt) {
  ASSERT_FALSE(image_dir().empty());
  const std::vector<std::string> places = ballwheel::sim::pil_image_candidates(ballwheel::sim::QemuTransport::kSemihost);
  ASSERT_EQ(places.size(), 2U);
  EXPECT_EQ(fs::path(places[1]), fs::path(image_dir()) / "ballwheel_stm32f4_pil_semihost.elf");
  const ProcessResult r = run_process(run_args((scratch() / "readme").string()), milliseconds(60000));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(scratch() / "readme" / "summary.json"));
}

TEST(PilCli, AnImageIsCheckedBeforeQemuStarts) {
  const fs::path dir = image_dir();
  const fs::path pil = dir / "ballwheel_stm32f4_pil_semihost.elf";
  const fs::path text = scratch() / "notes.elf";
  std::ofstream(text) << "not an image\n";
  // Cut short: in its loaded segments (4 KB left), and past them (the section headers lost).
  const fs::path cut = scratch() / "cut.elf";
  const fs::path tail_cut = scratch() / "tail_cut.elf";
  {
    std::ifstream in(pil, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GT(bytes.size(), 8192U);
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, 4096);
    std::ofstream(tail_cut, std::ios::binary) << bytes.substr(0, bytes.size() - 100);
  }
  struct Case {
    fs::path image;
    std::vector<std::string> extra;
    std::string why;
  };
  const std::vector<Case> cases{
      {text, {}, "not an ELF file"},
      {cut, {}, "truncated (a loadable segment ends at byte"},
      {tail_cut, {}, "truncated (its section headers"},
      {dir / "ballwheel_stm32f4.elf", {}, "this is not a PIL image (the board's image"},
      {dir / "ballwheel_stm32f4_pil.elf", {}, "the USART PIL image: give --qemu-transport usart"},
      {pil, {"--qemu-transport", "usart"}, "the semihosting PIL image"},
      {scratch() / "missing.elf", {}, "no such file"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.image.string());
    std::vector<std::string> extra{"--image", c.image.string()};
    extra.insert(extra.end(), c.extra.begin(), c.extra.end());
    const ProcessResult r = run_process(run_args((scratch() / "img").string(), extra), milliseconds(30000));
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find(c.why), std::string::npos) << r.err;
  }
}

/// A TMPDIR of exactly n characters (an existing directory).
fs::path tmpdir_of_length(std::size_t n) {
  fs::path p = scratch() / "t";
  while (p.string().size() + 2 <= n) p /= "d";
  p += std::string(n - p.string().size(), 'x');
  fs::create_directories(p);
  EXPECT_EQ(p.string().size(), n);
  return p;
}

TEST(PilCli, ATmpdirTooLongForTheImagesCommandLineIsRefused) {
  const fs::path longest = tmpdir_of_length(96);
  const fs::path longer = tmpdir_of_length(97);
  ASSERT_EQ(::setenv("TMPDIR", longer.c_str(), 1), 0);
  ProcessResult r = run_process(run_args((scratch() / "tmp97").string()), milliseconds(30000));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("$TMPDIR (97 characters) is too long for the image"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("at most 96 characters"), std::string::npos) << r.err;
  ASSERT_EQ(::setenv("TMPDIR", longest.c_str(), 1), 0);
  r = run_process(run_args((scratch() / "tmp96").string()), milliseconds(60000));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::is_empty(longest));
  (void)::unsetenv("TMPDIR");
}

TEST(PilCli, ASignalDuringARunRemovesTheSemihostingFiles) {
  for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
    SCOPED_TRACE(sig);
    const fs::path tmp = scratch() / ("sig" + std::to_string(sig));
    fs::create_directories(tmp / "out");
    ASSERT_EQ(::setenv("TMPDIR", tmp.c_str(), 1), 0);
    std::vector<std::string> args = run_args((tmp / "out" / "r").string());
    args[4] = "run.duration_s=60";
    Process p(args);
    (void)::unsetenv("TMPDIR");
    // Wait until the image is running: the file to it grows (21 B per tick).
    fs::path to_board;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (std::chrono::steady_clock::now() < deadline) {
      for (const fs::directory_entry& e : fs::directory_iterator(tmp)) {
        if (e.path().filename().string().starts_with("ballwheel-pil-")) to_board = e.path() / "to_board";
      }
      std::error_code ec;
      if (!to_board.empty() && fs::file_size(to_board, ec) > 21U * 500U) break;
      std::this_thread::sleep_for(milliseconds(20));
    }
    ASSERT_FALSE(to_board.empty()) << "no semihosting directory appeared";
    ASSERT_TRUE(p.signal(sig));
    const ProcessResult r = p.wait(milliseconds(10000));
    EXPECT_EQ(r.exit_code, -1) << "died of the signal: " << r.err;
    std::vector<std::string> left;
    for (const fs::directory_entry& e : fs::directory_iterator(tmp)) left.push_back(e.path().filename().string());
    EXPECT_EQ(left, std::vector<std::string>{"out"});
    EXPECT_TRUE(fs::is_empty(tmp / "out")) << "the staging directory or the lock is left";
  }
}

}  // namespace
