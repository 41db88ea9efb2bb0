// ballwheel-link against the virtual rig (ballwheel-sim rig: the real
// Application, ControlLoop and ParameterStore on the simulator's plant and
// sensors, in real time behind a loopback TCP socket; a pty for the serial
// path), as a user runs it: hello, the
// parameters (list, get, set, save, refusals with the reason and the bound),
// commands (arm, disarm, a burst of 50), and record, whose trajectory.csv and
// summary.json must have ballwheel-sim run's names for the same columns and
// keys, and whose data show a changed parameter. Bad frames injected into
// the board's stream are counted and reported in one line; bad bytes sent to
// the board are counted by the board.
#include <gtest/gtest.h>
#include <pty.h>
#include <sys/file.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <termios.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel/sim/link_record.hpp"
#include "ballwheel/sim/link_transport.hpp"
#include "ballwheel_test/process.hpp"
#include "ballwheel_test/scratch.hpp"
#include "ballwheel_test/virtual_rig.hpp"

namespace {

namespace fs = std::filesystem;
namespace fw = ballwheel::firmware;
using ballwheel::test::Process;
using ballwheel::test::ProcessResult;
using ballwheel::test::run_process;
using ballwheel::test::slurp;
using std::chrono::milliseconds;

const std::string kTool = BALLWHEEL_LINK_EXE;
const std::string kSim = BALLWHEEL_SIM_EXE;

/// This process's scratch directory, removed at exit.
fs::path scratch() {
  static const ballwheel::test::ScratchDir d("ballwheel_link_test_");
  return d.path();
}

/// The virtual rig on an ephemeral port, the ball held at --theta1 (the
/// default scenario: Table 1's plant, the paper's gains; the rig's sensor
/// noise of about one ADC code, 5e-4 rad, so that a still ball is not a frozen
/// sensor to the loop); --inject N adds N bad frames of each kind; --erase-ms MS
/// makes each flash sector erase stall the board MS. Killed when the test ends.
class TestBoard {
 public:
  explicit TestBoard(std::vector<std::string> args = {}) {
    std::vector<std::string> argv{"--set", "sensors.ball_noise_std_rad=5e-4", "--set", "sensors.seed=7",
                                  "--set", "initial.theta1_rad=0.05"};
    for (std::size_t i = 0; i + 1 < args.size(); i += 2) {
      if (args[i] == "--theta1") {
        argv[5] = "initial.theta1_rad=" + args[i + 1];
      } else if (args[i] == "--inject") {
        argv.insert(argv.end(), {"--bad-frames", args[i + 1]});
      } else if (args[i] == "--erase-ms") {
        argv.insert(argv.end(), {"--flash-erase-ms", args[i + 1]});
      }
    }
    rig_ = std::make_unique<ballwheel::test::VirtualRig>(kSim, argv);
  }
  [[nodiscard]] const std::string& port() const { return rig_->port(); }

  /// ballwheel-link SUBCOMMAND... --port THIS.
  ProcessResult tool(std::vector<std::string> args, milliseconds timeout = milliseconds(30000)) const {
    std::vector<std::string> argv{kTool};
    argv.insert(argv.end(), args.begin(), args.end());
    argv.insert(argv.end(), {"--port", port()});
    return run_process(argv, timeout);
  }

 private:
  std::unique_ptr<ballwheel::test::VirtualRig> rig_;
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  return out;
}

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  [[nodiscard]] std::size_t col(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == name) return i;
    }
    ADD_FAILURE() << "no column " << name;
    return 0;
  }
};

Csv read_csv(const fs::path& p) {
  Csv c;
  std::ifstream f(p);
  std::string line;
  if (!std::getline(f, line)) return c;
  c.header = split(line, ',');
  while (std::getline(f, line)) {
    std::vector<double> row;
    for (const std::string& cell : split(line, ',')) row.push_back(std::stod(cell));
    c.rows.push_back(row);
  }
  return c;
}

#define ASSERT_BOARD(b) ASSERT_FALSE((b).port().empty()) << "the virtual rig did not start"

TEST(LinkTool, HelloSaysWhatTheBoardIs) {
  TestBoard b;
  ASSERT_BOARD(b);
  const ProcessResult r = b.tool({"hello"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("image       ballwheel_virtual_rig (git 0000000000000000, host), protocol 3"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("ticks of 1000 us"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("parameters  " + std::to_string(fw::kParamCount) + " from defaults"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("reset cause power_on"), std::string::npos) << r.out;
  EXPECT_EQ(r.err, "");
}

TEST(LinkTool, ASaveIsWaitedForBeyondTheAnswerTimeOut) {
  // The board is deaf while a sector erases (1.5 s here, up to 2 s on the
  // STM32F405/407): the tool waits link::kParamSaveMaxMs beyond --timeout
  // for the save's answer instead of reporting no answer after 500 ms.
  TestBoard b({"--erase-ms", "1500"});
  ASSERT_BOARD(b);
  const ProcessResult r = b.tool({"params", "save", "--timeout", "500"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("saved to flash slot 0, generation 1"), std::string::npos) << r.out << r.err;
}

TEST(LinkTool, ClearErrorsForAMissingPortABusyPortAndASilentBoard) {
  // Nothing listening.
  ProcessResult r = run_process({kTool, "hello", "--port", "tcp:127.0.0.1:1", "--timeout", "500"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot connect"), std::string::npos) << r.err;
  // No such device.
  r = run_process({kTool, "hello", "--port", (scratch() / "ttyNONE").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no such port"), std::string::npos) << r.err;
  // A silent "board": a pty nobody answers on; the tool gives up after --timeout.
  int master = -1;
  int slave = -1;
  std::array<char, 256> name{};
  ASSERT_EQ(::openpty(&master, &slave, name.data(), nullptr, nullptr), 0);
  const auto start = std::chrono::steady_clock::now();
  r = run_process({kTool, "hello", "--port", name.data(), "--timeout", "300"}, milliseconds(10000));
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no answer within 300 ms"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  // Busy: another program holds the port.
  const int holder = ::open(name.data(), O_RDWR | O_NOCTTY);
  ASSERT_GE(holder, 0);
  ASSERT_EQ(::flock(holder, LOCK_EX | LOCK_NB), 0);
  r = run_process({kTool, "hello", "--port", name.data(), "--timeout", "300"}, milliseconds(10000));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("busy"), std::string::npos) << r.err;
  ::close(holder);
  ::close(slave);
  ::close(master);
  // Bad input is refused before anything is opened.
  r = run_process({kTool, "hello", "--port", "tcp:127.0.0.1:99999"});
  EXPECT_EQ(r.exit_code, 2);
  r = run_process({kTool, "hello", "--port", "/dev/null", "--baud", "9"});
  EXPECT_EQ(r.exit_code, 2);
}

/// Relays bytes between a pty's master and the rig's socket: the
/// board as it appears behind a USB-serial adapter.
class PtyBridge {
 public:
  explicit PtyBridge(const std::string& tcp_port) {
    if (::openpty(&master_, &slave_, name_.data(), nullptr, nullptr) != 0) return;
    link_ = ballwheel::sim::open_transport(tcp_port, 0, milliseconds(2000));
    thread_ = std::thread([this] {
      std::array<std::uint8_t, 4096> buf{};
      while (!stop_) {
        pollfd p{master_, POLLIN, 0};
        if (::poll(&p, 1, 5) > 0 && (p.revents & POLLIN) != 0) {
          const ssize_t n = ::read(master_, buf.data(), buf.size());
          if (n > 0) link_->write(std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(n)), milliseconds(1000));
        }
        try {
          const std::size_t n = link_->read(buf, milliseconds(1));
          std::size_t done = 0;
          while (done < n) {
            const ssize_t w = ::write(master_, buf.data() + done, n - done);
            if (w <= 0) break;
            done += static_cast<std::size_t>(w);
          }
        } catch (const std::exception&) {
          return;
        }
      }
    });
  }
  ~PtyBridge() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (slave_ >= 0) ::close(slave_);
    if (master_ >= 0) ::close(master_);
  }
  PtyBridge(const PtyBridge&) = delete;
  PtyBridge& operator=(const PtyBridge&) = delete;
  [[nodiscard]] std::string device() const { return name_.data(); }

 private:
  int master_ = -1;
  int slave_ = -1;
  std::array<char, 256> name_{};
  std::unique_ptr<ballwheel::sim::Transport> link_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

TEST(LinkTool, TheSerialPathAt921600BaudRawEightNOne) {
  TestBoard b;
  ASSERT_BOARD(b);
  PtyBridge bridge(b.port());
  const ProcessResult r = run_process({kTool, "hello", "--port", bridge.device(), "--baud", "921600"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find(bridge.device() + " at 921600 baud"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("ballwheel_virtual_rig"), std::string::npos) << r.out;
}

TEST(LinkTool, ParametersListSetGetSaveAndRefusalsWithTheBound) {
  TestBoard b;
  ASSERT_BOARD(b);
  ProcessResult r = b.tool({"params", "list"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Every row of the table, with its default (the board is new: no saved set).
  const std::vector<std::string> lines = split(r.out, '\n');
  ASSERT_EQ(lines.size(), fw::kParamCount + 1) << r.out;
  for (std::size_t i = 0; i < fw::kParamCount; ++i) {
    const auto& row = fw::kParameterTable<float>[i];
    EXPECT_NE(lines[i].find(row.name), std::string::npos) << lines[i];
    EXPECT_NE(lines[i].find(std::to_string(row.id) + "  "), std::string::npos) << lines[i];
  }
  EXPECT_NE(lines.back().find(std::to_string(fw::kParamCount) + " parameters, set hash"), std::string::npos);

  r = b.tool({"params", "set", "controller.saturation_v=3", "controller.velocity_filter_cutoff_hz=40"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("set 2 value(s)"), std::string::npos) << r.out;
  r = b.tool({"params", "get", "controller.saturation_v", "6"});  // by name and by id
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("controller.saturation_v"), std::string::npos);
  EXPECT_NE(r.out.find("=            3 V"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("=           40 Hz"), std::string::npos) << r.out;
  r = b.tool({"params", "save"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("saved to flash slot"), std::string::npos) << r.out;

  // Out of the table's range: refused here, nothing sent (the board counts no request).
  r = b.tool({"params", "set", "controller.saturation_v=25"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("controller.saturation_v above the maximum 20 V"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("nothing sent"), std::string::npos) << r.err;
  r = b.tool({"params", "set", "controller.velocity_filter_order=2.5"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("not a whole number"), std::string::npos) << r.err;
  // Refused by the board, with its reason, in one line: K4 = 0.001 with the
  // default K1..K3 fails Routh-Hurwitz (K4 K3 < K2), which only the set as a whole shows.
  r = b.tool({"params", "set", "controller.k4=0.001"});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("unstable gains"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("nothing changed"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  r = b.tool({"params", "set", "controller.no_such_thing=1"});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("unknown parameter"), std::string::npos) << r.err;
  // Still the values set before.
  r = b.tool({"params", "get", "controller.k4", "controller.saturation_v"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("=            6 1/s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("=            3 V"), std::string::npos) << r.out;
}

// An enum parameter by the name its scenario key takes (docs/controllers.md's
// `params set controller.law=lqr`), shown with its name; a wrong name lists
// the right ones and sends nothing.
TEST(LinkTool, TheLawIsChosenByName) {
  TestBoard b;
  ASSERT_BOARD(b);
  ProcessResult r = b.tool({"params", "set", "controller.law=lqr"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = b.tool({"params", "get", "controller.law"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find(" 2 lqr -"), std::string::npos) << r.out;  // kLawNames[2], unit -
  r = b.tool({"params", "set", "controller.law=1"});  // by number as before
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = b.tool({"params", "get", "controller.law"});
  EXPECT_NE(r.out.find("pole_placement"), std::string::npos) << r.out;
  r = b.tool({"params", "set", "controller.law=hinf_pid"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("one of linearizing, pole_placement, lqr"), std::string::npos) << r.err;
}

TEST(LinkTool, ArmDisarmAndTheArmingWindowsRefusal) {
  {
    TestBoard b({"--theta1", "0.05"});  // inside the arming window (0.15 rad)
    ASSERT_BOARD(b);
    ProcessResult r = b.tool({"arm"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("arm: applied at tick"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("arm armed"), std::string::npos) << r.out;
    r = b.tool({"disarm"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("disarm: applied"), std::string::npos) << r.out;
  }
  TestBoard b({"--theta1", "0.3"});  // outside it
  ASSERT_BOARD(b);
  const ProcessResult r = b.tool({"arm"});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("refused_theta1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("outside the arming window"), std::string::npos) << r.err;
}

TEST(LinkTool, ABurstOfFiftyCommandsIsAcknowledgedInOrder) {
  TestBoard b({"--theta1", "0.0"});
  ASSERT_BOARD(b);
  std::vector<std::string> args{"commands"};
  const char* cycle[] = {"zero", "arm", "disarm", "reset", "zero"};
  for (int i = 0; i < 50; ++i) args.emplace_back(cycle[i % 5]);
  const ProcessResult r = b.tool(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("50 of 50 commands acknowledged in order (0 refused or not armed)"), std::string::npos) << r.out;
  // In the order sent: line i names command i.
  const std::vector<std::string> lines = split(r.out, '\n');
  ASSERT_GE(lines.size(), 51U);
  for (int i = 0; i < 50; ++i) {
    EXPECT_NE(lines[static_cast<std::size_t>(i)].find(std::string(cycle[i % 5]) + ": applied"), std::string::npos)
        << lines[static_cast<std::size_t>(i)];
  }
}

std::string last_record_err;  ///< the latest record's stderr, for failure messages

/// record --start on a fresh rig (ball held at 0.05 rad); the result directory.
fs::path record(const TestBoard& b, const std::string& name, std::vector<std::string> extra = {}) {
  const fs::path out = scratch() / name;
  std::vector<std::string> args{"record", "--out", out.string(), "--duration", "1.5", "--start", "--no-plots"};
  args.insert(args.end(), extra.begin(), extra.end());
  const ProcessResult r = b.tool(args);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("record: "), std::string::npos) << "no live line: " << r.err;
  last_record_err = r.err;
  return out;
}

nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(slurp(p)); }

std::set<std::string> keys_of(const nlohmann::json& j) {
  std::set<std::string> k;
  for (const auto& [key, v] : j.items()) k.insert(key);
  return k;
}

/// A UDP socket on 127.0.0.1 (PlotJuggler's end of --live-udp).
class UdpSink {
 public:
  UdpSink() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (::bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0 &&
        ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len) == 0) {
      port_ = ntohs(a.sin_port);
    }
  }
  ~UdpSink() { ::close(fd_); }
  UdpSink(const UdpSink&) = delete;
  UdpSink& operator=(const UdpSink&) = delete;
  [[nodiscard]] std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  /// Every datagram that arrived.
  std::vector<std::string> received() {
    std::vector<std::string> out;
    std::array<char, 65536> buf{};
    for (;;) {
      const ssize_t n = ::recv(fd_, buf.data(), buf.size(), MSG_DONTWAIT);
      if (n <= 0) return out;
      out.emplace_back(buf.data(), static_cast<std::size_t>(n));
    }
  }

 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
};

TEST(LinkTool, ARecordHasTheSimulatorsColumnsAndSummaryKeys) {
  TestBoard b({"--theta1", "0.05"});
  ASSERT_BOARD(b);
  UdpSink udp;
  const fs::path dir = record(b, "rec", {"--live-udp", udp.address()});
  const Csv rec = read_csv(dir / "trajectory.csv");
  // 1.5 s at 1 kHz, every tick, none missing.
  ASSERT_EQ(rec.rows.size(), 1500U);
  const std::size_t tick = rec.col("tick");
  const std::size_t t = rec.col("t_s");
  const std::size_t seq = rec.col("seq");
  for (std::size_t i = 1; i < rec.rows.size(); ++i) {
    ASSERT_EQ(rec.rows[i][tick], rec.rows[i - 1][tick] + 1) << i;
    ASSERT_EQ(std::fmod(rec.rows[i][seq] - rec.rows[i - 1][seq] + 65536.0, 65536.0), 1.0) << i;
    ASSERT_NEAR(rec.rows[i][t], (rec.rows[i][tick] - rec.rows[0][tick]) * 1e-3, 1e-12);
  }
  // The ball was held at 0.05 rad: the first sample measures it (the ADC's
  // step is 0.5 mrad, the sensor's noise 0.5 mrad), and the loop balances it.
  EXPECT_NEAR(rec.rows[0][rec.col("meas_theta1_rad")], 0.05, 3e-3);
  EXPECT_EQ(rec.rows.back()[rec.col("mode")], 1.0);  // balancing

  // The simulator's columns for the same quantities, in its order and with its names.
  const fs::path sim = scratch() / "sim";
  const ProcessResult s = run_process({kSim, "run", "--set", "run.duration_s=0.05", "--out", sim.string(), "--no-plots", "--quiet"});
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const Csv simcsv = read_csv(sim / "trajectory.csv");
  std::vector<std::string> shared;
  for (const std::string& c : simcsv.header) {
    if (std::find(rec.header.begin(), rec.header.end(), c) != rec.header.end()) shared.push_back(c);
  }
  const std::vector<std::string> board_only{"seq", "arm", "est_N_check_N", "skipped_periods", "tick_cycles"};
  std::vector<std::string> expected = shared;
  expected.insert(expected.end(), board_only.begin(), board_only.end());
  EXPECT_EQ(rec.header, expected);
  for (const char* c : {"t_s", "meas_theta1_rad", "meas_theta2_rad", "est_theta1dot_rad_s", "est_theta2dot_rad_s",
                        "est_N_N", "law_V", "cmd_V", "dac_code", "encoder_count", "adc_code", "mode", "fault",
                        "law_flags", "tick"}) {
    EXPECT_NE(std::find(shared.begin(), shared.end(), c), shared.end()) << c;
  }

  // summary.json: the simulator's keys, less what only a simulation knows, plus "link".
  const nlohmann::json rs = read_json(dir / "summary.json");
  const nlohmann::json ss = read_json(sim / "summary.json");
  std::set<std::string> want = keys_of(ss);
  for (const std::string& k : ballwheel::sim::simulation_only_summary_keys()) want.erase(k);
  want.insert("link");
  EXPECT_EQ(keys_of(rs), want);
  EXPECT_EQ(keys_of(rs["settling"]), keys_of(ss["settling"]));
  EXPECT_EQ(keys_of(rs["settling"]["initial"]), keys_of(ss["settling"]["initial"]));
  EXPECT_EQ(rs["mode"], "rig");
  EXPECT_EQ(rs["ticks"], 1500);
  EXPECT_EQ(rs["link"]["missing_ticks"], 0);
  EXPECT_EQ(rs["link"]["host_counters"]["bad_frames"], 0);
  EXPECT_EQ(rs["link"]["host_counters"]["lost_frames"], 0);
  EXPECT_EQ(rs["link"]["board_during_recording"]["telemetry_dropped"], 0);
  EXPECT_EQ(rs["link"]["start"]["arm"], "armed");
  EXPECT_EQ(rs["link"]["parameters"].size(), fw::kParamCount);
  EXPECT_EQ(rs["link"]["parameters"]["controller.saturation_v"], 20.0);
  // The minimum estimated N is the smallest est_N_N of the rows.
  double min_n = 1e9;
  for (const auto& row : rec.rows) min_n = std::min(min_n, row[rec.col("est_N_N")]);
  EXPECT_NEAR(rs["min_normal_force_n"].get<double>(), min_n, 1e-6 * std::abs(min_n));

  // The live scope: every 10th tick as one JSON datagram, its values those of the CSV's row.
  const std::vector<std::string> live = udp.received();
  EXPECT_EQ(live.size(), 150U);
  for (const std::string& d : live) {
    const nlohmann::json j = nlohmann::json::parse(d);
    const auto i = static_cast<std::size_t>(std::lround(j["t_s"].get<double>() * 1000.0));
    ASSERT_LT(i, rec.rows.size());
    EXPECT_EQ(j["tick"].get<double>(), rec.rows[i][tick]);
    EXPECT_NEAR(j["meas_theta1_rad"].get<double>(), rec.rows[i][rec.col("meas_theta1_rad")], 1e-6);
    EXPECT_NEAR(j["cmd_V"].get<double>(), rec.rows[i][rec.col("cmd_V")], 1e-5);
  }
}

TEST(LinkTool, ASetParameterChangesWhatTheBoardDoes) {
  // The same start from 0.05 rad, first with the default saturation (20 V),
  // then with controller.saturation_v = 0.8 V set over the link: the
  // commanded voltage must stay within +-0.8 V, which the first run exceeds.
  double peak_default = 0.0;
  {
    TestBoard b({"--theta1", "0.05"});
    ASSERT_BOARD(b);
    const nlohmann::json s = read_json(record(b, "default") / "summary.json");
    peak_default = s["peak_abs_u_v"].get<double>();
    if (peak_default <= 1.0) ADD_FAILURE() << last_record_err << s.dump();
    EXPECT_FALSE(s["saturated"].get<bool>());
  }
  ASSERT_GT(peak_default, 1.0);
  TestBoard b({"--theta1", "0.05"});
  ASSERT_BOARD(b);
  const ProcessResult r = b.tool({"params", "set", "controller.saturation_v=0.8"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const fs::path dir = record(b, "saturated");
  const nlohmann::json s = read_json(dir / "summary.json");
  EXPECT_NEAR(s["saturation_v"].get<double>(), 0.8, 1e-7);  // the board's float
  EXPECT_NEAR(s["link"]["parameters"]["controller.saturation_v"].get<double>(), 0.8, 1e-7);
  EXPECT_TRUE(s["saturated"].get<bool>()) << last_record_err;
  const Csv c = read_csv(dir / "trajectory.csv");
  double peak = 0.0;
  for (const auto& row : c.rows) peak = std::max(peak, std::abs(row[c.col("cmd_V")]));
  EXPECT_LE(peak, 0.8 + 1e-6);
  EXPECT_GT(peak, 0.79) << last_record_err << s.dump();  // it did saturate
}

TEST(LinkTool, BadFramesFromTheBoardAreCountedReportedAndNeverActedOn) {
  TestBoard b({"--theta1", "0.05", "--inject", "5"});
  ASSERT_BOARD(b);
  const fs::path out = scratch() / "bad";
  const ProcessResult r =
      b.tool({"record", "--out", out.string(), "--duration", "1", "--no-plots", "--quiet"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // One line, each kind with its count; the real frames all arrived.
  EXPECT_NE(r.err.find("bad frames from the board: 20 (5 corrupted (CRC), 5 truncated, 5 wrong version, 5 replayed); "
                       "frames lost on the way: 0; missing ticks: 0"),
            std::string::npos)
      << r.err;
  const nlohmann::json s = read_json(out / "summary.json");
  EXPECT_EQ(s["link"]["host_counters"]["crc_errors"], 5);
  EXPECT_EQ(s["link"]["host_counters"]["replayed"], 5);
  EXPECT_EQ(s["ticks"], 1000);
}

TEST(LinkTool, BadBytesSentToTheBoardAreCountedThere) {
  TestBoard b;
  ASSERT_BOARD(b);
  {
    auto t = ballwheel::sim::open_transport(b.port(), 0, milliseconds(2000));
    // Random bytes (not COBS), a truncated frame, and a good frame with one bit flipped.
    const std::vector<std::uint8_t> junk{0x05, 0x11, 0x00, 0x02, 0x01, 0x00};
    t->write(junk, milliseconds(1000));
    ballwheel::link::FrameBuffer f{};
    const std::size_t n = ballwheel::link::encode_frame(ballwheel::link::CommandRequest{1, 0}, 1, f);
    f[3] ^= 0x04U;  // inside the body, not the delimiter
    t->write(std::span<const std::uint8_t>(f.data(), n), milliseconds(1000));
    std::this_thread::sleep_for(milliseconds(50));
  }
  const ProcessResult r = b.tool({"counters"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("cobs_errors             1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("too_short (truncated)   1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("crc_errors (corrupted)  1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("commands_applied        0"), std::string::npos) << r.out;  // the damaged arm was not acted on
}

}  // namespace
