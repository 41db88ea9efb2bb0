// ballwheel-link against a board that breaks the rules (hostile_board: the
// link protocol with no loop behind it, misbehaving on request): nothing the
// board sends is trusted. A value outside this host's table is written as
// unknown with its number, never used as an index; the board's texts are
// escaped; the samples survive what the board got wrong elsewhere; answers
// that break the protocol are errors with exit status 1; a refused command
// in a burst is exit status 3; a stopped recording stops the board's
// telemetry and disarms it; the next command joins a running stream without
// calling its first bytes an error. Each case is about half a second.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "ballwheel/firmware/parameters.hpp"
#include "ballwheel_test/process.hpp"
#include "ballwheel_test/scratch.hpp"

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
const std::string kBoard = BALLWHEEL_HOSTILE_BOARD_EXE;

fs::path scratch() {
  static const ballwheel::test::ScratchDir d("ballwheel_hostile_test_");
  return d.path();
}

/// The fake board; killed when the test ends.
class Hostile {
 public:
  explicit Hostile(std::vector<std::string> args = {}) {
    args.insert(args.begin(), {kBoard, "--max-seconds", "30"});
    port_ = ballwheel::test::start_tcp_server(proc_, args);
  }
  [[nodiscard]] const std::string& port() const { return port_; }
  [[nodiscard]] std::vector<std::string> argv(std::vector<std::string> args) const {
    std::vector<std::string> v{kTool};
    v.insert(v.end(), args.begin(), args.end());
    v.insert(v.end(), {"--port", port_});
    return v;
  }
  ProcessResult tool(std::vector<std::string> args) const { return run_process(argv(std::move(args)), milliseconds(20000)); }
  /// The requests it took so far ("rx ..." lines), waiting up to `wait` for `until` among them.
  std::vector<std::string> requests(const std::string& until = "", milliseconds wait = milliseconds(0)) {
    const auto deadline = std::chrono::steady_clock::now() + wait;
    const auto seen = [&] { return !until.empty() && std::find(lines_.begin(), lines_.end(), until) != lines_.end(); };
    while (!seen()) {
      const auto left = std::chrono::duration_cast<milliseconds>(deadline - std::chrono::steady_clock::now());
      const auto line = proc_->read_line(left.count() > 0 ? left : milliseconds(50));
      if (line) {
        lines_.push_back(*line);
      } else if (left.count() <= 0) {
        break;
      }
    }
    return lines_;
  }

 private:
  std::unique_ptr<Process> proc_;
  std::string port_;
  std::vector<std::string> lines_;
};

#define ASSERT_BOARD(b) ASSERT_FALSE((b).port().empty()) << "the fake board did not start"

std::string id_of(const char* name) { return std::to_string(fw::parameter_id<float>(name)); }

/// record --duration S --out scratch()/name (plots off unless asked).
ProcessResult record(const Hostile& b, const std::string& name, std::vector<std::string> extra = {},
                     const std::string& duration = "0.1") {
  std::vector<std::string> args{"record", "--out", (scratch() / name).string(), "--duration", duration, "--quiet"};
  args.insert(args.end(), extra.begin(), extra.end());
  return b.tool(args);
}

nlohmann::json summary_of(const std::string& name) { return nlohmann::json::parse(slurp(scratch() / name / "summary.json")); }

// A board reporting a law or reference this host has no name for (a newer
// image, a corrupt list): the recording is written, the value named unknown
// with its number, and the board's value is not used as this host's setting.
TEST(HostileBoard, UnknownEnumerationValuesAreWrittenAsUnknownWithTheirNumber) {
  const std::string law = id_of("controller.law");
  const std::string kind = id_of("reference.kind");
  struct Case {
    std::string value;
    std::string text;
  };
  for (const Case& c : {Case{"1e6", "unknown (1000000)"}, Case{"3", "unknown (3)"}, Case{"4", "unknown (4)"},
                        Case{"-1", "unknown (-1)"}, Case{"1.5", "unknown (1.5)"}}) {
    SCOPED_TRACE(c.value);
    Hostile b({"--param", law + "=" + c.value, "--param", kind + "=255"});
    ASSERT_BOARD(b);
    const ProcessResult r = record(b, "law" + c.value);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json s = summary_of("law" + c.value);
    EXPECT_EQ(s["law"], c.text);
    EXPECT_TRUE(s["tracking"].is_null());  // reference.kind 255 is not a reference this host knows
    ASSERT_EQ(s["link"]["rejected_parameters"].size(), 2U) << s["link"].dump();
    EXPECT_EQ(s["link"]["rejected_parameters"][0]["name"], "controller.law");
    EXPECT_EQ(s["link"]["rejected_parameters"][1]["name"], "reference.kind");
    EXPECT_NE(r.err.find("the board lists controller.law = "), std::string::npos) << r.err;
    EXPECT_EQ(s["ticks"], 100);
  }
}

// Non-UTF-8 bytes in the board's image name and a parameter's name: escaped
// as `hello` prints them, the recording written.
TEST(HostileBoard, TheBoardsTextsAreEscapedAndTheRecordingIsWritten) {
  Hostile b({"--image-name", "ff41fe80", "--param-name", id_of("controller.saturation_v") + "=c328410a"});
  ASSERT_BOARD(b);
  const ProcessResult h = b.tool({"hello"});
  ASSERT_EQ(h.exit_code, 0) << h.err;
  EXPECT_NE(h.out.find("\\xffA\\xfe\\x80"), std::string::npos) << h.out;
  const ProcessResult r = record(b, "texts");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json s = summary_of("texts");
  EXPECT_EQ(s["link"]["image"]["name"], "\\xffA\\xfe\\x80");
  EXPECT_TRUE(s["link"]["parameters"].contains("\\xc3(A\\x0a")) << s["link"]["parameters"].dump();
  EXPECT_TRUE(fs::exists(scratch() / "texts" / "trajectory.csv"));
}

// A sample of -inf N, and a ball angle NaN throughout (as in a non_finite
// fault): the CSV, the summary and every figure are written (gnuplot gets
// only finite ranges, and a fixed one for a figure with nothing finite).
TEST(HostileBoard, NonFiniteSamplesGiveEveryFileAndEveryFigure) {
  if (ballwheel::test::run_process({"/bin/sh", "-c", "command -v gnuplot"}).exit_code != 0) {
    GTEST_SKIP() << "gnuplot is not on PATH";
  }
  for (const std::string& sample : {std::string("normal_force=-inf"), std::string("theta1=nan")}) {
    SCOPED_TRACE(sample);
    Hostile b({"--sample", sample});
    ASSERT_BOARD(b);
    const std::string name = sample.substr(0, sample.find('='));
    const ProcessResult r = b.tool({"record", "--out", (scratch() / name).string(), "--duration", "0.05", "--quiet"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    for (const char* f : {"trajectory.csv", "summary.json", "link.json", "plot.gp", "theta1.png", "theta2.png",
                          "voltage.png", "normal_force.png"}) {
      EXPECT_TRUE(fs::exists(scratch() / name / f)) << f;
    }
    const std::string script = slurp(scratch() / name / "plot.gp");
    EXPECT_EQ(script.find("inf:"), std::string::npos) << script;
    EXPECT_EQ(script.find("nan"), std::string::npos) << script;
  }
}

// When gnuplot itself refuses a figure, the samples, the summary and the
// script stay, and the message names the figure: exit status 4. (A gnuplot
// that always complains stands in for one that disagrees with the script.)
TEST(HostileBoard, AFailedPlotKeepsEverythingElseAndSaysWhichFigure) {
  const fs::path bin = scratch() / "fakebin";
  fs::create_directories(bin);
  std::ofstream(bin / "gnuplot") << "#!/bin/sh\necho '\"plot.gp\" line 12: all points y value undefined!' >&2\nexit 1\n";
  fs::permissions(bin / "gnuplot", fs::perms::owner_all);
  Hostile b;
  ASSERT_BOARD(b);
  std::vector<std::string> argv = b.argv({"record", "--out", (scratch() / "failedplot").string(), "--duration", "0.05",
                                          "--quiet"});
  const std::string cmd = "PATH=" + bin.string() + ":/usr/bin:/bin";
  argv.insert(argv.begin(), {"/usr/bin/env", cmd});
  const ProcessResult r = run_process(argv, milliseconds(20000));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("a plot failed: gnuplot stopped on plot.gp at theta1.png"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not drawn: theta1.png, theta2.png, voltage.png, normal_force.png"), std::string::npos) << r.err;
  for (const char* f : {"trajectory.csv", "summary.json", "link.json", "plot.gp"}) {
    EXPECT_TRUE(fs::exists(scratch() / "failedplot" / f)) << f;
  }
  EXPECT_FALSE(fs::exists(scratch() / "failedplot" / "theta1.png"));
}

// A parameter list whose rows claim 60000 rows: a protocol error that says so.
TEST(HostileBoard, AnImplausibleParameterCountIsAProtocolError) {
  Hostile b({"--param-count", "60000"});
  ASSERT_BOARD(b);
  const ProcessResult r = b.tool({"params", "list"});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("says the list has 60000 rows, more than the 1000 a list may have"), std::string::npos) << r.err;
}

// A CommandAck that names another command than the request's.
TEST(HostileBoard, AnAcknowledgementOfAnotherCommandIsAProtocolError) {
  Hostile b({"--ack-other-command"});
  ASSERT_BOARD(b);
  for (const std::vector<std::string>& args : {std::vector<std::string>{"arm"}, std::vector<std::string>{"commands", "zero"}}) {
    const ProcessResult r = b.tool(args);
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find(") acknowledges command "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("the board breaks the protocol"), std::string::npos) << r.err;
    EXPECT_EQ(r.out.find("unknown status"), std::string::npos) << r.out;
  }
}

// A burst with a refused arm: every ack printed, exit status 3 (docs/link.md).
TEST(HostileBoard, ABurstWithARefusedArmExitsThree) {
  Hostile b({"--arm-result", std::to_string(static_cast<int>(fw::ArmResult::kRefusedTheta1))});
  ASSERT_BOARD(b);
  const ProcessResult r = b.tool({"commands", "arm", "zero", "arm"});
  EXPECT_EQ(r.exit_code, 3) << r.out << r.err;
  EXPECT_NE(r.out.find("3 of 3 commands acknowledged in order (2 refused or not armed)"), std::string::npos) << r.out;
}

// Ticks out of order: put in their place, counted, reported; t_s increases,
// and `ballwheel-sim compare` takes the file.
TEST(HostileBoard, OutOfOrderTicksAreCountedAndTimeStaysMonotonic) {
  Hostile b({"--swap-ticks", "7"});
  ASSERT_BOARD(b);
  const ProcessResult r = record(b, "order", {}, "0.2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("samples out of tick order"), std::string::npos) << r.err;
  const nlohmann::json s = summary_of("order");
  EXPECT_GE(s["link"]["out_of_order_samples"].get<int>(), 20);
  EXPECT_EQ(s["link"]["missing_ticks"], 0);
  std::istringstream csv(slurp(scratch() / "order" / "trajectory.csv"));
  std::string line;
  std::getline(csv, line);
  double last = -1.0;
  int rows = 0;
  while (std::getline(csv, line)) {
    const double t = std::stod(line.substr(0, line.find(',')));
    EXPECT_GT(t, last) << line;
    last = t;
    ++rows;
  }
  EXPECT_EQ(rows, 200);
  const ProcessResult c = run_process({kSim, "compare", (scratch() / "order").string(), (scratch() / "order").string(),
                                       "--out", (scratch() / "order-cmp").string(), "--no-plots", "--quiet"});
  EXPECT_EQ(c.exit_code, 0) << c.err;
}

// Ctrl-C (SIGINT), SIGTERM or SIGHUP during record --start --disarm: the
// board's telemetry is stopped and it is disarmed before the tool exits with
// 128 + the signal; --out is untouched, nothing is left beside it.
TEST(HostileBoard, AStoppedRecordingStopsTheTelemetryAndDisarms) {
  for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
    SCOPED_TRACE(sig);
    Hostile b;
    ASSERT_BOARD(b);
    const fs::path dir = scratch() / ("stopped" + std::to_string(sig));
    fs::create_directories(dir);
    Process tool(b.argv({"record", "--out", (dir / "rec").string(), "--duration", "60", "--start", "--disarm", "--quiet"}));
    b.requests("rx command 5", milliseconds(5000));  // the start
    std::this_thread::sleep_for(milliseconds(100));
    ASSERT_TRUE(tool.signal(sig));
    const ProcessResult r = tool.wait(milliseconds(10000));
    EXPECT_EQ(r.exit_code, 128 + sig) << r.err;
    EXPECT_NE(r.err.find("record stopped by signal"), std::string::npos) << r.err;
    const std::vector<std::string> seen = b.requests("rx command 2", milliseconds(2000));
    const auto at = [&](const std::string& l) { return std::find(seen.begin(), seen.end(), l) - seen.begin(); };
    EXPECT_LT(at("rx command 5"), at("rx log 0"));
    EXPECT_LT(at("rx log 0"), at("rx command 2"));  // telemetry off, then disarm
    EXPECT_LT(at("rx command 2"), static_cast<std::ptrdiff_t>(seen.size()));
    EXPECT_TRUE(fs::is_empty(dir)) << "left in " << dir;
  }
}

// A board still streaming when the tool connects (its previous recording was
// killed): the first bytes are the tail of a frame, which the tool discards
// without reporting a bad frame.
TEST(HostileBoard, JoiningAStreamMidFrameIsNotABadFrame) {
  Hostile b({"--mid-frame"});
  ASSERT_BOARD(b);
  const ProcessResult r = b.tool({"hello"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");  // no "bad frames from the board" line
}

// Input the tool refuses before it sends anything (exit status 2).
TEST(HostileBoard, RefusedBeforeAnythingIsSent) {
  Hostile b;
  ASSERT_BOARD(b);
  ProcessResult r = b.tool({"params", "set", "controller.k4=5", "controller.k4=6"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("controller.k4 is given twice"), std::string::npos) << r.err;
  r = b.tool({"params", "set", "controller.k4=5", id_of("controller.k4") + "=6"});  // by name and by id
  EXPECT_EQ(r.exit_code, 2) << r.err;
  r = b.tool({"record", "--out", (scratch() / "short").string(), "--duration", "0.0001"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("shorter than one tick"), std::string::npos) << r.err;
  EXPECT_TRUE(b.requests().empty()) << "the board was asked something";
  r = run_process({kTool, "bogus", "--port", b.port()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown subcommand 'bogus' (one of: hello, params"), std::string::npos) << r.err;
  r = run_process({kTool, "params", "lsit", "--port", b.port()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown subcommand 'lsit' of params"), std::string::npos) << r.err;
  // A directory or a FIFO is not a port.
  const fs::path fifo = scratch() / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const fs::path& p : {scratch(), fifo}) {
    r = run_process({kTool, "hello", "--port", p.string(), "--timeout", "300"});
    EXPECT_EQ(r.exit_code, 2) << p << r.err;
    EXPECT_NE(r.err.find("not a serial device"), std::string::npos) << r.err;
  }
}

// A second record into the same --out names the first one's program.
TEST(HostileBoard, ASecondRecordIntoTheSameOutNamesTheOtherProgram) {
  Hostile b;
  ASSERT_BOARD(b);
  Process first(b.argv({"record", "--out", (scratch() / "busy").string(), "--duration", "5", "--quiet"}));
  b.requests("rx log 1", milliseconds(5000));
  const ProcessResult r = run_process({kTool, "record", "--out", (scratch() / "busy").string(), "--port", b.port()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("is being written by another run (ballwheel-link pid"), std::string::npos) << r.err;
  first.kill();
}

}  // namespace
