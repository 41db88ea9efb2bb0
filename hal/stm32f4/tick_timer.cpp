#include "stm32f4/tick_timer.hpp"

#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4 {

TickTimerSetup configure_tick_timer(const ClockTree& clocks, const Stm32f4Board& board) {
  using namespace reg;
  TickTimerSetup s{};
  if (clocks.apb1_timer_hz % board.tick_counter_hz != 0U) return s;
  s.prescaler = clocks.apb1_timer_hz / board.tick_counter_hz - 1U;
  s.reload = board.tick_counts - 1U;
  s.rate_millihz = static_cast<std::uint32_t>(static_cast<std::uint64_t>(clocks.apb1_timer_hz) * 1000U /
                                              (static_cast<std::uint64_t>(s.prescaler + 1U) * (s.reload + 1U)));

  Rcc& rcc = reg::rcc();
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kTim2en;
  (void)rcc.APB1ENR;
  Tim& t = tim2();
  t.CR1 = tim_cr1::kUrs;  // UG below reloads PSC without raising UIF
  t.PSC = s.prescaler;
  t.ARR = s.reload;
  t.CNT = 0;
  t.EGR = tim_egr::kUg;  // PSC is buffered: load it now
  t.SR = 0;
  t.DIER = tim_dier::kUie;
  t.CR2 = tim_cr2::kMmsUpdate;  // each update event is a TRGO pulse for TIM5
  // Channel 2: the ADC's trigger, a rising OC2REF edge lead counts before the update.
  const std::uint32_t lead = board.adc_trigger_lead_counts(clocks.pclk2_hz);
  s.adc_trigger_count = lead < board.tick_counts ? board.tick_counts - lead : 0U;
  t.CCMR1 = tim_ccmr1::kOc2mPwm2;
  t.CCR2 = s.adc_trigger_count;
  t.CCER = tim_ccer::kCc2e;

  // TIM5 counts those pulses: external clock mode 1 on ITR0 (TIM2), no prescaler.
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kTim5en;
  (void)rcc.APB1ENR;
  Tim& count = tim5();
  count.CR1 = 0;
  count.PSC = 0;
  count.ARR = 0xFFFF'FFFFU;
  count.EGR = tim_egr::kUg;  // PSC and ARR take effect now
  count.CNT = 0;
  count.SR = 0;
  count.SMCR = (0U << tim_smcr::kTsShift) | tim_smcr::kSmsExternalClock1;

  Nvic& n = nvic();
  n.IPR[board.tick_irq] = board.tick_priority;
  n.ICPR[board.tick_irq / 32U] = 1U << (board.tick_irq % 32U);
  n.ISER[board.tick_irq / 32U] = 1U << (board.tick_irq % 32U);
  s.ok = true;
  return s;
}

void enable_tick_timer() {
  reg::tim5().CR1 = reg::tim_cr1::kCen;  // first: it must see TIM2's first update
  reg::tim2().CR1 = reg::tim_cr1::kUrs | reg::tim_cr1::kCen;
}

void acknowledge_tick() {
  reg::tim2().SR = ~reg::tim_sr::kUif;  // rc_w0: writing 1 elsewhere changes nothing
}

bool tick_overrun() { return (reg::tim2().SR & reg::tim_sr::kUif) != 0U; }

std::uint32_t tick_period_count() { return reg::tim5().CNT; }

}  // namespace ballwheel::hal::stm32f4
