#pragma once
// The numbers summary.json reports, computed from a run's rows.
//
// Settling (docs/simulator.md): band = max(settling.fraction * |theta1(0)|,
// settling.min_band_rad). The settling time is the time of the first tick from
// which the true |theta1| stays within the band up to the first tap (or the end
// of the run); "settled" is false when the last tick of that stretch is outside
// the band, when the ball has been inside it for less than settling.hold_s at
// the end of the stretch, or when the ball left the wheel or the loop faulted
// in it. After a
// tap, the recovery time is measured the same way from the tap to the next tap
// (or the end), with the same band.
//
// Host only.

#include <deque>
#include <optional>
#include <utility>
#include <vector>

#include "ballwheel/sim/simulator.hpp"

namespace ballwheel::sim {

struct Settling {
  double start_s = 0.0;  ///< where the stretch begins (0, or the tap's time)
  double end_s = 0.0;    ///< where it ends (the next tap, or the run's last tick)
  bool settled = false;
  double time_s = 0.0;   ///< from start_s to the first tick of the final in-band run (settled only)
  double peak_abs_theta1_rad = 0.0;     ///< largest true |theta1| in the stretch
  double residual_abs_theta1_rad = 0.0; ///< largest true |theta1| in the stretch's last second
};

/// How well the wheel followed the reference (reference.*; summary.json's
/// "tracking"): the error true theta2 - x3_ref over the tick rows from
/// reference.start_s on (before it the loop regulates to theta2_start_rad
/// from the initial state: that transient is not tracking).
struct Tracking {
  bool active = false;                 ///< a reference was set
  double max_abs_err_theta2_rad = 0.0;  ///< the largest |error| [rad]
  double max_err_time_s = 0.0;
  double rms_err_theta2_rad = 0.0;     ///< its root mean square [rad]
  double final_abs_err_theta2_rad = 0.0;  ///< at the last tick [rad]
  double peak_abs_ref_u_v = 0.0;       ///< the largest nominal |u_ref| [V]
};

struct Summary {
  double band_rad = 0.0;
  Settling initial;              ///< from t = 0 to the first tap (or the end)
  std::vector<Settling> taps;    ///< one per tap inside the run
  double peak_abs_u_v = 0.0;     ///< largest |voltage asked of the amplifier| at the ticks [V] (u_V)
  double peak_abs_u_time_s = 0.0;
  double peak_abs_delivered_v = 0.0;  ///< largest |voltage the amplifier delivered| at the ticks [V] (u_delivered_V)
  double peak_abs_delivered_time_s = 0.0;
  double peak_abs_law_v = 0.0;   ///< largest |(37) before saturation| (ticks and, ideal, internal steps)
  bool saturated = false;        ///< the law asked for more than controller.saturation_v
  std::size_t saturated_ticks = 0;
  double peak_abs_current_a = 0.0;  ///< largest |armature current| delivered at the rows [A]
  double peak_abs_current_demand_a = 0.0;  ///< largest |(u - K_m theta2_dot) / R_a| at the rows [A]
  double peak_abs_current_demand_time_s = 0.0;
  std::size_t current_limited_rows = 0;    ///< rows (ticks) at which the current limit acts
  double time_current_limited_s = 0.0;     ///< those rows times the tick period [s] (1 ms resolution)
  double min_normal_force_n = 0.0;  ///< smallest true N over the rows (the separation row included)
  double min_normal_force_time_s = 0.0;
  double end_time_s = 0.0;
  std::size_t ticks = 0;          ///< tick rows
  Tracking tracking{};
  double peak_abs_theta1_rad = 0.0;  ///< largest true |theta1| over all rows (the separation row included)
};

/// The summary of a run whose rows are kept.
[[nodiscard]] Summary summarize(const RunResult& r);

/// The same numbers from the rows one at a time, as simulate(s, sink) hands
/// them over, in memory that does not grow with the run's length (a window
/// of the last second's ticks and one record per stretch): a batch of 3600 s
/// runs keeps no trajectory. summarize() is this over the kept rows.
class SummaryBuilder {
 public:
  explicit SummaryBuilder(const Scenario& s);  ///< s must outlive the builder
  void add(const Row& row);
  /// After the last row; r gives the separation, the fault and (ideal mode)
  /// the law's peak between rows (its rows may be empty).
  [[nodiscard]] Summary finish(const RunResult& r);

 private:
  struct Stretch {
    double start_s = 0.0;
    bool measured_from_start = false;  ///< the initial stretch includes t = start
    bool any = false;
    bool in_band = false;
    bool last_out = true;
    double first_in_band_s = 0.0;  ///< of the final in-band run
    double peak = 0.0;
    double residual = 0.0;
    double end_s = 0.0;
    Stretch(double start, bool from_start) : start_s(start), measured_from_start(from_start) {}
  };
  void close_stretch(double end_s);
  [[nodiscard]] double band_rad() const;

  const Scenario* scenario_;
  std::vector<double> tap_times_;
  std::size_t next_tap_ = 0;
  std::vector<Stretch> stretches_;
  std::deque<std::pair<double, double>> window_;  ///< (t, |theta1|) of the current stretch's last second
  std::size_t rows_ = 0;
  std::size_t ticks_ = 0;
  double last_tick_s_ = 0.0;
  double peak_abs_u_v_ = 0.0;
  double peak_abs_u_time_s_ = 0.0;
  double peak_abs_law_v_ = 0.0;
  double peak_abs_delivered_v_ = 0.0;
  double peak_abs_delivered_time_s_ = 0.0;
  bool saturated_ = false;
  std::size_t saturated_ticks_ = 0;
  double peak_abs_current_a_ = 0.0;
  double peak_abs_current_demand_a_ = 0.0;
  double peak_abs_current_demand_time_s_ = 0.0;
  std::size_t current_limited_rows_ = 0;
  double min_normal_force_n_ = 0.0;
  double min_normal_force_time_s_ = 0.0;
  double end_time_s_ = 0.0;
  double peak_abs_theta1_ = 0.0;
  Tracking tracking_{};
  double err_sq_sum_ = 0.0;
  std::size_t tracked_ticks_ = 0;
};

}  // namespace ballwheel::sim
