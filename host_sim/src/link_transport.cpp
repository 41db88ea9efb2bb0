#include "ballwheel/sim/link_transport.hpp"

// termios2 (arbitrary baud, BOTHER) comes from the kernel's header, which
// clashes with glibc's <termios.h>: only the kernel's is included here.
#include <asm/termbits.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <system_error>
#include <string_view>

#include "ballwheel/sim/input_checks.hpp"

namespace ballwheel::sim {

namespace {

std::string errno_text(int e) { return std::generic_category().message(e); }  // thread-safe, unlike strerror

/// A file descriptor, closed once.
class Fd {
 public:
  explicit Fd(int fd = -1) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  [[nodiscard]] int get() const { return fd_; }

 private:
  int fd_;
};

/// poll() for one event, retried on EINTR; false on a time-out.
bool wait_for(int fd, short events, std::chrono::milliseconds timeout, const std::string& name) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    pollfd p{fd, events, 0};
    const int n = ::poll(&p, 1, static_cast<int>(left.count() < 0 ? 0 : left.count()));
    if (n > 0) {
      if ((p.revents & POLLNVAL) != 0) throw LinkError(name + ": the port was closed");
      return true;  // POLLERR / POLLHUP: the read or write that follows says what happened
    }
    if (n == 0) return false;
    if (errno != EINTR) throw LinkError(name + ": poll: " + errno_text(errno));
  }
}

class FdTransport : public Transport {
 public:
  FdTransport(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}

  std::size_t read(std::span<std::uint8_t> out, std::chrono::milliseconds timeout) override {
    if (out.empty()) return 0;
    if (!wait_for(fd_.get(), POLLIN, timeout, name_)) return 0;
    for (;;) {
      const ssize_t n = ::read(fd_.get(), out.data(), out.size());
      if (n > 0) return static_cast<std::size_t>(n);
      if (n == 0) throw LinkError(name_ + ": closed by the other end");
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return 0;
      throw LinkError(name_ + ": read: " + errno_text(errno));
    }
  }

  void write(std::span<const std::uint8_t> bytes, std::chrono::milliseconds timeout) override {
    std::size_t done = 0;
    while (done < bytes.size()) {
      if (!wait_for(fd_.get(), POLLOUT, timeout, name_)) {
        throw LinkError(name_ + ": write timed out after " + std::to_string(timeout.count()) +
                        " ms (the other end does not take bytes)");
      }
      const ssize_t n = send_some(bytes.subspan(done));
      if (n > 0) {
        done += static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK)) continue;
      throw LinkError(name_ + ": write: " + (n < 0 ? errno_text(errno) : std::string("no progress")));
    }
  }

  [[nodiscard]] std::string name() const override { return name_; }

 protected:
  virtual ssize_t send_some(std::span<const std::uint8_t> bytes) {
    return ::write(fd_.get(), bytes.data(), bytes.size());
  }
  [[nodiscard]] int fd() const { return fd_.get(); }

 private:
  Fd fd_;
  std::string name_;
};

class SocketTransport final : public FdTransport {
 public:
  using FdTransport::FdTransport;

 protected:
  ssize_t send_some(std::span<const std::uint8_t> bytes) override {
    return ::send(fd(), bytes.data(), bytes.size(), MSG_NOSIGNAL);  // no SIGPIPE from a closed peer
  }
};

std::unique_ptr<Transport> open_tcp(std::string_view rest, const std::string& spec,
                                    std::chrono::milliseconds timeout) {
  // HOST:PORT, HOST possibly [v6].
  std::string host;
  std::string_view port_text;
  if (!rest.empty() && rest.front() == '[') {
    const std::size_t close = rest.find(']');
    if (close == std::string_view::npos || close + 1 >= rest.size() || rest[close + 1] != ':') {
      throw std::invalid_argument("port " + quote_input(spec) + ": expected tcp:[IPv6]:PORT");
    }
    host = std::string(rest.substr(1, close - 1));
    port_text = rest.substr(close + 2);
  } else {
    const std::size_t colon = rest.rfind(':');
    if (colon == std::string_view::npos) throw std::invalid_argument("port " + quote_input(spec) + ": expected tcp:HOST:PORT");
    host = std::string(rest.substr(0, colon));
    port_text = rest.substr(colon + 1);
  }
  unsigned port = 0;
  const auto [ptr, ec] = std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (host.empty() || ec != std::errc() || ptr != port_text.data() + port_text.size() || port == 0 || port > 65535) {
    throw std::invalid_argument("port " + quote_input(spec) + ": expected tcp:HOST:PORT with PORT 1..65535");
  }
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  const std::string port_str = std::to_string(port);
  const int gai = ::getaddrinfo(host.c_str(), port_str.c_str(), &hints, &found);
  if (gai != 0) throw LinkError(spec + ": cannot resolve " + quote_input(host) + ": " + ::gai_strerror(gai));
  std::string last_error = "no address";
  for (addrinfo* a = found; a != nullptr; a = a->ai_next) {
    const int s = ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (s < 0) {
      last_error = errno_text(errno);
      continue;
    }
    auto t = std::make_unique<SocketTransport>(s, spec);
    if (::connect(s, a->ai_addr, a->ai_addrlen) != 0) {
      if (errno != EINPROGRESS) {
        last_error = errno_text(errno);
        continue;
      }
      if (!wait_for(s, POLLOUT, timeout, spec)) {
        last_error = "no answer within " + std::to_string(timeout.count()) + " ms";
        continue;
      }
      int err = 0;
      socklen_t len = sizeof err;
      if (::getsockopt(s, SOL_SOCKET, SO_ERROR, &err, &len) != 0 || err != 0) {
        last_error = errno_text(err != 0 ? err : errno);
        continue;
      }
    }
    const int one = 1;
    (void)::setsockopt(s, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);  // commands go out at once
    ::freeaddrinfo(found);
    return t;
  }
  ::freeaddrinfo(found);
  throw LinkError(spec + ": cannot connect: " + last_error + " (is the board or the emulator listening?)");
}

std::unique_ptr<Transport> open_serial(const std::string& path, std::uint32_t baud) {
  if (baud < 50 || baud > 4000000) {
    throw std::invalid_argument("--baud " + std::to_string(baud) + ": must be 50..4000000");
  }
  const std::string name = path + " at " + std::to_string(baud) + " baud";
  // Something that exists and is not a character device is not a port at
  // all: bad input, refused before it is opened (a FIFO's open would succeed).
  struct stat before {};
  if (::stat(path.c_str(), &before) == 0 && !S_ISCHR(before.st_mode)) {
    const char* what = S_ISDIR(before.st_mode)    ? "a directory"
                       : S_ISFIFO(before.st_mode) ? "a FIFO"
                       : S_ISREG(before.st_mode)  ? "a regular file"
                       : S_ISSOCK(before.st_mode) ? "a socket"
                                                  : "not a character device";
    throw std::invalid_argument("--port " + quote_input(path) + ": " + what +
                                ", not a serial device (/dev/ttyUSB0, /dev/ttyACM0) or tcp:HOST:PORT");
  }
  const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    if (e == ENOENT) throw LinkError(path + ": no such port (is the adapter plugged in? ls /dev/ttyUSB* /dev/ttyACM*)");
    if (e == EBUSY) throw LinkError(path + ": busy (another program has the port open)");
    if (e == EACCES) throw LinkError(path + ": permission denied (add yourself to the dialout group)");
    throw LinkError(path + ": cannot open: " + errno_text(e));
  }
  auto t = std::make_unique<FdTransport>(fd, name);
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISCHR(st.st_mode)) throw LinkError(path + ": not a serial device");
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    throw LinkError(path + ": busy (another program holds the port: " + errno_text(errno) + ")");
  }
  (void)::ioctl(fd, TIOCEXCL);  // no second opener while we have it
  termios2 tio{};
  if (::ioctl(fd, TCGETS2, &tio) != 0) {
    const int e = errno;
    if (e == ENOTTY) {
      throw std::invalid_argument("--port " + quote_input(path) + ": a character device that is not a terminal, not a "
                                  "serial port (" + errno_text(e) + ")");
    }
    throw LinkError(path + ": not a serial port (" + errno_text(e) + ")");
  }
  // Raw 8N1, no flow control, no echo, no line discipline.
  tio.c_iflag &= ~static_cast<tcflag_t>(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON | IXOFF | IXANY);
  tio.c_oflag &= ~static_cast<tcflag_t>(OPOST);
  tio.c_lflag &= ~static_cast<tcflag_t>(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
  tio.c_cflag &= ~static_cast<tcflag_t>(CSIZE | PARENB | CSTOPB | CRTSCTS | CBAUD | (CBAUD << IBSHIFT));
  tio.c_cflag |= CS8 | CREAD | CLOCAL | BOTHER | (BOTHER << IBSHIFT);
  tio.c_ispeed = baud;
  tio.c_ospeed = baud;
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  if (::ioctl(fd, TCSETS2, &tio) != 0) throw LinkError(name + ": cannot set: " + errno_text(errno));
  termios2 back{};
  if (::ioctl(fd, TCGETS2, &back) != 0 || back.c_ospeed != baud) {
    throw LinkError(path + ": the adapter does not take " + std::to_string(baud) + " baud (it set " +
                    std::to_string(back.c_ospeed) + ")");
  }
  (void)::ioctl(fd, TCFLSH, TCIOFLUSH);  // drop what arrived before we listened
  return t;
}

}  // namespace

std::unique_ptr<Transport> open_transport(const std::string& spec, std::uint32_t baud,
                                          std::chrono::milliseconds connect_timeout) {
  constexpr std::string_view kTcp = "tcp:";
  if (spec.empty()) throw std::invalid_argument("--port: empty (a serial device such as /dev/ttyUSB0, or tcp:HOST:PORT)");
  if (std::string_view(spec).starts_with(kTcp)) return open_tcp(std::string_view(spec).substr(kTcp.size()), spec, connect_timeout);
  return open_serial(spec, baud);
}

}  // namespace ballwheel::sim
