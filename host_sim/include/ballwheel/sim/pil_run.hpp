#pragma once
// Where a run's loop runs (ballwheel-sim run --loop, docs/pil.md):
//   host        the local loop (SIL: the firmware's ControlLoop compiled for the host)
//   pil         the board image behind --port (tcp:HOST:PORT, or a serial
//               device such as /dev/ttyACM0 at --baud): a real board, or a
//               QEMU started by hand
//   qemu        qemu-system-arm -M netduinoplus2 with a PIL image, started
//               here and killed when the run ends, however it ends (error,
//               exception, SIGINT: the child also dies with us,
//               PR_SET_PDEATHSIG). Two byte transports (QemuTransport):
//               semihosting (default; ballwheel_stm32f4_pil_semihost.elf on
//               two files in a directory this process makes and removes) or usart (the flashable
//               ballwheel_stm32f4_pil.elf on QEMU's serial0, a TCP server on
//               127.0.0.1)
//   in_process  the image's PIL code compiled for the host (InProcessBoard):
//               the protocol without QEMU, for the host's own cost per tick
// In every remote case the scenario's loop parameters are sent through the
// parameter protocol before the session starts and read back bit for bit.
//
// Host only (POSIX). Throws PilError / LinkError with a one-line message.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ballwheel/sim/pil.hpp"
#include "ballwheel/sim/simulator.hpp"

namespace ballwheel::sim {

enum class LoopWhere { kHost, kPort, kQemu, kInProcess };

/// --loop qemu's byte transport (docs/pil.md "Transports").
enum class QemuTransport {
  kSemihost,  ///< ARM semihosting file I/O on two host files: a frame per emulator exit
  kUsart,     ///< USART1 as QEMU's -serial over TCP: QEMU 7.2 moves one byte per main-loop round trip
};

struct LoopRunOptions {
  LoopWhere where = LoopWhere::kHost;
  std::string port;                 ///< kPort: tcp:HOST:PORT or a serial device
  std::uint32_t baud = 921600;      ///< kPort, serial devices
  std::string image;                ///< kQemu: the PIL image (empty: default_pil_image(qemu_transport))
  QemuTransport qemu_transport = QemuTransport::kSemihost;  ///< kQemu
  /// kQemu: -icount shift=S,align=off,sleep=off (0..10; -1: none), for the
  /// board's cost in instructions (summary.json loop.board_instructions).
  int qemu_icount_shift = -1;
  std::string qemu = "qemu-system-arm";
  PilOptions link{};
  std::chrono::milliseconds connect_timeout{10000};
};

/// qemu-system-arm -M netduinoplus2 running `image`, connected:
///  - kUsart: its serial0 (USART1) a TCP server on a free port of 127.0.0.1;
///  - kSemihost: semihosting on; in a directory this object makes (mkdtemp
///    under $TMPDIR or /tmp) a regular file the frames to the image are
///    appended to (the image's reads at its end return 0 bytes: they never
///    block) and a FIFO the image's frames come back on, named in
///    -semihosting-config arg=IN,arg=OUT; connected once the image's boot
///    Hello is readable. The files and the directory (only what this object
///    made) are removed after QEMU is killed.
/// The destructor kills QEMU (SIGKILL) and reaps it; if this process dies
/// first, the kernel kills it (PR_SET_PDEATHSIG). Throws PilError: no image,
/// QEMU not started or exited, no connection within connect_timeout.
class QemuBoard {
 public:
  /// icount_shift >= 0: -icount shift=S,align=off,sleep=off (virtual time
  /// 2^S ns per instruction; the image's SysTick counts 0.168 * 2^S per instruction).
  QemuBoard(const std::string& qemu, const std::string& image, std::chrono::milliseconds connect_timeout,
            QemuTransport transport = QemuTransport::kUsart, int icount_shift = -1);
  QemuBoard(const QemuBoard&) = delete;
  QemuBoard& operator=(const QemuBoard&) = delete;
  ~QemuBoard();
  [[nodiscard]] ByteStream& stream();
  /// tcp:127.0.0.1:PORT (usart) or semihosting:DIR/to_board,DIR/from_board (semihost).
  [[nodiscard]] const std::string& port() const { return port_; }

 private:
  struct Impl;
  std::string port_;
  std::unique_ptr<Impl> impl_;
};

/// Where a PIL image for `transport` (ballwheel_stm32f4_pil.elf for usart,
/// ballwheel_stm32f4_pil_semihost.elf for semihost) is built, in order: the
/// stm32f4 preset's tree of this source tree (build/stm32f4/firmware/target),
/// then the one the test suite builds in this build tree
/// (tests/target/stm32f4-image/firmware/target).
[[nodiscard]] std::vector<std::string> pil_image_candidates(QemuTransport transport);
/// The default of --image: the first of the candidates that exists (the first
/// if none does).
[[nodiscard]] std::string default_pil_image(QemuTransport transport = QemuTransport::kUsart);

/// The size of the PIL image's buffer for QEMU's semihosting command line
/// "IN OUT" (firmware/target/main_pil.cpp, open_port()) [bytes, its NUL included].
inline constexpr std::size_t kImageCommandLineBytes = 256;
/// The mkdtemp() pattern of the semihosting files' directory: $TMPDIR (made
/// absolute; /tmp without it) + /ballwheel-pil-XXXXXX. Throws PilError if the
/// path has a space or a comma, or if the two files' paths would not fit the
/// image's command line (kImageCommandLineBytes).
[[nodiscard]] std::string semihost_directory_pattern();
/// Checks that `image` is a PIL image for `transport`: an ELF32 ARM
/// executable, whole (every loadable segment inside the file), holding that
/// transport's PIL image name. Throws ScenarioError("--image", why): not a
/// file, not ELF, another machine's, truncated, the other transport's image,
/// not a PIL image (the board's image named as such).
void check_pil_image(const std::string& image, QemuTransport transport);
[[nodiscard]] const char* to_string(QemuTransport transport);

/// The scenario's loop settings as the board holds them (floats, the
/// simulated rig's index angle included): what the parameter protocol sends.
[[nodiscard]] firmware::LoopSettings<float> board_settings(const Scenario& s);

/// Runs s with its loop where o says; r.loop records where and the link's counts.
[[nodiscard]] RunResult simulate_with_loop(const Scenario& s, const LoopRunOptions& o);

}  // namespace ballwheel::sim
