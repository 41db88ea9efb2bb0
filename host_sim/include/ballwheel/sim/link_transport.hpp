#pragma once
// The byte stream of ballwheel-link (docs/link.md, "ballwheel-link"): a serial
// port (a USB-serial adapter on the board's USART1) or a TCP socket (the
// emulator: qemu-system-arm ... -serial tcp:127.0.0.1:PORT,server).
//
//   open_transport("/dev/ttyUSB0", 921600)   termios raw 8N1, no flow control,
//                                           any baud the adapter takes
//                                           (termios2 BOTHER), exclusive
//   open_transport("tcp:127.0.0.1:5555", 0)  a TCP connection (baud ignored)
//
// Every call has a time-out: nothing here blocks longer than it is told, so a
// silent or unplugged board gives an error, never a hang.
//
// Host only (POSIX). Errors are LinkError: one line naming the port and the
// reason (missing, busy, refused, timed out, closed by the other end).

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>

namespace ballwheel::sim {

/// The link could not be opened or failed (exit code 1 of ballwheel-link).
class LinkError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Transport {
 public:
  virtual ~Transport() = default;
  Transport(const Transport&) = delete;
  Transport& operator=(const Transport&) = delete;

  /// Up to out.size() bytes, waiting at most `timeout` for the first; 0 on a
  /// time-out. Throws LinkError when the other end closed or the port failed.
  virtual std::size_t read(std::span<std::uint8_t> out, std::chrono::milliseconds timeout) = 0;
  /// All of bytes, or LinkError after `timeout` without progress.
  virtual void write(std::span<const std::uint8_t> bytes, std::chrono::milliseconds timeout) = 0;
  /// What it is connected to, for messages ("tcp:127.0.0.1:5555", "/dev/ttyUSB0 at 921600 baud").
  [[nodiscard]] virtual std::string name() const = 0;

 protected:
  Transport() = default;
};

/// A port spec: "tcp:HOST:PORT" (HOST a name or an IPv4/IPv6 address, IPv6 in
/// brackets) or a serial device path. baud: 50..4000000 for a serial port.
/// Throws LinkError (the port cannot be used) or std::invalid_argument (the
/// spec or baud is malformed: bad input).
[[nodiscard]] std::unique_ptr<Transport> open_transport(const std::string& spec, std::uint32_t baud,
                                                        std::chrono::milliseconds connect_timeout);

}  // namespace ballwheel::sim
