#pragma once
// ballwheel-sim animate DIR --out run.mp4 [--overlay DIR_B] [--size WxH] [--fps F]:
// a video of a result directory (a simulation or a recording) with the
// dashboard's drawing (animate.cpp). Host only; needs ffmpeg on PATH.
#include <iosfwd>
#include <string>

namespace ballwheel::sim::animate {

struct Options {
  std::string dir;
  std::string overlay;  ///< empty: none
  std::string out;
  int width = 1280;
  int height = 720;
  double fps = 30.0;
};

/// Writes o.out (a new file: refuses one that exists). Throws CsvError
/// (a bad trajectory.csv), ScenarioError or OutputDirError (bad options),
/// std::runtime_error (ffmpeg failed).
void render(const Options& o, std::ostream& log);

}  // namespace ballwheel::sim::animate
