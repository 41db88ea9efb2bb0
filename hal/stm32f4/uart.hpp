#pragma once
// USART1 (RM0090 §30) as the host link's hal::SerialPort (docs/link.md):
// 8N1 at the board's uart_baud (921600), both directions by interrupt, each
// through a lock-free ring buffer, so that nothing here ever waits on a flag.
//
//  - Receive: RXNEIE. on_interrupt() moves the received byte from DR into the
//    1 KiB receive ring (11 ms of the line at 921600 baud); read() (thread
//    mode) takes bytes out. A byte must leave DR within one byte time after
//    RXNE (10.85 us at 921600 8N1), or the next one overwrites it (SR.ORE).
//    USART1's interrupt is above the tick (board.uart_priority) and bounded
//    (a few bytes a direction per entry), so its response time is its own entry
//    plus the longest stretch with interrupts masked (the main loop's idle
//    check: a few dozen instructions), never the tick's cost:
//    docs/performance.md "Interrupts" has the worst case from measured
//    instruction counts and its margin, and a test fails if it goes negative.
//    Not covered: a parameter save, whose flash erase (up to 2 s) and byte
//    programming (up to 100 us each) mask every interrupt; the host sends
//    nothing until ParamSaveAck (docs/link.md). A byte the hardware
//    overwrote (SR.ORE) and a byte that found the ring full are both counted:
//    rx_overruns() is their sum, overrun_errors() and ring_drops() each part.
//  - Transmit: write() (thread mode) queues bytes in the 2 KiB transmit ring
//    and enables TXEIE; on_interrupt() moves one byte per TXE into DR and,
//    when the ring is empty, disables TXEIE again. write() takes a frame only
//    whole (write_space()); it never blocks and never drops silently.
//  - CR1 is written whole (never read-modify-write) from both contexts, so a
//    preemption between them cannot lose RXNEIE; at worst one spurious TXE
//    interrupt finds the ring empty and turns TXEIE off.
//
// QEMU 7.2 (hw/char/stm32f2xx_usart.c) models exactly this path: its TXE is
// always set (a DR write goes out at once) and it offers the next received
// byte only after DR was read, so it never overruns.
//
// Calling context: init() once from main() with interrupts masked, before the
// tick starts; read(), write(), write_space(), rx_overruns() from thread mode;
// on_interrupt() from USART1_IRQHandler only (NVIC priority board.uart_priority,
// above the tick). on_interrupt() costs ~40 instructions per byte and
// measures each entry (interrupt_max_cycles(): Counters::uart_isr_max_cycles).
// No heap, no exceptions.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <span>

#include "ballwheel/hal/serial_port.hpp"
#include "stm32f4/board_stm32f4.hpp"
#include "stm32f4/clock.hpp"
#include "stm32f4/ring_buffer.hpp"

namespace ballwheel::hal::stm32f4 {

/// What init() set up.
struct UartSetup {
  std::uint32_t brr = 0;           ///< BRR as written (OVER8 = 0)
  std::uint32_t actual_baud = 0;   ///< f_PCLK2 / BRR [baud]
  std::uint32_t error_ppm = 0;     ///< |actual - nominal| / nominal [ppm]
  bool baud_ok = false;            ///< error_ppm <= board.uart_max_baud_error_ppm
};

class Uart final : public hal::SerialPort {  // NOLINT(cppcoreguidelines-virtual-class-destructor): final, static, never deleted
 public:
  static constexpr std::size_t kRxCapacity = 1024;
  static constexpr std::size_t kTxCapacity = 2048;

  Uart() = default;

  /// Pins, clock, BRR from the clock tree's PCLK2, the NVIC. On a clock whose
  /// PCLK2 cannot make the baud within tolerance (the 16 MHz HSI without its
  /// PLL: 2.1 % fast) the nearest BRR is still written and baud_ok is false:
  /// QEMU, which models no RCC, runs on that clock and ignores the baud.
  UartSetup init(const ClockTree& clocks, const Stm32f4Board& board);

  // hal::SerialPort (thread mode).
  std::size_t read(std::span<std::uint8_t> out) override;
  std::size_t write(std::span<const std::uint8_t> bytes) override;
  [[nodiscard]] std::size_t write_space() const override { return tx_.free_space(); }
  [[nodiscard]] std::uint32_t rx_overruns() const override { return overrun_errors() + ring_drops(); }
  /// The largest cost of one on_interrupt() since boot [core cycles].
  [[nodiscard]] std::uint32_t interrupt_max_cycles() const override { return isr_max_.load(std::memory_order_relaxed); }
  /// Every on_interrupt()'s cost summed since boot, modulo 2^32 [core cycles]:
  /// the tick takes the difference over its own run out of its measured cost
  /// (this interrupt preempts it). Any context; one load.
  [[nodiscard]] std::uint32_t interrupt_cycles_total() const { return isr_total_.load(std::memory_order_relaxed); }

  /// Bytes the hardware lost (SR.ORE) since boot.
  [[nodiscard]] std::uint32_t overrun_errors() const { return ore_.load(std::memory_order_relaxed); }
  /// Received bytes dropped because the receive ring was full, since boot.
  [[nodiscard]] std::uint32_t ring_drops() const { return rx_.dropped(); }
  /// Whether every queued byte has been handed to the transmitter.
  [[nodiscard]] bool tx_idle() const { return tx_.empty(); }
  /// Whether no received byte waits for read().
  [[nodiscard]] bool rx_empty() const { return rx_.empty(); }
  [[nodiscard]] const UartSetup& setup() const { return setup_; }

  /// USART1_IRQHandler: received bytes into the ring, queued bytes to DR.
  void on_interrupt();

 private:
  RingBuffer<kRxCapacity> rx_{};
  RingBuffer<kTxCapacity> tx_{};
  std::atomic<std::uint32_t> ore_{0};  ///< written by the interrupt only
  std::atomic<std::uint32_t> isr_max_{0};  ///< written by the interrupt only
  std::atomic<std::uint32_t> isr_total_{0};  ///< written by the interrupt only
  UartSetup setup_{};
};

}  // namespace ballwheel::hal::stm32f4
