#pragma once
// A board on the host for the link's tests: the real ControlLoop on a scripted
// HAL, the real ParameterStore on a simulated flash, the real Application on a
// fake byte link; and a host side that frames requests and deframes what the
// board sends. One tick is what the board's TIM2 interrupt does:
// tick_begin(), ControlLoop::tick(), tick_end(cost); poll() is its main loop.
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "ballwheel/app/application.hpp"
#include "ballwheel/firmware/parameter_store.hpp"
#include "ballwheel/hal/host/simulated_flash.hpp"
#include "ballwheel/hal/serial_port.hpp"
#include "ballwheel/link/frame.hpp"
#include "ballwheel/link/messages.hpp"
#include "ballwheel_test/fake_peripherals.hpp"

namespace ballwheel::test {

/// Bytes in both directions; the board's transmit side has a bounded space.
class FakeSerial final : public hal::SerialPort {
 public:
  std::deque<std::uint8_t> to_board;
  std::deque<std::uint8_t> from_board;
  std::size_t tx_capacity = 1u << 20;  ///< the board's transmit buffer [bytes]

  std::size_t read(std::span<std::uint8_t> out) override {
    std::size_t n = 0;
    while (n < out.size() && !to_board.empty()) {
      out[n++] = to_board.front();
      to_board.pop_front();
    }
    return n;
  }
  std::size_t write(std::span<const std::uint8_t> bytes) override {
    std::size_t n = 0;
    for (const std::uint8_t b : bytes) {
      if (from_board.size() >= tx_capacity) break;
      from_board.push_back(b);
      ++n;
    }
    return n;
  }
  [[nodiscard]] std::size_t write_space() const override {
    return from_board.size() >= tx_capacity ? 0 : tx_capacity - from_board.size();
  }
  [[nodiscard]] std::uint32_t rx_overruns() const override { return 0; }
};

/// The board: loop, flash, store and application, booted from `flash`.
struct Board {
  explicit Board(std::shared_ptr<hal::host::SimulatedFlash> f = nullptr,
                 app::ConfigAdjust adjust = nullptr)
      : flash(f ? std::move(f) : std::make_shared<hal::host::SimulatedFlash>(2, 1024)),
        store(*flash),
        boot(store.load()),
        loop(hw, app::loop_config_for(boot.settings, hal::kBoard, adjust)),
        application(loop, port, &store, hal::kBoard, app::BootInfo{boot, "power_on", {}},
                    app::ImageInfo{"test_image", "0123456789abcdef", "Release"}, adjust) {}

  /// One tick interrupt; `cost` is what the interrupt measured of itself.
  void tick(std::uint32_t cost = 100) {
    application.tick_begin();
    loop.tick();
    application.tick_end(cost);
  }
  /// n periods of the board: main loop, tick, main loop.
  void run(int n) {
    for (int i = 0; i < n; ++i) {
      application.poll();
      tick();
      application.poll();
    }
  }

  FakePeripherals hw;
  std::shared_ptr<hal::host::SimulatedFlash> flash;
  firmware::ParameterStore store;
  firmware::StoredParameters boot;
  firmware::ControlLoop loop;
  FakeSerial port;
  app::Application application;
};

/// A frame the host received.
struct Received {
  std::uint8_t version = 0;
  std::uint8_t id = 0;
  std::uint16_t sequence = 0;
  std::vector<std::uint8_t> payload;

  template <class M>
  [[nodiscard]] std::optional<M> as() const {
    link::FrameView f{version, id, sequence, payload};
    M m{};
    if (!link::decode_payload(f, m)) return std::nullopt;
    return m;
  }
  [[nodiscard]] bool is(link::MessageId m) const { return id == static_cast<std::uint8_t>(m); }
};

/// The host's end of the link.
class Host {
 public:
  explicit Host(FakeSerial& port) : port_(port) {}

  template <class M>
  std::uint16_t send(const M& m) {
    const std::uint16_t seq = sequence_++;
    send_with(m, seq);
    return seq;
  }
  template <class M>
  void send_with(const M& m, std::uint16_t seq) {
    link::FrameBuffer buf{};
    const std::size_t n = link::encode_frame(m, seq, buf);
    for (std::size_t i = 0; i < n; ++i) port_.to_board.push_back(buf[i]);
  }
  void send_raw(std::span<const std::uint8_t> bytes) {
    for (const std::uint8_t b : bytes) port_.to_board.push_back(b);
  }
  /// Every whole frame the board has sent since the last call.
  std::vector<Received> receive() {
    std::vector<Received> out;
    while (!port_.from_board.empty()) {
      const std::uint8_t b = port_.from_board.front();
      port_.from_board.pop_front();
      const link::DeframeStatus st = deframer_.push(b);
      if (st == link::DeframeStatus::kFrame) {
        const link::FrameView& f = deframer_.frame();
        out.push_back({f.version, f.message_id, f.sequence, {f.payload.begin(), f.payload.end()}});
      } else if (st != link::DeframeStatus::kNone) {
        ++bad_frames;
      }
    }
    return out;
  }
  void set_sequence(std::uint16_t s) { sequence_ = s; }
  std::uint32_t bad_frames = 0;  ///< frames that arrived damaged

 private:
  FakeSerial& port_;
  link::Deframer deframer_{};
  std::uint16_t sequence_ = 1;
};

/// A parameter set request for one value by name.
inline link::ParamSetRequest set_by_name(std::string_view name, float value) {
  link::ParamSetRequest r{};
  link::ParamAssignment a{};
  a.which.name.assign(name);
  a.value = value;
  r.values.push_back(a);
  return r;
}

inline link::CommandRequest command(link::Command c, std::uint16_t arg = 0) {
  link::CommandRequest r{};
  r.command = static_cast<std::uint8_t>(c);
  r.arg = arg;
  return r;
}

}  // namespace ballwheel::test
