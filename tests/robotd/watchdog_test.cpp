// The daemon's fail-safe clock on a hand-driven clock: expiry after the deadline, the wait of
// each answered frame, in-order answers, overflow, clear; the summary's nearest-rank percentile.
#include "cep/robotd/watchdog.hpp"

#include <gtest/gtest.h>

#include "cep/core/error.hpp"
#include "cep/robotd/robot_daemon.hpp"

namespace cep::robotd {
namespace {

using std::chrono::microseconds;
using std::chrono::milliseconds;

TEST(Watchdog, ExpiresOnlyWhenTheOldestUnansweredFrameWaitedLongerThanTheDeadline) {
  Watchdog w(milliseconds(20), 8);
  const auto t0 = Watchdog::Clock::time_point{} + std::chrono::seconds(100);
  EXPECT_FALSE(w.expired(t0));
  w.sent(1, t0);
  w.sent(2, t0 + milliseconds(2));
  EXPECT_FALSE(w.expired(t0 + milliseconds(20)));  // exactly the deadline: not yet
  EXPECT_TRUE(w.expired(t0 + milliseconds(20) + microseconds(1)));
  EXPECT_EQ(w.oldestWait(t0 + milliseconds(15)), milliseconds(15));
  // Frame 1 answered: frame 2 (sent 2 ms later) is now the oldest.
  EXPECT_EQ(w.answered(1, t0 + milliseconds(5)), milliseconds(5));
  EXPECT_FALSE(w.expired(t0 + milliseconds(21)));
  EXPECT_TRUE(w.expired(t0 + milliseconds(23)));
  EXPECT_EQ(w.pending(), 1U);
}

TEST(Watchdog, AnAnswerAnswersEveryEarlierFrameAndReturnsOnlyItsOwnWait) {
  Watchdog w(milliseconds(20), 8);
  const auto t0 = Watchdog::Clock::time_point{} + std::chrono::seconds(1);
  for (std::uint64_t s = 1; s <= 4; ++s) w.sent(s, t0 + milliseconds(s));
  EXPECT_EQ(w.answered(3, t0 + milliseconds(10)), milliseconds(7));
  EXPECT_EQ(w.pending(), 1U);
  EXPECT_LT(w.answered(2, t0 + milliseconds(11)).count(), 0) << "an old answer tracks nothing";
  EXPECT_EQ(w.pending(), 1U);
  EXPECT_EQ(w.answered(4, t0 + milliseconds(12)), milliseconds(8));
  EXPECT_EQ(w.pending(), 0U);
  EXPECT_FALSE(w.expired(t0 + std::chrono::seconds(10)));
}

TEST(Watchdog, MoreUnansweredFramesThanItsCapacityCountAsExpiredUntilCleared) {
  Watchdog w(milliseconds(20), 2);
  const auto t0 = Watchdog::Clock::time_point{} + std::chrono::seconds(1);
  w.sent(1, t0);
  w.sent(2, t0);
  EXPECT_FALSE(w.expired(t0));
  w.sent(3, t0);
  EXPECT_TRUE(w.expired(t0)) << "the server is at least the ring behind";
  w.clear();
  EXPECT_FALSE(w.expired(t0));
  EXPECT_EQ(w.pending(), 0U);
}

TEST(Watchdog, RefusesADeadlineOrCapacityOfZero) {
  EXPECT_THROW(Watchdog(microseconds(0), 4), InvalidArgument);
  EXPECT_THROW(Watchdog(milliseconds(20), 0), InvalidArgument);
}

TEST(Percentile, IsTheNearestRank) {
  EXPECT_EQ(percentile({}, 50), 0.0);
  const std::vector<double> v = {10, 1, 9, 2, 8, 3, 7, 4, 6, 5};
  EXPECT_EQ(percentile(v, 0), 1.0);
  EXPECT_EQ(percentile(v, 50), 5.0);   // the 5th of 10
  EXPECT_EQ(percentile(v, 51), 6.0);
  EXPECT_EQ(percentile(v, 99), 10.0);
  EXPECT_EQ(percentile(v, 100), 10.0);
}

}  // namespace
}  // namespace cep::robotd
