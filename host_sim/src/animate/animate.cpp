// ballwheel-sim animate DIR --out run.mp4 (docs/dashboard.md): the dashboard's
// drawing of the wheel and the ball (host_sim/web/page/wheel.js: the same
// geometry, proportions and colours, to scale) for every frame of a result
// directory's trajectory.csv, piped as raw RGB into ffmpeg (Debian's) for an
// H.264 video. --overlay DIR_B draws a second run as a grey ghost, as the
// dashboard's replay does.
#include "animate.hpp"

#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "ballwheel/model/parameters.hpp"
#include "ballwheel/sim/csv_table.hpp"
#include "ballwheel/sim/input_checks.hpp"
#include "ballwheel/sim/result_directory.hpp"
#include "ballwheel/sim/scenario.hpp"

namespace ballwheel::sim::animate {

namespace {

namespace fs = std::filesystem;

struct Rgb {
  std::uint8_t r, g, b;
};
// wheel.js's COLORS.
constexpr Rgb kBackground{0xfb, 0xfc, 0xfd}, kWheel{0xc9, 0xce, 0xd6}, kRim{0x5a, 0x64, 0x72}, kSpoke{0x8a, 0x93, 0xa0},
    kMark{0xc9, 0x30, 0x2c}, kBall{0x2f, 0x6f, 0xd6}, kWarn{0xe0, 0xa1, 0x00}, kDanger{0xc9, 0x30, 0x2c},
    kGhost{0x9a, 0x9a, 0x9a}, kGrid{0xe3, 0xe6, 0xea}, kInk{0x1d, 0x24, 0x30}, kWhite{0xff, 0xff, 0xff};

/// An RGB frame with anti-aliased discs, thick segments and rectangles.
class Canvas {
 public:
  Canvas(int w, int h) : w_(w), h_(h), px_(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3U) {}
  void clear(Rgb c) {
    for (std::size_t i = 0; i < px_.size(); i += 3) set(i, c, 1.0);
  }
  /// A filled disc of radius r at (x, y); alpha 0..1.
  void disc(double x, double y, double r, Rgb c, double alpha = 1.0) {
    span(x - r, y - r, x + r, y + r, [&](double px, double py) { return r - std::hypot(px - x, py - y); }, c, alpha);
  }
  /// A ring of width w.
  void ring(double x, double y, double r, double w, Rgb c) {
    span(x - r - w, y - r - w, x + r + w, y + r + w,
         [&](double px, double py) { return w / 2 - std::abs(std::hypot(px - x, py - y) - r); }, c, 1.0);
  }
  /// A segment of width w.
  void line(double x0, double y0, double x1, double y1, double w, Rgb c, double alpha = 1.0) {
    const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy;
    span(std::min(x0, x1) - w, std::min(y0, y1) - w, std::max(x0, x1) + w, std::max(y0, y1) + w,
         [&](double px, double py) {
           const double t = len2 > 0 ? std::clamp(((px - x0) * dx + (py - y0) * dy) / len2, 0.0, 1.0) : 0.0;
           return w / 2 - std::hypot(px - (x0 + t * dx), py - (y0 + t * dy));
         },
         c, alpha);
  }
  void rect(double x, double y, double w, double h, Rgb c) {
    if (w < 0) {
      x += w;
      w = -w;
    }
    span(x, y, x + w, y + h, [&](double px, double py) {
      return std::min({px - x, x + w - px, py - y, y + h - py}) + 0.5;
    }, c, 1.0);
  }
  [[nodiscard]] const std::vector<std::uint8_t>& pixels() const { return px_; }

 private:
  template <class Inside>
  void span(double x0, double y0, double x1, double y1, Inside inside, Rgb c, double alpha) {
    const int ix0 = std::max(0, static_cast<int>(std::floor(x0)) - 1), iy0 = std::max(0, static_cast<int>(std::floor(y0)) - 1);
    const int ix1 = std::min(w_ - 1, static_cast<int>(std::ceil(x1)) + 1), iy1 = std::min(h_ - 1, static_cast<int>(std::ceil(y1)) + 1);
    for (int y = iy0; y <= iy1; ++y) {
      for (int x = ix0; x <= ix1; ++x) {
        const double cover = std::clamp(inside(x + 0.5, y + 0.5) + 0.5, 0.0, 1.0);  // signed distance -> coverage
        if (cover > 0) set((static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x)) * 3U, c, cover * alpha);
      }
    }
  }
  void set(std::size_t i, Rgb c, double a) {
    const auto mix = [a](std::uint8_t old, std::uint8_t v) {
      return static_cast<std::uint8_t>(std::lround(old * (1 - a) + v * a));
    };
    px_[i] = mix(px_[i], c.r);
    px_[i + 1] = mix(px_[i + 1], c.g);
    px_[i + 2] = mix(px_[i + 2], c.b);
  }
  int w_, h_;
  std::vector<std::uint8_t> px_;
};

struct Track {
  std::vector<double> t, th1, th2, u, n;
  /// The index of the last sample at or before t.
  [[nodiscard]] std::size_t at(double time) const {
    const auto it = std::upper_bound(this->t.begin(), this->t.end(), time);
    return it == this->t.begin() ? 0 : static_cast<std::size_t>(it - this->t.begin()) - 1;
  }
};

struct Geometry {
  double R = 0.075, r = 0.0125, weight = 0.042 * 9.81, vmax = 20.0;
};

Track read_track(const fs::path& dir) {
  const CsvTable c = CsvTable::read((dir / "trajectory.csv").string());
  Track tr;
  tr.t = c.number("t_s");
  // Measured angles (what the board and the dashboard see); a simulation's true state if it has no sensors.
  tr.th1 = c.number(c.first_of({"meas_theta1_rad", "theta1_rad"}));
  tr.th2 = c.number(c.first_of({"meas_theta2_rad", "theta2_rad"}));
  tr.u = c.number(c.first_of({"cmd_V", "u_V"}));
  tr.n = c.number(c.first_of({"est_N_N", "N_N"}));
  if (tr.t.empty()) throw CsvError(c.name() + ": no rows");
  for (std::size_t i = 1; i < tr.t.size(); ++i) {
    if (!(tr.t[i] >= tr.t[i - 1])) throw CsvError(c.name() + ": t_s goes backwards at row " + std::to_string(i + 1));
  }
  return tr;
}

/// The plant's size from the directory's summary.json (a recording: the
/// board's parameters; a simulation: the scenario's plant), else Table 1.
Geometry read_geometry(const fs::path& dir) {
  Geometry g;
  const model::PlantParameters<double> t1 = model::table1<double>();
  g.R = t1.wheel_radius_m;
  g.r = t1.ball_radius_m;
  g.weight = t1.ball_mass_kg * t1.gravity_m_s2;
  std::ifstream f(dir / "summary.json");
  if (!f) return g;
  const nlohmann::json j = nlohmann::json::parse(f, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return g;
  const auto num = [](const nlohmann::json& o, const char* k, double lo, double hi, double& out) {
    if (o.is_object() && o.contains(k) && o[k].is_number()) {
      const double v = o[k].get<double>();
      if (v >= lo && v <= hi) out = v;
    }
  };
  if (j.contains("link") && j["link"].is_object() && j["link"].contains("parameters")) {
    const nlohmann::json& p = j["link"]["parameters"];
    num(p, "controller.model.wheel_radius_m", 0.02, 0.5, g.R);
    num(p, "controller.model.ball_radius_m", 1e-3, 0.05, g.r);
    double m = 0, grav = 9.81;
    num(p, "controller.model.ball_mass_kg", 1e-3, 1.0, m);
    num(p, "controller.model.gravity_m_s2", 9.7, 9.9, grav);
    if (m > 0) g.weight = m * grav;
  } else if (j.contains("scenario") && j["scenario"].is_object() && j["scenario"].contains("plant")) {
    const nlohmann::json& p = j["scenario"]["plant"];
    num(p, "wheel_radius_m", 0.02, 0.5, g.R);
    num(p, "ball_radius_m", 1e-3, 0.05, g.r);
  }
  num(j, "saturation_v", 0.1, 100.0, g.vmax);
  return g;
}

Rgb ball_colour(double n, double weight) {
  const double f = weight > 0 ? n / weight : 1.0;
  return f < 0.2 ? kDanger : f < 0.5 ? kWarn : kBall;
}

/// wheel.js's draw() without its text (ffmpeg's drawtext writes the time).
void draw(Canvas& c, int W, int H, const Geometry& g, double th1, double th2, double u, double n,
          const std::optional<std::array<double, 2>>& ghost) {
  c.clear(kBackground);
  const double R = g.R, r = g.r;
  const double scale = std::min(W * 0.62 / (2 * (R + 2 * r)), (H - 110) / (2 * R + 2 * r));
  const double cx = W * 0.46, cy = H - 60 - R * scale;
  const auto px = [scale](double m) { return m * scale; };
  c.disc(cx, cy, px(R), kWheel);
  c.ring(cx, cy, px(R), 3, kRim);
  for (int i = 0; i < 3; ++i) {
    const double a = th2 + i * M_PI / 3;
    c.line(cx + px(R) * 0.92 * std::sin(a), cy + px(R) * 0.92 * std::cos(a), cx - px(R) * 0.92 * std::sin(a),
           cy - px(R) * 0.92 * std::cos(a), 2, kSpoke);
  }
  c.disc(cx, cy, px(R) * 0.08, kRim);
  const auto mark = [&](double a, Rgb col, double alpha) {
    c.line(cx - px(R) * 0.55 * std::sin(a), cy - px(R) * 0.55 * std::cos(a), cx - px(R) * 0.98 * std::sin(a),
           cy - px(R) * 0.98 * std::cos(a), 5, col, alpha);
  };
  const auto ball = [&](double a1, double a2, Rgb col, double alpha) {
    const double bx = cx - px(R + r) * std::sin(a1), by = cy - px(R + r) * std::cos(a1);
    c.disc(bx, by, px(r), col, alpha);
    const double spin = ((R + r) * a1 - R * a2) / r;
    c.line(bx, by, bx - px(r) * 0.9 * std::sin(spin), by - px(r) * 0.9 * std::cos(spin), 2, kWhite, alpha);
  };
  if (ghost) mark((*ghost)[1], kGhost, 0.6);
  mark(th2, kMark, 1.0);
  if (ghost) ball((*ghost)[0], (*ghost)[1], kGhost, 0.6);
  ball(th1, th2, ball_colour(n, g.weight), 1.0);
  // The voltage bar and the normal-force gauge.
  const double bw = W * 0.7, bx0 = W * 0.08, byb = H - 34;
  c.rect(bx0, byb, bw, 12, kGrid);
  const double f = std::clamp(u / g.vmax, -1.0, 1.0);
  c.rect(bx0 + bw / 2, byb, f * bw / 2, 12, std::abs(f) >= 0.999 ? kDanger : kBall);
  c.rect(bx0 + bw / 2 - 1, byb - 3, 2, 18, kInk);
  const double gx = W - 44, gy = 40, gh = H - 120;
  c.rect(gx, gy, 16, gh, kGrid);
  const double nf = g.weight > 0 ? std::clamp(n / g.weight, 0.0, 1.5) / 1.5 : 0.0;
  c.rect(gx, gy + gh * (1 - nf), 16, gh * nf, ball_colour(n, g.weight));
  c.rect(gx - 4, gy + gh * (1 - 1 / 1.5), 24, 1, kRim);
}

}  // namespace

void render(const Options& o, std::ostream& log) {
  if (o.width < 160 || o.width > 3840 || o.height < 120 || o.height > 2160 || o.width % 2 != 0 || o.height % 2 != 0) {
    throw ScenarioError("--size", "WIDTHxHEIGHT, even, 160x120 .. 3840x2160");
  }
  if (!(o.fps >= 1 && o.fps <= 120)) throw ScenarioError("--fps", "1..120");
  const fs::path out = fs::absolute(o.out);
  if (out.extension() != ".mp4") throw ScenarioError("--out", "a .mp4 file");
  if (fs::exists(out)) throw OutputDirError("--out " + printable(o.out) + " exists: ballwheel-sim writes only a new file");
  if (!fs::is_directory(out.parent_path())) throw OutputDirError("--out: no folder " + printable(out.parent_path().string()));
  const Track a = read_track(o.dir);
  const Geometry g = read_geometry(o.dir);
  std::optional<Track> b;
  if (!o.overlay.empty()) b = read_track(o.overlay);

  const fs::path partial = out.string() + ".partial.mp4";
  if (fs::exists(partial)) throw OutputDirError(printable(partial.string()) + " exists (a previous animate was cut short?): remove it");
  std::string font = "/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf";
  std::string filter = fs::exists(font) ? "drawtext=fontfile=" + font + ":fontsize=22:fontcolor=0x1d2430:x=14:y=14:text='t = %{pts\\:flt} s'" : "null";
  const std::string size = std::to_string(o.width) + "x" + std::to_string(o.height);
  const std::string cmd = "ffmpeg -loglevel error -nostdin -f rawvideo -pix_fmt rgb24 -s " + size + " -r " +
                          std::to_string(o.fps) + " -i - -vf \"" + filter + "\" -c:v libx264 -pix_fmt yuv420p -movflags +faststart \"" +
                          partial.string() + "\"";
  // The only shell input is ours: the size and rate are numbers, the path is the resolved --out (checked below).
  if (partial.string().find_first_of("\"$`\\") != std::string::npos) throw ScenarioError("--out", "a path without \" $ ` or \\");
  (void)std::signal(SIGPIPE, SIG_IGN);
  FILE* pipe = ::popen(cmd.c_str(), "w");
  if (pipe == nullptr) throw std::runtime_error("cannot start ffmpeg: " + std::string(std::strerror(errno)));
  Canvas c(o.width, o.height);
  const double end = std::max(a.t.back(), b ? b->t.back() : 0.0);
  const auto frames = static_cast<std::size_t>(std::floor(end * o.fps)) + 1U;
  bool ok = true;
  for (std::size_t k = 0; k < frames && ok; ++k) {
    const double t = a.t.front() + static_cast<double>(k) / o.fps;
    const std::size_t i = a.at(t);
    std::optional<std::array<double, 2>> ghost;
    if (b) {
      const std::size_t j = b->at(t);
      ghost = std::array<double, 2>{b->th1[j], b->th2[j]};
    }
    draw(c, o.width, o.height, g, a.th1[i], a.th2[i], a.u[i], a.n[i], ghost);
    ok = std::fwrite(c.pixels().data(), 1, c.pixels().size(), pipe) == c.pixels().size();
  }
  const int status = ::pclose(pipe);
  if (!ok || status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::error_code ec;
    fs::remove(partial, ec);
    throw std::runtime_error("ffmpeg failed (is it installed? cmake/setup-debian.sh installs it)");
  }
  fs::rename(partial, out);
  log << "ballwheel-sim animate: " << frames << " frames at " << o.fps << " fps (" << size << ") from "
      << printable(o.dir) << (b ? " with " + printable(o.overlay) + " overlaid" : std::string()) << "\n  " << out.string()
      << "\n";
}

}  // namespace ballwheel::sim::animate
