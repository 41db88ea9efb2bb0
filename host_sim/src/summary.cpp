#include "ballwheel/sim/summary.hpp"

#include <algorithm>
#include <cmath>

namespace ballwheel::sim {

namespace {

Settling settle(const RunResult& r, double start_s, double end_s, double band_rad, double hold_s,
                bool measured_from_start) {
  Settling st{};
  st.start_s = start_s;
  st.end_s = end_s;
  const Row* first_in_band = nullptr;  // of the final in-band run
  bool any = false;
  bool last_out = true;
  for (const Row& row : r.rows) {
    if (row.event != RowEvent::kTick) continue;
    if (row.t_s < start_s || row.t_s > end_s) continue;
    if (!measured_from_start && row.t_s <= start_s) continue;  // a tap acts after its tick
    any = true;
    const double a = std::fabs(row.x[model::kTheta1]);
    st.peak_abs_theta1_rad = std::max(st.peak_abs_theta1_rad, a);
    if (row.t_s >= end_s - 1.0) st.residual_abs_theta1_rad = std::max(st.residual_abs_theta1_rad, a);
    if (a > band_rad) {
      first_in_band = nullptr;
      last_out = true;
    } else {
      if (first_in_band == nullptr) first_in_band = &row;
      last_out = false;
    }
  }
  const bool interrupted = (r.separation && r.separation->time_s <= end_s) ||
                           (r.fault && r.fault->time_s <= end_s);
  // A zero crossing of an oscillation that happens to end the stretch is not
  // settling: the final in-band run must have lasted hold_s.
  const bool held = first_in_band != nullptr && end_s - first_in_band->t_s >= hold_s - 1e-9;
  st.settled = any && !last_out && !interrupted && held;
  if (st.settled) st.time_s = first_in_band->t_s - start_s;
  return st;
}

}  // namespace

Summary summarize(const RunResult& r) {
  Summary sm{};
  const Scenario& s = r.scenario;
  sm.band_rad = std::max(s.settling_fraction * std::fabs(s.initial[model::kTheta1]),
                         s.settling_min_band_rad);
  sm.min_normal_force_n = r.rows.empty() ? 0.0 : r.rows.front().normal_force_n;
  double last_tick_s = 0.0;
  for (const Row& row : r.rows) {
    if (row.event == RowEvent::kTick) {
      ++sm.ticks;
      last_tick_s = row.t_s;
      if (std::fabs(row.u_v) > sm.peak_abs_u_v) {
        sm.peak_abs_u_v = std::fabs(row.u_v);
        sm.peak_abs_u_time_s = row.t_s;
      }
      sm.peak_abs_law_v = std::max(sm.peak_abs_law_v, static_cast<double>(std::fabs(row.law_v)));
      if ((row.law_flags & control::kLawSaturated) != 0U) {
        sm.saturated = true;
        ++sm.saturated_ticks;
      }
    }
    sm.peak_abs_current_a = std::max(sm.peak_abs_current_a, std::fabs(row.current_a));
    if (std::fabs(row.current_demand_a) > sm.peak_abs_current_demand_a) {
      sm.peak_abs_current_demand_a = std::fabs(row.current_demand_a);
      sm.peak_abs_current_demand_time_s = row.t_s;
    }
    if (row.current_limited && row.event != RowEvent::kSeparation) ++sm.current_limited_rows;
    if (row.normal_force_n < sm.min_normal_force_n) {
      sm.min_normal_force_n = row.normal_force_n;
      sm.min_normal_force_time_s = row.t_s;
    }
    sm.end_time_s = row.t_s;
  }
  sm.time_current_limited_s = static_cast<double>(sm.current_limited_rows) * r.tick_period_s;
  // Ideal mode: the law is continuous in time; peaks between the rows count too.
  if (s.mode == Mode::kIdeal) {
    sm.peak_abs_law_v = std::max(sm.peak_abs_law_v, r.peak_abs_law_between_rows_v);
    if (sm.peak_abs_law_v > s.loop.saturation_v) {
      sm.saturated = true;
      sm.peak_abs_u_v = std::max(sm.peak_abs_u_v, s.loop.saturation_v);
    } else {
      sm.peak_abs_u_v = std::max(sm.peak_abs_u_v, r.peak_abs_law_between_rows_v);
    }
  }
  double segment_end = last_tick_s;
  std::vector<double> tap_times;
  for (const Tap& t : s.taps) {
    if (t.time_s <= last_tick_s) tap_times.push_back(t.time_s);
  }
  sm.initial = settle(r, 0.0, tap_times.empty() ? segment_end : tap_times.front(), sm.band_rad, s.settling_hold_s, true);
  for (std::size_t i = 0; i < tap_times.size(); ++i) {
    const double end = i + 1 < tap_times.size() ? tap_times[i + 1] : segment_end;
    sm.taps.push_back(settle(r, tap_times[i], end, sm.band_rad, s.settling_hold_s, false));
  }
  return sm;
}

}  // namespace ballwheel::sim
