#pragma once
// Child processes for the tests that run real executables (ballwheel-link,
// the test board, QEMU): no shell, stdin from /dev/null, stdout and stderr
// captured, and a time-out after which the child is killed (SIGKILL), so no
// test can hang on a stuck child or leave one behind.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace ballwheel::test {

struct ProcessResult {
  int exit_code = -1;     ///< -1: killed (time-out) or by a signal
  bool timed_out = false;
  std::string out;
  std::string err;
};

/// A running child with its stdout and stderr on pipes.
class Process {
 public:
  explicit Process(const std::vector<std::string>& argv) {
    int out[2] = {-1, -1};
    int err[2] = {-1, -1};
    if (::pipe2(out, O_CLOEXEC) != 0 || ::pipe2(err, O_CLOEXEC) != 0) return;
    pid_ = ::fork();
    if (pid_ == 0) {
      const int devnull = ::open("/dev/null", O_RDONLY);
      ::dup2(devnull, 0);
      ::dup2(out[1], 1);
      ::dup2(err[1], 2);
      std::vector<char*> args;
      for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      ::execv(args[0], args.data());
      ::_exit(127);
    }
    ::close(out[1]);
    ::close(err[1]);
    out_ = out[0];
    err_ = err[0];
  }
  ~Process() {
    kill();
    if (out_ >= 0) ::close(out_);
    if (err_ >= 0) ::close(err_);
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  [[nodiscard]] bool started() const { return pid_ > 0; }

  /// Sends sig to the running child (false if there is none).
  bool signal(int sig) const { return pid_ > 0 && ::kill(pid_, sig) == 0; }

  /// Reads stdout until a whole line arrives (without the newline), or nullopt after the time-out.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      const std::size_t nl = out_text_.find('\n');
      if (nl != std::string::npos) {
        std::string line = out_text_.substr(0, nl);
        out_text_.erase(0, nl + 1);
        return line;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0 || !pump(static_cast<int>(left.count()))) return std::nullopt;
    }
  }

  /// Waits for the exit, collecting the output; kills the child after the time-out.
  ProcessResult wait(std::chrono::milliseconds timeout) {
    ProcessResult r;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (out_ >= 0 || err_ >= 0) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) {
        r.timed_out = true;
        break;
      }
      (void)pump(static_cast<int>(left.count()));
    }
    if (r.timed_out) kill();
    int status = 0;
    if (pid_ > 0 && ::waitpid(pid_, &status, 0) == pid_) {
      r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    pid_ = -1;
    r.out = out_text_;
    r.err = err_text_;
    return r;
  }

  /// SIGKILL and reap (nothing if it has exited and been reaped).
  void kill() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      (void)::waitpid(pid_, &status, 0);
      pid_ = -1;
    }
  }

 private:
  /// One poll of both pipes; false when both are closed or nothing came in time.
  bool pump(int timeout_ms) {
    std::array<pollfd, 2> p{{{out_, POLLIN, 0}, {err_, POLLIN, 0}}};
    const int n = ::poll(p.data(), p.size(), timeout_ms);
    if (n <= 0) return false;
    bool any = false;
    for (std::size_t i = 0; i < 2; ++i) {
      if (p[i].fd < 0 || p[i].revents == 0) continue;
      std::array<char, 4096> buf{};
      const ssize_t k = ::read(p[i].fd, buf.data(), buf.size());
      int& fd = i == 0 ? out_ : err_;
      if (k <= 0) {
        ::close(fd);
        fd = -1;
        continue;
      }
      (i == 0 ? out_text_ : err_text_).append(buf.data(), static_cast<std::size_t>(k));
      any = true;
    }
    return any || out_ >= 0 || err_ >= 0;
  }

  pid_t pid_ = -1;
  int out_ = -1;
  int err_ = -1;
  std::string out_text_;
  std::string err_text_;
};

/// Starts a test server (argv) that prints "port N" on its first line once it
/// listens on 127.0.0.1; returns "tcp:127.0.0.1:N", or "" if it did not say so
/// within 10 s. The server runs until `server` is destroyed.
inline std::string start_tcp_server(std::unique_ptr<Process>& server, const std::vector<std::string>& argv) {
  server = std::make_unique<Process>(argv);
  const auto line = server->read_line(std::chrono::milliseconds(10000));
  return line && line->starts_with("port ") ? "tcp:127.0.0.1:" + line->substr(5) : std::string();
}

/// Runs argv to its end (at most `timeout`).
inline ProcessResult run_process(const std::vector<std::string>& argv,
                                 std::chrono::milliseconds timeout = std::chrono::milliseconds(30000)) {
  Process p(argv);
  return p.wait(timeout);
}

}  // namespace ballwheel::test
