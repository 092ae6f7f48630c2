// Unit tests of the load generator's pure parts: the pacing schedule, the percentiles and the
// replay layout of a recording.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <random>
#include <vector>

#include "cep/core/error.hpp"
#include "latency_stats.hpp"
#include "pacing.hpp"
#include "replay_source.hpp"

namespace cep::load {
namespace {

using std::chrono::nanoseconds;

TEST(PacingSchedule, FrameDueIsPhasePlusIndexOverRate) {
  const PacingSchedule s(1000.0, 1, 4, 2.0);
  EXPECT_EQ(s.framesPerRobot(), 2000u);
  EXPECT_EQ(s.batchesPerRobot(), 2000u);
  EXPECT_EQ(s.period(), nanoseconds(1'000'000));
  // Four robots spread over one 1 ms period: 0, 250, 500, 750 µs.
  for (std::size_t r = 0; r < 4; ++r) EXPECT_EQ(s.phase(r), nanoseconds(250'000 * static_cast<std::int64_t>(r)));
  EXPECT_EQ(s.frameDue(0, 0), nanoseconds(0));
  EXPECT_EQ(s.frameDue(3, 1999), nanoseconds(1'999'000'000 + 750'000));
}

TEST(PacingSchedule, ManyRobotsShareAtMostEightInstantsPerPeriod) {
  const PacingSchedule s(1000.0, 1, 32, 1.0);
  EXPECT_EQ(s.phase(7), nanoseconds(875'000));
  EXPECT_EQ(s.phase(8), s.phase(0));
  EXPECT_EQ(s.phase(31), s.phase(7));
  EXPECT_EQ(s.frameDue(9, 2), nanoseconds(2'125'000));
  const PacingSchedule aligned(1000.0, 1, 32, 1.0, 1);
  EXPECT_EQ(aligned.phase(31), nanoseconds(0));
  const PacingSchedule two(1000.0, 1, 32, 1.0, 2);
  EXPECT_EQ(two.phase(3), nanoseconds(500'000));
}

TEST(PacingSchedule, DoesNotDriftOverALongRun) {
  // 1/3 ms is not representable; adding periods would drift, computing from the index does not.
  const PacingSchedule s(3000.0, 1, 1, 3600.0);
  EXPECT_EQ(s.framesPerRobot(), 10'800'000u);
  EXPECT_EQ(s.frameDue(0, 3000), nanoseconds(1'000'000'000));
  EXPECT_EQ(s.frameDue(0, 10'799'999), nanoseconds(3'599'999'666'667));
  EXPECT_EQ(s.frameDue(0, 3000ull * 3599), nanoseconds(3'599'000'000'000));
}

TEST(PacingSchedule, BatchIsDueWithItsLastFrameAndTheLastBatchMayBePartial) {
  const PacingSchedule s(200.0, 8, 2, 0.1);  // 20 frames: batches of 8, 8, 4
  EXPECT_EQ(s.framesPerRobot(), 20u);
  EXPECT_EQ(s.batchesPerRobot(), 3u);
  EXPECT_EQ(s.batchSize(0), 8u);
  EXPECT_EQ(s.batchSize(2), 4u);
  EXPECT_EQ(s.batchSize(3), 0u);
  EXPECT_EQ(s.batchFirstFrame(2), 16u);
  EXPECT_EQ(s.batchDue(0, 0), s.frameDue(0, 7));
  EXPECT_EQ(s.batchDue(1, 1), s.frameDue(1, 15));
  EXPECT_EQ(s.batchDue(1, 2), s.frameDue(1, 19));
  EXPECT_EQ(s.phase(1), nanoseconds(2'500'000));  // half of the 5 ms period
}

TEST(PacingSchedule, CountsTheFramesDueBeforeTheEnd) {
  EXPECT_EQ(PacingSchedule(1000.0, 1, 1, 0.0015).framesPerRobot(), 2u);  // frames at 0 and 1 ms
  EXPECT_EQ(PacingSchedule(200.0, 1, 1, 2.0).framesPerRobot(), 400u);
  EXPECT_EQ(PacingSchedule(0.3, 1, 1, 10.0).framesPerRobot(), 3u);  // 0, 3.33, 6.67 s
}

TEST(PacingSchedule, RejectsBadParameters) {
  EXPECT_THROW(PacingSchedule(0.0, 1, 1, 1.0), InvalidArgument);
  EXPECT_THROW(PacingSchedule(-5.0, 1, 1, 1.0), InvalidArgument);
  EXPECT_THROW(PacingSchedule(1000.0, 0, 1, 1.0), InvalidArgument);
  EXPECT_THROW(PacingSchedule(1000.0, 1, 0, 1.0), InvalidArgument);
  EXPECT_THROW(PacingSchedule(1000.0, 1, 1, 0.0), InvalidArgument);
  EXPECT_THROW(PacingSchedule(1000.0, 1, 1, 1.0, 0), InvalidArgument);
}

/// The nearest-rank percentile from a fully sorted copy, with the rank in integers:
/// p = numerator / denominator, rank = ceil(p · n).
std::int64_t referencePercentile(std::vector<std::int64_t> v, std::uint64_t numerator, std::uint64_t denominator) {
  std::sort(v.begin(), v.end());
  const std::uint64_t n = v.size();
  const std::uint64_t rank = std::max<std::uint64_t>(1, (numerator * n + denominator - 1) / denominator);
  return v[rank - 1];
}

TEST(Percentile, MatchesASortedArrayReference) {
  std::mt19937_64 rng(16);
  std::lognormal_distribution<double> latency(4.0, 1.0);
  for (const std::size_t n : {1u, 2u, 3u, 10u, 999u, 1000u, 1001u, 12345u}) {
    std::vector<std::int64_t> values(n);
    for (auto& v : values) v = static_cast<std::int64_t>(latency(rng) * 1000.0);
    values[n / 2] = values[0];  // ties
    for (const auto& [p, num, den] : {std::tuple{50.0, 1u, 2u}, {99.0, 99u, 100u}, {99.9, 999u, 1000u}, {100.0, 1u, 1u}}) {
      std::vector<std::int64_t> work = values;
      EXPECT_EQ(percentile(work, p), referencePercentile(values, num, den)) << "n = " << n << ", p = " << p;
    }
  }
}

TEST(Percentile, KnownValues) {
  std::vector<std::int64_t> v = {50, 10, 40, 20, 30};
  EXPECT_EQ(percentile(v, 50.0), 30);
  EXPECT_EQ(percentile(v, 20.0), 10);
  EXPECT_EQ(percentile(v, 20.1), 20);
  EXPECT_EQ(percentile(v, 100.0), 50);
  std::vector<std::int64_t> thousand(1000);
  for (std::size_t i = 0; i < thousand.size(); ++i) thousand[i] = static_cast<std::int64_t>(1000 - i);
  EXPECT_EQ(percentile(thousand, 99.9), 999);  // rank 999, not 1000
  EXPECT_EQ(percentile(thousand, 99.0), 990);
}

TEST(Percentile, RejectsEmptyInputAndPercentagesOutOfRange) {
  std::vector<std::int64_t> empty;
  EXPECT_THROW(percentile(empty, 50.0), InvalidArgument);
  std::vector<std::int64_t> one = {1};
  EXPECT_THROW(percentile(one, 0.0), InvalidArgument);
  EXPECT_THROW(percentile(one, 100.5), InvalidArgument);
}

TEST(LatencySummary, OrdersThePercentilesAndConvertsToMicroseconds) {
  std::vector<std::int64_t> ns;
  for (int i = 1; i <= 2000; ++i) ns.push_back(i * 1000);  // 1 .. 2000 µs
  const LatencySummary s = summarize(ns);
  EXPECT_EQ(s.count, 2000u);
  EXPECT_DOUBLE_EQ(s.p50_us, 1000.0);
  EXPECT_DOUBLE_EQ(s.p99_us, 1980.0);
  EXPECT_DOUBLE_EQ(s.p999_us, 1998.0);
  EXPECT_DOUBLE_EQ(s.max_us, 2000.0);
  EXPECT_DOUBLE_EQ(s.mean_us, 1000.5);
  std::vector<std::int64_t> none;
  EXPECT_EQ(summarize(none).count, 0u);
}

TEST(ReplaySource, LaysOutTheSignalColumnsInColumnNameOrder) {
  Recording r;
  r.channels.position = true;
  r.channels.tau.set(0);
  r.channels.wrench.set(2);  // fz
  r.channels.joint.set(6);   // q7
  Frame f;
  f.p = {1, 2, 3};
  f.tau_ext[0] = 4;
  f.w[2] = 5;
  f.q[6] = 6;
  r.frames = {f, f};
  r.frames[1].t = 0.002;
  r.frames[1].q[6] = 7;
  const ReplaySource s = makeReplaySource(r, "x.csv");
  EXPECT_EQ(s.columns, (std::vector<std::string>{"px", "py", "pz", "tau1", "fz", "q7"}));
  EXPECT_EQ(s.columns, r.channels.columnNames());
  ASSERT_EQ(s.frames, 2u);
  EXPECT_EQ(std::vector<double>(s.row(0), s.row(0) + 6), (std::vector<double>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(s.row(1)[5], 7.0);
}

TEST(ReplaySource, RejectsARecordingWithoutFrames) {
  Recording r;
  r.channels = ChannelSet::all();
  EXPECT_THROW(makeReplaySource(r, "empty.csv"), InvalidArgument);
}

}  // namespace
}  // namespace cep::load
