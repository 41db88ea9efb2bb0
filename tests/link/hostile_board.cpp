// A fake board for ballwheel-link's tests of what it must not trust: it speaks
// the link protocol (firmware/include/ballwheel/link/, the real encoder and
// deframer) behind a loopback TCP socket, with no loop behind it, and
// misbehaves on request the ways a buggy, newer or hostile board could:
//
//   hostile_board [--param ID=VALUE]...     list parameter ID with this value (1e6, -1, 3, nan, ...)
//                 [--param-name ID=HEX]...  ... with this name (hex bytes: non-UTF-8, control characters)
//                 [--image-name HEX]        Hello's image name (hex bytes)
//                 [--param-count N]         every ParamInfo's count field (60000)
//                 [--sample FIELD=VALUE]... every telemetry sample's field: theta1, theta2,
//                                           normal_force, law_v, commanded_v, mode, fault (nan, -inf, ...)
//                 [--swap-ticks K]          every K-th pair of samples goes out in swapped order
//                 [--ack-other-command]     a CommandAck names another command than the request's
//                 [--arm-result N]          the ArmResult of arm and start (default 1, armed)
//                 [--mid-frame]             each connection starts with the second half of a frame
//                 [--max-seconds S]         exit after S seconds (default 60)
//
// Prints "port N" on stdout once it listens (127.0.0.1, an ephemeral port),
// then one line per request it takes ("rx command 2", "rx log 0", "rx hello",
// ...) so that a test sees what the tool sent. Its state (the telemetry's
// decimation, armed or not) persists between connections, as a board's does.
// Telemetry runs on a 1 kHz tick counter of the wall clock (uptime in ms).
//
// Test code only; never a model of the board's behaviour beyond the frames.
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"

namespace {

namespace fw = ballwheel::firmware;
namespace link = ballwheel::link;

struct Options {
  std::map<std::uint16_t, float> values;
  std::map<std::uint16_t, std::string> names;
  std::string image_name = "hostile_board";
  int param_count = -1;  ///< -1: the real count
  std::map<std::string, float> sample;
  unsigned swap_ticks = 0;
  bool ack_other_command = false;
  std::uint8_t arm_result = static_cast<std::uint8_t>(fw::ArmResult::kArmed);
  bool mid_frame = false;
  double max_seconds = 60.0;
};

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr, "hostile_board: %s\n", why.c_str());
  std::exit(2);
}

std::string from_hex(const std::string& hex) {
  if (hex.size() % 2 != 0) usage("odd hex " + hex);
  std::string out;
  for (std::size_t i = 0; i < hex.size(); i += 2) {
    out.push_back(static_cast<char>(std::strtoul(hex.substr(i, 2).c_str(), nullptr, 16)));
  }
  return out;
}

/// "ID=REST" -> (ID, REST)
std::pair<std::uint16_t, std::string> id_and(const std::string& arg) {
  const std::size_t eq = arg.find('=');
  if (eq == std::string::npos) usage("expected ID=VALUE: " + arg);
  return {static_cast<std::uint16_t>(std::strtoul(arg.substr(0, eq).c_str(), nullptr, 10)), arg.substr(eq + 1)};
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(k + " needs a value");
      return argv[++i];
    };
    if (k == "--param") {
      const auto [id, v] = id_and(value());
      o.values[id] = std::strtof(v.c_str(), nullptr);
    } else if (k == "--param-name") {
      const auto [id, v] = id_and(value());
      o.names[id] = from_hex(v);
    } else if (k == "--image-name") {
      o.image_name = from_hex(value());
    } else if (k == "--param-count") {
      o.param_count = std::atoi(value().c_str());
    } else if (k == "--sample") {
      const std::string a = value();
      const std::size_t eq = a.find('=');
      if (eq == std::string::npos) usage("expected FIELD=VALUE: " + a);
      o.sample[a.substr(0, eq)] = std::strtof(a.substr(eq + 1).c_str(), nullptr);
    } else if (k == "--swap-ticks") {
      o.swap_ticks = static_cast<unsigned>(std::strtoul(value().c_str(), nullptr, 10));
    } else if (k == "--ack-other-command") {
      o.ack_other_command = true;
    } else if (k == "--arm-result") {
      o.arm_result = static_cast<std::uint8_t>(std::strtoul(value().c_str(), nullptr, 10));
    } else if (k == "--mid-frame") {
      o.mid_frame = true;
    } else if (k == "--max-seconds") {
      o.max_seconds = std::strtod(value().c_str(), nullptr);
    } else {
      usage("unknown option " + k);
    }
  }
  return o;
}

void say(const std::string& line) {
  std::printf("%s\n", line.c_str());
  std::fflush(stdout);
}

class Board {
 public:
  explicit Board(const Options& o) : o_(o), start_(std::chrono::steady_clock::now()) {}

  /// The uptime in ticks (1 ms each).
  [[nodiscard]] std::uint32_t now() const {
    return static_cast<std::uint32_t>(
        std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - start_).count());
  }

  /// A new connection: what goes out first.
  void connected() {
    out_.clear();
    deframer_ = link::Deframer{};
    if (o_.mid_frame) {
      link::FrameBuffer f{};
      const std::size_t n = link::encode_frame(sample(now()), tx_seq_++, f);
      out_.insert(out_.end(), f.begin() + static_cast<std::ptrdiff_t>(n / 2), f.begin() + static_cast<std::ptrdiff_t>(n));
    }
  }

  void received(const std::uint8_t* bytes, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      if (deframer_.push(bytes[i]) == link::DeframeStatus::kFrame) handle(deframer_.frame());
    }
  }

  /// The telemetry due up to now.
  void run_telemetry() {
    const std::uint32_t t = now();
    if (decimation_ == 0) {
      next_tick_ = t;
      return;
    }
    while (static_cast<std::int32_t>(t - next_tick_) >= 0) {
      const link::Telemetry s = sample(next_tick_);
      next_tick_ += decimation_;
      ++samples_;
      if (o_.swap_ticks != 0 && samples_ % o_.swap_ticks == 0) {
        held_ = s;  // goes out after the next one: the later tick first
        continue;
      }
      send(s);
      if (held_) {
        send(*held_);
        held_.reset();
      }
    }
  }

  std::vector<std::uint8_t>& pending() { return out_; }

 private:
  template <class M>
  void send(const M& m) {
    link::FrameBuffer f{};
    const std::size_t n = link::encode_frame(m, tx_seq_++, f);
    if (out_.size() < (1U << 20)) out_.insert(out_.end(), f.begin(), f.begin() + static_cast<std::ptrdiff_t>(n));
  }

  [[nodiscard]] link::Telemetry sample(std::uint32_t tick) const {
    link::Telemetry t{};
    t.tick = tick;
    t.mode = static_cast<std::uint8_t>(armed_ ? fw::Mode::kBalancing : fw::Mode::kIdle);
    t.arm = arm_;
    t.theta1_rad = 0.01F;
    t.normal_force_n = 0.41F;
    t.normal_force_check_n = 0.41F;
    t.law_v = 0.5F;
    t.commanded_v = armed_ ? 0.5F : 0.0F;
    t.adc_code = 2048;
    t.dac_code = 2048;
    const auto field = [&](const char* name, float& f) {
      const auto it = o_.sample.find(name);
      if (it != o_.sample.end()) f = it->second;
    };
    field("theta1", t.theta1_rad);
    field("theta2", t.theta2_rad);
    field("normal_force", t.normal_force_n);
    field("law_v", t.law_v);
    field("commanded_v", t.commanded_v);
    float mode = t.mode;
    float fault = t.fault;
    field("mode", mode);
    field("fault", fault);
    t.mode = static_cast<std::uint8_t>(mode);
    t.fault = static_cast<std::uint8_t>(fault);
    return t;
  }

  link::ParamInfo info(std::size_t index, std::uint16_t seq) const {
    const fw::ParamRow<float>& row = fw::kParameterTable<float>[index];
    link::ParamInfo p{};
    p.request_sequence = seq;
    p.index = static_cast<std::uint16_t>(index);
    p.count = o_.param_count >= 0 ? static_cast<std::uint16_t>(o_.param_count) : static_cast<std::uint16_t>(fw::kParamCount);
    p.id = row.id;
    p.type = static_cast<std::uint8_t>(row.type);
    const auto v = o_.values.find(row.id);
    p.value = v != o_.values.end() ? v->second : row.default_value();
    p.minimum = row.minimum;
    p.maximum = row.maximum;
    p.default_value = row.default_value();
    const auto n = o_.names.find(row.id);
    p.name.assign(n != o_.names.end() ? std::string_view(n->second) : std::string_view(row.name));
    p.unit.assign(row.unit);
    return p;
  }

  void handle(const link::FrameView& f) {
    next_rx_ = static_cast<std::uint16_t>(f.sequence + 1U);
    switch (static_cast<link::MessageId>(f.message_id)) {
      case link::MessageId::kHelloRequest: {
        say("rx hello");
        link::Hello h{};
        h.image_name.assign(o_.image_name);
        h.git_hash.assign("0000000000000000");
        h.build_type.assign("host");
        h.reset_cause.assign("power_on");
        h.tick_period_us = 1000;
        h.uptime_ticks = now();
        h.next_rx_sequence = next_rx_;
        h.param_count = static_cast<std::uint16_t>(fw::kParamCount);
        h.log_decimation = decimation_;
        send(h);
        break;
      }
      case link::MessageId::kParamList: {
        say("rx params list");
        for (std::size_t i = 0; i < fw::kParamCount; ++i) send(info(i, f.sequence));
        link::ParamListEnd e{};
        e.request_sequence = f.sequence;
        e.count = static_cast<std::uint16_t>(fw::kParamCount);
        send(e);
        break;
      }
      case link::MessageId::kCountersRequest: {
        send(link::Counters{});
        break;
      }
      case link::MessageId::kLogControl: {
        link::LogControl r{};
        if (!link::decode_payload(f, r)) break;
        say("rx log " + std::to_string(r.decimation));
        decimation_ = r.decimation;
        next_tick_ = now() + 1;
        link::LogAck a{};
        a.request_sequence = f.sequence;
        a.decimation = r.decimation;
        a.tick = next_tick_;
        send(a);
        break;
      }
      case link::MessageId::kCommand: {
        link::CommandRequest r{};
        if (!link::decode_payload(f, r)) break;
        say("rx command " + std::to_string(r.command));
        link::CommandAck a{};
        a.request_sequence = f.sequence;
        a.command = o_.ack_other_command ? static_cast<std::uint8_t>(r.command % link::kCommandCount + 1U) : r.command;
        a.tick = now() + 1;
        const auto c = static_cast<link::Command>(r.command);
        if (c == link::Command::kArm || c == link::Command::kStartExperiment) {
          arm_ = o_.arm_result;
          armed_ = arm_ == static_cast<std::uint8_t>(fw::ArmResult::kArmed);
          a.arm = arm_;
        } else if (c == link::Command::kDisarm) {
          armed_ = false;
        }
        if (c == link::Command::kStartExperiment) {
          decimation_ = r.arg == 0 ? 1 : r.arg;
          next_tick_ = a.tick;
        }
        send(a);
        break;
      }
      default: {
        say("rx id " + std::to_string(f.message_id));
        link::Nack n{};
        n.request_sequence = f.sequence;
        n.request_id = f.message_id;
        n.reason = static_cast<std::uint8_t>(link::NackReason::kUnknownMessage);
        send(n);
        break;
      }
    }
  }

  const Options& o_;
  std::chrono::steady_clock::time_point start_;
  link::Deframer deframer_{};
  std::vector<std::uint8_t> out_;
  std::uint16_t tx_seq_ = 1;
  std::uint16_t next_rx_ = 1;
  std::uint16_t decimation_ = 0;
  std::uint32_t next_tick_ = 0;
  std::uint64_t samples_ = 0;
  std::optional<link::Telemetry> held_;  ///< --swap-ticks: the sample that goes out after the next
  bool armed_ = false;
  std::uint8_t arm_ = 0;
};

int listen_socket(std::uint16_t& port) {
  const int s = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (s < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;  // any free port
  if (::bind(s, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 || ::listen(s, 4) != 0) return -1;
  socklen_t len = sizeof a;
  if (::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len) != 0) return -1;
  port = ntohs(a.sin_port);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  std::uint16_t port = 0;
  const int listener = listen_socket(port);
  if (listener < 0) {
    std::fprintf(stderr, "hostile_board: cannot listen: %s\n", std::strerror(errno));
    return 1;
  }
  say("port " + std::to_string(port));
  Board board(o);
  int client = -1;
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < std::chrono::duration<double>(o.max_seconds)) {
    if (client < 0) {
      client = ::accept4(listener, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (client >= 0) {
        const int one = 1;
        (void)::setsockopt(client, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        board.connected();
      }
    }
    if (client >= 0) {
      std::array<std::uint8_t, 4096> buf{};
      const ssize_t n = ::recv(client, buf.data(), buf.size(), 0);
      if (n > 0) {
        board.received(buf.data(), static_cast<std::size_t>(n));
      } else if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
        ::close(client);  // the tool went away; the board's state stays
        client = -1;
      }
    }
    board.run_telemetry();
    std::vector<std::uint8_t>& out = board.pending();
    if (client >= 0) {
      while (!out.empty()) {
        const ssize_t n = ::send(client, out.data(), out.size(), MSG_NOSIGNAL);
        if (n <= 0) break;
        out.erase(out.begin(), out.begin() + n);
      }
    } else {
      out.clear();  // nobody listens: the line's bytes are lost
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  if (client >= 0) ::close(client);
  ::close(listener);
  return 0;
}
