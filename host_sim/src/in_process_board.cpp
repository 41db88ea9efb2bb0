#include "ballwheel/sim/in_process_board.hpp"

#include <algorithm>

#include "ballwheel/app/application.hpp"
#include "ballwheel/pil/pil_server.hpp"

namespace ballwheel::sim {

namespace {

/// hal::SerialPort over two byte queues.
// final, never deleted through hal::SerialPort (protected destructor).
class QueuePort final : public hal::SerialPort {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
 public:
  std::size_t read(std::span<std::uint8_t> out) override {
    const std::size_t n = std::min(out.size(), rx.size());
    std::copy_n(rx.begin(), n, out.begin());
    rx.erase(rx.begin(), rx.begin() + static_cast<std::ptrdiff_t>(n));
    return n;
  }
  std::size_t write(std::span<const std::uint8_t> bytes) override {
    const std::size_t n = std::min(bytes.size(), write_space());
    tx.insert(tx.end(), bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(n));
    return n;
  }
  [[nodiscard]] std::size_t write_space() const override { return tx.size() < kTxCapacity ? kTxCapacity - tx.size() : 0U; }
  [[nodiscard]] std::uint32_t rx_overruns() const override { return 0; }

  static constexpr std::size_t kTxCapacity = 2048;  ///< as a USART's transmit ring
  std::deque<std::uint8_t> rx;  ///< host -> board
  std::deque<std::uint8_t> tx;  ///< board -> host
};

}  // namespace

struct InProcessBoard::Impl {
  Impl()
      : loop(std::in_place, hw, app::loop_config_for(boot.parameters.settings, hal::kBoard, nullptr)),
        application(*loop, port, nullptr, hal::kBoard, boot, image, nullptr),
        server(loop, hw, application) {
    application.set_extension(&server);
  }
  QueuePort port;
  pil::LinkPeripherals hw;
  app::BootInfo boot{{}, "power_on", {}};
  app::ImageInfo image{"ballwheel_in_process_pil", "host", "host"};
  std::optional<firmware::ControlLoop> loop;
  app::Application application;
  pil::PilServer server;
};

InProcessBoard::InProcessBoard() : impl_(std::make_unique<Impl>()) {}
InProcessBoard::~InProcessBoard() = default;

void InProcessBoard::pump() {
  // The main loop's pass, the pended tick(s), the answers out.
  for (int pass = 0; pass < 4; ++pass) {
    impl_->application.poll();
    while (impl_->server.take_tick_request()) impl_->server.run_pending();  // the pended tick interrupt
    impl_->server.poll();
    impl_->application.poll();
  }
}

void InProcessBoard::write(std::span<const std::uint8_t> bytes) {
  impl_->port.rx.insert(impl_->port.rx.end(), bytes.begin(), bytes.end());
}

void InProcessBoard::inject_bytes(std::span<const std::uint8_t> bytes) { write(bytes); }

std::size_t InProcessBoard::read(std::span<std::uint8_t> out, std::chrono::milliseconds /*timeout*/) {
  pump();
  if (impl_->port.tx.empty()) {
    // Nothing to say yet: one period of the board's clock passes (the link
    // time-out counts; real time: the tick runs).
    advance_periods(1);
  }
  std::deque<std::uint8_t>& tx = impl_->port.tx;
  const std::size_t n = std::min(out.size(), tx.size());
  std::copy_n(tx.begin(), n, out.begin());
  tx.erase(tx.begin(), tx.begin() + static_cast<std::ptrdiff_t>(n));
  return n;
}

void InProcessBoard::advance_periods(std::uint32_t n) {
  for (std::uint32_t i = 0; i < n; ++i) {
    ++periods_;
    impl_->server.timer_period();
    impl_->server.run_pending();  // the timer's interrupt runs both
    pump();
  }
}

firmware::Telemetry InProcessBoard::telemetry() const { return impl_->loop->telemetry(); }
std::uint32_t InProcessBoard::ticks_run() const { return impl_->server.ticks_run(); }
std::uint32_t InProcessBoard::stale_frames() const { return impl_->server.stale_frames(); }

}  // namespace ballwheel::sim
