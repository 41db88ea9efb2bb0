#include "ballwheel/sim/summary.hpp"

#include <algorithm>
#include <cmath>

namespace ballwheel::sim {

SummaryBuilder::SummaryBuilder(const Scenario& s) : scenario_(&s) {
  for (const Tap& t : s.taps) tap_times_.push_back(t.time_s);  // sorted (load_scenario)
  std::sort(tap_times_.begin(), tap_times_.end());
  stretches_.push_back(Stretch{0.0, true});
  tracking_.active = s.loop.reference_kind != 0.0;
}

void SummaryBuilder::close_stretch(double end_s) {
  Stretch& st = stretches_.back();
  st.end_s = end_s;
  for (const auto& [t, a] : window_) {
    if (t >= end_s - 1.0) st.residual = std::max(st.residual, a);
  }
  window_.clear();
}

void SummaryBuilder::add(const Row& row) {
  const double abs_theta1 = std::fabs(row.x[model::kTheta1]);
  peak_abs_theta1_ = std::max(peak_abs_theta1_, abs_theta1);
  if (rows_ == 0) min_normal_force_n_ = row.normal_force_n;  // its time stays 0: the first row's
  ++rows_;
  if (row.event == RowEvent::kTick) {
    ++ticks_;
    last_tick_s_ = row.t_s;
    if (std::fabs(row.u_v) > peak_abs_u_v_) {
      peak_abs_u_v_ = std::fabs(row.u_v);
      peak_abs_u_time_s_ = row.t_s;
    }
    // Tracking (issue 13): from the reference's start on (before it the loop regulates from the initial state).
    if (tracking_.active && row.t_s >= scenario_->loop.reference_start_s - 1e-9) {
      const double e = std::fabs(row.err_theta2_rad);
      if (e > tracking_.max_abs_err_theta2_rad) {
        tracking_.max_abs_err_theta2_rad = e;
        tracking_.max_err_time_s = row.t_s;
      }
      err_sq_sum_ += e * e;
      ++tracked_ticks_;
      tracking_.final_abs_err_theta2_rad = e;
      tracking_.peak_abs_ref_u_v = std::max(tracking_.peak_abs_ref_u_v, std::fabs(row.ref_u_v));
    }
    peak_abs_law_v_ = std::max(peak_abs_law_v_, std::fabs(row.law_v));
    if (std::fabs(row.delivered_v) > peak_abs_delivered_v_) {
      peak_abs_delivered_v_ = std::fabs(row.delivered_v);
      peak_abs_delivered_time_s_ = row.t_s;
    }
    if ((row.law_flags & control::kLawSaturated) != 0U) {
      saturated_ = true;
      ++saturated_ticks_;
    }
    // The stretch this tick belongs to: the initial one up to and including
    // the first tap's time, then (tap, next tap].
    while (next_tap_ < tap_times_.size() && row.t_s > tap_times_[next_tap_]) {
      close_stretch(tap_times_[next_tap_]);
      stretches_.push_back(Stretch{tap_times_[next_tap_], false});
      ++next_tap_;
    }
    Stretch& st = stretches_.back();
    if (st.measured_from_start || row.t_s > st.start_s) {
      st.any = true;
      st.peak = std::max(st.peak, abs_theta1);
      // The residual is the largest |theta1| in the stretch's last second; its
      // end is known only when it closes, and lies at or after this row, so
      // only rows within 1 s of the latest can count.
      window_.emplace_back(row.t_s, abs_theta1);
      while (!window_.empty() && window_.front().first < row.t_s - 1.0) window_.pop_front();
      if (abs_theta1 > band_rad()) {
        st.in_band = false;
        st.last_out = true;
      } else {
        if (!st.in_band) st.first_in_band_s = row.t_s;
        st.in_band = true;
        st.last_out = false;
      }
    }
  }
  peak_abs_current_a_ = std::max(peak_abs_current_a_, std::fabs(row.current_a));
  if (std::fabs(row.current_demand_a) > peak_abs_current_demand_a_) {
    peak_abs_current_demand_a_ = std::fabs(row.current_demand_a);
    peak_abs_current_demand_time_s_ = row.t_s;
  }
  if (row.current_limited && row.event != RowEvent::kSeparation) ++current_limited_rows_;
  if (row.normal_force_n < min_normal_force_n_) {
    min_normal_force_n_ = row.normal_force_n;
    min_normal_force_time_s_ = row.t_s;
  }
  end_time_s_ = row.t_s;
}

double SummaryBuilder::band_rad() const {
  const Scenario& s = *scenario_;
  return std::max(s.settling_fraction * std::fabs(s.initial[model::kTheta1]), s.settling_min_band_rad);
}

Summary SummaryBuilder::finish(const RunResult& r) {
  const Scenario& s = *scenario_;
  Summary sm{};
  sm.band_rad = band_rad();
  sm.ticks = ticks_;
  sm.peak_abs_u_v = peak_abs_u_v_;
  sm.peak_abs_u_time_s = peak_abs_u_time_s_;
  sm.peak_abs_law_v = peak_abs_law_v_;
  sm.peak_abs_delivered_v = peak_abs_delivered_v_;
  sm.peak_abs_delivered_time_s = peak_abs_delivered_time_s_;
  sm.saturated = saturated_;
  sm.saturated_ticks = saturated_ticks_;
  sm.peak_abs_current_a = peak_abs_current_a_;
  sm.peak_abs_current_demand_a = peak_abs_current_demand_a_;
  sm.peak_abs_current_demand_time_s = peak_abs_current_demand_time_s_;
  sm.current_limited_rows = current_limited_rows_;
  sm.time_current_limited_s = static_cast<double>(current_limited_rows_) * r.tick_period_s;
  sm.min_normal_force_n = min_normal_force_n_;
  sm.min_normal_force_time_s = min_normal_force_time_s_;
  sm.end_time_s = end_time_s_;
  sm.peak_abs_theta1_rad = peak_abs_theta1_;
  sm.tracking = tracking_;
  if (tracking_.active && tracked_ticks_ > 0) {
    sm.tracking.rms_err_theta2_rad = std::sqrt(err_sq_sum_ / static_cast<double>(tracked_ticks_));
  }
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
  // Taps up to the last tick end a stretch even when no tick came after them.
  while (next_tap_ < tap_times_.size() && tap_times_[next_tap_] <= last_tick_s_) {
    close_stretch(tap_times_[next_tap_]);
    stretches_.push_back(Stretch{tap_times_[next_tap_], false});
    ++next_tap_;
  }
  close_stretch(last_tick_s_);
  for (std::size_t i = 0; i < stretches_.size(); ++i) {
    const Stretch& st = stretches_[i];
    Settling out{};
    out.start_s = st.start_s;
    out.end_s = st.end_s;
    out.peak_abs_theta1_rad = st.peak;
    out.residual_abs_theta1_rad = st.residual;
    const bool interrupted = (r.separation && r.separation->time_s <= st.end_s) ||
                             (r.fault && r.fault->time_s <= st.end_s);
    // A zero crossing of an oscillation that happens to end the stretch is not
    // settling: the final in-band run must have lasted hold_s.
    const bool held = st.in_band && st.end_s - st.first_in_band_s >= s.settling_hold_s - 1e-9;
    out.settled = st.any && !st.last_out && !interrupted && held;
    if (out.settled) out.time_s = st.first_in_band_s - st.start_s;
    if (i == 0) {
      sm.initial = out;
    } else {
      sm.taps.push_back(out);
    }
  }
  return sm;
}

Summary summarize(const RunResult& r) {
  SummaryBuilder b(r.scenario);
  for (const Row& row : r.rows) b.add(row);
  return b.finish(r);
}

}  // namespace ballwheel::sim
