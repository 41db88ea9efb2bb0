// ballwheel-sim animate: a result directory into a video with the dashboard's
// drawing (ffmpeg). The video has one frame per 1/fps of the run, the ball
// moves between frames, and nothing that exists is overwritten.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "ballwheel_test/process.hpp"

namespace {

namespace fs = std::filesystem;
using ballwheel::test::run_process;

const std::string kSim = BALLWHEEL_SIM_EXE;
const std::string kScenarios = BALLWHEEL_SCENARIO_DIR;
const std::string kFfmpeg = BALLWHEEL_FFMPEG;
const std::string kFfprobe = BALLWHEEL_FFPROBE;

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

TEST(Animate, AVideoOfARunWithOneFramePerStepAndAMovingBall) {
  const fs::path work = fs::temp_directory_path() / ("ballwheel_animate_" + std::to_string(::getpid()));
  fs::remove_all(work);
  fs::create_directories(work);
  auto r = run_process({kSim, "run", kScenarios + "/paper_experiment.toml", "--set", "run.duration_s=1", "--out",
                        (work / "run").string(), "--no-plots", "--quiet"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const fs::path video = work / "run.mp4";
  r = run_process({kSim, "animate", (work / "run").string(), "--out", video.string(), "--size", "320x240", "--fps", "10"},
                  std::chrono::milliseconds(60000));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_TRUE(fs::is_regular_file(video));
  // 1 s at 10 fps: frames at t = 0, 0.1, ..., 1.0.
  r = run_process({kFfprobe, "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                   "stream=nb_read_frames,width,height", "-of", "csv=p=0", video.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "320,240,11\n");
  // The first and the last frame differ (the ball moved from -0.08 rad towards 0).
  r = run_process({kFfmpeg, "-v", "error", "-i", video.string(), "-vf", "select=eq(n\\,0)+eq(n\\,10)", "-vsync", "0",
                   (work / "f%d.png").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(slurp(work / "f1.png"), slurp(work / "f2.png"));
  // An existing file is not overwritten.
  r = run_process({kSim, "animate", (work / "run").string(), "--out", video.string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("exists"), std::string::npos) << r.err;
  fs::remove_all(work);
}

}  // namespace
