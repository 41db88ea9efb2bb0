// A board on the host behind a loopback TCP socket, for ballwheel-link's tests
// (tests/link/CMakeLists.txt): the real app::Application, firmware::ControlLoop
// and ParameterStore (on a simulated flash), hal/host's SimulatedPeripherals
// for the sensors (with the rig's ball-sensor noise) and the amplifier, and the paper's plant (14)-(17)
// (model/plant.hpp) integrated between the ticks with RK4 (1 ms in 20 steps).
// It runs in real time, 1 kHz, like the board; USART1 at 921600 baud is
// UartLink (92 bytes per tick), so the link's real bandwidth applies.
//
// The ball is held where it is by the user's hand until the loop balances
// (as on the rig: hold the ball near the top, start the experiment); from
// then on the plant moves, and when the loop stops balancing (disarm, fault)
// the hand holds the ball again where it is.
//
//   link_test_board [--theta1 RAD] [--inject N] [--erase-ms MS] [--max-seconds S]
//
// --erase-ms: each sector erase takes that long, the board deaf meanwhile (a
// 128 KB sector of the STM32F405/407 takes 1-2 s; docs/link.md "Saving").
// Prints "port N" (the TCP port it listens on, 127.0.0.1) on stdout once it
// listens; serves one connection at a time, the board's state persisting
// between them, as a board does between two runs of the tool. Exits after
// --max-seconds (default 120), so that no test can leave it behind.
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include "ballwheel/app/application.hpp"
#include "ballwheel/firmware/control_loop.hpp"
#include "ballwheel/firmware/parameter_store.hpp"
#include "ballwheel/hal/board.hpp"
#include "ballwheel/hal/host/simulated_flash.hpp"
#include "ballwheel/hal/host/simulated_peripherals.hpp"
#include "ballwheel/model/parameters.hpp"
#include "ballwheel/model/plant.hpp"
#include "ballwheel_test/uart_link.hpp"

namespace {

namespace hal = ballwheel::hal;
namespace fw = ballwheel::firmware;
namespace app = ballwheel::app;
namespace model = ballwheel::model;

struct Options {
  double theta1_rad = 0.05;
  unsigned inject = 0;
  unsigned erase_ms = 0;
  double max_seconds = 120.0;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const char* v = argv[i + 1];
    if (k == "--theta1") {
      o.theta1_rad = std::strtod(v, nullptr);
    } else if (k == "--inject") {
      o.inject = static_cast<unsigned>(std::strtoul(v, nullptr, 10));
    } else if (k == "--erase-ms") {
      o.erase_ms = static_cast<unsigned>(std::strtoul(v, nullptr, 10));
    } else if (k == "--max-seconds") {
      o.max_seconds = std::strtod(v, nullptr);
    } else {
      std::fprintf(stderr, "link_test_board: unknown option %s\n", k.c_str());
      std::exit(2);
    }
  }
  return o;
}

/// The plant of (14)-(17) in double: one tick of RK4 with the drive held.
struct Plant {
  model::PlantParameters<double> P = model::table1<double>();
  model::State<double> x{};
  void advance(double dt_s, const hal::host::MotorDrive& drive) {
    const auto f = [&](const model::State<double>& s) {
      if (drive.enabled) return model::euler_lagrange_derivative(P, s, drive.voltage_v);
      const auto acc = model::euler_lagrange_accelerations(P, s[model::kTheta1], 0.0);  // open circuit: no torque
      return model::State<double>{s[model::kTheta1Dot], acc[0], s[model::kTheta2Dot], acc[1]};
    };
    constexpr int kSteps = 20;
    const double h = dt_s / kSteps;
    for (int i = 0; i < kSteps; ++i) {
      const auto add = [](const model::State<double>& a, const model::State<double>& b, double k) {
        return model::State<double>{a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2], a[3] + k * b[3]};
      };
      const auto k1 = f(x);
      const auto k2 = f(add(x, k1, h / 2));
      const auto k3 = f(add(x, k2, h / 2));
      const auto k4 = f(add(x, k3, h));
      for (std::size_t j = 0; j < 4; ++j) x[j] += h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
    }
  }
};

/// A flash whose erase takes `erase_ms` (the whole board stalls, as the
/// board's CPU does while its flash erases), the rest as SimulatedFlash.
// final, never deleted through the base (whose destructor is protected).
class SlowFlash final : public hal::FlashSectors {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  SlowFlash(std::size_t count, std::size_t size, unsigned erase_ms)
      : FlashSectors(count, size), flash_(count, size), erase_ms_(erase_ms) {}

 private:
  bool do_erase(std::size_t sector) override {
    std::this_thread::sleep_for(std::chrono::milliseconds(erase_ms_));
    return flash_.erase(sector);
  }
  bool do_program(std::size_t sector, std::size_t offset, std::span<const std::uint8_t> bytes) override {
    return flash_.program(sector, offset, bytes);
  }
  bool do_read(std::size_t sector, std::size_t offset, std::span<std::uint8_t> out) override {
    return flash_.read(sector, offset, out);
  }
  hal::host::SimulatedFlash flash_;
  unsigned erase_ms_;
};

int listen_socket(std::uint16_t& port) {
  const int s = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (s < 0) return -1;
  const int one = 1;
  (void)::setsockopt(s, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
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
    std::fprintf(stderr, "link_test_board: cannot listen: %s\n", std::strerror(errno));
    return 1;
  }

  // The rig's ball-sensor noise (5e-4 rad, about one ADC code, as in
  // tests/bench/bench_scenarios.hpp): a perfectly still reading would be the
  // frozen sensor the loop's check looks for.
  hal::host::SensorOptions sensors{};
  sensors.ball_noise_std_rad = 5e-4;
  sensors.seed = 7;
  hal::host::SimulatedPeripherals hw(hal::kBoard, sensors);
  SlowFlash flash(2, 1024, o.erase_ms);
  fw::ParameterStore store(flash);
  const fw::StoredParameters boot = store.load();
  Plant plant;
  plant.x = {o.theta1_rad, 0.0, 0.0, 0.0};
  fw::ControlLoop loop(hw, app::loop_config_for(boot.settings, hal::kBoard, nullptr));
  (void)loop.set_wheel_reference(hw.encoder_count_at(0.0), 0.0F);
  ballwheel::test::UartLink uart(ballwheel::test::BadFrameInjection{o.inject, 20, 10});
  app::Application application(loop, uart, &store, hal::kBoard, app::BootInfo{boot, "power_on", {}},
                               app::ImageInfo{"link_test_board", "0000000000000000", "host"}, nullptr);
  application.announce();

  std::printf("port %u\n", static_cast<unsigned>(port));
  std::fflush(stdout);

  const double dt = static_cast<double>(hal::kBoard.tick_period_s);
  const std::size_t bytes_per_tick = hal::kHostLink.bytes_per_second() / 1000U;  // 92 at 921600 baud
  int client = -1;
  std::vector<std::uint8_t> unsent;  // accepted by the line, not yet by the socket
  bool mid_frame = false;            // a host that connected inside a frame hears the line from the next one on
  bool at_boundary = true;           // the line's last byte ended a frame (or none went out yet)
  const auto start = std::chrono::steady_clock::now();
  auto next = start;
  for (;;) {
    if (std::chrono::steady_clock::now() - start > std::chrono::duration<double>(o.max_seconds)) break;
    if (client < 0) {
      client = ::accept4(listener, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (client >= 0) {
        const int one = 1;
        (void)::setsockopt(client, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        unsent.clear();
        mid_frame = !at_boundary;
      }
    }
    if (client >= 0) {
      std::array<std::uint8_t, 4096> buf{};
      const ssize_t n = ::recv(client, buf.data(), buf.size(), 0);
      if (n > 0) {
        uart.received(std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(n)));
      } else if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
        ::close(client);  // the tool went away: the board runs on
        client = -1;
      }
    }
    // One period of the board: main loop, the tick interrupt, main loop.
    application.poll();
    hw.begin_tick(plant.x[model::kTheta1], plant.x[model::kTheta2]);
    application.tick_begin();
    loop.tick();
    application.tick_end(100);
    application.poll();
    const hal::host::MotorDrive drive = hw.motor_drive();
    if (loop.telemetry().mode == fw::Mode::kBalancing) plant.advance(dt, drive);  // else the hand holds the ball
    // The line: 92 bytes a millisecond; what no one listens to is lost.
    std::vector<std::uint8_t> out = uart.transmit(bytes_per_tick);
    if (!out.empty()) at_boundary = out.back() == 0U;
    if (client >= 0) {
      // A frame the host connected in the middle of is not its: from the next delimiter on.
      auto from = out.begin();
      if (mid_frame) {
        from = std::find(out.begin(), out.end(), std::uint8_t{0});
        if (from != out.end()) {
          ++from;
          mid_frame = false;
        }
      }
      unsent.insert(unsent.end(), from, out.end());
      while (!unsent.empty()) {
        const ssize_t n = ::send(client, unsent.data(), unsent.size(), MSG_NOSIGNAL);
        if (n <= 0) break;
        unsent.erase(unsent.begin(), unsent.begin() + n);
      }
    }
    next += std::chrono::microseconds(1000);
    const auto now = std::chrono::steady_clock::now();
    if (next > now) {
      std::this_thread::sleep_until(next);
    } else if (now - next > std::chrono::milliseconds(50)) {
      next = now;  // far behind (a loaded machine): do not race to catch up
    }
  }
  if (client >= 0) ::close(client);
  ::close(listener);
  return 0;
}
