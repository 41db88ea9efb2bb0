#include "stm32f4/uart.hpp"

#include "stm32f4/cycle_counter.hpp"
#include "stm32f4/gpio.hpp"
#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4 {

namespace {

constexpr std::uint32_t kIrq = kStm32f4Board.uart_irq;
constexpr std::uint32_t kCr1Receiving = reg::usart_cr1::kUe | reg::usart_cr1::kTe | reg::usart_cr1::kRe |
                                        reg::usart_cr1::kRxneie;  // 8 data bits, no parity, 16x
constexpr std::uint32_t kCr1Sending = kCr1Receiving | reg::usart_cr1::kTxeie;
/// Bytes moved per interrupt entry, each direction: the bound on the entry's
/// cost, which is the receive path's own blocking term (docs/performance.md
/// "Interrupts"). On silicon RXNE and TXE each allow at most two bytes an
/// entry (the data and the shift register); under QEMU TXE never clears, and
/// the transmit loop stops at its bound and pends the next entry.
constexpr int kMaxRxBytesPerEntry = 2;
constexpr int kMaxTxBytesPerEntry = 4;

/// Sets USART1's interrupt pending in the NVIC. QEMU 7.2's USART model raises
/// its interrupt line only for RXNE (TXE and TC are not modelled as
/// interrupts), so the driver pends its own interrupt when it queues bytes and
/// when an entry ends with work left; on silicon the TXE interrupt would come
/// anyway and the extra pend costs one entry that finds nothing to do.
void pend() { reg::nvic().ISPR[kIrq / 32U] = 1U << (kIrq % 32U); }

}  // namespace

UartSetup Uart::init(const ClockTree& clocks, const Stm32f4Board& board) {
  using namespace reg;
  gpio::configure(board.uart_tx, gpio_mode::kAlternate, gpio_pull::kNone);
  gpio::configure(board.uart_rx, gpio_mode::kAlternate, gpio_pull::kUp);
  Rcc& rcc = reg::rcc();
  rcc.APB2ENR = rcc.APB2ENR | rcc_apb2enr::kUsart1en;
  (void)rcc.APB2ENR;
  Usart& u = usart1();
  u.CR1 = 0;
  setup_.brr = board.uart_brr(clocks.pclk2_hz);
  setup_.actual_baud = board.uart_actual_baud(clocks.pclk2_hz);
  setup_.error_ppm = board.uart_baud_error_ppm(clocks.pclk2_hz);
  setup_.baud_ok = setup_.brr >= 16U && setup_.error_ppm <= board.uart_max_baud_error_ppm;
  u.BRR = setup_.brr;
  u.CR2 = 0;  // 1 stop bit
  u.CR3 = 0;  // no DMA, no flow control
  (void)u.SR;
  (void)u.DR;  // a stale byte and ORE cleared
  u.CR1 = kCr1Receiving;

  Nvic& n = nvic();
  n.IPR[board.uart_irq] = board.uart_priority;
  n.ICPR[board.uart_irq / 32U] = 1U << (board.uart_irq % 32U);
  n.ISER[board.uart_irq / 32U] = 1U << (board.uart_irq % 32U);
  static_assert(kIrq < 64U);
  return setup_;
}

std::size_t Uart::read(std::span<std::uint8_t> out) {
  std::size_t n = 0;
  while (n < out.size() && rx_.pop(out[n])) ++n;
  return n;
}

std::size_t Uart::write(std::span<const std::uint8_t> bytes) {
  std::size_t n = 0;
  while (n < bytes.size() && tx_.push(bytes[n])) ++n;
  if (n != 0U) {
    reg::usart1().CR1 = kCr1Sending;  // after the bytes: the interrupt finds them
    pend();
  }
  return n;
}

void Uart::on_interrupt() {
  const std::uint32_t entry = cycles::now();
  reg::Usart& u = reg::usart1();
  std::uint32_t sr = u.SR;
  for (int i = 0; i < kMaxRxBytesPerEntry && (sr & (reg::usart_sr::kRxne | reg::usart_sr::kOre)) != 0U; ++i) {
    // Reading SR, then DR, clears RXNE and ORE (RM0090 §30.6.1).
    if ((sr & reg::usart_sr::kOre) != 0U) ore_.store(ore_.load(std::memory_order_relaxed) + 1U, std::memory_order_relaxed);
    (void)rx_.push(static_cast<std::uint8_t>(u.DR & 0xFFU));  // a full ring counts the drop
    sr = u.SR;
  }
  bool more = (sr & reg::usart_sr::kRxne) != 0U;
  if ((u.CR1 & reg::usart_cr1::kTxeie) != 0U) {
    int i = 0;
    for (; i < kMaxTxBytesPerEntry && (u.SR & reg::usart_sr::kTxe) != 0U; ++i) {
      std::uint8_t b = 0;
      if (!tx_.pop(b)) {
        u.CR1 = kCr1Receiving;  // nothing left: TXE may stay set without interrupting
        break;
      }
      u.DR = b;
    }
    // Stopped by the bound with the transmitter still ready (QEMU): continue
    // in the next entry. Stopped by TXE clearing: its interrupt comes.
    if (i == kMaxTxBytesPerEntry && !tx_.empty()) more = true;
  }
  if (more) pend();
  const std::uint32_t spent = cycles::since(entry);
  if (spent > isr_max_.load(std::memory_order_relaxed)) isr_max_.store(spent, std::memory_order_relaxed);
  isr_total_.store(isr_total_.load(std::memory_order_relaxed) + spent, std::memory_order_relaxed);
}

}  // namespace ballwheel::hal::stm32f4
