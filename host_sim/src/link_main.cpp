// ballwheel-link: the host's end of the board's link (docs/link.md, "ballwheel-link").
//
//   ballwheel-link hello                     --port PORT [--baud B] [--timeout MS]
//   ballwheel-link params list
//   ballwheel-link params get NAME|ID...
//   ballwheel-link params set NAME=VALUE...  (1..4, all or none; checked against the table first)
//   ballwheel-link params save | defaults
//   ballwheel-link arm | disarm | reset | zero | start [--decimation D]
//   ballwheel-link commands CMD...           (a burst: every command sent at once, every ack awaited)
//   ballwheel-link counters
//   ballwheel-link record --out DIR [--duration S] [--start] [--decimation D] [--disarm]
//                         [--live-udp HOST:PORT] [--no-plots]
//   ballwheel-link rig place THETA1|tap [RAD_S]|fault NAME|clear|status  (the virtual rig only)
//   ballwheel-link dashboard [--http HOST:PORT] [--results DIR]  (a live page: docs/dashboard.md)
// PORT: a serial device (/dev/ttyUSB0; --baud, default 921600) or tcp:HOST:PORT
// (the emulator: qemu-system-arm ... -serial tcp:127.0.0.1:PORT,server).
//
// Each subcommand is an options struct, a function that declares its options,
// and a function that runs it; guarded() maps what a run throws to the exit
// code: 0 done, 2 bad input (one printable line naming the input; nothing
// sent), 1 a failure of the link (the port missing or busy, no answer within
// --timeout, the board closed it, an answer that breaks the protocol) or of
// writing the result, 3 the board refused (a Nack with its reason and bound,
// a refused command or arm, in a burst any one of them), 4 (record) the
// recording is written but gnuplot refused a figure, 128 + N a recording
// stopped by signal N (the board's telemetry stopped, disarmed with --disarm;
// --out unchanged). docs/link.md lists them.
// --out is prepared (resolved, checked, locked) before the board is asked
// for anything (result_directory.hpp).
#include <CLI/CLI.hpp>
#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iomanip>
#include <iostream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameter_store.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/hal/board.hpp"
#include "ballwheel/sim/cli_subcommands.hpp"
#include "ballwheel/sim/input_checks.hpp"
#include "ballwheel/sim/link_client.hpp"
#include "ballwheel/sim/link_record.hpp"
#include "ballwheel/sim/link_transport.hpp"
#include "ballwheel/sim/result_directory.hpp"
#include "ballwheel/sim/scenario.hpp"
#include "dashboard/dashboard_command.hpp"
#include "rig/rig_link_command.hpp"

namespace {

using namespace ballwheel::sim;
namespace link = ballwheel::link;
namespace fw = ballwheel::firmware;
using std::chrono::milliseconds;

constexpr int kFailure = 1;
constexpr int kBadInput = 2;
constexpr int kRefused = 3;
constexpr int kPlotFailed = 4;
constexpr int kSignalled = 128;  ///< + the signal's number

class BadInput : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// The board said no: exit 3 with its message.
class Refused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// A signal stopped the command after it put the board in a safe state: exit 128 + the signal.
class Interrupted : public std::runtime_error {
 public:
  Interrupted(const std::string& what, int sig) : std::runtime_error(what), signal_(sig) {}
  [[nodiscard]] int signal() const { return signal_; }

 private:
  int signal_;
};

template <typename Body>
int guarded(Body&& body) {
  int code = kFailure;
  try {
    code = body();
  } catch (const BadInput& e) {
    std::cerr << "ballwheel-link: error: " << printable_line(e.what()) << "\n";
    code = kBadInput;
  } catch (const std::invalid_argument& e) {
    std::cerr << "ballwheel-link: error: " << printable_line(e.what()) << "\n";
    code = kBadInput;
  } catch (const ScenarioError& e) {  // an option's value (parse_integer_option)
    std::cerr << "ballwheel-link: error: " << printable_line(e.what()) << "\n";
    code = kBadInput;
  } catch (const OutputDirError& e) {
    std::cerr << "ballwheel-link: error: " << printable_line(e.what()) << "\n";
    code = kBadInput;
  } catch (const Refused& e) {
    std::cerr << "ballwheel-link: refused: " << printable_line(e.what()) << "\n";
    code = kRefused;
  } catch (const Interrupted& e) {
    std::cerr << "ballwheel-link: interrupted: " << printable_line(e.what()) << "\n";
    code = kSignalled + e.signal();
  } catch (const std::exception& e) {
    std::cerr << "ballwheel-link: failed: " << printable_line(e.what()) << "\n";
    code = kFailure;
  }
  if (!flush_stdout()) {
    std::cerr << "ballwheel-link: failed: cannot write to standard output: " << std::strerror(errno) << "\n";
    return kFailure;
  }
  return code;
}

// ---------------------------------------------------------------- connection
struct ConnOptions {
  std::string port;
  std::string baud_text = "921600";
  std::string timeout_text = "2000";
};

void add_conn(CLI::App* cmd, ConnOptions& o) {
  cmd->add_option("--port", o.port, "serial device (/dev/ttyUSB0) or tcp:HOST:PORT (the emulator)")->required();
  cmd->add_option("--baud", o.baud_text, "serial baud rate, 50..4000000 (default 921600, the board's)");
  cmd->add_option("--timeout", o.timeout_text, "how long any answer may take [ms], 10..60000 (default 2000)");
}

struct Session {
  std::unique_ptr<Transport> transport;
  std::unique_ptr<LinkClient> client;
  link::Hello hello{};
};

Session open_session(const ConnOptions& o) {
  const auto baud = static_cast<std::uint32_t>(parse_integer_option(o.baud_text, "--baud", 50, 4000000));
  const milliseconds timeout(parse_integer_option(o.timeout_text, "--timeout", 10, 60000));
  Session s;
  s.transport = open_transport(o.port, baud, timeout);
  s.client = std::make_unique<LinkClient>(*s.transport, timeout);
  s.hello = s.client->connect();
  if (s.hello.protocol_version != link::kProtocolVersion) {
    throw ballwheel::sim::LinkError(o.port + ": the board speaks protocol " + std::to_string(s.hello.protocol_version) +
                                    ", this tool " + std::to_string(link::kProtocolVersion));
  }
  return s;
}

/// The host's bad-frame line, on stderr, whenever something was discarded.
void report_bad_frames(const LinkClient& c) {
  if (c.counters().bad_frames() > 0 || c.counters().lost_frames > 0) {
    std::cerr << "ballwheel-link: " << c.counters().line() << "\n";
  }
}

std::string hex32(std::uint32_t v) {
  std::ostringstream o;
  o << "0x" << std::hex << std::setw(8) << std::setfill('0') << v;
  return o.str();
}

/// The shortest text that reads back to the same float (0.15, not 0.150000006).
std::string value_text(float v, std::uint8_t type) {
  if (type != static_cast<std::uint8_t>(fw::ParamType::kFloat) && std::isfinite(v) && std::abs(v) < 1e9F) {
    return std::to_string(static_cast<long>(v));
  }
  std::array<char, 32> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return {buf.data(), res.ptr};
}

// ---------------------------------------------------------------- hello
/// "hse_pll, core 168.000 MHz, tick 1000.000 Hz, link 923077 baud (+0.16 %)".
std::string clock_text(const link::Hello& h) {
  static constexpr const char* kSources[] = {"unknown", "hse_pll (the crystal)", "hsi_pll (the crystal failed)",
                                             "hsi (no PLL)"};
  std::ostringstream o;
  o << (h.clock_source < 4 ? kSources[h.clock_source] : "unknown") << std::fixed << std::setprecision(3);
  if (h.core_clock_hz != 0U) o << ", core " << h.core_clock_hz * 1e-6 << " MHz";
  o << ", tick " << (h.tick_rate_millihz == 0U ? std::string("none") : "");
  if (h.tick_rate_millihz != 0U) o << h.tick_rate_millihz * 1e-3 << " Hz";
  if (h.uart_baud != 0U) {
    const double error = (static_cast<double>(h.uart_baud) - ballwheel::hal::kHostLink.baud) / ballwheel::hal::kHostLink.baud * 100.0;
    o << ", link " << h.uart_baud << " baud (" << std::showpos << std::setprecision(2) << error << std::noshowpos
      << " %" << ((h.board_flags & link::kBoardBaudOk) != 0U ? "" : ", beyond the tolerance") << ")";
  }
  return o.str();
}

std::string arming_text(const link::Hello& h) {
  if ((h.board_flags & link::kBoardClockPlanned) != 0U) return "allowed: the planned clock";
  if ((h.board_flags & link::kBoardClockCheckWaived) != 0U) {
    return "allowed on any clock: an emulator or PIL image (no clock tree under QEMU; no motor in PIL)";
  }
  return "refused: not the planned clock (the crystal through the PLL at 168 MHz, the 1 kHz tick, the baud)";
}

int run_hello(const ConnOptions& o) {
  Session s = open_session(o);
  const link::Hello& h = s.hello;
  std::cout << "image       " << printable_line(h.image_name.view()) << " (git " << printable_line(h.git_hash.view())
            << ", " << printable_line(h.build_type.view()) << "), protocol " << int{h.protocol_version} << "\n"
            << "port        " << s.transport->name() << "\n"
            << "uptime      " << h.uptime_ticks << " ticks of " << h.tick_period_us << " us\n"
            << "reset cause " << printable_line(h.reset_cause.view()) << "\n"
            << "parameters  " << h.param_count << " from " << param_source_text(h.param_source) << " (generation "
            << h.param_generation << ", "
            << (h.param_load_detail <= 3 ? fw::to_string(static_cast<fw::LoadDetail>(h.param_load_detail)) : "unknown")
            << "), set hash " << hex32(h.param_set_hash) << "\n"
            << "telemetry   " << (h.log_decimation == 0 ? std::string("off") : "every " + std::to_string(h.log_decimation) + " ticks")
            << "\n"
            << "last fault  " << (h.last_fault.valid ? "a fault record from the previous boot (pc " + hex32(h.last_fault.pc) + ")"
                                                     : std::string("none"))
            << "\n"
            << "clock       " << clock_text(h) << "\n"
            << "arming      " << arming_text(h) << "\n"
            << "supply      "
            << ((h.board_flags & link::kBoardSupplyLowAtBoot) != 0U
                    ? "low at boot: below the PVD's 2.8 V (the loop refuses to arm while it stays low)"
                    : "not low at boot")
            << "\n";
  report_bad_frames(*s.client);
  return 0;
}

// ---------------------------------------------------------------- params
struct ParamsOptions {
  ConnOptions conn;
  std::vector<std::string> args;
};

link::ParamSelector selector(const std::string& text) {
  link::ParamSelector sel{};
  if (text.empty() || text.size() > link::kMaxNameLength) {
    throw BadInput("parameter " + quote_input(text) + ": a name of 1.." + std::to_string(link::kMaxNameLength) +
                   " characters or an id");
  }
  unsigned id = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), id);
  if (ec == std::errc() && ptr == text.data() + text.size()) {
    if (id == 0 || id > 65535) throw BadInput("parameter id " + quote_input(text) + ": must be 1..65535");
    sel.id = static_cast<std::uint16_t>(id);
  } else {
    sel.name.assign(text);
  }
  return sel;
}

std::string param_name(const link::ParamSelector& sel) {
  if (sel.id != 0) {
    const auto* row = fw::find_parameter<float>(sel.id);
    return row != nullptr ? std::string(row->name) : "id " + std::to_string(sel.id);
  }
  return std::string(sel.name.view());
}

/// The value, with its name for an enum this host knows ("2 lqr").
std::string enum_value_text(const link::ParamInfo& p) {
  std::string text = value_text(p.value, p.type);
  const auto* row = fw::find_parameter<float>(p.id);
  if (row != nullptr && p.type == static_cast<std::uint8_t>(fw::ParamType::kEnum)) {
    const char* name = fw::choice_name(*row, p.value);
    text += std::string(" ") + (name != nullptr ? name : "(unknown to this host)");
  }
  return text;
}

void print_info(const link::ParamInfo& p) {
  std::cout << std::setw(3) << p.id << "  " << std::left << std::setw(46) << printable_line(p.name.view()) << std::right
            << " = " << std::setw(12) << enum_value_text(p) << " " << std::left << std::setw(7)
            << printable_line(p.unit.view()) << std::right << "  [" << value_text(p.minimum, p.type) << " .. "
            << value_text(p.maximum, p.type) << "], default " << value_text(p.default_value, p.type) << "\n";
}

/// NAME=VALUE, checked against this host's parameter table when it has the row.
link::ParamAssignment assignment(const std::string& text) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos) throw BadInput(quote_input(text) + ": expected NAME=VALUE");
  link::ParamAssignment a{};
  a.which = selector(text.substr(0, eq));
  const std::string value_text_in = text.substr(eq + 1);
  const auto* row = a.which.id != 0 ? fw::find_parameter<float>(a.which.id) : fw::find_parameter<float>(a.which.name.view());
  // An enum (controller.law, reference.kind) by its name, as the scenario key takes it.
  if (row != nullptr && row->type == fw::ParamType::kEnum && row->choices != nullptr) {
    for (int i = 0; i <= static_cast<int>(row->maximum); ++i) {
      if (value_text_in == row->choices[i]) {
        a.value = static_cast<float>(i);
        return a;
      }
    }
  }
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(value_text_in.data(), value_text_in.data() + value_text_in.size(), v);
  if (value_text_in.empty() || ec != std::errc() || ptr != value_text_in.data() + value_text_in.size() || !std::isfinite(v)) {
    std::string names;
    if (row != nullptr && row->type == fw::ParamType::kEnum && row->choices != nullptr) {
      for (int i = 0; i <= static_cast<int>(row->maximum); ++i) names += std::string(names.empty() ? "" : ", ") + row->choices[i];
      throw BadInput(quote_input(text) + ": " + std::string(row->name) + " is one of " + names + " (or its number 0.." +
                     std::to_string(static_cast<int>(row->maximum)) + ")");
    }
    throw BadInput(quote_input(text) + ": the value is not a finite number");
  }
  a.value = static_cast<float>(v);
  if (row != nullptr) {
    const fw::ParamCheck<float> c = fw::check_value(*row, a.value);
    if (!c.ok()) {
      std::ostringstream m;
      m << quote_input(text) << ": " << row->name << " " << fw::to_string(c.error);
      if (c.error == fw::ParamError::kBelowMinimum || c.error == fw::ParamError::kAboveMaximum) {
        m << " " << c.bound << " " << row->unit;
      }
      m << " (range " << row->minimum << " .. " << row->maximum << " " << row->unit << ", type "
        << fw::to_string(row->type) << "); nothing sent";
      throw BadInput(m.str());
    }
  }
  // A name this host does not know goes to the board as it is: a newer image may have it.
  return a;
}

int run_params(const std::string& verb, const ParamsOptions& o) {
  if ((verb == "get" || verb == "set") && o.args.empty()) throw BadInput("params " + verb + ": name at least one parameter");
  std::vector<link::ParamAssignment> sets;
  if (verb == "set") {
    if (o.args.size() > 4) throw BadInput("params set: at most 4 values at once (they are set all or none)");
    for (const std::string& a : o.args) sets.push_back(assignment(a));
    // One value per parameter: by name and by id alike (which of two would win is the board's order, not the user's).
    for (std::size_t i = 0; i < sets.size(); ++i) {
      for (std::size_t j = 0; j < i; ++j) {
        if (param_name(sets[i].which) == param_name(sets[j].which)) {
          throw BadInput("params set: " + printable_line(param_name(sets[i].which)) + " is given twice (" +
                         quote_input(o.args[j]) + ", " + quote_input(o.args[i]) + "); nothing sent");
        }
      }
    }
  }
  std::vector<link::ParamSelector> gets;
  if (verb == "get") {
    for (const std::string& a : o.args) gets.push_back(selector(a));
  }
  Session s = open_session(o.conn);
  LinkClient& c = *s.client;
  int code = 0;
  if (verb == "list") {
    link::ParamListEnd end{};
    const std::vector<link::ParamInfo> rows = c.list_parameters(&end);
    for (const link::ParamInfo& p : rows) print_info(p);
    std::cout << rows.size() << " parameters, set hash " << hex32(end.param_set_hash) << "\n";
  } else if (verb == "get") {
    for (const link::ParamSelector& sel : gets) {
      link::ParamGetRequest r{};
      r.which = sel;
      const Answer<link::ParamInfo> a = c.request<link::ParamInfo>(r);
      if (const auto* n = std::get_if<link::Nack>(&a)) {
        std::cerr << "ballwheel-link: refused: params get " << printable_line(param_name(sel)) << ": " << nack_text(*n) << "\n";
        code = kRefused;
        continue;
      }
      print_info(std::get<link::ParamInfo>(a));
    }
  } else if (verb == "set") {
    link::ParamSetRequest r{};
    for (const link::ParamAssignment& a : sets) (void)r.values.push_back(a);
    const Answer<link::ParamSetAck> a = c.request<link::ParamSetAck>(r);
    if (const auto* n = std::get_if<link::Nack>(&a)) {
      std::string what;
      for (const std::string& t : o.args) what += (what.empty() ? "" : " ") + t;
      throw Refused("params set " + what + ": " + nack_text(*n) + "; nothing changed");
    }
    const auto& ack = std::get<link::ParamSetAck>(a);
    std::cout << "set " << int{ack.count} << " value(s); in the loop from tick " << ack.tick << "; set hash "
              << hex32(ack.param_set_hash) << " (not saved: params save)\n";
  } else if (verb == "save") {
    // The board erases a flash sector meanwhile, deaf to the link: its answer
    // may take up to link::kParamSaveMaxMs beyond the usual round trip.
    const Answer<link::ParamSaveAck> a =
        c.await<link::ParamSaveAck>(c.send(link::ParamSaveRequest{}), milliseconds(link::kParamSaveMaxMs));
    if (const auto* n = std::get_if<link::Nack>(&a)) throw Refused("params save: " + nack_text(*n));
    const auto& ack = std::get<link::ParamSaveAck>(a);
    std::cout << "saved to flash slot " << int{ack.slot} << ", generation " << ack.generation << ", set hash "
              << hex32(ack.param_set_hash) << "\n";
  } else if (verb == "defaults") {
    const Answer<link::ParamSetAck> a = c.request<link::ParamSetAck>(link::ParamDefaultsRequest{});
    if (const auto* n = std::get_if<link::Nack>(&a)) throw Refused("params defaults: " + nack_text(*n));
    const auto& ack = std::get<link::ParamSetAck>(a);
    std::cout << "every parameter at its default from tick " << ack.tick << "; set hash " << hex32(ack.param_set_hash)
              << " (not saved: params save)\n";
  }
  report_bad_frames(c);
  return code;
}

// ---------------------------------------------------------------- commands
std::optional<link::Command> command_of(const std::string& word) {
  for (std::uint8_t i = 1; i <= link::kCommandCount; ++i) {
    const auto c = static_cast<link::Command>(i);
    if (word == command_name(c)) return c;
  }
  return std::nullopt;
}

struct CommandOptions {
  ConnOptions conn;
  std::string decimation_text = "1";
  std::vector<std::string> words;  ///< commands: the burst
};

std::uint16_t decimation_of(const std::string& text) {
  return static_cast<std::uint16_t>(parse_integer_option(text, "--decimation", 1, link::kMaxDecimation));
}

int run_command(link::Command cmd, const CommandOptions& o) {
  const std::uint16_t arg = cmd == link::Command::kStartExperiment ? decimation_of(o.decimation_text) : 0;
  Session s = open_session(o.conn);
  link::CommandRequest r{};
  r.command = static_cast<std::uint8_t>(cmd);
  r.arg = arg;
  const Answer<link::CommandAck> a = command_answer(*s.client, s.client->send(r), cmd);
  if (const auto* n = std::get_if<link::Nack>(&a)) throw Refused(std::string(command_name(cmd)) + ": " + nack_text(*n));
  std::ostringstream line;
  const bool ok = describe(std::get<link::CommandAck>(a), line);
  report_bad_frames(*s.client);
  if (!ok) throw Refused(line.str());
  std::cout << line.str() << "\n";
  return 0;
}

int run_commands(const CommandOptions& o) {
  std::vector<link::Command> cmds;
  for (const std::string& w : o.words) {
    const auto c = command_of(w);
    if (!c) throw BadInput("commands: " + quote_input(w) + " is not one of arm, disarm, reset, zero, start");
    cmds.push_back(*c);
  }
  if (cmds.empty() || cmds.size() > 1000) throw BadInput("commands: name 1..1000 commands");
  Session s = open_session(o.conn);
  std::vector<std::uint16_t> seqs;
  for (const link::Command c : cmds) {  // all at once: the board queues them
    link::CommandRequest r{};
    r.command = static_cast<std::uint8_t>(c);
    seqs.push_back(s.client->send(r));
  }
  std::size_t acked = 0;
  std::size_t refused = 0;
  for (std::size_t i = 0; i < seqs.size(); ++i) {
    const Answer<link::CommandAck> a = command_answer(*s.client, seqs[i], cmds[i]);
    std::cout << std::setw(4) << i + 1 << "  ";
    if (const auto* n = std::get_if<link::Nack>(&a)) {
      std::cout << command_name(cmds[i]) << ": refused: " << nack_text(*n) << "\n";
      ++refused;
      continue;
    }
    ++acked;
    if (!describe(std::get<link::CommandAck>(a), std::cout)) ++refused;
    std::cout << "\n";
  }
  std::cout << acked << " of " << cmds.size() << " commands acknowledged in order (" << refused
            << " refused or not armed)\n";
  report_bad_frames(*s.client);
  if (refused > 0) {
    std::cerr << "ballwheel-link: refused: " << refused << " of " << cmds.size() << " commands refused or not armed\n";
    return kRefused;
  }
  return 0;
}

// ---------------------------------------------------------------- counters
int run_counters(const ConnOptions& o) {
  Session s = open_session(o);
  const link::Counters c = s.client->board_counters();
  const std::vector<std::pair<const char*, std::uint32_t>> rows{
      {"rx_bytes", c.rx_bytes},           {"frames_ok", c.frames_ok},
      {"cobs_errors", c.cobs_errors},     {"too_short (truncated)", c.too_short},
      {"crc_errors (corrupted)", c.crc_errors}, {"oversized", c.oversized},
      {"wrong_version", c.wrong_version}, {"unknown_message", c.unknown_message},
      {"malformed", c.malformed},         {"replayed", c.replayed},
      {"rx_overruns", c.rx_overruns},     {"telemetry_dropped", c.telemetry_dropped},
      {"tx_frames", c.tx_frames},         {"commands_received", c.commands_received},
      {"commands_applied", c.commands_applied}, {"nacks", c.nacks},
      {"tick_isr_max_cycles", c.tick_isr_max_cycles}, {"uart_isr_max_cycles", c.uart_isr_max_cycles}};
  std::cout << "what the board counted since boot:\n";
  for (const auto& [name, v] : rows) std::cout << "  " << std::left << std::setw(24) << name << std::right << v << "\n";
  report_bad_frames(*s.client);
  return 0;
}

// ---------------------------------------------------------------- record
struct RecordOptions {
  ConnOptions conn;
  std::string out_dir;
  std::string duration_text = "10";
  std::string decimation_text = "1";
  std::string live_udp;
  std::string live_every_text = "10";
  bool start = false;
  bool disarm = false;
  bool no_plots = false;
  bool quiet = false;
};

/// JSON samples to PlotJuggler's UDP server (one datagram each, its "t_s" the time stamp).
class LiveUdp {
 public:
  explicit LiveUdp(const std::string& spec) {
    const std::size_t colon = spec.rfind(':');
    if (colon == std::string::npos || colon == 0) throw BadInput("--live-udp " + quote_input(spec) + ": expected HOST:PORT");
    const std::string host = spec.substr(0, colon);
    const std::string port = spec.substr(colon + 1);
    (void)parse_integer_option(port, "--live-udp's PORT", 1, 65535);
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_DGRAM;
    addrinfo* found = nullptr;
    if (::getaddrinfo(host.c_str(), port.c_str(), &hints, &found) != 0 || found == nullptr) {
      throw BadInput("--live-udp " + quote_input(spec) + ": cannot resolve the host");
    }
    fd_ = ::socket(found->ai_family, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd_ < 0 || ::connect(fd_, found->ai_addr, found->ai_addrlen) != 0) {
      ::freeaddrinfo(found);
      throw ballwheel::sim::LinkError("--live-udp " + spec + ": " + std::strerror(errno));
    }
    ::freeaddrinfo(found);
  }
  ~LiveUdp() {
    if (fd_ >= 0) ::close(fd_);
  }
  LiveUdp(const LiveUdp&) = delete;
  LiveUdp& operator=(const LiveUdp&) = delete;

  void send(const link::Telemetry& t, double t_s) {
    nlohmann::ordered_json j = {{"t_s", t_s},
                                {"tick", t.tick},
                                {"meas_theta1_rad", t.theta1_rad},
                                {"meas_theta2_rad", t.theta2_rad},
                                {"est_theta1dot_rad_s", t.theta1_dot_rad_s},
                                {"est_theta2dot_rad_s", t.theta2_dot_rad_s},
                                {"est_N_N", t.normal_force_n},
                                {"law_V", t.law_v},
                                {"cmd_V", t.commanded_v},
                                {"mode", t.mode},
                                {"fault", t.fault}};
    const std::string text = j.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
    if (::send(fd_, text.data(), text.size(), MSG_DONTWAIT | MSG_NOSIGNAL) < 0) ++failed_;  // nobody listening: fine
  }
  [[nodiscard]] std::uint64_t failed() const { return failed_; }

 private:
  int fd_ = -1;
  std::uint64_t failed_ = 0;
};

const char* mode_text(std::uint8_t m) { return m <= 2 ? fw::to_string(static_cast<fw::Mode>(m)) : "?"; }

int run_record(const RecordOptions& o) {
  const double duration_s = [&] {
    double d = 0.0;
    const auto [ptr, ec] = std::from_chars(o.duration_text.data(), o.duration_text.data() + o.duration_text.size(), d);
    if (o.duration_text.empty() || ec != std::errc() || ptr != o.duration_text.data() + o.duration_text.size() ||
        !(d > 0.0 && d <= 3600.0)) {
      throw BadInput("--duration " + quote_input(o.duration_text) + ": must be a number of seconds in (0, 3600]");
    }
    return d;
  }();
  const std::uint16_t decimation = decimation_of(o.decimation_text);
  // At least one tick (the board's period; its nominal one before its Hello says).
  const auto ticks_in = [&](double period_s) { return static_cast<std::uint64_t>(std::llround(duration_s / period_s)); };
  const auto too_short = [&](double period_s) {
    return BadInput("--duration " + quote_input(o.duration_text) + ": shorter than one tick of the board (" +
                    shortest(period_s) + " s): nothing to record");
  };
  if (ticks_in(static_cast<double>(ballwheel::hal::kBoard.tick_period_s)) < 1) {
    throw too_short(static_cast<double>(ballwheel::hal::kBoard.tick_period_s));
  }
  const auto live_every = static_cast<std::uint32_t>(parse_integer_option(o.live_every_text, "--live-every", 1, 1000));
  std::optional<LiveUdp> udp;
  if (!o.live_udp.empty()) udp.emplace(o.live_udp);
  ResultDirectory out(o.out_dir, record_result_kind(), &std::cerr);  // before the board is asked for anything
  // From here a SIGINT, SIGTERM or SIGHUP ends the recording the way its end
  // does (telemetry off, --disarm), then unwinds: --out stays as it was.
  const SignalDeferral deferral;

  Session s = open_session(o.conn);
  LinkClient& c = *s.client;
  Recording rec;
  rec.port = s.transport->name();
  rec.hello = s.hello;
  rec.decimation = decimation;
  rec.started = o.start;
  link::ParamListEnd end{};
  rec.parameters = c.list_parameters(&end);
  rec.param_set_hash = end.param_set_hash;
  rec.board_before = c.board_counters();

  const double T = s.hello.tick_period_us == 0 ? 0.001 : s.hello.tick_period_us * 1e-6;
  const std::uint64_t want_ticks = ticks_in(T);
  if (want_ticks < 1) throw too_short(T);
  std::uint32_t first_tick = 0;
  bool logging = false;
  std::uint32_t log_from = 0;
  c.on_telemetry([&](const link::Telemetry& t, std::uint16_t seq) {
    if (!logging || static_cast<std::int32_t>(t.tick - log_from) < 0) return;  // from before this recording
    if (!rec.samples.empty() && static_cast<std::int32_t>(t.tick - first_tick) >= 0 && t.tick - first_tick >= want_ticks) {
      return;
    }
    add_sample(rec, {t, seq});  // in tick order, whatever order the board sent
    first_tick = rec.samples.front().telemetry.tick;
    if (udp && static_cast<std::int32_t>(t.tick - first_tick) >= 0 && (t.tick - first_tick) % live_every == 0) {
      udp->send(t, static_cast<double>(t.tick - first_tick) * T);
    }
  });
  // If anything fails from here on (the link, a refused start), the board is
  // asked, without waiting, to stop its telemetry and, with --disarm, to
  // disarm: the next command then finds a quiet link.
  struct StopOnError {
    LinkClient& c;
    bool disarm;
    bool done = false;
    StopOnError(LinkClient& client, bool disarm_too) : c(client), disarm(disarm_too) {}
    StopOnError(const StopOnError&) = delete;
    StopOnError& operator=(const StopOnError&) = delete;
    ~StopOnError() {
      if (done) return;
      try {
        (void)c.send(link::LogControl{});
        if (disarm) {
          link::CommandRequest d{};
          d.command = static_cast<std::uint8_t>(link::Command::kDisarm);
          (void)c.send(d);
        }
      } catch (const std::exception&) {  // the link itself failed: nothing more can be sent
      }
    }
  } stop_on_error{c, o.disarm};
  if (o.start) {
    link::CommandRequest r{};
    r.command = static_cast<std::uint8_t>(link::Command::kStartExperiment);
    r.arg = decimation;
    logging = true;
    log_from = 0;
    const Answer<link::CommandAck> a = command_answer(c, c.send(r), link::Command::kStartExperiment);
    if (const auto* n = std::get_if<link::Nack>(&a)) throw Refused("record --start: " + nack_text(*n));
    rec.start_ack = std::get<link::CommandAck>(a);
    log_from = rec.start_ack->tick;
    std::ostringstream line;
    if (!describe(*rec.start_ack, line)) std::cerr << "ballwheel-link: record: " << line.str() << " (recording anyway)\n";
  } else {
    link::LogControl r{};
    r.decimation = decimation;
    logging = true;
    const Answer<link::LogAck> a = c.await<link::LogAck>(c.send(r));
    if (const auto* n = std::get_if<link::Nack>(&a)) throw Refused("record: log control: " + nack_text(*n));
    log_from = std::get<link::LogAck>(a).tick;
  }
  // Drop what arrived before the log's first tick.
  std::erase_if(rec.samples, [&](const RecordedSample& x) { return static_cast<std::int32_t>(x.telemetry.tick - log_from) < 0; });
  if (!rec.samples.empty()) first_tick = rec.samples.front().telemetry.tick;

  const bool tty = ::isatty(STDERR_FILENO) == 1;
  auto last_live = std::chrono::steady_clock::now();
  auto last_sample = last_live;
  std::size_t seen = rec.samples.size();
  const auto live = [&](bool final) {
    const link::Telemetry* t = rec.samples.empty() ? nullptr : &rec.samples.back().telemetry;
    std::ostringstream l;
    l << "record: " << (t != nullptr ? t->tick - first_tick + 1 : 0) << "/" << want_ticks << " ticks, "
      << missing_ticks(rec) << " missing, mode " << (t != nullptr ? mode_text(t->mode) : "-") << ", fault "
      << (t != nullptr && t->fault != 0 ? fw::to_string(static_cast<fw::FaultReason>(t->fault)) : "none")
      << ", bad frames " << c.counters().bad_frames();
    if (o.quiet && !final) return;
    if (tty) {
      std::cerr << "\r" << l.str() << "   " << (final ? "\n" : "") << std::flush;
    } else {
      std::cerr << l.str() << "\n";
    }
  };
  for (;;) {
    if (SignalDeferral::pending() != 0) break;
    c.pump(milliseconds(20));
    const auto now = std::chrono::steady_clock::now();
    if (rec.samples.size() != seen) {
      seen = rec.samples.size();
      last_sample = now;
    }
    if (!rec.samples.empty() && rec.samples.back().telemetry.tick - first_tick + decimation >= want_ticks) break;
    if (now - last_sample > c.reply_timeout()) {
      throw ballwheel::sim::LinkError(rec.port + ": telemetry stopped after " + std::to_string(rec.samples.size()) +
                                      " samples (nothing for " + std::to_string(c.reply_timeout().count()) + " ms)");
    }
    if (now - last_live >= milliseconds(tty ? 200 : 1000)) {
      live(false);
      last_live = now;
    }
  }
  logging = false;
  {
    link::LogControl r{};
    r.decimation = 0;
    const Answer<link::LogAck> a = c.await<link::LogAck>(c.send(r));
    if (std::holds_alternative<link::Nack>(a)) std::cerr << "ballwheel-link: record: the board refused to stop its telemetry\n";
  }
  if (o.disarm) {
    link::CommandRequest r{};
    r.command = static_cast<std::uint8_t>(link::Command::kDisarm);
    (void)command_answer(c, c.send(r), link::Command::kDisarm);
  }
  stop_on_error.done = true;
  if (const int sig = SignalDeferral::pending(); sig != 0) {
    live(true);
    throw Interrupted("record stopped by signal " + std::to_string(sig) + " after " + std::to_string(rec.samples.size()) +
                          " samples: the board's telemetry is off" + (o.disarm ? ", the board disarmed" : "") +
                          "; " + o.out_dir + " is as it was",
                      sig);
  }
  rec.board_after = c.board_counters();
  rec.host = c.counters();
  live(true);
  const WriteOutcome written = write_recording(out, rec, !o.no_plots, &std::cerr);
  std::cerr << "ballwheel-link: " << c.counters().line() << "; missing ticks: " << missing_ticks(rec)
            << "; telemetry the board dropped: " << rec.board_after.telemetry_dropped - rec.board_before.telemetry_dropped
            << "\n";
  if (rec.out_of_order != 0 || rec.duplicate_ticks != 0) {
    std::cerr << "ballwheel-link: record: the board sent " << rec.out_of_order << " samples out of tick order (put in "
              << "their place) and " << rec.duplicate_ticks << " of a tick already recorded (dropped)\n";
  }
  for (const std::string& r : rejected_parameters(rec)) {
    std::cerr << "ballwheel-link: record: the board lists " << printable_line(r)
              << ": outside this host's table, not used for the summary\n";
  }
  if (!written.ok()) {
    std::cerr << "ballwheel-link: record: " << printable_line(written.line()) << "\n";
    return kPlotFailed;
  }
  if (!o.quiet) {
    std::cout << "ballwheel-link: recorded " << rec.samples.size() << " samples (" << duration_s << " s at decimation "
              << decimation << ") from " << rec.port << "\n"
              << "  " << o.out_dir << "/trajectory.csv\n"
              << "  " << o.out_dir << "/summary.json\n";
    if (!o.no_plots) std::cout << "  " << o.out_dir << "/{theta1,theta2,voltage,normal_force}.png\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ballwheel-link: talk to the ball-and-wheel board (or its emulator) over its link"};
  app.require_subcommand(1);

  ConnOptions hello_opts;
  CLI::App* hello = app.add_subcommand("hello", "what the board is: image, uptime, where its parameters came from");
  add_conn(hello, hello_opts);

  ParamsOptions params_opts;
  CLI::App* params = app.add_subcommand("params", "list, get, set, save the board's parameters");
  params->require_subcommand(1);
  std::vector<std::pair<std::string, CLI::App*>> params_verbs;
  for (const char* verb : {"list", "get", "set", "save", "defaults"}) {
    const std::string v(verb);
    CLI::App* sub = params->add_subcommand(
        v, v == "list"  ? "every parameter: id, name, value, unit, range, default"
           : v == "get" ? "NAME|ID...: the parameters' values"
           : v == "set" ? "NAME=VALUE... (1..4, all or none; checked against the table here first)"
           : v == "save" ? "write the set in use to flash (while idle)"
                         : "every parameter back to its default (in RAM)");
    add_conn(sub, params_opts.conn);
    if (v == "get" || v == "set") sub->add_option("args", params_opts.args, v == "get" ? "NAME or ID" : "NAME=VALUE");
    params_verbs.emplace_back(v, sub);
  }

  CommandOptions cmd_opts;
  std::vector<std::pair<link::Command, CLI::App*>> command_apps;
  for (std::uint8_t i = 1; i <= link::kCommandCount; ++i) {
    const auto c = static_cast<link::Command>(i);
    const char* help = c == link::Command::kArm          ? "arm the loop (refused outside the arming window, with the reason)"
                       : c == link::Command::kDisarm     ? "back to idle, motor at 0 V"
                       : c == link::Command::kResetFault ? "clear a latched fault"
                       : c == link::Command::kZeroWheel  ? "take the wheel's angle now as theta2 = 0"
                                                         : "zero, arm and start the telemetry in one tick";
    CLI::App* sub = app.add_subcommand(command_name(c), help);
    add_conn(sub, cmd_opts.conn);
    if (c == link::Command::kStartExperiment) {
      sub->add_option("--decimation", cmd_opts.decimation_text, "telemetry every D ticks, 1..1000 (default 1)");
    }
    command_apps.emplace_back(c, sub);
  }
  CLI::App* commands = app.add_subcommand("commands", "send CMD... (arm, disarm, reset, zero, start) in one burst; print every ack");
  add_conn(commands, cmd_opts.conn);
  commands->add_option("words", cmd_opts.words, "the commands, in order")->required();

  ConnOptions counters_opts;
  CLI::App* counters = app.add_subcommand("counters", "what the board counted on the link since boot");
  add_conn(counters, counters_opts);

  RecordOptions rec_opts;
  CLI::App* record = app.add_subcommand("record", "record the board's telemetry: trajectory.csv, summary.json, plots");
  add_conn(record, rec_opts.conn);
  record->add_option("--out", rec_opts.out_dir, "result directory (replaced only if it is a previous recording)")->required();
  record->add_option("--duration", rec_opts.duration_text, "seconds of board time to record, (0, 3600] (default 10)");
  record->add_option("--decimation", rec_opts.decimation_text, "one sample every D ticks, 1..1000 (default 1)");
  record->add_flag("--start", rec_opts.start, "zero the wheel, arm and start logging in one tick (the experiment)");
  record->add_flag("--disarm", rec_opts.disarm, "disarm at the end");
  record->add_option("--live-udp", rec_opts.live_udp, "stream JSON samples to HOST:PORT (PlotJuggler's UDP server)");
  record->add_option("--live-every", rec_opts.live_every_text, "one UDP sample every N ticks, 1..1000 (default 10)");
  record->add_flag("--no-plots", rec_opts.no_plots, "skip the PNG plots");
  record->add_flag("--quiet", rec_opts.quiet, "no live line, nothing on stdout on success");

  ballwheel::sim::rig::RigLinkOptions rig_opts;
  const CLI::App* rig = ballwheel::sim::rig::add_rig_link_command(app, rig_opts);
  ballwheel::sim::dashboard::DashboardCommandOptions dash_opts;
  const CLI::App* dash = ballwheel::sim::dashboard::add_dashboard_command(app, dash_opts);

  const int parsed = guarded([&] {
    if (const auto unknown = unknown_subcommand(app, argc, argv, "ballwheel-link")) throw BadInput(*unknown);
    try {
      app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
      return app.exit(e) == 0 ? -1 : kBadInput;
    } catch (const CLI::CallForAllHelp& e) {
      return app.exit(e) == 0 ? -1 : kBadInput;
    } catch (const CLI::ParseError& e) {
      std::string what = e.what();
      std::replace(what.begin(), what.end(), '\n', ' ');
      throw BadInput(what + " (ballwheel-link --help)");
    }
    return 0;
  });
  if (parsed == -1) return 0;
  if (parsed != 0) return parsed;

  if (hello->parsed()) return guarded([&] { return run_hello(hello_opts); });
  for (const auto& [verb, sub] : params_verbs) {
    if (sub->parsed()) return guarded([&, v = verb] { return run_params(v, params_opts); });
  }
  for (const auto& [c, sub] : command_apps) {
    if (sub->parsed()) return guarded([&, cmd = c] { return run_command(cmd, cmd_opts); });
  }
  if (commands->parsed()) return guarded([&] { return run_commands(cmd_opts); });
  if (counters->parsed()) return guarded([&] { return run_counters(counters_opts); });
  if (record->parsed()) return guarded([&] { return run_record(rec_opts); });
  if (rig->parsed()) return guarded([&] { return ballwheel::sim::rig::run_rig_link_command(rig_opts); });
  if (dash->parsed()) return guarded([&] { return ballwheel::sim::dashboard::run_dashboard_command(dash_opts); });
  return kBadInput;
}
