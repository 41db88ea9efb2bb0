#include "ballwheel/sim/pil_run.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string_view>
#include <thread>
#include <vector>

#include "ballwheel/sim/in_process_board.hpp"
#include "ballwheel/sim/input_checks.hpp"
#include "ballwheel/sim/link_transport.hpp"
#include "ballwheel/sim/result_directory.hpp"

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

/// An open file descriptor, closed by the destructor.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd_ >= 0) (void)::close(fd_);
  }
  [[nodiscard]] int get() const { return fd_; }

 private:
  int fd_ = -1;
};

/// The semihosting transport's two files, in a directory this object makes
/// (mkdtemp under $TMPDIR or /tmp) and removes, with only what it created
/// there, when it is destroyed (after QEMU, which QemuBoard kills first):
///   to_board    a regular file this side appends its frames to; the image
///               reads it from the start (0 bytes at its end: never blocks);
///               it grows by the frames sent (21 B per tick);
///   from_board  a FIFO the image writes its frames to; opened here first,
///               without blocking, so that the image's open does not wait.
/// Paths with a space or a comma are refused (QEMU's option syntax and the
/// image's "IN OUT" command line).
class SemihostFiles final : public ByteStream {
 public:
  SemihostFiles() {
    std::string pattern = semihost_directory_pattern();
    std::vector<char> buf(pattern.begin(), pattern.end());
    buf.push_back('\0');
    if (::mkdtemp(buf.data()) == nullptr) {
      throw PilError("qemu: cannot make a directory for the semihosting files from " + pattern + ": " +
                     std::strerror(errno));
    }
    dir_ = buf.data();
    to_board_ = dir_ + "/to_board";
    from_board_ = dir_ + "/from_board";
    try {
      to_ = std::make_unique<Fd>(::open(to_board_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_APPEND | O_CLOEXEC, 0600));
      if (to_->get() < 0) throw PilError("qemu: cannot create " + to_board_ + ": " + std::strerror(errno));
      made_to_ = true;
      if (::mkfifo(from_board_.c_str(), 0600) != 0) {
        throw PilError("qemu: cannot make the FIFO " + from_board_ + ": " + std::strerror(errno));
      }
      made_from_ = true;
      from_ = std::make_unique<Fd>(::open(from_board_.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC));
      if (from_->get() < 0) throw PilError("qemu: cannot open " + from_board_ + ": " + std::strerror(errno));
      // A SIGINT, SIGTERM or SIGHUP from here on removes them too (QEMU dies with this process).
      on_signal_ = std::make_unique<TemporaryFiles>(std::vector<std::string>{to_board_, from_board_}, dir_);
    } catch (...) {
      remove_files();
      throw;
    }
  }
  SemihostFiles(const SemihostFiles&) = delete;
  SemihostFiles& operator=(const SemihostFiles&) = delete;
  ~SemihostFiles() override {
    to_.reset();
    from_.reset();
    remove_files();
    on_signal_.reset();
  }
  [[nodiscard]] const std::string& to_board() const { return to_board_; }
  [[nodiscard]] const std::string& from_board() const { return from_board_; }

  /// Whether the image has written anything within `timeout` (its boot Hello).
  bool readable(std::chrono::milliseconds timeout) const {
    pollfd p{from_->get(), POLLIN, 0};
    return ::poll(&p, 1, static_cast<int>(timeout.count())) == 1 && (p.revents & POLLIN) != 0;
  }

  void write(std::span<const std::uint8_t> bytes) override {
    while (!bytes.empty()) {  // a regular file: takes everything, or fails
      const ssize_t n = ::write(to_->get(), bytes.data(), bytes.size());
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) throw LinkError("semihosting: cannot write " + to_board_ + ": " + std::strerror(errno));
      bytes = bytes.subspan(static_cast<std::size_t>(n));
    }
  }
  std::size_t read(std::span<std::uint8_t> out, std::chrono::milliseconds timeout) override {
    const Clock::time_point deadline = Clock::now() + timeout;
    for (;;) {
      const ssize_t n = ::read(from_->get(), out.data(), out.size());
      if (n > 0) {
        seen_writer_ = true;
        return static_cast<std::size_t>(n);
      }
      if (n == 0 && seen_writer_) throw LinkError("semihosting: the image closed " + from_board_ + " (QEMU ended?)");
      if (n < 0 && errno != EAGAIN && errno != EINTR) {
        throw LinkError("semihosting: cannot read " + from_board_ + ": " + std::strerror(errno));
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
      if (left.count() <= 0) return 0;
      pollfd p{from_->get(), POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) == 0) return 0;
      if (!seen_writer_ && (p.revents & POLLIN) == 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));  // no writer yet: EOF without data
      }
    }
  }

 private:
  /// Removes what this object made, and only that.
  void remove_files() {
    if (made_to_) (void)::unlink(to_board_.c_str());
    if (made_from_) (void)::unlink(from_board_.c_str());
    made_to_ = made_from_ = false;
    if (!dir_.empty()) (void)::rmdir(dir_.c_str());
    dir_.clear();
  }

  std::string dir_;
  std::string to_board_;
  std::string from_board_;
  bool made_to_ = false;
  bool made_from_ = false;
  bool seen_writer_ = false;
  std::unique_ptr<Fd> to_;
  std::unique_ptr<Fd> from_;
  std::unique_ptr<TemporaryFiles> on_signal_;
};

/// The image names the PIL images carry (firmware/target/main_pil.cpp's
/// BALLWHEEL_IMAGE_NAME, in their Hello), NUL-terminated in their .rodata.
constexpr std::string_view kSemihostImageName{"ballwheel_stm32f4_pil_semihost\0", 31};
constexpr std::string_view kUsartImageName{"ballwheel_stm32f4_pil\0", 22};
constexpr std::string_view kBoardImageName{"ballwheel_stm32f4\0", 18};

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
  where.board_image = printable_line(h.image_name.view());
  // The PIL images' build type ends in "+PIL" (main_pil.cpp): another image
  // (the board's own, whose loop drives a motor) would refuse the session.
  if (!h.build_type.view().ends_with("+PIL")) {
    throw PilError("PIL: the board runs " + quote_input(h.image_name.view()) + " (build " +
                   quote_input(h.build_type.view()) + "), not a PIL image: flash ballwheel_stm32f4_pil.elf (docs/pil.md)");
  }
  client.set_parameters(board_settings(s));
  const double setup_wait_s = client.stats().wait_s;  // Hello and parameters: not the run's
  const Clock::time_point t0 = Clock::now();
  RunResult r = simulate(s, {}, &client);
  where.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  // The session ends here (the board serves requests again, and the next
  // run's PilStart finds no session); after a board time-out it had ended already.
  (void)client.stop();
  const PilStats& st = client.stats();
  where.ticks = st.ticks;
  where.wait_s = st.wait_s - setup_wait_s;
  where.late_frames = st.late_frames;
  where.board_timeouts = st.board_timeouts;
  where.bytes_sent = st.bytes_sent;
  where.bytes_received = st.bytes_received;
  if (st.tick_cycles_count != 0U) {
    where.board_tick_cycles_mean = static_cast<double>(st.tick_cycles_sum) / static_cast<double>(st.tick_cycles_count);
    where.board_tick_cycles_max = st.tick_cycles_max;
  }
  if (st.frame_cycles_count != 0U) {
    where.board_frame_cycles_mean =
        static_cast<double>(st.frame_cycles_sum) / static_cast<double>(st.frame_cycles_count);
    where.board_frame_cycles_max = st.frame_cycles_max;
  }
  r.loop = where;
  return r;
}

const char* clock_name(link::PilClock c) { return c == link::PilClock::kRealTime ? "real_time" : "lockstep"; }

}  // namespace

/// qemu-system-arm with the PIL image; killed (SIGKILL) and reaped by the
/// destructor, and by the kernel if this process dies first.
class QemuProcess {
 public:
  explicit QemuProcess(std::vector<std::string> args) {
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
  explicit Impl(std::vector<std::string> args, std::unique_ptr<SemihostFiles> semihost_files)
      : files(std::move(semihost_files)), process(std::move(args)) {}
  std::unique_ptr<SemihostFiles> files;  ///< semihost: outlives QEMU (declared before it: destroyed after)
  QemuProcess process;
  std::unique_ptr<TransportStream> stream;  ///< usart
};

std::string semihost_directory_pattern() {
  const char* tmp = std::getenv("TMPDIR");
  std::error_code ec;
  const std::string base = tmp != nullptr && *tmp != '\0' ? std::filesystem::absolute(tmp, ec).string() : "/tmp";
  const std::string pattern = base + "/ballwheel-pil-XXXXXX";
  if (pattern.find_first_of(" ,") != std::string::npos) {
    throw PilError("qemu: the temporary directory's path has a space or a comma (set TMPDIR): " + pattern);
  }
  // The image reads "IN OUT" (SYS_GET_CMDLINE) into kImageCommandLineBytes,
  // its NUL included, and QEMU refuses a longer line: both paths must fit.
  constexpr std::size_t kFixed = std::string_view("/to_board").size() + std::string_view("/from_board").size() + 2;
  const std::size_t line = 2 * pattern.size() + kFixed;
  if (line > kImageCommandLineBytes) {
    const std::size_t most = (kImageCommandLineBytes - kFixed) / 2 - std::string_view("/ballwheel-pil-XXXXXX").size();
    throw PilError("qemu: $TMPDIR (" + std::to_string(base.size()) + " characters) is too long for the image: its two "
                   "files' paths would take " + std::to_string(line) + " of the " +
                   std::to_string(kImageCommandLineBytes) + " bytes it reads them into; use one of at most " +
                   std::to_string(most) + " characters");
  }
  return pattern;
}

void check_pil_image(const std::string& image, QemuTransport transport) {
  const auto bad = [&](const std::string& why) { return ScenarioError("--image", quote_input(image, 200) + ": " + why); };
  std::error_code ec;
  if (!std::filesystem::is_regular_file(image, ec)) throw bad("no such file (or not a regular file)");
  const std::string elf = read_input_file(image, 64U << 20U, "--image");  // an image is ~100 KB
  const auto u8 = [&](std::size_t at) { return static_cast<std::uint8_t>(elf[at]); };
  const auto u16 = [&](std::size_t at) { return static_cast<std::uint32_t>(u8(at) | (u8(at + 1) << 8U)); };
  const auto u32 = [&](std::size_t at) { return u16(at) | (u16(at + 2) << 16U); };
  // ELF32, little-endian, ARM, an executable: an image for the M4's core.
  if (elf.size() < 52 || elf.compare(0, 4, "\x7f" "ELF") != 0) throw bad("not an ELF file");
  if (u8(4) != 1 || u8(5) != 1 || u16(16) != 2 || u16(18) != 40) {
    throw bad("not a 32-bit little-endian ARM executable (an image for another machine?)");
  }
  const std::uint64_t phoff = u32(28);
  const std::uint64_t phentsize = u16(42);
  const std::uint64_t phnum = u16(44);
  if (phentsize < 32 || phnum == 0 || phoff + phentsize * phnum > elf.size()) throw bad("truncated (its program headers are cut off)");
  for (std::uint64_t i = 0; i < phnum; ++i) {
    const std::size_t ph = static_cast<std::size_t>(phoff + i * phentsize);
    const std::uint64_t type = u32(ph);
    const std::uint64_t offset = u32(ph + 4);
    const std::uint64_t filesz = u32(ph + 16);
    if (type == 1 && offset + filesz > elf.size()) {
      throw bad("truncated (a loadable segment ends at byte " + std::to_string(offset + filesz) + " of " +
                std::to_string(elf.size()) + ")");
    }
  }
  const std::uint64_t shoff = u32(32);
  if (shoff != 0 && shoff + std::uint64_t{u16(46)} * u16(48) > elf.size()) {
    throw bad("truncated (its section headers, the file's last part, are cut off)");
  }
  const bool semihost = elf.find(kSemihostImageName) != std::string::npos;
  const bool usart = elf.find(kUsartImageName) != std::string::npos;
  if (transport == QemuTransport::kSemihost && !semihost) {
    throw bad(usart ? "the USART PIL image: give --qemu-transport usart, or the semihosting image "
                      "ballwheel_stm32f4_pil_semihost.elf"
                    : std::string("this is not a PIL image") +
                          (elf.find(kBoardImageName) != std::string::npos ? " (the board's image: its loop drives a motor)"
                                                                           : "") +
                          "; --loop qemu runs ballwheel_stm32f4_pil_semihost.elf (docs/pil.md)");
  }
  if (transport == QemuTransport::kUsart && !usart) {
    throw bad(semihost ? "the semihosting PIL image: leave --qemu-transport at semihost, or give ballwheel_stm32f4_pil.elf"
                       : std::string("this is not a PIL image") +
                             (elf.find(kBoardImageName) != std::string::npos ? " (the board's image: its loop drives a motor)"
                                                                              : "") +
                             "; --qemu-transport usart runs ballwheel_stm32f4_pil.elf (docs/pil.md)");
  }
}

QemuBoard::QemuBoard(const std::string& qemu, const std::string& image, std::chrono::milliseconds connect_timeout,
                     QemuTransport transport, int icount_shift) {
  if (transport == QemuTransport::kSemihost) (void)semihost_directory_pattern();  // $TMPDIR: before anything starts
  const std::vector<std::string> places = pil_image_candidates(transport);
  std::error_code ec;
  if (std::find(places.begin(), places.end(), image) != places.end() && !std::filesystem::exists(image, ec)) {
    throw PilError("qemu: no PIL image at " + places.front() + " nor at " + places.back() +
                   " (build it: cmake --preset stm32f4 && cmake --build --preset stm32f4, or give --image)");
  }
  check_pil_image(image, transport);
  std::vector<std::string> args{qemu, "-M", "netduinoplus2", "-nographic", "-monitor", "none"};
  std::unique_ptr<SemihostFiles> files;
  if (transport == QemuTransport::kSemihost) {
    files = std::make_unique<SemihostFiles>();
    port_ = "semihosting:" + files->to_board() + "," + files->from_board();
    args.insert(args.end(), {"-serial", "null", "-semihosting-config",
                             "enable=on,target=native,arg=" + files->to_board() + ",arg=" + files->from_board()});
  } else {
    port_ = "tcp:127.0.0.1:" + std::to_string(free_port());
    args.insert(args.end(), {"-serial", port_ + ",server=on,wait=off,nodelay=on"});
  }
  if (icount_shift >= 0) {
    args.insert(args.end(), {"-icount", "shift=" + std::to_string(icount_shift) + ",align=off,sleep=off"});
  }
  args.insert(args.end(), {"-kernel", image});
  impl_ = std::make_unique<Impl>(std::move(args), std::move(files));  // killed on every way out from here
  const Clock::time_point deadline = Clock::now() + connect_timeout;
  for (;;) {
    int status = 0;
    if (!impl_->process.running(status)) {
      throw PilError(qemu + " exited at start (status " + std::to_string(WEXITSTATUS(status)) +
                     "; 127: not found, cmake/setup-debian.sh installs qemu-system-arm; 1 from a semihosting "
                     "image: it could not open its files, or the image is not a semihosting one)");
    }
    if (impl_->files) {
      if (impl_->files->readable(std::chrono::milliseconds(50))) return;  // the boot Hello is there
      if (Clock::now() >= deadline) throw PilError("qemu: the semihosting image said nothing at boot (" + image + ")");
      continue;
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

ByteStream& QemuBoard::stream() {
  if (impl_->files) return *impl_->files;
  return *impl_->stream;
}

std::vector<std::string> pil_image_candidates(QemuTransport transport) {
  const char* file = transport == QemuTransport::kSemihost ? "ballwheel_stm32f4_pil_semihost.elf" : "ballwheel_stm32f4_pil.elf";
  return {std::string(BALLWHEEL_STM32F4_PRESET_IMAGE_DIR) + "/" + file,
          std::string(BALLWHEEL_TEST_TREE_IMAGE_DIR) + "/" + file};
}

std::string default_pil_image(QemuTransport transport) {
  const std::vector<std::string> places = pil_image_candidates(transport);
  for (const std::string& p : places) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(p, ec)) return p;
  }
  return places.front();
}

const char* to_string(QemuTransport transport) {
  return transport == QemuTransport::kSemihost ? "semihost" : "usart";
}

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
  where.image = o.image.empty() ? default_pil_image(o.qemu_transport) : o.image;
  where.qemu_icount_shift = o.qemu_icount_shift;
  QemuBoard qemu(o.qemu, where.image, o.connect_timeout, o.qemu_transport, o.qemu_icount_shift);  // QEMU killed however this scope ends
  where.port = qemu.port();
  return run_remote(s, qemu.stream(), o, where);
}

}  // namespace ballwheel::sim
