#pragma once
// USART1 (RM0090 §30) for the status lines and one-letter commands.
// 115200 8N1, polled: nothing here waits on a flag.
//  - write() queues bytes into a 1 KiB ring buffer (drops what does not fit,
//    never blocks);
//  - poll_tx() moves queued bytes into the data register while TXE is set
//    (the main loop calls it);
//  - read() returns a received byte if RXNE is set.
//
// Calling context: init() once from main(); the rest from the main loop
// (thread mode). Nothing is called from the tick interrupt.

#include <cstdint>
#include <string_view>

#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"
#include "stm32f4/ring_buffer.hpp"

namespace ballwheel::hal::stm32f4 {

class Uart {
 public:
  static constexpr std::size_t kTxCapacity = 1024;

  void init(const ClockTree& clocks, const Stm32f4Board& board);
  /// Queues text; returns false if some of it was dropped.
  bool write(std::string_view text);
  /// Sends what the transmitter accepts now. Returns true while bytes remain queued.
  bool poll_tx();
  /// A received byte, or -1.
  [[nodiscard]] int read();
  [[nodiscard]] bool tx_idle() const { return tx_.empty(); }
  [[nodiscard]] std::uint32_t dropped() const { return tx_.dropped(); }
  [[nodiscard]] std::uint32_t baud_register() const { return brr_; }

 private:
  RingBuffer<kTxCapacity> tx_{};
  std::uint32_t brr_ = 0;
};

}  // namespace ballwheel::hal::stm32f4
