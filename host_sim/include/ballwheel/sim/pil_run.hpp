#pragma once
// Where a run's loop runs (ballwheel-sim run --loop, docs/pil.md):
//   host        the local loop (SIL: the firmware's ControlLoop compiled for the host)
//   pil         the board image behind --port (tcp:HOST:PORT, or a serial
//               device such as /dev/ttyACM0 at --baud): a real board, or a
//               QEMU started by hand
//   qemu        qemu-system-arm -M netduinoplus2 with the PIL image, started
//               here, connected over its serial0 as a TCP server on
//               127.0.0.1, and killed when the run ends, however it ends
//               (error, exception, SIGINT: the child also dies with us,
//               PR_SET_PDEATHSIG)
//   in_process  the image's PIL code compiled for the host (InProcessBoard):
//               the protocol without QEMU, for the host's own cost per tick
// In every remote case the scenario's loop parameters are sent through the
// parameter protocol before the session starts and read back bit for bit.
//
// Host only (POSIX). Throws PilError / LinkError with a one-line message.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "ballwheel/sim/pil.hpp"
#include "ballwheel/sim/simulator.hpp"

namespace ballwheel::sim {

enum class LoopWhere { kHost, kPort, kQemu, kInProcess };

struct LoopRunOptions {
  LoopWhere where = LoopWhere::kHost;
  std::string port;                 ///< kPort: tcp:HOST:PORT or a serial device
  std::uint32_t baud = 921600;      ///< kPort, serial devices
  std::string image;                ///< kQemu: the PIL image (ballwheel_stm32f4_pil.elf)
  std::string qemu = "qemu-system-arm";
  PilOptions link{};
  std::chrono::milliseconds connect_timeout{10000};
};

/// qemu-system-arm -M netduinoplus2 running `image`, its serial0 (USART1) a
/// TCP server on a free port of 127.0.0.1, connected. The destructor kills
/// QEMU (SIGKILL) and reaps it; if this process dies first, the kernel kills
/// it (PR_SET_PDEATHSIG). Throws PilError: no image, QEMU not started, no connection.
class QemuBoard {
 public:
  QemuBoard(const std::string& qemu, const std::string& image, std::chrono::milliseconds connect_timeout);
  QemuBoard(const QemuBoard&) = delete;
  QemuBoard& operator=(const QemuBoard&) = delete;
  ~QemuBoard();
  [[nodiscard]] ByteStream& stream();
  [[nodiscard]] const std::string& port() const { return port_; }

 private:
  struct Impl;
  std::string port_;
  std::unique_ptr<Impl> impl_;
};

/// The PIL image the stm32f4 preset builds in this source tree (the default of --image).
[[nodiscard]] std::string default_pil_image();

/// The scenario's loop settings as the board holds them (floats, the
/// simulated rig's index angle included): what the parameter protocol sends.
[[nodiscard]] firmware::LoopSettings<float> board_settings(const Scenario& s);

/// Runs s with its loop where o says; r.loop records where and the link's counts.
[[nodiscard]] RunResult simulate_with_loop(const Scenario& s, const LoopRunOptions& o);

}  // namespace ballwheel::sim
