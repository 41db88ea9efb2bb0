// What the board images decide at boot about their clock (firmware/target/
// board_state.hpp): Hello's fields, and whether the loop may arm. Compiled for
// the host: the clock trees below are the ones hal/stm32f4/clock.cpp returns
// on a good crystal, a failed one, a failed PLL, and QEMU (which only ever
// runs the last: RCC reads 0).
#include <gtest/gtest.h>

#include "board_state.hpp"

namespace {

namespace bw = ballwheel::hal::stm32f4;
namespace link = ballwheel::link;
using ballwheel::target::boot_clock;

/// clock.cpp's tree when every step succeeds from `source` (the plan: 8 MHz
/// crystal or 16 MHz RC through the PLL to 168 MHz, APB1 /4, APB2 /2).
bw::ClockTree pll_tree(bw::ClockSource source) {
  bw::ClockTree t{};
  t.source = source;
  t.sysclk_hz = t.hclk_hz = 168'000'000;
  t.pclk1_hz = 42'000'000;
  t.pclk2_hz = 84'000'000;
  t.apb1_timer_hz = 84'000'000;
  t.apb2_timer_hz = 84'000'000;
  t.hse_started = source == bw::ClockSource::kHsePll;
  t.pll_locked = t.flash_latency_ok = t.switch_acknowledged = true;
  return t;
}

/// The 1 kHz tick as tick_timer.cpp sets it up on a timer clock that is a multiple of 1 MHz.
bw::TickTimerSetup tick_1khz() {
  bw::TickTimerSetup s{};
  s.ok = true;
  s.rate_millihz = 1'000'000;
  return s;
}

TEST(BootClock, TheCrystalsPllIsThePlannedClockAndTheLoopMayArm) {
  const auto b = boot_clock(pll_tree(bw::ClockSource::kHsePll), tick_1khz(), 923'077, true, false, false);
  EXPECT_TRUE(b.may_arm);
  EXPECT_EQ(b.state.clock_source, link::ClockSource::kHsePll);
  EXPECT_EQ(b.state.core_clock_hz, 168'000'000U);
  EXPECT_EQ(b.state.tick_rate_millihz, 1'000'000U);
  EXPECT_EQ(b.state.uart_baud, 923'077U);
  EXPECT_EQ(b.state.flags, link::kBoardClockPlanned | link::kBoardBaudOk);
}

TEST(BootClock, AFailedCrystalIsNotThePlannedClockEvenAt168MHz) {
  // The RC through the PLL: 168 MHz nominal, +-1 % (the link and the loop's
  // timing off their design): no arming.
  const auto b = boot_clock(pll_tree(bw::ClockSource::kHsiPll), tick_1khz(), 923'077, true, false, false);
  EXPECT_FALSE(b.may_arm);
  EXPECT_EQ(b.state.clock_source, link::ClockSource::kHsiPll);
  EXPECT_EQ(b.state.flags, link::kBoardBaudOk);
}

TEST(BootClock, TheRcWithoutItsPllNeitherAndItsBaudIsOff) {
  const bw::ClockTree hsi{};  // clock.cpp's tree when the PLL fails: 16 MHz everywhere
  const auto b = boot_clock(hsi, tick_1khz(), 941'176, false, false, false);
  EXPECT_FALSE(b.may_arm);
  EXPECT_EQ(b.state.clock_source, link::ClockSource::kHsi);
  EXPECT_EQ(b.state.core_clock_hz, 16'000'000U);
  EXPECT_EQ(b.state.flags, 0U);
}

TEST(BootClock, ThePlannedClockWithoutItsTickOrItsBaudIsNoPlannedClock) {
  bw::TickTimerSetup none{};  // the timer clock not a multiple of 1 MHz
  const auto no_tick = boot_clock(pll_tree(bw::ClockSource::kHsePll), none, 923'077, true, false, false);
  EXPECT_FALSE(no_tick.may_arm);
  EXPECT_EQ(no_tick.state.tick_rate_millihz, 0U);
  const auto bad_baud = boot_clock(pll_tree(bw::ClockSource::kHsePll), tick_1khz(), 950'000, false, false, false);
  EXPECT_FALSE(bad_baud.may_arm) << "baud_ok is not ignored";
}

TEST(BootClock, AnEmulatorImageArmsOnQemusClockAndSaysSo) {
  const bw::ClockTree hsi{};
  const auto b = boot_clock(hsi, tick_1khz(), 941'176, false, true, true);
  EXPECT_TRUE(b.may_arm);
  EXPECT_EQ(b.state.flags, link::kBoardClockCheckWaived | link::kBoardSupplyLowAtBoot)
      << "waived, not planned; the supply flag carried";
}

}  // namespace
