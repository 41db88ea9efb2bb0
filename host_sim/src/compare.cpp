#include "ballwheel/sim/compare.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/sim/csv_table.hpp"
#include "ballwheel/sim/output.hpp"

namespace ballwheel::sim {

namespace fs = std::filesystem;

namespace {

constexpr std::uintmax_t kMaxSummaryBytes = 16U * 1024U * 1024U;

std::string png_name(const std::string& signal) { return "compare_" + signal + ".png"; }

std::string num(double v, int precision = 6) {
  std::ostringstream os;
  os << std::setprecision(precision) << v;
  return os.str();
}

struct Side {
  std::string dir;
  CsvTable table;
  std::vector<double> t;
};

Side read_side(const std::string& dir, const char* label) {
  const std::string shown = printable(dir, 200);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw CompareError(std::string("compare: ") + label + " '" + shown + "' is not a directory");
  }
  const fs::path csv = fs::path(dir) / "trajectory.csv";
  if (!fs::is_regular_file(csv, ec)) {
    throw CompareError(std::string("compare: ") + label + " '" + shown + "' has no trajectory.csv");
  }
  Side s{dir, CsvTable::read(csv.string()), {}};
  if (!s.table.has("t_s")) throw CompareError("compare: " + printable(csv.string(), 200) + " has no t_s column");
  s.t = s.table.number("t_s");
  if (s.t.empty()) throw CompareError("compare: " + printable(csv.string(), 200) + " has no rows");
  for (std::size_t k = 1; k < s.t.size(); ++k) {
    if (!(s.t[k] > s.t[k - 1])) {
      throw CompareError("compare: " + printable(csv.string(), 200) + ": t_s does not increase at row " +
                         std::to_string(k + 1) + " (" + num(s.t[k], 10) + " s after " + num(s.t[k - 1], 10) + " s)");
    }
  }
  return s;
}

std::optional<double> finite_number(const nlohmann::json& j, const std::string& what, const std::string& file) {
  if (j.is_null()) return std::nullopt;
  if (!j.is_number()) throw CompareError("compare: " + file + ": " + what + " is not a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) throw CompareError("compare: " + file + ": " + what + " is not finite");
  return v;
}

/// The figures from summary.json (the simulator's keys), checked field by field.
std::optional<RunFigures> figures_from_summary(const std::string& dir) {
  const fs::path p = fs::path(dir) / "summary.json";
  std::error_code ec;
  if (!fs::exists(p, ec)) return std::nullopt;
  const std::string file = printable(p.string(), 200);
  if (!fs::is_regular_file(p, ec) || fs::file_size(p, ec) > kMaxSummaryBytes) {
    throw CompareError("compare: " + file + ": not a regular file of at most 16 MiB");
  }
  std::ifstream f(p, std::ios::binary);
  std::ostringstream text;
  text << f.rdbuf();
  const nlohmann::json j = nlohmann::json::parse(text.str(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) throw CompareError("compare: " + file + ": not a JSON object");
  RunFigures r;
  r.source = "summary.json";
  const auto field = [&](const char* key) -> const nlohmann::json& {
    if (!j.contains(key)) throw CompareError("compare: " + file + ": no '" + key + "'");
    return j.at(key);
  };
  const nlohmann::json& settling = field("settling");
  if (!settling.is_object() || !settling.contains("initial") || !settling.at("initial").is_object() ||
      !settling.at("initial").contains("settling_time_s")) {
    throw CompareError("compare: " + file + ": no settling.initial.settling_time_s");
  }
  r.settling_time_s = finite_number(settling.at("initial").at("settling_time_s"), "settling time", file);
  const std::optional<double> peak = finite_number(field("peak_abs_u_v"), "peak_abs_u_v", file);
  r.peak_abs_u_v = peak.value_or(0.0);
  r.min_normal_force_n = finite_number(field("min_normal_force_n"), "min_normal_force_n", file);
  const nlohmann::json& fault = field("fault");
  if (!fault.is_null()) {
    if (!fault.is_object() || !fault.contains("reason") || !fault.at("reason").is_string()) {
      throw CompareError("compare: " + file + ": fault has no reason");
    }
    r.fault = printable(fault.at("reason").get<std::string>(), 40);
  }
  return r;
}

/// The same figures from trajectory.csv, with summary.json's definitions (default
/// settling keys: band max(0.02 |theta1(0)|, 1e-3 rad), held >= 1 s, to the end).
RunFigures figures_from_csv(const Side& s) {
  const CsvTable& t = s.table;
  RunFigures r;
  r.source = "trajectory.csv";
  const std::vector<double> event = t.has("event") ? t.number("event") : std::vector<double>(t.rows(), 0.0);
  const std::string theta = t.first_of({"theta1_rad", "meas_theta1_rad"});
  if (!theta.empty()) {
    const std::vector<double> th = t.number(theta);
    const double band = std::max(0.02 * std::fabs(th.front()), 1e-3);
    std::optional<double> first_in;
    double last_t = 0.0;
    for (std::size_t k = 0; k < th.size(); ++k) {
      if (event[k] != 0.0) continue;
      last_t = s.t[k];
      if (std::fabs(th[k]) > band) {
        first_in.reset();
      } else if (!first_in) {
        first_in = s.t[k];
      }
    }
    if (first_in && last_t - *first_in >= 1.0 - 1e-9) r.settling_time_s = *first_in - s.t.front();
  }
  const std::string volt = t.first_of({"u_V", "cmd_V"});
  if (!volt.empty()) {
    for (const double u : t.number(volt)) r.peak_abs_u_v = std::max(r.peak_abs_u_v, std::fabs(u));
  }
  const std::string n = t.first_of({"N_N", "est_N_N"});
  if (!n.empty()) {
    const std::vector<double> v = t.number(n);
    r.min_normal_force_n = *std::min_element(v.begin(), v.end());
  }
  if (t.has("fault")) {
    for (const double code : t.number("fault")) {
      if (code == 0.0) continue;
      if (code >= 1.0 && code <= 255.0 && code == std::floor(code)) {
        r.fault = firmware::to_string(static_cast<firmware::FaultReason>(static_cast<int>(code)));
      } else {
        r.fault = "code " + num(code);
      }
      break;
    }
  }
  return r;
}

nlohmann::ordered_json figures_json(const RunFigures& f) {
  nlohmann::ordered_json j;
  j["source"] = f.source;
  j["settling_time_s"] = f.settling_time_s ? nlohmann::ordered_json(*f.settling_time_s) : nullptr;
  j["peak_abs_u_v"] = f.peak_abs_u_v;
  j["min_normal_force_n"] = f.min_normal_force_n ? nlohmann::ordered_json(*f.min_normal_force_n) : nullptr;
  j["fault"] = f.fault ? nlohmann::ordered_json(*f.fault) : nullptr;
  return j;
}

std::string opt(const std::optional<double>& v, const char* none) { return v ? num(*v) : none; }

}  // namespace

const std::vector<std::pair<std::string, std::string>>& comparable_signals() {
  static const std::vector<std::pair<std::string, std::string>> s = {
      {"theta1_rad", "rad"},          {"theta1dot_rad_s", "rad/s"},     {"theta2_rad", "rad"},
      {"theta2dot_rad_s", "rad/s"},   {"u_V", "V"},                     {"N_N", "N"},
      {"i_A", "A"},                   {"meas_theta1_rad", "rad"},       {"meas_theta2_rad", "rad"},
      {"est_theta1dot_rad_s", "rad/s"}, {"est_theta2dot_rad_s", "rad/s"}, {"est_N_N", "N"},
      {"law_V", "V"},                 {"cmd_V", "V"},
  };
  return s;
}

Comparison compare_runs(const std::string& dir_a, const std::string& dir_b, const CompareOptions& o) {
  const Side A = read_side(dir_a, "DIR_A");
  const Side B = read_side(dir_b, "DIR_B");
  Comparison c;
  c.dir_a = dir_a;
  c.dir_b = dir_b;
  c.rows_a = A.t.size();
  c.rows_b = B.t.size();
  // The signals.
  std::vector<std::pair<std::string, std::string>> chosen;
  if (o.signals.empty()) {
    for (const auto& s : comparable_signals()) {
      if (A.table.has(s.first) && B.table.has(s.first)) chosen.push_back(s);
    }
    if (chosen.empty()) throw CompareError("compare: the two trajectory.csv files have no signal in common");
  } else {
    for (const std::string& name : o.signals) {
      const auto it = std::find_if(comparable_signals().begin(), comparable_signals().end(),
                                   [&](const auto& s) { return s.first == name; });
      if (it == comparable_signals().end()) {
        std::string known;
        for (const auto& s : comparable_signals()) known += (known.empty() ? "" : ", ") + s.first;
        throw CompareError("compare: --signals: unknown signal '" + printable(name, 40) + "' (one of: " + known + ")");
      }
      if (!A.table.has(name) || !B.table.has(name)) {
        throw CompareError("compare: --signals: '" + name + "' is not in both trajectory.csv files");
      }
      if (std::find(chosen.begin(), chosen.end(), *it) == chosen.end()) chosen.push_back(*it);
    }
  }
  // The common span, at A's times.
  c.from_s = std::max(A.t.front(), B.t.front());
  c.to_s = std::min(A.t.back(), B.t.back());
  const double tol = 1e-9;
  std::vector<std::size_t> rows;
  for (std::size_t k = 0; k < A.t.size(); ++k) {
    if (A.t[k] >= c.from_s - tol && A.t[k] <= c.to_s + tol) rows.push_back(k);
  }
  if (rows.size() < 2) {
    throw CompareError("compare: the runs share no time span: A covers " + num(A.t.front()) + ".." + num(A.t.back()) +
                       " s, B " + num(B.t.front()) + ".." + num(B.t.back()) + " s");
  }
  // B's neighbours and weights at each of A's times.
  std::vector<std::size_t> j0(rows.size());
  std::vector<double> w(rows.size());
  std::size_t j = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double t = std::clamp(A.t[rows[i]], B.t.front(), B.t.back());
    while (j + 1 < B.t.size() && B.t[j + 1] <= t) ++j;
    j0[i] = j;
    w[i] = j + 1 < B.t.size() ? (t - B.t[j]) / (B.t[j + 1] - B.t[j]) : 0.0;
    if (w[i] != 0.0 && std::fabs(w[i]) > 1e-9 && std::fabs(w[i] - 1.0) > 1e-9) c.interpolated = true;
    c.t_s.push_back(A.t[rows[i]]);
  }
  for (const auto& [name, unit] : chosen) {
    const std::vector<double> va = A.table.number(name);
    const std::vector<double> vb = B.table.number(name);
    std::vector<double> a(rows.size());
    std::vector<double> b(rows.size());
    SignalDifference d{name, unit};
    double s2 = 0.0;
    double sa = 0.0;
    double sb = 0.0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      a[i] = va[rows[i]];
      const std::size_t k = j0[i];
      b[i] = w[i] == 0.0 ? vb[k] : vb[k] + w[i] * (vb[k + 1] - vb[k]);
      const double diff = b[i] - a[i];
      s2 += diff * diff;
      sa += a[i] * a[i];
      sb += b[i] * b[i];
      if (std::fabs(diff) > d.max_abs_diff) {
        d.max_abs_diff = std::fabs(diff);
        d.max_abs_diff_time_s = c.t_s[i];
      }
    }
    const auto n = static_cast<double>(rows.size());
    d.rms_diff = std::sqrt(s2 / n);
    d.rms_a = std::sqrt(sa / n);
    d.rms_b = std::sqrt(sb / n);
    c.signals.push_back(d);
    c.a.push_back(std::move(a));
    c.b.push_back(std::move(b));
  }
  const std::optional<RunFigures> fa = figures_from_summary(dir_a);
  const std::optional<RunFigures> fb = figures_from_summary(dir_b);
  c.figures_a = fa ? *fa : figures_from_csv(A);
  c.figures_b = fb ? *fb : figures_from_csv(B);
  return c;
}

nlohmann::ordered_json comparison_json(const Comparison& c) {
  nlohmann::ordered_json j;
  j["a"] = {{"dir", printable(c.dir_a, 400)}, {"rows", c.rows_a}};
  j["b"] = {{"dir", printable(c.dir_b, 400)}, {"rows", c.rows_b}};
  j["aligned"] = {{"on", "t_s (B linear at A's times)"},
                  {"from_s", c.from_s},
                  {"to_s", c.to_s},
                  {"samples", c.t_s.size()},
                  {"interpolated", c.interpolated}};
  nlohmann::ordered_json sig = nlohmann::ordered_json::array();
  for (const SignalDifference& d : c.signals) {
    sig.push_back({{"name", d.name},
                   {"unit", d.unit},
                   {"rms_diff", d.rms_diff},
                   {"max_abs_diff", d.max_abs_diff},
                   {"max_abs_diff_time_s", d.max_abs_diff_time_s},
                   {"rms_a", d.rms_a},
                   {"rms_b", d.rms_b}});
  }
  j["signals"] = sig;
  j["side_by_side"] = {{"a", figures_json(c.figures_a)}, {"b", figures_json(c.figures_b)}};
  return j;
}

std::string comparison_report(const Comparison& c) {
  std::ostringstream os;
  os << "ballwheel-sim compare: A " << printable(c.dir_a) << " (" << c.rows_a << " rows), B " << printable(c.dir_b)
     << " (" << c.rows_b << " rows); " << c.t_s.size() << " samples from " << num(c.from_s) << " to " << num(c.to_s)
     << " s" << (c.interpolated ? " (B interpolated at A's times)" : "") << "\n";
  os << "  " << std::left << std::setw(22) << "signal" << std::right << std::setw(14) << "rms(B-A)" << std::setw(14)
     << "max|B-A|" << std::setw(12) << "at t [s]" << "  unit\n";
  for (const SignalDifference& d : c.signals) {
    os << "  " << std::left << std::setw(22) << d.name << std::right << std::setw(14) << num(d.rms_diff, 4)
       << std::setw(14) << num(d.max_abs_diff, 4) << std::setw(12) << num(d.max_abs_diff_time_s, 5) << "  " << d.unit
       << "\n";
  }
  const RunFigures& a = c.figures_a;
  const RunFigures& b = c.figures_b;
  os << "  " << std::left << std::setw(22) << "" << std::right << std::setw(16) << "A" << std::setw(16) << "B" << "\n";
  const auto row = [&os](const char* what, const std::string& x, const std::string& y) {
    os << "  " << std::left << std::setw(22) << what << std::right << std::setw(16) << x << std::setw(16) << y << "\n";
  };
  row("settling time [s]", opt(a.settling_time_s, "not settled"), opt(b.settling_time_s, "not settled"));
  row("peak |u| [V]", num(a.peak_abs_u_v), num(b.peak_abs_u_v));
  row("min N [N]", opt(a.min_normal_force_n, "-"), opt(b.min_normal_force_n, "-"));
  row("fault", a.fault.value_or("none"), b.fault.value_or("none"));
  row("(from)", a.source, b.source);
  return os.str();
}

const ResultKind& compare_result_kind() {
  static const ResultKind kind = [] {
    ResultKind k{"compare", "compare.json", {"compare.json", "compare.dat", "compare.gp"}};
    for (const auto& s : comparable_signals()) k.files.push_back(png_name(s.first));
    return k;
  }();
  return kind;
}

void write_compare_directory(ResultDirectory& out, const Comparison& c, bool plots, std::ostream* log) {
  out.write_file("compare.json", comparison_json(c).dump(2) + "\n");
  // compare.dat: t, then A, B and B - A of each signal; the header names them
  // (gnuplot reads the titles from it: nothing from the inputs is in the script).
  out.write_file("compare.dat", [&](std::ostream& dat) {
    dat << "t_s";
    for (const SignalDifference& d : c.signals) dat << " " << d.name << "_A " << d.name << "_B " << d.name << "_diff";
    dat << "\n";
    for (std::size_t i = 0; i < c.t_s.size(); ++i) {
      dat << shortest(c.t_s[i]);
      for (std::size_t s = 0; s < c.signals.size(); ++s) {
        dat << " " << shortest(c.a[s][i]) << " " << shortest(c.b[s][i]) << " " << shortest(c.b[s][i] - c.a[s][i]);
      }
      dat << "\n";
    }
  });
  if (plots) {
    std::ostringstream gp;
    gp << "# ballwheel-sim compare: A and B overlaid, B - A below; data in compare.dat\n"
       << "set terminal pngcairo size 1000,700 noenhanced\n"
       << "set datafile separator whitespace\n"
       << "set key autotitle columnhead\n"
       << "set grid\nset lmargin 10\nset rmargin 4\n";
    std::vector<std::string> pngs;
    for (std::size_t s = 0; s < c.signals.size(); ++s) {
      // Names and units from comparable_signals() (this program's table), column numbers computed here.
      const SignalDifference& d = c.signals[s];
      const std::size_t col = 2 + 3 * s;
      pngs.push_back(png_name(d.name));
      gp << "\nset output '" << png_name(d.name) << "'\n"
         << "set multiplot layout 2,1\n"
         << "set title '" << d.name << ": A and B'\n"
         << "set ylabel '" << d.unit << "'\nunset xlabel\n"
         << "plot 'compare.dat' using 1:" << col << " with lines lw 2 lc rgb '#1f5fbf', '' using 1:" << col + 1
         << " with lines lw 1 lc rgb '#e08000'\n"
         << "set title 'B - A'\nset xlabel 't (s)'\n"
         << "plot 'compare.dat' using 1:" << col + 2 << " with lines lw 1 lc rgb '#c02020'\n"
         << "unset multiplot\n";
    }
    out.write_file("compare.gp", gp.str());
    (void)out.plot("compare.gp", pngs, log);
  }
  out.commit();
}

}  // namespace ballwheel::sim
