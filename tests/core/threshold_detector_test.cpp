#include "cep/core/threshold_detector.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_data.hpp"

namespace cep {
namespace {

using Array13 = std::array<double, kSensorChannelCount>;

void setSensor(Frame& f, std::size_t c, double v) {
  if (c < kJointCount) {
    f.tau_ext[c] = v;
  } else {
    f.w[c - kJointCount] = v;
  }
}

// Channel c of sample i holds (c + 1) · v_i + c, so every channel has its own mean and spread.
Recording handRecording(const std::vector<double>& v, const ChannelSet& channels = ChannelSet::all()) {
  Recording r;
  r.channels = channels;
  for (std::size_t i = 0; i < v.size(); ++i) {
    Frame f;
    f.t = 0.002 * static_cast<double>(i);
    for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
      setSensor(f, c, channels.hasSensor(c) ? (static_cast<double>(c) + 1.0) * v[i] + static_cast<double>(c) : 0.0);
    }
    r.frames.push_back(f);
  }
  return r;
}

ThresholdDetector unitDetector(const ChannelSet& channels = ChannelSet::all()) {
  Array13 mu, sigma;
  mu.fill(1.0);
  sigma.fill(0.5);
  return ThresholdDetector(channels, mu, sigma, 4.0);  // band [-1, 3]
}

Frame frameAt(double v) {
  Frame f;
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) setSensor(f, c, v);
  return f;
}

ChannelSet withoutWrench() {
  ChannelSet s = ChannelSet::all();
  s.wrench.reset();
  return s;
}

TEST(ThresholdDetector, FitMatchesHandComputedPopulationStatistics) {
  const std::vector<Recording> free_air = {handRecording({1.0, 2.0, 3.0}), handRecording({5.0})};
  const auto det = ThresholdDetector::fit(free_air, 6.0);
  // Stacked v = {1, 2, 3, 5}: mean 11/4, population variance 8.75 / 4.
  const double mean_v = 2.75;
  const double std_v = std::sqrt(8.75 / 4.0);
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    SCOPED_TRACE(kSensorChannelNames[c]);
    EXPECT_NEAR(det.mean()[c], (static_cast<double>(c) + 1.0) * mean_v + static_cast<double>(c), 1e-12);
    EXPECT_NEAR(det.stddev()[c], (static_cast<double>(c) + 1.0) * std_v, 1e-12);
  }
  EXPECT_EQ(det.k(), 6.0);
  EXPECT_EQ(det.channels().sensorCount(), kSensorChannelCount);
  EXPECT_FALSE(det.channels().position);  // only the sensor channels are used
  EXPECT_EQ(ThresholdDetector::fit(free_air).k(), 8.0);  // the thesis default
}

TEST(ThresholdDetector, FitAgreesWithDirectComputationOnSyntheticData) {
  const std::vector<Recording> free_air = {test::syntheticRecording(4.0, 500.0, 1), test::syntheticRecording(3.0, 500.0, 2)};
  const auto det = ThresholdDetector::fit(free_air);
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    double sum = 0.0, n = 0.0;
    for (const auto& r : free_air) {
      for (const auto& f : r.frames) {
        sum += sensorChannel(f, c);
        n += 1.0;
      }
    }
    const double mean = sum / n;
    double ss = 0.0;
    for (const auto& r : free_air) {
      for (const auto& f : r.frames) ss += (sensorChannel(f, c) - mean) * (sensorChannel(f, c) - mean);
    }
    EXPECT_NEAR(det.mean()[c], mean, 1e-12) << kSensorChannelNames[c];
    EXPECT_NEAR(det.stddev()[c], std::sqrt(ss / n), 1e-12) << kSensorChannelNames[c];
  }
}

TEST(ThresholdDetector, FlagsSampleBeyondKSigma) {
  const auto det = unitDetector();
  EXPECT_FALSE(det.flag(frameAt(1.0)));
  Frame above = frameAt(1.0);
  above.w[2] = 3.0001;  // fz just above mu + k·sigma
  EXPECT_TRUE(det.flag(above));
  Frame below = frameAt(1.0);
  below.tau_ext[0] = -1.0001;  // tau1 just below mu − k·sigma
  EXPECT_TRUE(det.flag(below));
}

TEST(ThresholdDetector, DoesNotFlagAtExactlyKSigma) {
  const auto det = unitDetector();
  Frame f = frameAt(1.0);
  f.w[2] = 3.0;         // |3 − 1| = 2 = 4 · 0.5 exactly
  f.tau_ext[6] = -1.0;  // the other side
  EXPECT_FALSE(det.flag(f));
}

TEST(ThresholdDetector, FlagsNaNReadingAsContact) {
  const auto det = unitDetector();
  Frame f = frameAt(1.0);
  f.tau_ext[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(det.flag(f));
}

TEST(ThresholdDetector, IgnoresChannelsOutsideItsSet) {
  const auto det = unitDetector(withoutWrench());
  EXPECT_EQ(det.channels().sensorCount(), kJointCount);
  Frame f = frameAt(1.0);
  f.w = {100.0, -100.0, 100.0, 100.0, 100.0, 100.0};
  EXPECT_FALSE(det.flag(f));
  f.tau_ext[4] = 100.0;
  EXPECT_TRUE(det.flag(f));
  EXPECT_EQ(det.mean()[kJointCount + 2], 0.0);    // absent channels are stored neutral
  EXPECT_EQ(det.stddev()[kJointCount + 2], 1.0);
}

TEST(ThresholdDetector, RecordingWithoutWrenchFitsASevenChannelDetector) {
  const std::vector<Recording> free_air = {handRecording({1.0, 2.0, 4.0}, withoutWrench())};
  const auto det = ThresholdDetector::fit(free_air);
  EXPECT_EQ(det.channels().sensorCount(), kJointCount);
  EXPECT_TRUE(det.channels().wrench.none());
  EXPECT_TRUE(det.channels().tau.all());
  EXPECT_NO_THROW(det.flags(free_air[0]));
}

TEST(ThresholdDetector, FitUsesTheChannelsAllRecordingsShare) {
  ChannelSet six_joints = ChannelSet::all();
  six_joints.tau.reset(6);
  six_joints.wrench.reset(5);
  const std::vector<Recording> free_air = {handRecording({1.0, 2.0}), handRecording({3.0, 5.0}, six_joints)};
  const auto det = ThresholdDetector::fit(free_air);
  EXPECT_EQ(det.channels().sensorCount(), kSensorChannelCount - 2);
  EXPECT_FALSE(det.channels().hasSensor(6));
  EXPECT_FALSE(det.channels().hasSensor(12));
  // tau1 uses all four samples {1, 2, 3, 5}: mean 2.75.
  EXPECT_NEAR(det.mean()[0], 2.75, 1e-12);
}

TEST(ThresholdDetector, FlagsOnRecordingMissingAChannelThrowsNamingIt) {
  const auto det = unitDetector();
  ChannelSet partial = ChannelSet::all();
  partial.wrench.reset(2);  // fz
  partial.wrench.reset(3);  // mx
  const Recording r = handRecording({1.0, 1.0}, partial);
  try {
    det.flags(r);
    FAIL() << "a recording without fz and mx was accepted";
  } catch (const InvalidArgument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("fz"), std::string::npos) << what;
    EXPECT_NE(what.find("mx"), std::string::npos) << what;
    EXPECT_EQ(what.find("fy"), std::string::npos) << what;
  }
  EXPECT_THROW(det.detect(r, 0), InvalidArgument);
}

TEST(ThresholdDetector, DetectGroupsFlagsWithTheMergeGap) {
  const auto det = unitDetector();
  // Flagged samples at 2, 3, 6 (gap of 2 at 4, 5) and 12.
  std::vector<double> v(15, 1.0);
  Recording r;
  r.channels = ChannelSet::all();
  for (std::size_t i = 0; i < v.size(); ++i) {
    Frame f = frameAt(1.0);
    f.t = 0.01 * static_cast<double>(i);
    if (i == 2 || i == 3 || i == 6 || i == 12) f.w[0] = 10.0;
    r.frames.push_back(f);
  }
  const auto flags = det.flags(r);
  ASSERT_EQ(flags.size(), v.size());
  EXPECT_TRUE(flags[2] && flags[3] && flags[6] && flags[12]);
  EXPECT_FALSE(flags[4] || flags[5] || flags[0] || flags[14]);
  EXPECT_EQ(det.detect(r, 3), (std::vector<ContactEvent>{{2, 7}, {12, 13}}));
  EXPECT_EQ(det.detect(r, 2), (std::vector<ContactEvent>{{2, 4}, {6, 7}, {12, 13}}));
}

TEST(ThresholdDetector, DetectsSyntheticContactsAndNothingElse) {
  const std::vector<Recording> free_air = {test::syntheticRecording(6.0, 500.0, 11), test::syntheticRecording(6.0, 500.0, 12)};
  const auto det = ThresholdDetector::fit(free_air);
  test::SyntheticContact a;
  a.start_s = 1.0;
  a.duration_s = 0.5;
  test::SyntheticContact b = a;
  b.start_s = 3.5;
  b.duration_s = 0.8;
  const Recording run = test::syntheticRecording(6.0, 500.0, 13, {a, b});
  const auto events = det.detect(run, 25);
  ASSERT_EQ(events.size(), 2u);
  for (std::size_t e = 0; e < 2; ++e) {
    for (std::size_t i = events[e].begin; i < events[e].end; ++i) {
      ASSERT_EQ(run.events[i], static_cast<int>(e + 1)) << "flag outside contact " << e + 1 << " at " << i;
    }
    EXPECT_GT(events[e].length(), 150u);  // most of the 250 / 400 samples
  }
  EXPECT_TRUE(det.detect(test::syntheticRecording(6.0, 500.0, 14), 25).empty());
}

TEST(ThresholdDetector, FlagAllocatesNothing) {
  const auto det = unitDetector();
  const Frame quiet = frameAt(1.0);
  Frame loud = quiet;
  loud.w[5] = 50.0;
  bool any = false;
  test::AllocationScope scope;
  for (int i = 0; i < 1000; ++i) any = det.flag(i % 2 ? loud : quiet) || any;
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_TRUE(any);
}

TEST(ThresholdDetector, RejectsInvalidParameters) {
  Array13 mu{}, sigma;
  sigma.fill(1.0);
  EXPECT_NO_THROW(ThresholdDetector(ChannelSet::all(), mu, sigma, 8.0));
  EXPECT_THROW(ThresholdDetector(ChannelSet::all(), mu, sigma, 0.0), InvalidArgument);
  EXPECT_THROW(ThresholdDetector(ChannelSet::all(), mu, sigma, -1.0), InvalidArgument);
  EXPECT_THROW(ThresholdDetector(ChannelSet::all(), mu, sigma, std::numeric_limits<double>::infinity()), InvalidArgument);
  Array13 bad_sigma = sigma;
  bad_sigma[9] = 0.0;  // fz
  try {
    ThresholdDetector(ChannelSet::all(), mu, bad_sigma, 8.0);
    FAIL() << "sigma 0 accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("fz"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(ThresholdDetector(withoutWrench(), mu, bad_sigma, 8.0));  // fz is not used
  Array13 bad_mu = mu;
  bad_mu[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ThresholdDetector(ChannelSet::all(), bad_mu, sigma, 8.0), InvalidArgument);
  ChannelSet none = ChannelSet::all();
  none.tau.reset();
  none.wrench.reset();
  EXPECT_THROW(ThresholdDetector(none, mu, sigma, 8.0), InvalidArgument);
}

TEST(ThresholdDetector, FitRejectsUnusableFreeAirData) {
  EXPECT_THROW(ThresholdDetector::fit(std::vector<Recording>{}), InvalidArgument);
  Recording empty;
  empty.channels = ChannelSet::all();
  EXPECT_THROW(ThresholdDetector::fit(std::vector<Recording>{empty}), InvalidArgument);
  // A constant channel has std 0: no band can be fitted.
  EXPECT_THROW(ThresholdDetector::fit(std::vector<Recording>{handRecording({2.0, 2.0, 2.0})}), InvalidArgument);
  ChannelSet only_tau = ChannelSet::all();
  only_tau.wrench.reset();
  ChannelSet only_wrench = ChannelSet::all();
  only_wrench.tau.reset();
  const std::vector<Recording> disjoint = {handRecording({1.0, 2.0}, only_tau), handRecording({1.0, 2.0}, only_wrench)};
  EXPECT_THROW(ThresholdDetector::fit(disjoint), InvalidArgument);
}

}  // namespace
}  // namespace cep
