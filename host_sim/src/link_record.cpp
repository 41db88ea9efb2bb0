#include "ballwheel/sim/link_record.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/sim/input_checks.hpp"
#include "ballwheel/sim/output.hpp"

namespace ballwheel::sim {

namespace {

double tick_period_of(const link::Hello& h) {
  return h.tick_period_us == 0 ? 0.001 : static_cast<double>(h.tick_period_us) * 1e-6;
}

nlohmann::ordered_json counters_json(const link::Counters& c) {
  return {{"rx_bytes", c.rx_bytes},
          {"frames_ok", c.frames_ok},
          {"cobs_errors", c.cobs_errors},
          {"too_short", c.too_short},
          {"crc_errors", c.crc_errors},
          {"oversized", c.oversized},
          {"wrong_version", c.wrong_version},
          {"unknown_message", c.unknown_message},
          {"malformed", c.malformed},
          {"replayed", c.replayed},
          {"rx_overruns", c.rx_overruns},
          {"telemetry_dropped", c.telemetry_dropped},
          {"tx_frames", c.tx_frames},
          {"commands_received", c.commands_received},
          {"commands_applied", c.commands_applied},
          {"nacks", c.nacks}};
}

nlohmann::ordered_json host_counters_json(const HostLinkCounters& c) {
  return {{"rx_bytes", c.rx_bytes},       {"frames_ok", c.frames_ok},
          {"bad_frames", c.bad_frames()}, {"cobs_errors", c.cobs_errors},
          {"too_short", c.too_short},     {"crc_errors", c.crc_errors},
          {"oversized", c.oversized},     {"wrong_version", c.wrong_version},
          {"unknown_message", c.unknown_message}, {"malformed", c.malformed},
          {"replayed", c.replayed},       {"lost_frames", c.lost_frames},
          {"joined_mid_frame", c.joined_mid_frame}};
}

std::uint32_t diff(std::uint32_t after, std::uint32_t before) { return after - before; }  // modulo 2^32

void put(std::string& out, float v) {
  std::array<char, 32> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out.append(buf.data(), res.ptr);
}
void put(std::string& out, std::uint32_t v) {
  std::array<char, 16> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out.append(buf.data(), res.ptr);
}

}  // namespace

void add_sample(Recording& rec, const RecordedSample& smp) {
  const auto after = [](std::uint32_t a, std::uint32_t b) { return static_cast<std::int32_t>(a - b) > 0; };
  std::vector<RecordedSample>& v = rec.samples;
  if (v.empty() || after(smp.telemetry.tick, v.back().telemetry.tick)) {
    v.push_back(smp);
    return;
  }
  // Not newer than the latest: the board sent its ticks out of order (or one twice).
  const auto at = std::lower_bound(v.begin(), v.end(), smp.telemetry.tick, [&](const RecordedSample& x, std::uint32_t t) {
    return after(t, x.telemetry.tick);
  });
  if (at != v.end() && at->telemetry.tick == smp.telemetry.tick) {
    ++rec.duplicate_ticks;
    return;
  }
  ++rec.out_of_order;
  v.insert(at, smp);
}

std::uint64_t missing_ticks(const Recording& rec) {
  std::uint64_t missing = 0;
  const std::uint32_t d = rec.decimation == 0 ? 1U : rec.decimation;
  for (std::size_t i = 1; i < rec.samples.size(); ++i) {
    const std::uint32_t step = rec.samples[i].telemetry.tick - rec.samples[i - 1].telemetry.tick;
    if (step > d && step < 0x80000000U) missing += (step - d) / d;
  }
  return missing;
}

RunResult recording_run(const Recording& rec) {
  RunResult r;
  Scenario& s = r.scenario;
  s.mode = Mode::kFirmware;
  // The board's parameter set, as it listed it, each value checked against
  // its row: one outside it (a newer image's law, a corrupt list) keeps this
  // host's default here and is reported (rejected_parameters()); rows this
  // host does not know are ignored here (summary.json's link block has both).
  for (const link::ParamInfo& p : rec.parameters) {
    const auto* row = firmware::find_parameter<double>(p.id);
    if (row != nullptr && firmware::check_value(*firmware::find_parameter<float>(p.id), p.value).ok()) {
      row->set(s.loop, static_cast<double>(p.value));
    }
  }
  s.gains_given = true;
  r.tick_period_s = tick_period_of(rec.hello);
  const double T = r.tick_period_s;
  r.rows.reserve(rec.samples.size());
  const std::uint32_t tick0 = rec.samples.empty() ? 0 : rec.samples.front().telemetry.tick;
  for (const RecordedSample& smp : rec.samples) {
    const link::Telemetry& t = smp.telemetry;
    Row row;
    row.tick = t.tick;
    row.t_s = static_cast<double>(t.tick - tick0) * T;
    row.x = {t.theta1_rad, t.theta1_dot_rad_s, t.theta2_rad, t.theta2_dot_rad_s};
    const bool balancing = t.mode == static_cast<std::uint8_t>(firmware::Mode::kBalancing);
    row.u_v = balancing ? static_cast<double>(t.commanded_v) : 0.0;
    row.amplifier_on = balancing;
    row.normal_force_n = t.normal_force_n;
    row.meas_theta1_rad = t.theta1_rad;
    row.meas_theta2_rad = t.theta2_rad;
    row.est_theta1_dot_rad_s = t.theta1_dot_rad_s;
    row.est_theta2_dot_rad_s = t.theta2_dot_rad_s;
    row.est_normal_force_n = t.normal_force_n;
    row.law_v = t.law_v;
    row.commanded_v = t.commanded_v;
    row.dac_code = t.dac_code;
    row.encoder_count = t.encoder_count;
    row.adc_code = t.adc_code;
    row.mode = t.mode;
    row.fault = t.fault;
    row.law_flags = t.law_flags;
    if (!r.fault && t.mode == static_cast<std::uint8_t>(firmware::Mode::kFault)) {
      r.fault = FaultEvent{static_cast<firmware::FaultReason>(t.fault), row.t_s, t.tick};
    }
    r.arm = static_cast<firmware::ArmResult>(t.arm);
    r.rows.push_back(row);
  }
  r.completed_ticks = static_cast<std::uint32_t>(rec.samples.size());
  s.duration_s = r.rows.empty() ? 0.0 : r.rows.back().t_s;
  if (!r.rows.empty()) s.initial = r.rows.front().x;  // the settling band is relative to the first measured angle
  return r;
}

const std::vector<std::string>& simulation_only_summary_keys() {
  static const std::vector<std::string> keys{"peak_abs_u_delivered_v", "peak_abs_u_delivered_time_s",
                                             "peak_abs_current_a", "current",     "friction_work_j",
                                             "ball_left_wheel",    "separation",  "watchdog_reset",
                                             "final_state",        "integrator",  "scenario"};
  return keys;
}

nlohmann::ordered_json recording_summary_json(const Recording& rec, const RunResult& r, const Summary& sm) {
  nlohmann::ordered_json j = summary_json(r, sm);
  for (const std::string& k : simulation_only_summary_keys()) j.erase(k);
  j["mode"] = "rig";
  nlohmann::ordered_json link;
  link["port"] = rec.port;
  // The board's texts as `hello` prints them: printable ASCII, any other byte \xNN.
  link["image"] = {{"name", printable_line(rec.hello.image_name.view())},
                   {"git_hash", printable_line(rec.hello.git_hash.view())},
                   {"build_type", printable_line(rec.hello.build_type.view())},
                   {"protocol_version", rec.hello.protocol_version},
                   {"reset_cause", printable_line(rec.hello.reset_cause.view())}};
  link["param_source"] = param_source_text(rec.hello.param_source);
  link["param_generation"] = rec.hello.param_generation;
  link["param_set_hash"] = rec.param_set_hash;
  nlohmann::ordered_json params = nlohmann::ordered_json::object();
  nlohmann::ordered_json rejected = nlohmann::ordered_json::array();
  const auto* law_row = firmware::find_parameter<double>("controller.law");
  j["law"] = nullptr;  // unless the board lists it: what it runs, as it says
  for (const link::ParamInfo& p : rec.parameters) {
    const std::string name = printable_line(p.name.view());
    params[name] = std::isfinite(p.value) ? nlohmann::ordered_json(p.value) : nlohmann::ordered_json(nullptr);
    if (p.id == law_row->id) j["law"] = enum_text(*law_row, static_cast<double>(p.value));
    const auto* row = firmware::find_parameter<float>(p.id);
    if (row == nullptr) continue;
    const firmware::ParamCheck<float> c = firmware::check_value(*row, p.value);
    if (!c.ok()) {
      rejected.push_back({{"id", p.id},
                          {"name", name},
                          {"value", std::isfinite(p.value) ? nlohmann::ordered_json(p.value) : nlohmann::ordered_json(shortest(p.value))},
                          {"reason", firmware::to_string(c.error)}});
    }
  }
  link["parameters"] = params;
  link["rejected_parameters"] = rejected;
  link["decimation"] = rec.decimation;
  link["started"] = rec.started;
  if (rec.start_ack) {
    link["start"] = {{"status", command_status_text(rec.start_ack->status)},
                     {"arm", firmware::to_string(static_cast<firmware::ArmResult>(rec.start_ack->arm))},
                     {"tick", rec.start_ack->tick}};
  } else {
    link["start"] = nullptr;
  }
  link["samples"] = rec.samples.size();
  link["first_tick"] = rec.samples.empty() ? 0U : rec.samples.front().telemetry.tick;
  link["missing_ticks"] = missing_ticks(rec);
  link["out_of_order_samples"] = rec.out_of_order;
  link["duplicate_ticks"] = rec.duplicate_ticks;
  const link::Counters& a = rec.board_after;
  const link::Counters& b = rec.board_before;
  link["board_during_recording"] = {{"telemetry_dropped", diff(a.telemetry_dropped, b.telemetry_dropped)},
                                    {"bad_frames_received", diff(a.cobs_errors + a.too_short + a.crc_errors + a.oversized,
                                                                 b.cobs_errors + b.too_short + b.crc_errors + b.oversized)},
                                    {"rx_overruns", diff(a.rx_overruns, b.rx_overruns)}};
  link["board_counters"] = counters_json(a);
  link["host_counters"] = host_counters_json(rec.host);
  j["link"] = link;
  return j;
}

const ResultKind& record_result_kind() {
  static const ResultKind kind{"ballwheel-link record",
                               "link.json",
                               {"trajectory.csv", "summary.json", "link.json", "plot.gp", "theta1.png", "theta2.png",
                                "voltage.png", "normal_force.png"}};
  return kind;
}

std::vector<std::string> rejected_parameters(const Recording& rec) {
  std::vector<std::string> out;
  for (const link::ParamInfo& p : rec.parameters) {
    const auto* row = firmware::find_parameter<float>(p.id);
    if (row == nullptr) continue;
    const firmware::ParamCheck<float> c = firmware::check_value(*row, p.value);
    if (!c.ok()) out.push_back(std::string(row->name) + " = " + shortest(p.value) + " (" + firmware::to_string(c.error) + ")");
  }
  return out;
}

WriteOutcome write_recording(ResultDirectory& out, const Recording& rec, bool plots, std::ostream* log) {
  const RunResult r = recording_run(rec);
  const Summary sm = summarize(r);
  ExtraColumns extra;
  extra.names = {"seq", "arm", "est_N_check_N", "skipped_periods", "tick_cycles"};
  extra.write = [&rec](std::string& line, std::size_t i) {
    const RecordedSample& smp = rec.samples[i];
    line += ',';
    put(line, std::uint32_t{smp.sequence});
    line += ',';
    put(line, std::uint32_t{smp.telemetry.arm});
    line += ',';
    put(line, smp.telemetry.normal_force_check_n);
    line += ',';
    put(line, std::uint32_t{smp.telemetry.skipped_periods});
    line += ',';
    put(line, smp.telemetry.tick_cycles);
  };
  // The samples first: whatever fails after them, they are the recording.
  out.write_file("trajectory.csv", [&](std::ostream& os) { write_csv(os, r, ColumnSet::kBoard, &extra); });
  const nlohmann::ordered_json summary = recording_summary_json(rec, r, sm);
  out.write_file("summary.json", json_text(summary));
  out.write_file("link.json", json_text(nlohmann::ordered_json{{"recorded_by", "ballwheel-link record"}, {"link", summary["link"]}}));
  WriteOutcome o;
  if (plots) {
    out.write_file("plot.gp", gnuplot_script(r, sm, ColumnSet::kBoard));
    o = plot_into(out, "plot.gp", run_plot_files(), log);
  }
  out.commit();
  return o;
}

}  // namespace ballwheel::sim
