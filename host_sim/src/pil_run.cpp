#include "ballwheel/sim/pil_run.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <thread>
#include <vector>

#include "ballwheel/sim/in_process_board.hpp"
#include "ballwheel/sim/link_transport.hpp"

namespace ballwheel::sim {

namespace {

using Clock = std::chrono::steady_clock;

/// 14c's Transport as PIL's ByteStream.
class TransportStream final : public ByteStream {
 public:
  explicit TransportStream(std::unique_ptr<Transport> t) : t_(std::move(t)) {}
  void write(std::span<const std::uint8_t> bytes) override { t_->write(bytes, std::chrono::milliseconds(2000)); }
  std::size_t read(std::span<std::uint8_t> out, std::chrono::milliseconds timeout) override {
    return t_->read(out, timeout);
  }

 private:
  std::unique_ptr<Transport> t_;
};

/// A free TCP port on 127.0.0.1 (bound and released: QEMU takes it next).
int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw PilError("qemu: no socket for a free port");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    ::close(fd);
    throw PilError("qemu: cannot find a free TCP port on 127.0.0.1");
  }
  ::close(fd);
  return ntohs(a.sin_port);
}

/// The remote run itself, on an open stream.
RunResult run_remote(const Scenario& s, ByteStream& stream, const LoopRunOptions& o, LoopLocation where) {
  PilClient client(stream, o.link);
  const link::Hello h = client.hello();
  where.board_image = std::string(h.image_name.view());
  client.set_parameters(board_settings(s));
  const Clock::time_point t0 = Clock::now();
  RunResult r = simulate(s, {}, &client);
  where.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  const PilStats& st = client.stats();
  where.ticks = st.ticks;
  where.wait_s = st.wait_s;
  where.late_frames = st.late_frames;
  where.board_timeouts = st.board_timeouts;
  where.bytes_sent = st.bytes_sent;
  where.bytes_received = st.bytes_received;
  r.loop = where;
  return r;
}

const char* clock_name(link::PilClock c) { return c == link::PilClock::kRealTime ? "real_time" : "lockstep"; }

}  // namespace

/// qemu-system-arm with the PIL image; killed (SIGKILL) and reaped by the
/// destructor, and by the kernel if this process dies first.
class QemuProcess {
 public:
  QemuProcess(const std::string& qemu, const std::string& image, int port) {
    const std::string serial = "tcp:127.0.0.1:" + std::to_string(port) + ",server=on,wait=off,nodelay=on";
    std::vector<std::string> args{qemu, "-M", "netduinoplus2", "-nographic", "-monitor", "none",
                                  "-serial", serial, "-kernel", image};
    const pid_t parent = ::getpid();
    pid_ = ::fork();
    if (pid_ < 0) throw PilError("qemu: fork failed");
    if (pid_ == 0) {
      // The child: dies with the parent (SIGINT, a crash, SIGKILL included).
      (void)::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(126);
      const int null = ::open("/dev/null", O_RDWR);
      if (null >= 0) {
        (void)::dup2(null, 0);
        (void)::dup2(null, 1);
        (void)::dup2(null, 2);
      }
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execvp(argv[0], argv.data());
      ::_exit(127);
    }
  }
  QemuProcess(const QemuProcess&) = delete;
  QemuProcess& operator=(const QemuProcess&) = delete;
  ~QemuProcess() {
    if (pid_ <= 0) return;
    (void)::kill(pid_, SIGKILL);
    int status = 0;
    (void)::waitpid(pid_, &status, 0);
  }
  /// Whether it still runs; its exit status otherwise.
  [[nodiscard]] bool running(int& status) const {
    return ::waitpid(pid_, &status, WNOHANG) == 0;
  }

 private:
  pid_t pid_ = -1;
};

struct QemuBoard::Impl {
  Impl(const std::string& qemu, const std::string& image, int port) : process(qemu, image, port) {}
  QemuProcess process;
  std::unique_ptr<TransportStream> stream;
};

QemuBoard::QemuBoard(const std::string& qemu, const std::string& image, std::chrono::milliseconds connect_timeout) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(image, ec)) {
    throw PilError("qemu: no PIL image at " + image +
                   " (build it: cmake --preset stm32f4 && cmake --build --preset stm32f4, or give --image)");
  }
  const int tcp = free_port();
  port_ = "tcp:127.0.0.1:" + std::to_string(tcp);
  impl_ = std::make_unique<Impl>(qemu, image, tcp);  // killed on every way out from here
  const Clock::time_point deadline = Clock::now() + connect_timeout;
  for (;;) {
    int status = 0;
    if (!impl_->process.running(status)) {
      throw PilError(qemu + " exited at start (status " + std::to_string(WEXITSTATUS(status)) +
                     "; 127: not found, cmake/setup-debian.sh installs qemu-system-arm)");
    }
    try {
      impl_->stream = std::make_unique<TransportStream>(open_transport(port_, 0, std::chrono::milliseconds(500)));
      return;
    } catch (const LinkError& e) {
      if (Clock::now() >= deadline) throw PilError(std::string("qemu: cannot connect to its serial port: ") + e.what());
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
}

QemuBoard::~QemuBoard() = default;

ByteStream& QemuBoard::stream() { return *impl_->stream; }

std::string default_pil_image() { return BALLWHEEL_DEFAULT_PIL_IMAGE; }

firmware::LoopSettings<float> board_settings(const Scenario& s) {
  firmware::LoopSettings<double> st = s.loop;
  st.encoder_index_theta2_rad = s.sensors.encoder_index_rad;
  return firmware::settings_cast<float>(st);
}

RunResult simulate_with_loop(const Scenario& s, const LoopRunOptions& o) {
  if (o.where != LoopWhere::kHost && s.mode != Mode::kFirmware) {
    throw ScenarioError("run.mode", "the loop runs on a board only in firmware mode, not " +
                                        std::string(to_string(s.mode)));
  }
  LoopLocation where{};
  where.clock = clock_name(o.link.clock);
  switch (o.where) {
    case LoopWhere::kHost: {
      const Clock::time_point t0 = Clock::now();
      RunResult r = simulate(s);
      r.loop.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
      r.loop.ticks = r.rows.size();
      return r;
    }
    case LoopWhere::kInProcess: {
      where.where = "in_process";
      InProcessBoard board;
      return run_remote(s, board, o, where);
    }
    case LoopWhere::kPort: {
      where.where = "pil";
      where.port = o.port;
      TransportStream stream(open_transport(o.port, o.baud, o.connect_timeout));
      return run_remote(s, stream, o, where);
    }
    case LoopWhere::kQemu: break;
  }
  where.where = "qemu";
  where.image = o.image.empty() ? default_pil_image() : o.image;
  QemuBoard qemu(o.qemu, where.image, o.connect_timeout);  // QEMU killed however this scope ends
  where.port = qemu.port();
  return run_remote(s, qemu.stream(), o, where);
}

}  // namespace ballwheel::sim
