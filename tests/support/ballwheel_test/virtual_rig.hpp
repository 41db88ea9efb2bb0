#pragma once
// The virtual rig (ballwheel-sim rig) as a test's board: started on an
// ephemeral port, killed when the object goes (and by itself after
// max_seconds, so that no test leaves one behind).
#include <chrono>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "ballwheel_test/process.hpp"

namespace ballwheel::test {

class VirtualRig {
 public:
  /// ballwheel-sim rig ARGS... --listen 127.0.0.1:0 --max-seconds S; port() is
  /// empty if it did not say where it listens within 10 s.
  VirtualRig(const std::string& sim_exe, const std::vector<std::string>& args, int max_seconds = 60) {
    std::vector<std::string> argv{sim_exe, "rig"};
    argv.insert(argv.end(), args.begin(), args.end());
    argv.insert(argv.end(), {"--listen", "127.0.0.1:0", "--max-seconds", std::to_string(max_seconds)});
    proc_ = std::make_unique<Process>(argv);
    for (int i = 0; i < 5 && port_.empty(); ++i) {
      const auto line = proc_->read_line(std::chrono::milliseconds(10000));
      if (!line) break;
      constexpr std::string_view kListening = "rig: listening on ";
      if (line->starts_with(kListening)) port_ = line->substr(kListening.size());
    }
  }
  /// "tcp:127.0.0.1:PORT", ballwheel-link's --port.
  [[nodiscard]] const std::string& port() const { return port_; }

 private:
  std::unique_ptr<Process> proc_;
  std::string port_;
};

}  // namespace ballwheel::test
