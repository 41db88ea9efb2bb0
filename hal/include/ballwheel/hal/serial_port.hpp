#pragma once
// A byte stream to the host: what firmware/app's link reads frames from and
// writes frames to.
//
// Backends: on the board (issue 14's phase B) USART1 with a receive interrupt
// filling a ring buffer and a transmit interrupt draining another; in the
// tests a fake byte link; the host tool's transports (serial port, TCP) can
// offer the same.
//
// Contract:
//  - read() copies up to out.size() received bytes, oldest first, and returns
//    how many; it never blocks and never returns a byte twice;
//  - write() queues bytes for sending and returns how many it took (all of
//    them when write_space() said so); it never blocks; queued bytes go out in
//    order;
//  - write_space(): how many bytes write() would take now. The link writes a
//    frame only when it fits whole, so a frame is never cut;
//  - rx_overruns(): received bytes the backend had to drop before read() took
//    them (a full ring buffer, a UART overrun), counted since boot;
//  - interrupt_max_cycles(): the largest cost of one entry of the backend's
//    interrupt since boot, in core cycles (0 where it has none or does not
//    measure it): the figure docs/performance.md's interrupt analysis bounds.
//
// Calling context: thread mode (the main loop), never the tick interrupt. Each
// call is a copy of at most its span: a few microseconds. No heap, no
// exceptions.

#include <cstddef>
#include <cstdint>
#include <span>

namespace ballwheel::hal {

class SerialPort {
 public:
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  virtual std::size_t read(std::span<std::uint8_t> out) = 0;
  virtual std::size_t write(std::span<const std::uint8_t> bytes) = 0;
  [[nodiscard]] virtual std::size_t write_space() const = 0;
  [[nodiscard]] virtual std::uint32_t rx_overruns() const = 0;
  [[nodiscard]] virtual std::uint32_t interrupt_max_cycles() const { return 0; }

 protected:
  SerialPort() = default;
  ~SerialPort() = default;
};

}  // namespace ballwheel::hal
