#include "stm32f4/power.hpp"

#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4 {

bool start_supply_supervisor(const Stm32f4Board& board) {
  using namespace reg;
  Rcc& rcc = reg::rcc();
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kPwren;
  (void)rcc.APB1ENR;  // the clock is enabled two AHB cycles after the write
  // First the edge: PVDO rises when VDD falls below the threshold, a rising
  // edge on line 16, armed before the detector runs so that none is missed.
  constexpr std::uint32_t kLine = 1U << kExtiLinePvd;
  Exti& e = exti();
  e.FTSR = e.FTSR & ~kLine;
  e.RTSR = e.RTSR | kLine;
  e.IMR = e.IMR | kLine;
  Nvic& n = nvic();
  n.IPR[board.pvd_irq] = 0x00;  // above every other interrupt: it preempts the tick and the USART
  n.ISER[board.pvd_irq / 32U] = 1U << (board.pvd_irq % 32U);
  // Then the detector.
  pwr().CR = (pwr().CR & ~pwr_cr::kPlsMask) | ((board.pvd_level_code << pwr_cr::kPlsShift) & pwr_cr::kPlsMask) |
             pwr_cr::kPvde;
  // Its output settles within microseconds of PVDE (the datasheet gives no
  // figure); 200 volatile reads, >= 4 cycles each, are >= 50 us on the 16 MHz
  // reset clock.
  for (int i = 0; i < 200; ++i) (void)pwr().CSR;
  if (!supply_below_threshold()) return false;
  // Low already: the edge is the detector's own start, not a fall while
  // running. The loop refuses to arm while PVDO stays set.
  e.PR = kLine;  // rc_w1
  n.ICPR[board.pvd_irq / 32U] = 1U << (board.pvd_irq % 32U);
  return true;
}

namespace {
bool g_low_at_boot = false;  // .bss: set after the start-up code zeroed it
}  // namespace

void record_supply_at_boot(bool low) { g_low_at_boot = low; }
bool supply_low_at_boot() { return g_low_at_boot; }

}  // namespace ballwheel::hal::stm32f4
