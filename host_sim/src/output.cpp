#include "ballwheel/sim/output.hpp"


#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <functional>
#include <ostream>
#include <sstream>


namespace ballwheel::sim {

namespace {

void put(std::string& out, double v) {
  std::array<char, 32> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out.append(buf.data(), res.ptr);
}
void put(std::string& out, float v) {
  std::array<char, 32> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out.append(buf.data(), res.ptr);
}
void put(std::string& out, unsigned long v) {
  std::array<char, 24> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out.append(buf.data(), res.ptr);
}

struct Column {
  const char* name;
  std::function<void(std::string&, const Row&)> write;
  bool board = false;  ///< the board knows it (its telemetry carries it): ColumnSet::kBoard
};

const std::vector<Column>& columns() {
  static const std::vector<Column> cols = {
      {"t_s", [](std::string& o, const Row& r) { put(o, r.t_s); }, true},
      {"theta1_rad", [](std::string& o, const Row& r) { put(o, r.x[model::kTheta1]); }},
      {"theta1dot_rad_s", [](std::string& o, const Row& r) { put(o, r.x[model::kTheta1Dot]); }},
      {"theta2_rad", [](std::string& o, const Row& r) { put(o, r.x[model::kTheta2]); }},
      {"theta2dot_rad_s", [](std::string& o, const Row& r) { put(o, r.x[model::kTheta2Dot]); }},
      {"u_V", [](std::string& o, const Row& r) { put(o, r.u_v); }},
      {"N_N", [](std::string& o, const Row& r) { put(o, r.normal_force_n); }},
      {"amp_on", [](std::string& o, const Row& r) { put(o, r.amplifier_on ? 1UL : 0UL); }},
      {"i_A", [](std::string& o, const Row& r) { put(o, r.current_a); }},
      {"meas_theta1_rad", [](std::string& o, const Row& r) { put(o, r.meas_theta1_rad); }, true},
      {"meas_theta2_rad", [](std::string& o, const Row& r) { put(o, r.meas_theta2_rad); }, true},
      {"est_theta1dot_rad_s", [](std::string& o, const Row& r) { put(o, r.est_theta1_dot_rad_s); }, true},
      {"est_theta2dot_rad_s", [](std::string& o, const Row& r) { put(o, r.est_theta2_dot_rad_s); }, true},
      {"est_N_N", [](std::string& o, const Row& r) { put(o, r.est_normal_force_n); }, true},
      // As computed: the loop's float, the exact law's double.
      {"law_V", [](std::string& o, const Row& r) { r.law_in_double ? put(o, r.law_v) : put(o, static_cast<float>(r.law_v)); }, true},
      {"cmd_V", [](std::string& o, const Row& r) { put(o, r.commanded_v); }, true},
      {"dac_code", [](std::string& o, const Row& r) { put(o, static_cast<unsigned long>(r.dac_code)); }, true},
      {"encoder_count",
       [](std::string& o, const Row& r) { put(o, static_cast<unsigned long>(r.encoder_count)); }, true},
      {"adc_code", [](std::string& o, const Row& r) { put(o, static_cast<unsigned long>(r.adc_code)); }, true},
      {"ball_noise_rad", [](std::string& o, const Row& r) { put(o, r.ball_noise_rad); }},
      {"mode", [](std::string& o, const Row& r) { put(o, static_cast<unsigned long>(r.mode)); }, true},
      {"fault", [](std::string& o, const Row& r) { put(o, static_cast<unsigned long>(r.fault)); }, true},
      {"law_flags", [](std::string& o, const Row& r) { put(o, static_cast<unsigned long>(r.law_flags)); }, true},
      {"tick", [](std::string& o, const Row& r) { put(o, static_cast<unsigned long>(r.tick)); }, true},
      {"event", [](std::string& o, const Row& r) { put(o, static_cast<unsigned long>(r.event)); }},
      {"i_demand_A", [](std::string& o, const Row& r) { put(o, r.current_demand_a); }},
      {"i_limited", [](std::string& o, const Row& r) { put(o, r.current_limited ? 1UL : 0UL); }},
      {"ref_xi1", [](std::string& o, const Row& r) { put(o, r.ref_xi[0]); }},
      {"ref_xi2", [](std::string& o, const Row& r) { put(o, r.ref_xi[1]); }},
      {"ref_xi3", [](std::string& o, const Row& r) { put(o, r.ref_xi[2]); }},
      {"ref_xi4", [](std::string& o, const Row& r) { put(o, r.ref_xi[3]); }},
      {"ref_theta1_rad", [](std::string& o, const Row& r) { put(o, r.ref_theta1_rad); }},
      {"ref_theta2_rad", [](std::string& o, const Row& r) { put(o, r.ref_theta2_rad); }},
      {"ref_u_V", [](std::string& o, const Row& r) { put(o, r.ref_u_v); }},
      {"err_theta2_rad", [](std::string& o, const Row& r) { put(o, r.err_theta2_rad); }},
      {"u_delivered_V", [](std::string& o, const Row& r) { put(o, r.delivered_v); }},
  };
  return cols;
}

bool in_set(const Column& c, ColumnSet set) { return set == ColumnSet::kSimulation || c.board; }

int column_index(const char* name, ColumnSet set = ColumnSet::kSimulation) {  // 1-based, for gnuplot
  int i = 0;
  for (const Column& c : columns()) {
    if (!in_set(c, set)) continue;
    ++i;
    if (std::string_view(c.name) == name) return i;
  }
  return 0;
}

nlohmann::ordered_json finite_or_null(double v) {
  if (!std::isfinite(v)) return nullptr;
  return v;
}

nlohmann::ordered_json state_json(const model::State<double>& x) {
  return {{"theta1_rad", x[0]}, {"theta1dot_rad_s", x[1]}, {"theta2_rad", x[2]}, {"theta2dot_rad_s", x[3]}};
}


}  // namespace

std::string enum_text(const firmware::ParamRow<double>& row, double v) {
  if (const char* name = firmware::choice_name(row, v)) return name;
  const bool whole = std::isfinite(v) && v == std::trunc(v) && std::fabs(v) < 1e15;
  return "unknown (" + (whole ? std::to_string(static_cast<std::int64_t>(v)) : shortest(v)) + ")";
}

nlohmann::ordered_json row_json(const firmware::ParamRow<double>& row, double v) {
  if (row.type == firmware::ParamType::kEnum) return enum_text(row, v);
  if (!std::isfinite(v)) return nullptr;
  switch (row.type) {
    case firmware::ParamType::kFloat: return v;
    case firmware::ParamType::kBool: return v != 0.0;
    case firmware::ParamType::kInteger:
    case firmware::ParamType::kSign:
      // A whole number within the exact range of a double: as an integer.
      if (v == std::trunc(v) && std::fabs(v) <= 9007199254740992.0) return static_cast<std::int64_t>(v);
      return v;
    case firmware::ParamType::kEnum: break;
  }
  return v;
}

std::string json_text(const nlohmann::ordered_json& j) {
  return j.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
}

namespace {

constexpr std::string_view kModelPrefix = "controller.model.";

/// The model rows of the parameter table (controller.model.NAME) as {NAME: value}.
nlohmann::ordered_json parameters_json(const model::PlantParameters<double>& P) {
  firmware::LoopSettings<double> holder{};
  holder.model = P;
  nlohmann::ordered_json j = nlohmann::ordered_json::object();
  for (const firmware::ParamRow<double>& row : firmware::kParameterTable<double>) {
    const std::string_view name(row.name);
    if (name.starts_with(kModelPrefix)) j[std::string(name.substr(kModelPrefix.size()))] = row_json(row, row.get(holder));
  }
  return j;
}

nlohmann::ordered_json settling_json(const Settling& st) {
  nlohmann::ordered_json j;
  j["start_s"] = st.start_s;
  j["end_s"] = st.end_s;
  j["settled"] = st.settled;
  j["settling_time_s"] = st.settled ? nlohmann::ordered_json(st.time_s) : nlohmann::ordered_json(nullptr);
  j["peak_abs_theta1_rad"] = st.peak_abs_theta1_rad;
  j["residual_abs_theta1_rad"] = st.residual_abs_theta1_rad;
  return j;
}

/// A gnuplot single-quoted string. Only this file's fixed titles pass through
/// it, never text read from input (a file is untrusted: gnuplot runs what the
/// script says); still, a quote is doubled and anything that could end the
/// line is replaced.
std::string quoted(const std::string& s) {
  std::string out = "'";
  for (const char c : s) {
    if (c == '\'') {
      out += "''";
    } else if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7F) {
      out += '?';
    } else {
      out += c;
    }
  }
  return out + "'";
}

}  // namespace

/// The scenario's rig keys (plant.*, sensors.ball_*, actuator.current_limit_a,
/// openloop.*), added to the sections they belong to, in one place.
void rig_json(const Scenario& s, nlohmann::ordered_json& j) {
  const model::RigParameters<double>& rig = s.rig;
  nlohmann::ordered_json& p = j["plant"];
  p["armature_inductance_h"] = rig.armature_inductance_h;
  p["wheel_coulomb_friction_n_m"] = rig.wheel_coulomb_friction_n_m;
  p["wheel_viscous_friction_n_m_s"] = rig.wheel_viscous_friction_n_m_s;
  p["ball_rolling_resistance_m"] = rig.ball_rolling_resistance_m;
  p["friction_smoothing_rad_s"] = rig.friction_smoothing_rad_s;
  p["ball_on_wheel"] = s.ball_on_wheel;
  const hal::host::BallSensorModel& b = s.sensors.ball_sensor;
  std::size_t n = b.polynomial.size();
  while (n > 2 && b.polynomial[n - 1] == 0.0) --n;  // as given, without trailing zeros
  nlohmann::ordered_json& sensors = j["sensors"];
  sensors["ball_polynomial"] =
      std::vector<double>(b.polynomial.begin(), b.polynomial.begin() + static_cast<std::ptrdiff_t>(n));
  sensors["ball_filter_cutoff_hz"] = b.filter_cutoff_hz;
  sensors["ball_glitch_rate_hz"] = b.glitch_rate_hz;
  sensors["ball_glitch_duration_s"] = b.glitch_duration_s;
  j["actuator"]["current_limit_a"] = s.sensors.power_stage.current_limit_a;
  j["openloop"] = {{"time_s", s.open_loop.time_s}, {"voltage_v", s.open_loop.voltage_v}};
}

nlohmann::ordered_json scenario_json(const Scenario& s) {
  nlohmann::ordered_json j;
  j["run"] = {{"mode", to_string(s.mode)}, {"duration_s", s.duration_s}};
  j["initial"] = {{"theta1_rad", s.initial[0]},
                  {"theta1_dot_rad_s", s.initial[1]},
                  {"theta2_rad", s.initial[2]},
                  {"theta2_dot_rad_s", s.initial[3]}};
  nlohmann::ordered_json c;
  if (s.gains_given) {
    c["poles"] = nullptr;
    c["gains"] = s.loop.gains;
  } else {
    nlohmann::ordered_json poles = nlohmann::ordered_json::array();
    for (const auto& p : s.poles) poles.push_back(format_complex(p));
    c["poles"] = poles;
    c["gains"] = nlohmann::ordered_json::array();
  }
  c["gains_used"] = s.feedback_gains();
  c["lqr"] = {{"q", s.lqr.q}, {"r", s.lqr.r}, {"gains_used", s.loop.lqr_gains}};
  // Every other row of the loop's parameter table, under its key: the
  // controller.* rows here, the others (reference.*) in their own section.
  nlohmann::ordered_json sections = nlohmann::ordered_json::object();
  for (const firmware::ParamRow<double>& row : firmware::kParameterTable<double>) {
    const std::string_view name(row.name);
    if (!row.scenario_key || name.starts_with(kModelPrefix)) continue;
    const std::size_t dot = name.find('.');
    const std::string section(name.substr(0, dot));
    const std::string key(name.substr(dot + 1));
    if (section == "controller") {
      c[key] = row_json(row, row.get(s.loop));
    } else {
      sections[section][key] = row_json(row, row.get(s.loop));
    }
  }
  c["model"] = parameters_json(s.loop.model);
  j["controller"] = c;
  for (const auto& [section, values] : sections.items()) j[section] = values;
  j["plant"] = parameters_json(s.plant);
  j["sensors"] = {{"quantize", s.sensors.quantize},
                  {"ball_noise_std_rad", s.sensors.ball_noise_std_rad},
                  {"seed", s.sensors.seed},
                  {"encoder_offset_counts", s.sensors.encoder_offset_counts},
                  {"wheel_origin", s.sensors.wheel_origin == hal::host::WheelOrigin::kZeroed  ? "zeroed"
                                   : s.sensors.wheel_origin == hal::host::WheelOrigin::kIndex ? "index"
                                                                                              : "counter"},
                  {"encoder_index_rad", s.sensors.encoder_index_rad}};
  j["actuator"] = {{"output_delay_ticks", s.sensors.output_delay_ticks}};
  rig_json(s, j);
  j["timing"] = {{"tick_jitter_s", s.tick_jitter_s}};
  nlohmann::ordered_json taps = nlohmann::ordered_json::array();
  nlohmann::ordered_json t1 = nlohmann::ordered_json::array();
  nlohmann::ordered_json t2 = nlohmann::ordered_json::array();
  for (const Tap& t : s.taps) {
    taps.push_back(t.time_s);
    t1.push_back(t.theta1_dot_jump_rad_s);
    t2.push_back(t.theta2_dot_jump_rad_s);
  }
  j["disturbance"] = {{"tap_time_s", taps}, {"tap_theta1_dot_rad_s", t1}, {"tap_theta2_dot_rad_s", t2}};
  const FaultSchedule& f = s.faults;
  j["faults"] = {{"adc_rail_time_s", f.adc_rail_time_s},
                 {"adc_rail_code", f.adc_rail_code},
                 {"adc_stuck_time_s", f.adc_stuck_time_s},
                 {"adc_timeout_time_s", f.adc_timeout_time_s},
                 {"ball_jump_time_s", f.ball_jump_time_s},
                 {"ball_jump_rad", f.ball_jump_rad},
                 {"noise_burst_time_s", f.noise_burst_time_s},
                 {"noise_burst_duration_s", f.noise_burst_duration_s},
                 {"noise_burst_std_rad", f.noise_burst_std_rad},
                 {"encoder_jump_time_s", f.encoder_jump_time_s},
                 {"encoder_jump_counts", f.encoder_jump_counts},
                 {"encoder_missed_time_s", f.encoder_missed_time_s},
                 {"encoder_missed_counts", f.encoder_missed_counts},
                 {"dac_stuck_time_s", f.dac_stuck_time_s},
                 {"weak_amplifier_time_s", f.weak_amplifier_time_s},
                 {"weak_amplifier_limit_v", f.weak_amplifier_limit_v},
                 {"skip_ticks_time_s", f.skip_ticks_time_s},
                 {"skip_ticks_count", f.skip_ticks_count},
                 {"overrun_time_s", f.overrun_time_s}};
  const Mismatch& m = s.mismatch;
  j["mismatch"] = {{"time_s", m.time_s},
                   {"wheel_inertia_fraction", m.wheel_inertia_fraction},
                   {"motor_constant_fraction", m.motor_constant_fraction},
                   {"armature_resistance_fraction", m.armature_resistance_fraction},
                   {"ball_mass_fraction", m.ball_mass_fraction},
                   {"ball_radius_fraction", m.ball_radius_fraction}};
  j["integrator"] = {{"relative_tolerance", s.relative_tolerance},
                     {"absolute_tolerance", s.absolute_tolerance}};
  j["settling"] = {{"fraction", s.settling_fraction},
                   {"min_band_rad", s.settling_min_band_rad},
                   {"hold_s", s.settling_hold_s}};
  j["output"] = {{"plots", s.plots}};
  return j;
}

nlohmann::ordered_json summary_json(const RunResult& r, const Summary& sm) {
  const Scenario& s = r.scenario;
  nlohmann::ordered_json j;
  j["mode"] = to_string(s.mode);
  {
    const LoopLocation& l = r.loop;
    nlohmann::ordered_json loop = {{"where", l.where}};
    if (l.where != "host") {
      loop["port"] = l.port;
      if (!l.image.empty()) loop["image"] = l.image;
      loop["board_image"] = l.board_image;
      loop["clock"] = l.clock;
      loop["ticks"] = l.ticks;
      loop["wall_s"] = l.wall_s;
      loop["real_time_factor"] = l.wall_s > 0.0 ? static_cast<double>(l.ticks) * r.tick_period_s / l.wall_s : 0.0;
      loop["wait_s"] = l.wait_s;
      loop["late_frames"] = l.late_frames;
      loop["board_timeouts"] = l.board_timeouts;
      loop["bytes_sent"] = l.bytes_sent;
      loop["bytes_received"] = l.bytes_received;
      if (l.board_tick_cycles_max != 0U || l.board_frame_cycles_max != 0U) {
        // The board's own figures, in its core cycles; under QEMU -icount
        // shift=S its SysTick counts 0.168 * 2^S per instruction.
        nlohmann::ordered_json c = {{"tick_mean", l.board_tick_cycles_mean},
                                    {"tick_max", l.board_tick_cycles_max},
                                    {"frame_mean", l.board_frame_cycles_mean},
                                    {"frame_max", l.board_frame_cycles_max}};
        loop["board_cycles"] = c;
        if (l.qemu_icount_shift >= 0) {
          const double per_insn = 0.168 * std::ldexp(1.0, l.qemu_icount_shift);
          loop["icount_shift"] = l.qemu_icount_shift;
          loop["board_instructions"] = {{"tick_mean", l.board_tick_cycles_mean / per_insn},
                                        {"tick_max", static_cast<double>(l.board_tick_cycles_max) / per_insn},
                                        {"frame_mean", l.board_frame_cycles_mean / per_insn},
                                        {"frame_max", static_cast<double>(l.board_frame_cycles_max) / per_insn}};
        }
      }
    }
    j["loop"] = loop;
  }
  j["tick_period_s"] = r.tick_period_s;
  j["ticks"] = sm.ticks;
  j["end_time_s"] = sm.end_time_s;
  j["ended_by"] = r.separation ? "separation" : "duration";
  nlohmann::ordered_json settling;
  settling["band_rad"] = sm.band_rad;
  settling["hold_s"] = s.settling_hold_s;
  settling["definition"] =
      "time of the first tick from which |theta1| stays within band_rad = max(fraction * "
      "|theta1(0)|, min_band_rad) up to the first tap or the end, for at least hold_s";
  settling["initial"] = settling_json(sm.initial);
  nlohmann::ordered_json taps = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < sm.taps.size(); ++i) {
    nlohmann::ordered_json t = settling_json(sm.taps[i]);
    t["theta1_dot_jump_rad_s"] = s.taps[i].theta1_dot_jump_rad_s;
    t["theta2_dot_jump_rad_s"] = s.taps[i].theta2_dot_jump_rad_s;
    taps.push_back(t);
  }
  settling["after_taps"] = taps;
  j["settling"] = settling;
  j["peak_abs_u_v"] = sm.peak_abs_u_v;  // asked of the amplifier
  j["peak_abs_u_time_s"] = sm.peak_abs_u_time_s;
  j["peak_abs_u_delivered_v"] = sm.peak_abs_delivered_v;  // what it delivered (less when its current limit acts)
  j["peak_abs_u_delivered_time_s"] = sm.peak_abs_delivered_time_s;
  j["peak_abs_law_v"] = sm.peak_abs_law_v;
  j["saturated"] = sm.saturated;
  j["saturated_ticks"] = sm.saturated_ticks;
  j["saturation_v"] = s.loop.saturation_v;
  j["peak_abs_current_a"] = sm.peak_abs_current_a;
  j["current"] = {{"limit_a", s.sensors.power_stage.limits_current()
                                  ? nlohmann::ordered_json(s.sensors.power_stage.current_limit_a)
                                  : nlohmann::ordered_json(nullptr)},
                  {"time_limited_s", sm.time_current_limited_s},
                  {"limited_rows", sm.current_limited_rows},
                  {"peak_demanded_a", sm.peak_abs_current_demand_a},
                  {"peak_demanded_time_s", sm.peak_abs_current_demand_time_s},
                  {"peak_delivered_a", sm.peak_abs_current_a}};
  j["friction_work_j"] = {{"wheel", r.friction_work.wheel_j},
                          {"ball", r.friction_work.ball_j},
                          {"total", r.friction_work.wheel_j + r.friction_work.ball_j}};
  j["law"] = enum_text(*firmware::find_parameter<double>("controller.law"), s.loop.law);
  if (sm.tracking.active) {
    j["tracking"] = {{"reference", enum_text(*firmware::find_parameter<double>("reference.kind"), s.loop.reference_kind)},
                     {"max_abs_err_theta2_rad", sm.tracking.max_abs_err_theta2_rad},
                     {"max_err_time_s", sm.tracking.max_err_time_s},
                     {"rms_err_theta2_rad", sm.tracking.rms_err_theta2_rad},
                     {"final_abs_err_theta2_rad", sm.tracking.final_abs_err_theta2_rad},
                     {"peak_abs_ref_u_v", sm.tracking.peak_abs_ref_u_v}};
  } else {
    j["tracking"] = nullptr;
  }
  j["min_normal_force_n"] = finite_or_null(sm.min_normal_force_n);
  j["min_normal_force_time_s"] = sm.min_normal_force_time_s;
  j["ball_left_wheel"] = r.separation.has_value();
  if (r.separation) {
    j["separation"] = {{"time_s", r.separation->time_s}, {"state", state_json(r.separation->x)}};
  } else {
    j["separation"] = nullptr;
  }
  if (r.fault) {
    j["fault"] = {{"reason", firmware::to_string(r.fault->reason)},
                  {"code", static_cast<int>(r.fault->reason)},
                  {"time_s", r.fault->time_s},
                  {"tick", r.fault->tick}};
  } else {
    j["fault"] = nullptr;
  }
  j["arm"] = s.mode == Mode::kFirmware ? nlohmann::ordered_json(firmware::to_string(r.arm)) : nlohmann::ordered_json(nullptr);
  if (r.watchdog_reset) {
    j["watchdog_reset"] = {{"time_s", r.watchdog_reset->time_s}, {"tick", r.watchdog_reset->tick}};
  } else {
    j["watchdog_reset"] = nullptr;
  }
  j["final_state"] = r.rows.empty() ? nlohmann::ordered_json(nullptr) : state_json(r.rows.back().x);
  j["integrator"] = {{"method", PlantIntegrator::method_name()},
                     {"relative_tolerance", s.relative_tolerance},
                     {"absolute_tolerance", s.absolute_tolerance},
                     {"steps", r.integrator.steps},
                     {"step_attempts", r.integrator.attempts},
                     {"rhs_evals", r.integrator.rhs_evals},
                     {"restarts", r.integrator.restarts}};
  j["scenario"] = scenario_json(s);
  return j;
}

std::string csv_header(ColumnSet set, const ExtraColumns* extra) {
  std::string h;
  for (const Column& c : columns()) {
    if (!in_set(c, set)) continue;
    if (!h.empty()) h += ',';
    h += c.name;
  }
  if (extra != nullptr) {
    for (const std::string& name : extra->names) h += ',' + name;
  }
  return h;
}

void write_csv(std::ostream& os, const RunResult& r, ColumnSet set, const ExtraColumns* extra) {
  std::string line;
  line.reserve(512);
  os << csv_header(set, extra) << '\n';
  for (std::size_t i = 0; i < r.rows.size(); ++i) {
    line.clear();
    bool first = true;
    for (const Column& c : columns()) {
      if (!in_set(c, set)) continue;
      if (!first) line += ',';
      first = false;
      c.write(line, r.rows[i]);
    }
    if (extra != nullptr && extra->write) extra->write(line, i);
    line += '\n';
    os << line;
  }
}

std::vector<std::string> csv_columns(ColumnSet set) {
  std::vector<std::string> names;
  for (const Column& c : columns()) {
    if (in_set(c, set)) names.emplace_back(c.name);
  }
  return names;
}

std::string gnuplot_script(const RunResult& r, const Summary& sm, ColumnSet set) {
  const Scenario& s = r.scenario;
  const bool board = set == ColumnSet::kBoard;  // a recorded run: only what the board measured
  const bool firmware = s.mode == Mode::kFirmware;
  const auto col = [set](const char* name) { return column_index(name, set); };
  std::ostringstream g;
  g.precision(10);
  const int t = col("t_s");
  g << "# Written by " << (board ? "ballwheel-link record" : "ballwheel-sim")
    << "; run `gnuplot plot.gp` in this directory to redraw.\n"
    << "set terminal pngcairo size 900,540 enhanced font 'Sans,11'\n"
    << "set datafile separator ','\n"
    << "set datafile columnheaders\n"
    << "set key top right\n"
    << "set grid\n"
    << "set xlabel 'Time (s)'\n"
    << "set xrange [0:" << s.duration_s << "]\n";
  // Taps (Fig. 6 taps the ball at 7.6 s) as dashed vertical lines.
  std::ostringstream taps;
  for (const Tap& tap : s.taps) {
    taps << "set arrow from " << tap.time_s << ", graph 0 to " << tap.time_s
         << ", graph 1 nohead dashtype 2 lc rgb 'gray40'\n";
  }
  const std::string mode_note = board ? std::string(" (recorded on the board)") : std::string(" (") + to_string(s.mode) + " mode)";
  // A figure whose every value is NaN or infinite (a non_finite fault from
  // the start, a board's bad samples): gnuplot's autoscale refuses it ("all
  // points y value undefined"), so it gets a fixed range and says why.
  bool fixed_range = false;
  auto figure = [&](const char* file, const char* title, const char* ylabel, bool any_finite = true) {
    g << "\nunset arrow\n" << taps.str() << "set output '" << file << "'\n"
      << "set title " << quoted(std::string(title) + mode_note) << "\n"
      << "set ylabel " << quoted(ylabel) << "\n";
    if (fixed_range) g << "set autoscale y\nunset label 1\n";
    fixed_range = !any_finite;
    if (fixed_range) g << "set yrange [-1:1]\nset label 1 'no finite value to plot' at graph 0.5, graph 0.5 center\n";
  };
  const auto finite_in = [&r](auto value) {
    return std::any_of(r.rows.begin(), r.rows.end(), [&](const Row& row) { return std::isfinite(value(row)); });
  };
  const bool theta1_finite = board ? finite_in([](const Row& w) { return w.meas_theta1_rad; })
                                   : finite_in([](const Row& w) { return w.x[model::kTheta1]; }) ||
                                         (firmware && finite_in([](const Row& w) { return w.meas_theta1_rad; }));
  const bool theta2_finite = board ? finite_in([](const Row& w) { return w.meas_theta2_rad; })
                                   : finite_in([](const Row& w) { return w.x[model::kTheta2]; });
  const bool n_finite = board ? finite_in([](const Row& w) { return w.est_normal_force_n; })
                              : finite_in([](const Row& w) { return w.normal_force_n; });
  figure("theta1.png", "Angular position of the ball (cf. Fig. 6)", "theta_1 (rad)", theta1_finite);
  if (board) {
    g << "plot 'trajectory.csv' using " << t << ":" << col("meas_theta1_rad")
      << " with steps lw 1.5 lc rgb '#e08000' title 'measured by the loop'";
  } else {
    g << "plot 'trajectory.csv' using " << t << ":" << col("theta1_rad")
      << " with lines lw 2 lc rgb '#1f5fbf' title 'plant theta_1'";
    if (firmware) {
      g << ", '' using " << t << ":" << col("meas_theta1_rad")
        << " with steps lw 1 lc rgb '#e08000' title 'measured by the loop'";
    }
  }
  g << "\n";
  figure("theta2.png", "Angular position of the wheel (cf. Fig. 7)", "theta_2 (rad)", theta2_finite);
  if (board) {
    g << "plot 'trajectory.csv' using " << t << ":" << col("meas_theta2_rad")
      << " with steps lw 1.5 lc rgb '#e08000' title 'measured by the loop'\n";
  } else {
    g << "plot 'trajectory.csv' using " << t << ":" << col("theta2_rad")
      << " with lines lw 2 lc rgb '#1f5fbf' title 'plant theta_2'\n";
  }
  figure("voltage.png", "Control voltage (cf. Fig. 8)", "u (V)");
  g << "set arrow from graph 0, first " << s.loop.saturation_v << " to graph 1, first " << s.loop.saturation_v
    << " nohead dashtype 3 lc rgb 'red'\n"
    << "set arrow from graph 0, first " << -s.loop.saturation_v << " to graph 1, first "
    << -s.loop.saturation_v << " nohead dashtype 3 lc rgb 'red'\n"
    << "set yrange [" << -1.1 * s.loop.saturation_v << ":" << 1.1 * s.loop.saturation_v << "]\n"
    << "plot 'trajectory.csv' using " << t << ":" << (board ? col("cmd_V") : col("u_V"))
    << " with steps lw 1.5 lc rgb '#1f5fbf' title "
    << (board ? "'commanded u (saturation dotted)'" : "'applied u (saturation dotted)'") << "\n"
    << "set autoscale y\n";
  figure("normal_force.png",
         r.separation ? "Normal force N; the ball leaves the wheel (cf. Fig. 10)"
                      : "Normal force N (cf. Fig. 9)",
         "N (N)", n_finite);
  if (r.separation) {
    g << "set arrow from " << r.separation->time_s << ", 0 to " << s.duration_s
      << ", 0 nohead lw 2 lc rgb 'red'\n"
      << "set label sprintf('ball off the wheel at t = %.4f s', " << r.separation->time_s << ") at "
      << r.separation->time_s << ", graph 0.1 offset 1,0 tc rgb 'red'\n";
  }
  // From 0 or below (the smallest N, a finite one: gnuplot takes no inf).
  if (n_finite) g << "set yrange [" << (std::isfinite(sm.min_normal_force_n) ? std::min(0.0, sm.min_normal_force_n) : 0.0) << ":*]\n";
  g << "plot 'trajectory.csv' using " << t << ":" << (board ? col("est_N_N") : col("N_N"))
    << " with lines lw 2 lc rgb '#1f5fbf' title " << (board ? "'N of (16), estimated by the loop'" : "'N of (16)'")
    << "\n";
  return g.str();
}

std::string WriteOutcome::line() const {
  if (ok()) return "";
  std::string drawn;
  std::string missing;
  bool after = false;
  for (const std::string& png : pngs) {
    after = after || png == failed_png;
    std::string& list = after ? missing : drawn;
    list += (list.empty() ? "" : ", ") + png;
  }
  return "a plot failed: " + why + "; not drawn: " + missing +
         (drawn.empty() ? std::string() : "; drawn: " + drawn) + "; every other file is written";
}

const std::vector<std::string>& run_plot_files() {
  static const std::vector<std::string> pngs{"theta1.png", "theta2.png", "voltage.png", "normal_force.png"};
  return pngs;
}

WriteOutcome plot_into(ResultDirectory& out, const std::string& script, const std::vector<std::string>& pngs,
                       std::ostream* log) {
  WriteOutcome o;
  try {
    (void)out.plot(script, pngs, log);
  } catch (const PlotError& e) {
    o.failed_png = e.png();
    o.why = e.what();
    o.pngs = pngs;
  }
  return o;
}

WriteOutcome write_result_directory(ResultDirectory& out, const RunResult& r, const Summary& sm,
                                    const WriteOptions& options) {
  // The samples first: whatever fails after them, they are the run.
  out.write_file("trajectory.csv", [&](std::ostream& os) { write_csv(os, r); });
  out.write_file("summary.json", json_text(summary_json(r, sm)));
  WriteOutcome o;
  if (options.plots) {
    out.write_file("plot.gp", gnuplot_script(r, sm));
    o = plot_into(out, "plot.gp", run_plot_files(), options.log);
  }
  out.commit();
  return o;
}

WriteOutcome write_result_directory(const std::string& dir, const RunResult& r, const Summary& sm,
                                    const WriteOptions& options) {
  ResultDirectory out(dir, run_result_kind(), options.log);
  return write_result_directory(out, r, sm, options);
}

}  // namespace ballwheel::sim
