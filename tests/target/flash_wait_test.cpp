// The flash driver's wait (hal/stm32f4/flash_wait.hpp), the code the board's
// RAM-resident erase and program routine inlines, against a simulated flash
// interface: QEMU has no flash interface, so only here can an erase be slow.
// RM0090 §3.6: writing FLASH_CR, or fetching from the flash, while BSY is set
// stalls the bus until BSY clears, so the wait must never return while BSY is
// set, whatever its bounds; it must feed the watchdog meanwhile, and stop
// feeding it at the hard limit (the watchdog then resets the board).
#include <gtest/gtest.h>

#include <cstdint>

#include "stm32f4/flash_wait.hpp"

namespace {

namespace bw = ballwheel::hal::stm32f4;

/// A flash busy for `busy_polls` reads of BSY; SysTick advancing `step`
/// counts per poll; a watchdog that counts its refreshes and when the last came.
struct SimulatedFlash {
  std::uint64_t busy_polls = 0;
  std::uint32_t step = 1;
  std::uint64_t polls = 0;
  std::uint64_t feeds = 0;
  std::uint64_t last_feed_poll = 0;
  bool returned_while_busy = false;

  bool run(std::uint32_t limit, std::uint32_t hard_limit) {
    const bool timed_out = bw::wait_while_flash_busy(
        [this] { return polls++ < busy_polls; }, [this] { return step; },
        [this] {
          ++feeds;
          last_feed_poll = polls;
        },
        limit, hard_limit);
    returned_while_busy = polls <= busy_polls;  // the last poll read BSY clear
    return timed_out;
  }
};

TEST(FlashWait, AnOperationWithinItsBoundIsNoTimeOutAndTheWatchdogIsFedThroughout) {
  SimulatedFlash f;
  f.busy_polls = 1000;  // 1000 x 100 counts: well inside 1e6
  f.step = 100;
  EXPECT_FALSE(f.run(1'000'000, 2'000'000));
  EXPECT_FALSE(f.returned_while_busy);
  EXPECT_EQ(f.feeds, 1000U);
}

TEST(FlashWait, AnEraseBeyondItsBoundIsReportedOnlyOnceTheFlashIsIdle) {
  // The erase takes three times its bound: timed out, but the wait returns
  // (and the caller touches FLASH_CR, or returns to flash) only after BSY
  // cleared, with the watchdog fed all along.
  SimulatedFlash f;
  f.busy_polls = 30'000;
  f.step = 100;  // 3e6 counts against a bound of 1e6
  EXPECT_TRUE(f.run(1'000'000, 10'000'000));
  EXPECT_FALSE(f.returned_while_busy);
  EXPECT_EQ(f.polls, f.busy_polls + 1U);
  EXPECT_EQ(f.feeds, f.busy_polls);
}

TEST(FlashWait, AFlashStillBusyAtTheHardLimitIsNoLongerFedSoTheWatchdogResetsTheBoard) {
  SimulatedFlash f;
  f.busy_polls = 50'000;  // 5e6 counts, the hard limit at 2e6
  f.step = 100;
  EXPECT_TRUE(f.run(1'000'000, 2'000'000));
  EXPECT_FALSE(f.returned_while_busy);
  // Fed up to the hard limit (elapsed <= 2e6 before each feed: polls 1..20001), never after.
  EXPECT_EQ(f.feeds, 20'001U);
  EXPECT_EQ(f.last_feed_poll, 20'001U);
}

TEST(FlashWait, ElapsedCountsSaturateInsteadOfWrappingToASmallNumber) {
  // A wait longer than 2^32 counts must not look short: with a wrapping sum
  // the watchdog would be fed again past the hard limit.
  SimulatedFlash f;
  f.busy_polls = 10;
  f.step = 0x8000'0000U;  // two polls past 2^32
  EXPECT_TRUE(f.run(1'000, 0xF000'0000U));
  EXPECT_EQ(f.feeds, 2U);  // at elapsed 0 and 2^31; not at the saturated sums after
}

}  // namespace
