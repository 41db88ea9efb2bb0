#include "stm32f4/power.hpp"

#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4 {

void start_supply_supervisor(const Stm32f4Board& board) {
  using namespace reg;
  Rcc& rcc = reg::rcc();
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kPwren;
  (void)rcc.APB1ENR;  // the clock is enabled two AHB cycles after the write
  pwr().CR = (pwr().CR & ~pwr_cr::kPlsMask) | ((board.pvd_level_code << pwr_cr::kPlsShift) & pwr_cr::kPlsMask) |
             pwr_cr::kPvde;
  // PVDO rises when VDD falls below the threshold: a rising edge on line 16.
  constexpr std::uint32_t kLine = 1U << kExtiLinePvd;
  Exti& e = exti();
  e.FTSR = e.FTSR & ~kLine;
  e.RTSR = e.RTSR | kLine;
  e.IMR = e.IMR | kLine;
  Nvic& n = nvic();
  n.IPR[board.pvd_irq] = 0x00;  // above the tick (0x10): it preempts it
  n.ISER[board.pvd_irq / 32U] = 1U << (board.pvd_irq % 32U);
}

}  // namespace ballwheel::hal::stm32f4
