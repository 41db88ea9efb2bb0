#include "stm32f4/clock.hpp"

#include "stm32f4/cycle_counter.hpp"
#include "stm32f4/registers.hpp"

namespace ballwheel::hal::stm32f4 {

const char* to_string(ClockSource s) {
  switch (s) {
    case ClockSource::kHsePll: return "hse-pll";
    case ClockSource::kHsiPll: return "hsi-pll";
    case ClockSource::kHsi: return "hsi";
  }
  return "unknown";
}

namespace {

/// PPRE code (RM0090 §7.3.3) for an APB divider of 1, 2, 4, 8 or 16.
constexpr std::uint32_t ppre_code(std::uint32_t div) {
  switch (div) {
    case 2: return 0x4U;
    case 4: return 0x5U;
    case 8: return 0x6U;
    case 16: return 0x7U;
    default: return 0x0U;
  }
}

constexpr std::uint32_t timer_clock(std::uint32_t pclk_hz, std::uint32_t apb_div) {
  return apb_div == 1U ? pclk_hz : 2U * pclk_hz;
}

}  // namespace

ClockTree configure_clocks(const ClockPlan& plan) {
  using namespace reg;
  Rcc& rcc = reg::rcc();
  ClockTree tree{};
  tree.sysclk_hz = tree.hclk_hz = tree.pclk1_hz = tree.pclk2_hz = plan.hsi_hz;
  tree.apb1_timer_hz = tree.apb2_timer_hz = plan.hsi_hz;
  // All waits below run on the HSI.
  const auto us = [&](std::uint32_t t) { return cycles::from_us(t, plan.hsi_hz); };

  // Regulator scale 1, required above 144 MHz (RM0090 §5.4.1; the reset value,
  // set again in case a boot loader changed it).
  rcc.APB1ENR = rcc.APB1ENR | rcc_apb1enr::kPwren;
  (void)rcc.APB1ENR;  // the clock is enabled two AHB cycles after the write
  pwr().CR = pwr().CR | pwr_cr::kVosScale1;

  // 1. Crystal.
  rcc.CR = rcc.CR | rcc_cr::kHseon;
  tree.hse_started = cycles::wait_until([&] { return (rcc.CR & rcc_cr::kHserdy) != 0U; },
                                        us(plan.hse_startup_timeout_us));
  if (!tree.hse_started) rcc.CR = rcc.CR & ~rcc_cr::kHseon;

  // 2. PLL from whichever source is there (it must be off to be configured).
  rcc.CR = rcc.CR & ~rcc_cr::kPllon;
  const std::uint32_t m = tree.hse_started ? plan.pll_m_hse : plan.pll_m_hsi;
  const std::uint32_t p_code = plan.pll_p / 2U - 1U;
  rcc.PLLCFGR = (rcc.PLLCFGR & ~rcc_pllcfgr::kFieldsMask) | (m << rcc_pllcfgr::kPllmShift) |
                (plan.pll_n << rcc_pllcfgr::kPllnShift) | (p_code << rcc_pllcfgr::kPllpShift) |
                (plan.pll_q << rcc_pllcfgr::kPllqShift) |
                (tree.hse_started ? rcc_pllcfgr::kPllsrcHse : 0U);
  rcc.CR = rcc.CR | rcc_cr::kPllon;
  tree.pll_locked = cycles::wait_until([&] { return (rcc.CR & rcc_cr::kPllrdy) != 0U; },
                                       us(plan.pll_lock_timeout_us));
  if (!tree.pll_locked) {
    rcc.CR = rcc.CR & ~rcc_cr::kPllon;
    return tree;  // stay on the HSI, 0 wait states
  }

  // 3. Flash wait states, caches and prefetch before the clock goes up; verify.
  Flash& fl = reg::flash();
  fl.ACR = flash_acr::kPrften | flash_acr::kIcen | flash_acr::kDcen |
           (plan.flash_wait_states_pll & flash_acr::kLatencyMask);
  tree.flash_latency_ok = (fl.ACR & flash_acr::kLatencyMask) == plan.flash_wait_states_pll;
  if (!tree.flash_latency_ok) {
    fl.ACR = 0;
    rcc.CR = rcc.CR & ~rcc_cr::kPllon;
    return tree;
  }

  // 4. Bus dividers (APB1 <= 42 MHz, APB2 <= 84 MHz) before the switch, then the switch.
  const std::uint32_t dividers = (0U << rcc_cfgr::kHpreShift) |
                                 (ppre_code(plan.apb1_div) << rcc_cfgr::kPpre1Shift) |
                                 (ppre_code(plan.apb2_div) << rcc_cfgr::kPpre2Shift);
  rcc.CFGR = dividers | rcc_cfgr::kSwHsi;
  rcc.CFGR = dividers | rcc_cfgr::kSwPll;
  tree.switch_acknowledged = cycles::wait_until(
      [&] { return ((rcc.CFGR >> rcc_cfgr::kSwsShift) & rcc_cfgr::kSwMask) == rcc_cfgr::kSwPll; },
      us(plan.switch_timeout_us));
  if (!tree.switch_acknowledged) {
    rcc.CFGR = rcc_cfgr::kSwHsi;  // dividers back to 1
    fl.ACR = 0;
    rcc.CR = rcc.CR & ~rcc_cr::kPllon;
    return tree;
  }

  const std::uint32_t src_hz = tree.hse_started ? plan.hse_hz : plan.hsi_hz;
  tree.source = tree.hse_started ? ClockSource::kHsePll : ClockSource::kHsiPll;
  tree.sysclk_hz = src_hz / m * plan.pll_n / plan.pll_p;
  tree.hclk_hz = tree.sysclk_hz / plan.ahb_div;
  tree.pclk1_hz = tree.hclk_hz / plan.apb1_div;
  tree.pclk2_hz = tree.hclk_hz / plan.apb2_div;
  tree.apb1_timer_hz = timer_clock(tree.pclk1_hz, plan.apb1_div);
  tree.apb2_timer_hz = timer_clock(tree.pclk2_hz, plan.apb2_div);
  tree.flash_wait_states = plan.flash_wait_states_pll;
  // Clock security system: if the crystal stops later, the hardware falls back
  // to the HSI and raises the NMI, whose handler stops the motor.
  if (tree.hse_started) rcc.CR = rcc.CR | rcc_cr::kCsson;
  return tree;
}

}  // namespace ballwheel::hal::stm32f4
