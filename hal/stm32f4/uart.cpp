#include "stm32f4/uart.hpp"

#include "stm32f4/gpio.hpp"
#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4 {

void Uart::init(const ClockTree& clocks, const Stm32f4Board& board) {
  using namespace reg;
  gpio::configure(board.uart_tx, gpio_mode::kAlternate, gpio_pull::kNone);
  gpio::configure(board.uart_rx, gpio_mode::kAlternate, gpio_pull::kUp);
  Rcc& rcc = reg::rcc();
  rcc.APB2ENR = rcc.APB2ENR | rcc_apb2enr::kUsart1en;
  (void)rcc.APB2ENR;
  Usart& u = usart1();
  u.CR1 = 0;
  // RM0090 §30.3.4 with OVER8 = 0: BRR = USARTDIV * 16 = f_PCLK2 / baud, rounded.
  // 84 MHz / 115200 = 729.2 -> 729 (0.03 % fast); 16 MHz -> 139 (0.08 % slow).
  brr_ = (clocks.pclk2_hz + board.uart_baud / 2U) / board.uart_baud;
  u.BRR = brr_;
  u.CR2 = 0;  // 1 stop bit
  u.CR3 = 0;
  u.CR1 = usart_cr1::kUe | usart_cr1::kTe | usart_cr1::kRe;  // 8 data bits, no parity
}

bool Uart::write(std::string_view text) {
  bool all = true;
  for (const char c : text) all = tx_.push(static_cast<std::uint8_t>(c)) && all;
  return all;
}

bool Uart::poll_tx() {
  reg::Usart& u = reg::usart1();
  std::uint8_t b = 0;
  while ((u.SR & reg::usart_sr::kTxe) != 0U && tx_.pop(b)) u.DR = b;
  return !tx_.empty();
}

int Uart::read() {
  reg::Usart& u = reg::usart1();
  const std::uint32_t sr = u.SR;
  if ((sr & (reg::usart_sr::kRxne | reg::usart_sr::kOre)) == 0U) return -1;
  return static_cast<int>(u.DR & 0xFFU);  // the SR-then-DR read also clears ORE
}

}  // namespace ballwheel::hal::stm32f4
