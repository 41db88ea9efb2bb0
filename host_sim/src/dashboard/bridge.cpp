#include "bridge.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <ostream>
#include <regex>
#include <sstream>
#include <variant>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel/sim/input_checks.hpp"
#include "ballwheel/sim/link_client.hpp"
#include "ballwheel/sim/link_record.hpp"
#include "ballwheel/sim/link_transport.hpp"
#include "ballwheel/sim/result_directory.hpp"
#include "ballwheel/sim/rig/rig_messages.hpp"

namespace ballwheel::sim::dashboard {

namespace {

namespace fw = firmware;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr auto kBatchPeriod = milliseconds(20);    ///< telemetry to the pages: 50 batches a second
constexpr auto kCountersPeriod = milliseconds(1000);
constexpr auto kReconnectPeriod = milliseconds(1000);
constexpr double kMaxRecordSeconds = 600.0;

/// The wall clock in ms since the epoch: the page's performance.timeOrigin + now() is on the same clock.
double wall_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::system_clock::now().time_since_epoch()).count();
}

/// Six decimals: micro-radians, micro-volts; keeps the messages short.
double r6(float v) { return std::isfinite(v) ? std::round(static_cast<double>(v) * 1e6) / 1e6 : 0.0; }

std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

std::string text_of(std::string_view s) { return printable_line(s); }

/// The columns of one batch of telemetry.
struct Batch {
  json k = json::array(), rx = json::array(), th1 = json::array(), th2 = json::array(), w1 = json::array(),
       w2 = json::array(), u = json::array(), law = json::array(), n = json::array(), mode = json::array(),
       fault = json::array();
  std::size_t size = 0;
  void push(const link::Telemetry& t, double rx_ms) {
    k.push_back(t.tick);
    rx.push_back(std::round(rx_ms * 100.0) / 100.0);
    th1.push_back(r6(t.theta1_rad));
    th2.push_back(r6(t.theta2_rad));
    w1.push_back(r6(t.theta1_dot_rad_s));
    w2.push_back(r6(t.theta2_dot_rad_s));
    u.push_back(r6(t.commanded_v));
    law.push_back(r6(t.law_v));
    n.push_back(r6(t.normal_force_n));
    mode.push_back(t.mode);
    fault.push_back(t.fault);
    ++size;
  }
  std::string take() {
    json j = {{"type", "tel"}, {"k", std::move(k)}, {"rx", std::move(rx)}, {"th1", std::move(th1)},
              {"th2", std::move(th2)}, {"w1", std::move(w1)}, {"w2", std::move(w2)}, {"u", std::move(u)},
              {"law", std::move(law)}, {"N", std::move(n)}, {"mode", std::move(mode)}, {"fault", std::move(fault)}};
    *this = Batch{};
    return dump(j);
  }
};

json param_json(const link::ParamInfo& p) {
  json row = {{"id", p.id},           {"name", text_of(p.name.view())}, {"unit", text_of(p.unit.view())},
              {"type", p.type},       {"value", p.value},               {"min", p.minimum},
              {"max", p.maximum},     {"default", p.default_value}};
  if (const auto* known = fw::find_parameter<float>(p.id)) {
    row["meaning"] = known->meaning;
    if (known->type == fw::ParamType::kEnum && known->choices != nullptr) {
      json c = json::array();
      for (int i = 0; i <= static_cast<int>(known->maximum); ++i) c.push_back(known->choices[i]);
      row["choices"] = c;
    }
  }
  return row;
}

/// A refusal for the page, with the board's reason and bound.
json nack_json(const link::Nack& n) {
  json j = {{"ok", false}, {"text", nack_text(n)}, {"reason", n.reason}};
  if (n.param_id != 0) {
    const auto* row = fw::find_parameter<float>(n.param_id);
    j["param"] = row != nullptr ? std::string(row->name) : std::to_string(n.param_id);
  }
  if (n.bound_kind != 0) {
    j["bound"] = n.bound;
    j["bound_kind"] = n.bound_kind == static_cast<std::uint8_t>(link::BoundKind::kMinimum) ? "minimum" : "maximum";
  }
  return j;
}

}  // namespace

struct Bridge::Impl {
  Impl(BridgeOptions opts, Broadcast b, std::ostream& l) : o(std::move(opts)), broadcast(std::move(b)), log(l) {}

  BridgeOptions o;
  Broadcast broadcast;
  std::ostream& log;

  // Between the threads.
  mutable std::mutex mu;
  std::deque<std::pair<std::string, Reply>> queue;
  std::string hello_msg, params_msg, link_msg, rig_msg;

  // The link thread's.
  std::unique_ptr<Transport> transport;
  std::unique_ptr<LinkClient> client;
  link::Hello hello{};
  std::vector<link::ParamInfo> params;
  std::uint32_t param_hash = 0;
  bool rig = false;
  Batch batch;
  std::optional<std::uint32_t> last_tick;
  std::uint64_t missing = 0;
  std::uint64_t samples = 0;
  std::uint64_t samples_at_counters = 0;
  Clock::time_point last_flush{}, last_counters{}, next_connect{}, last_progress{};
  struct Rec {
    Recording rec;
    std::unique_ptr<ResultDirectory> dir;
    std::string name;
    std::uint64_t want = 0;
    std::uint32_t log_from = 0;
  };
  std::optional<Rec> recording;
  std::vector<std::thread> writers;

  void set_cached(std::string& slot, const json& j) {
    const std::string m = dump(j);
    {
      const std::lock_guard<std::mutex> lock(mu);
      slot = m;
    }
    broadcast(m, false);
  }

  void link_state(bool up, const std::string& text) {
    set_cached(link_msg, {{"type", "link"},
                          {"up", up},
                          {"port", o.port},
                          {"text", text},
                          {"rule", "the board's loop does not need the link: if it was balancing, it goes on "
                                   "balancing until it is disarmed or faults"}});
  }

  void connect() {
    transport = open_transport(o.port, o.baud, o.timeout);
    client = std::make_unique<LinkClient>(*transport, o.timeout);
    client->on_telemetry([this](const link::Telemetry& t, std::uint16_t seq) { on_sample(t, seq); });
    hello = client->connect();
    if (hello.protocol_version != link::kProtocolVersion) {
      throw LinkError(o.port + ": the board speaks protocol " + std::to_string(hello.protocol_version) + ", this tool " +
                      std::to_string(link::kProtocolVersion));
    }
    json fault_names = json::array();
    for (int i = 0; i <= static_cast<int>(fw::FaultReason::kLinkCorrupt); ++i) {
      fault_names.push_back(fw::to_string(static_cast<fw::FaultReason>(i)));
    }
    json mode_names = json::array();
    for (int i = 0; i <= static_cast<int>(fw::Mode::kFault); ++i) mode_names.push_back(fw::to_string(static_cast<fw::Mode>(i)));
    set_cached(hello_msg, {{"type", "hello"},
                           {"fault_names", fault_names},
                           {"mode_names", mode_names},
                           {"image", text_of(hello.image_name.view())},
                           {"git", text_of(hello.git_hash.view())},
                           {"build", text_of(hello.build_type.view())},
                           {"port", transport->name()},
                           {"tick_period_us", hello.tick_period_us},
                           {"param_source", param_source_text(hello.param_source)},
                           {"param_generation", hello.param_generation}});
    relist();
    link::LogControl lc{};
    lc.decimation = 1;  // every tick
    const Answer<link::LogAck> a = client->request<link::LogAck>(lc);
    if (std::holds_alternative<link::Nack>(a)) throw LinkError(o.port + ": the board refused its telemetry at 1 kHz");
    // A virtual rig answers its own status request; a board refuses it.
    rig::RigAction st{};
    st.action = static_cast<std::uint8_t>(rig::Action::kStatus);
    const Answer<rig::RigActionAck> r = client->request<rig::RigActionAck>(st);
    rig = std::holds_alternative<rig::RigActionAck>(r);
    json faults = json::array();
    if (rig) {
      for (const auto n : rig::kFaultNames) faults.push_back(std::string(n));
    }
    set_cached(rig_msg, {{"type", "rig"}, {"available", rig}, {"faults", faults},
                         {"text", rig ? "the virtual rig: a hand, a tap, injected faults"
                                      : "a board: no rig actions (they exist only on the virtual rig)"}});
    last_tick.reset();
    last_logged.clear();
    link_state(true, "connected to " + transport->name());
    log << "dashboard: connected to " << transport->name() << " (" << text_of(hello.image_name.view()) << ")\n"
        << std::flush;
  }

  void relist() {
    link::ParamListEnd end{};
    params = client->list_parameters(&end);
    param_hash = end.param_set_hash;
    json rows = json::array();
    for (const auto& p : params) rows.push_back(param_json(p));
    char hash[16];
    std::snprintf(hash, sizeof hash, "0x%08x", param_hash);
    set_cached(params_msg, {{"type", "params"}, {"rows", rows}, {"hash", hash},
                            {"source", param_source_text(hello.param_source)}});
  }

  void on_sample(const link::Telemetry& t, std::uint16_t seq) {
    const double rx = wall_ms();
    if (last_tick && static_cast<std::int32_t>(t.tick - *last_tick) > 1) missing += t.tick - *last_tick - 1U;
    last_tick = t.tick;
    ++samples;
    batch.push(t, rx);
    // Also while a request waits for its answer (a parameter list takes ~100 ms beside 1 kHz telemetry).
    const auto now = Clock::now();
    if (now - last_flush >= kBatchPeriod) flush(now);
    if (recording && static_cast<std::int32_t>(t.tick - recording->log_from) >= 0 &&
        recording->rec.samples.size() < recording->want) {
      recording->rec.samples.push_back({t, seq});
    }
  }

  void flush(Clock::time_point now) {
    if (batch.size > 0) broadcast(batch.take(), true);
    last_flush = now;
  }

  void counters(Clock::time_point now) {
    const link::Counters b = client->board_counters();
    const HostLinkCounters& h = client->counters();
    const double dt = std::chrono::duration<double>(now - last_counters).count();
    json j = {{"type", "counters"},
              {"host", {{"bad_frames", h.bad_frames()}, {"lost_frames", h.lost_frames}, {"line", h.line()}}},
              {"board", {{"telemetry_dropped", b.telemetry_dropped}, {"rx_bytes", b.rx_bytes}, {"nacks", b.nacks},
                         {"bad_frames", b.cobs_errors + b.too_short + b.crc_errors + b.oversized + b.wrong_version +
                                            b.replayed + b.malformed}}},
              {"missing_ticks", missing},
              {"samples_per_s", dt > 0 ? static_cast<double>(samples - samples_at_counters) / dt : 0.0}};
    if (rig) {
      rig::RigAction st{};
      st.action = static_cast<std::uint8_t>(rig::Action::kStatus);
      const Answer<rig::RigActionAck> r = client->request<rig::RigActionAck>(st);
      if (const auto* a = std::get_if<rig::RigActionAck>(&r)) {
        j["rig"] = {{"late_ticks", a->late_ticks}, {"held", a->held}};
      }
    }
    samples_at_counters = samples;
    last_counters = now;
    broadcast(dump(j), false);
  }

  /// One request of a page; its answer (with the request's id) goes to that page.
  void serve(const std::string& text, const Reply& reply) {
    json req;
    try {
      req = json::parse(text);
    } catch (const json::exception&) {
      reply(dump({{"type", "reply"}, {"ok", false}, {"text", "not JSON"}}));
      return;
    }
    const std::string id = req.value("id", std::string());
    const std::string op = req.value("op", std::string());
    const auto answer = [&](json j) {
      j["type"] = "reply";
      j["id"] = id;
      j["op"] = op;
      reply(dump(j));
    };
    const auto event = [&](const std::string& what) { broadcast(dump({{"type", "event"}, {"text", what}}), false); };
    if (!client) {
      answer({{"ok", false}, {"text", "no link to the board (" + o.port + "): it reconnects every second"}});
      return;
    }
    if (op == "command") {
      const std::string name = req.value("name", std::string());
      std::optional<link::Command> cmd;
      for (std::uint8_t i = 1; i <= link::kCommandCount; ++i) {
        if (name == command_name(static_cast<link::Command>(i))) cmd = static_cast<link::Command>(i);
      }
      if (!cmd) {
        answer({{"ok", false}, {"text", "unknown command"}});
        return;
      }
      link::CommandRequest r{};
      r.command = static_cast<std::uint8_t>(*cmd);
      r.arg = *cmd == link::Command::kStartExperiment ? 1 : 0;
      const Answer<link::CommandAck> a = command_answer(*client, client->send(r), *cmd);
      if (const auto* n = std::get_if<link::Nack>(&a)) {
        answer(nack_json(*n));
        return;
      }
      std::ostringstream line;
      const bool ok = describe(std::get<link::CommandAck>(a), line);
      answer({{"ok", ok}, {"text", line.str()}});
      event(line.str());
    } else if (op == "param_set" || op == "param_defaults") {
      Answer<link::ParamSetAck> a = link::Nack{};
      std::string what;
      if (op == "param_set") {
        link::ParamSetRequest r{};
        const json values = req.value("values", json::array());
        if (!values.is_array() || values.empty() || values.size() > 4) {
          answer({{"ok", false}, {"text", "1..4 values at once"}});
          return;
        }
        for (const json& v : values) {
          link::ParamAssignment as{};
          const std::string name = v.value("name", std::string());
          if (name.empty() || name.size() > link::kMaxNameLength || !v.contains("value") || !v["value"].is_number()) {
            answer({{"ok", false}, {"text", "each value needs a name and a number"}});
            return;
          }
          as.which.name.assign(name);
          as.value = v["value"].get<float>();
          (void)r.values.push_back(as);
          what += (what.empty() ? "" : ", ") + name + " = " + v["value"].dump();
        }
        a = client->request<link::ParamSetAck>(r);
      } else {
        what = "every parameter to its default";
        a = client->request<link::ParamSetAck>(link::ParamDefaultsRequest{});
      }
      if (const auto* n = std::get_if<link::Nack>(&a)) {
        json j = nack_json(*n);
        j["text"] = "refused: " + what + ": " + nack_text(*n) + "; nothing changed";
        answer(j);
        return;
      }
      relist();
      answer({{"ok", true}, {"text", "set " + what + " (in RAM; Save writes it to flash)"}});
      event("parameters: " + what);
    } else if (op == "param_save") {
      const Answer<link::ParamSaveAck> a = client->request<link::ParamSaveAck>(link::ParamSaveRequest{});
      if (const auto* n = std::get_if<link::Nack>(&a)) {
        answer(nack_json(*n));
        return;
      }
      const auto& ack = std::get<link::ParamSaveAck>(a);
      const std::string t = "saved to flash slot " + std::to_string(ack.slot) + ", generation " + std::to_string(ack.generation);
      answer({{"ok", true}, {"text", t}});
      event(t);
    } else if (op == "rig") {
      rig_request(req, answer, event);
    } else if (op == "record") {
      start_recording(req, answer);
    } else {
      answer({{"ok", false}, {"text", "unknown request"}});
    }
  }

  template <class Answerer, class Event>
  void rig_request(const json& req, const Answerer& answer, const Event& event) {
    rig::RigAction a{};
    const std::string action = req.value("action", std::string());
    if (action == "place") {
      a.action = static_cast<std::uint8_t>(rig::Action::kPlace);
    } else if (action == "tap") {
      a.action = static_cast<std::uint8_t>(rig::Action::kTap);
    } else if (action == "fault") {
      a.action = static_cast<std::uint8_t>(rig::Action::kInjectFault);
      a.index = rig::fault_index(req.value("fault", std::string()));
    } else if (action == "clear") {
      a.action = static_cast<std::uint8_t>(rig::Action::kClearFaults);
    } else {
      answer({{"ok", false}, {"text", "unknown rig action"}});
      return;
    }
    a.value = req.contains("value") && req["value"].is_number() ? req["value"].get<float>() : std::nanf("");
    const Answer<rig::RigActionAck> r = client->request<rig::RigActionAck>(a);
    if (const auto* n = std::get_if<link::Nack>(&r)) {
      json j = nack_json(*n);
      if (n->reason == static_cast<std::uint8_t>(link::NackReason::kUnknownMessage)) {
        j["text"] = "this board is not the virtual rig: no rig actions on hardware";
      }
      answer(j);
      return;
    }
    const auto& ack = std::get<rig::RigActionAck>(r);
    const bool ok = ack.status == static_cast<std::uint8_t>(rig::ActionStatus::kDone);
    answer({{"ok", ok}, {"text", text_of(ack.detail.view())}, {"tick", ack.tick}});
    if (ok) event("rig: " + text_of(ack.detail.view()));
  }

  template <class Answerer>
  void start_recording(const json& req, const Answerer& answer) {
    if (recording) {
      answer({{"ok", false}, {"text", "a recording is under way"}});
      return;
    }
    const std::string name = req.value("name", std::string());
    static const std::regex kName("[A-Za-z0-9][A-Za-z0-9_.-]{0,63}");
    if (!std::regex_match(name, kName)) {
      answer({{"ok", false}, {"text", "a name of 1..64 letters, digits, '_', '-', '.' (not starting with one of the last three)"}});
      return;
    }
    const double duration = req.contains("duration_s") && req["duration_s"].is_number() ? req["duration_s"].get<double>() : 0.0;
    if (!(duration > 0.0 && duration <= kMaxRecordSeconds)) {
      answer({{"ok", false}, {"text", "a duration in (0, 600] s"}});
      return;
    }
    Rec r;
    try {
      r.dir = std::make_unique<ResultDirectory>((std::filesystem::path(o.results_dir) / name).string(),
                                                record_result_kind(), nullptr);
    } catch (const std::exception& e) {
      answer({{"ok", false}, {"text", printable_line(e.what())}});
      return;
    }
    r.name = name;
    const double T = hello.tick_period_us == 0 ? 1e-3 : hello.tick_period_us * 1e-6;
    r.want = static_cast<std::uint64_t>(std::llround(duration / T));
    r.rec.port = transport->name();
    r.rec.hello = hello;
    r.rec.parameters = params;
    r.rec.param_set_hash = param_hash;
    r.rec.decimation = 1;
    r.rec.board_before = client->board_counters();
    r.log_from = last_tick ? *last_tick + 1U : 0U;
    r.rec.started = req.value("start", false);
    recording = std::move(r);
    if (recording->rec.started) {
      link::CommandRequest c{};
      c.command = static_cast<std::uint8_t>(link::Command::kStartExperiment);
      c.arg = 1;
      const Answer<link::CommandAck> a = command_answer(*client, client->send(c), link::Command::kStartExperiment);
      if (const auto* n = std::get_if<link::Nack>(&a)) {
        recording.reset();
        answer(nack_json(*n));
        return;
      }
      recording->rec.start_ack = std::get<link::CommandAck>(a);
      recording->log_from = recording->rec.start_ack->tick;
      std::erase_if(recording->rec.samples, [&](const RecordedSample& x) {
        return static_cast<std::int32_t>(x.telemetry.tick - recording->log_from) < 0;
      });
      std::ostringstream line;
      if (!describe(*recording->rec.start_ack, line)) broadcast(dump({{"type", "event"}, {"text", "record: " + line.str() + " (recording anyway)"}}), false);
    }
    broadcast(dump({{"type", "recording"}, {"name", name}, {"ticks", recording->want}, {"done", 0}}), false);
  }

  void check_recording() {
    if (!recording || recording->rec.samples.size() < recording->want) {
      if (recording) {
        const auto now = Clock::now();
        if (now - last_progress > milliseconds(250)) {
          broadcast(dump({{"type", "recording"}, {"name", recording->name}, {"ticks", recording->want},
                          {"done", recording->rec.samples.size()}}),
                    false);
          last_progress = now;
        }
      }
      return;
    }
    recording->rec.board_after = client->board_counters();
    recording->rec.host = client->counters();
    auto r = std::make_shared<Rec>(std::move(*recording));
    recording.reset();
    // Plots take a second or two: written beside the link, which keeps going.
    writers.emplace_back([this, r] {
      json j = {{"type", "recorded"}, {"name", r->name}};
      try {
        std::ostringstream quiet;
        const WriteOutcome written = write_recording(*r->dir, r->rec, true, &quiet);
        // The samples and the summary are written whatever gnuplot did; a
        // figure it refused is named, and only the drawn ones are linked.
        j["ok"] = true;
        j["missing_ticks"] = missing_ticks(r->rec);
        j["samples"] = r->rec.samples.size();
        json files = {"trajectory.csv", "summary.json"};
        for (const std::string& png : written.ok() ? run_plot_files() : written.pngs) {
          if (png == written.failed_png) break;
          files.push_back(png);
        }
        j["files"] = files;
        if (!written.ok()) j["plot_failed"] = printable_line(written.line());
      } catch (const std::exception& e) {
        j["ok"] = false;
        j["text"] = printable_line(e.what());
      }
      broadcast(dump(j), false);
    });
  }

  void drop_link(const std::string& why) {
    client.reset();
    transport.reset();
    if (recording) {
      broadcast(dump({{"type", "recorded"}, {"name", recording->name}, {"ok", false}, {"text", "the link failed: " + why}}), false);
      recording.reset();
    }
    link_state(false, why);
    if (why != last_logged) log << "dashboard: " << why << " (trying again every second)\n" << std::flush;
    last_logged = why;
  }
  std::string last_logged;  ///< the latest link failure logged (a retry that fails alike is not logged again)
};

Bridge::Bridge(BridgeOptions o, Broadcast broadcast, std::ostream& log)
    : impl_(std::make_unique<Impl>(std::move(o), std::move(broadcast), log)) {}

Bridge::~Bridge() {
  for (std::thread& t : impl_->writers) {
    if (t.joinable()) t.join();
  }
}

void Bridge::run(const std::atomic<bool>& stop) {
  Impl& m = *impl_;
  m.link_state(false, "connecting to " + m.o.port);
  while (!stop.load(std::memory_order_relaxed)) {
    const auto now = Clock::now();
    if (!m.client) {
      if (now < m.next_connect) {
        std::this_thread::sleep_for(milliseconds(20));
        continue;
      }
      m.next_connect = now + kReconnectPeriod;
      try {
        m.connect();
        m.last_flush = m.last_counters = Clock::now();
      } catch (const std::exception& e) {
        m.drop_link(printable_line(e.what()));
      }
      continue;
    }
    try {
      m.client->pump(milliseconds(5));
      for (;;) {
        std::pair<std::string, Reply> req;
        {
          const std::lock_guard<std::mutex> lock(m.mu);
          if (m.queue.empty()) break;
          req = std::move(m.queue.front());
          m.queue.pop_front();
        }
        m.serve(req.first, req.second);
      }
      const auto t = Clock::now();
      if (t - m.last_flush >= kBatchPeriod) m.flush(t);
      if (t - m.last_counters >= kCountersPeriod) m.counters(t);
      m.check_recording();
    } catch (const std::exception& e) {
      m.drop_link(printable_line(e.what()));
    }
  }
}

void Bridge::submit(const std::string& text, Reply reply) {
  const std::lock_guard<std::mutex> lock(impl_->mu);
  if (impl_->queue.size() >= 64) {
    reply(dump({{"type", "reply"}, {"ok", false}, {"text", "too many requests waiting"}}));
    return;
  }
  impl_->queue.emplace_back(text, std::move(reply));
}

std::vector<std::string> Bridge::snapshot() const {
  const std::lock_guard<std::mutex> lock(impl_->mu);
  std::vector<std::string> out;
  for (const std::string* s : {&impl_->link_msg, &impl_->hello_msg, &impl_->params_msg, &impl_->rig_msg}) {
    if (!s->empty()) out.push_back(*s);
  }
  return out;
}

void Bridge::pages(std::size_t n) {
  impl_->broadcast(dump({{"type", "pages"}, {"n", n}}), false);
}

}  // namespace ballwheel::sim::dashboard
