#include "cep/core/motion_features.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "cep/core/error.hpp"

namespace cep {
namespace {

constexpr double kRate = 100.0;

FeatureConfig smallConfig() {
  FeatureConfig c;
  c.window = 6;
  c.lag = 2;
  c.sample_rate_hz = kRate;
  return c;
}

// Reproducible, non-trivial motion and torques: reference and execution differ everywhere.
Recording makeRun(std::size_t frames, double phase, double tau_offset) {
  Recording r;
  r.channels = ChannelSet::all();
  for (std::size_t i = 0; i < frames; ++i) {
    Frame f;
    f.t = static_cast<double>(i) / kRate;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      const double x = static_cast<double>(i) * 0.07 + static_cast<double>(j) + phase;
      f.q[j] = 0.4 * std::sin(x) + 0.01 * static_cast<double>(i * j);
      f.tau_ext[j] = std::cos(1.3 * x) + tau_offset * static_cast<double>(j + 1);
    }
    r.frames.push_back(f);
  }
  return r;
}

// Independent spelling of the definitions in motion_features.hpp: the window of rows
// [r, r + n) read straight from the recordings, reference frames min(i, last).
std::array<double, kMotionFeatureCount> handFeatures(const Recording& x, const Recording& y, std::size_t r,
                                                     std::size_t n, const std::vector<std::size_t>& joints) {
  const std::size_t last = y.frames.size() - 1;
  const auto ref = [&](std::size_t i) -> const Frame& { return y.frames[std::min(i, last)]; };
  double dot = 0.0, vv = 0.0, tt = 0.0, off = 0.0, newest = 0.0;
  for (std::size_t i = r + 1; i < r + n; ++i) {
    double s2 = 0.0;
    for (std::size_t j : joints) {
      const double v = (ref(i).q[j] - ref(i - 1).q[j]) / (1.0 / kRate);
      const double ve = (x.frames[i].q[j] - x.frames[i - 1].q[j]) / (1.0 / kRate);
      const double d = x.frames[i].tau_ext[j] - ref(i).tau_ext[j];
      dot += v * d;
      off += (ve - v) * d;
      s2 += v * v;
      tt += d * d;
    }
    vv += s2;
    if (i == r + n - 1) newest = std::sqrt(s2);
  }
  return {newest, dot / kRate, vv > 0.0 && tt > 0.0 ? dot / std::sqrt(vv * tt) : 0.0, off / kRate};
}

TEST(MotionFeatures, NamesFollowTheWindowFeatures) {
  EXPECT_EQ(motionFeatureNames(), (std::vector<std::string>{"plan_speed", "plan_work", "plan_cos", "deviation_work"}));
  EXPECT_EQ(motionFeatureNames().size(), kMotionFeatureCount);
  const auto plain = classifierFeatureNames(ChannelSet::all(), false);
  EXPECT_EQ(plain, featureNames(ChannelSet::all()));
  const auto with = classifierFeatureNames(ChannelSet::all(), true);
  ASSERT_EQ(with.size(), kFullFeatureCount + kMotionFeatureCount);
  EXPECT_EQ(std::vector<std::string>(with.begin(), with.begin() + kFullFeatureCount), plain);
  EXPECT_EQ(with.back(), "deviation_work");
}

TEST(MotionFeatures, EveryWindowMatchesAHandComputation) {
  const Recording x = makeRun(40, 0.0, 0.3);
  const Recording y = makeRun(30, 0.2, 0.0);  // shorter: the last windows use its held last frame
  const FeatureMatrix m = extractMotionFeatures(x, y, smallConfig(), ChannelSet::all());
  ASSERT_EQ(m.rows(), 40u - 6u + 1u);
  ASSERT_EQ(m.cols(), kMotionFeatureCount);
  const std::vector<std::size_t> all = {0, 1, 2, 3, 4, 5, 6};
  for (std::size_t r = 0; r < m.rows(); ++r) {
    const auto h = handFeatures(x, y, r, 6, all);
    for (std::size_t k = 0; k < kMotionFeatureCount; ++k)
      EXPECT_NEAR(m(r, k), h[k], 1e-12) << "row " << r << " k " << k;
  }
  // Past the reference's end the plan stands still: no planned speed, work or direction.
  const std::size_t held = m.rows() - 1;  // window [34, 40) lies wholly past frame 29
  EXPECT_EQ(m(held, 0), 0.0);
  EXPECT_EQ(m(held, 1), 0.0);
  EXPECT_EQ(m(held, 2), 0.0);
  EXPECT_NE(m(held, 3), 0.0);  // the execution still moves against the deviation torques
}

TEST(MotionFeatures, StreamingGivesTheBatchRowsAndResetStartsAFreshWindow) {
  const Recording x = makeRun(25, 0.0, 0.3);
  const Recording y = makeRun(25, 0.5, -0.1);
  const FeatureMatrix m = extractMotionFeatures(x, y, smallConfig(), ChannelSet::all());
  MotionFeatureWindow w(smallConfig(), ChannelSet::all());
  for (int pass = 0; pass < 2; ++pass) {
    for (std::size_t i = 0; i < x.frames.size(); ++i) {
      const bool ready = w.push(x.frames[i], y.frames[i]);
      ASSERT_EQ(ready, i + 1 >= 6) << i;
      if (!ready) continue;
      for (std::size_t k = 0; k < kMotionFeatureCount; ++k) EXPECT_EQ(w.features()[k], m(i - 5, k)) << i;
    }
    w.reset();
  }
}

TEST(MotionFeatures, ATorqueAgainstThePlannedMotionIsACosineOfMinusOne) {
  // The plan moves every joint at +0.5 rad/s; the deviation torque opposes it in proportion.
  Recording y, x;
  y.channels = x.channels = ChannelSet::all();
  for (std::size_t i = 0; i < 10; ++i) {
    Frame fy, fx;
    fy.t = fx.t = static_cast<double>(i) / kRate;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      fy.q[j] = fx.q[j] = 0.005 * static_cast<double>(i) * static_cast<double>(j + 1);
      fx.tau_ext[j] = -2.0 * static_cast<double>(j + 1);
    }
    y.frames.push_back(fy);
    x.frames.push_back(fx);
  }
  const FeatureMatrix m = extractMotionFeatures(x, y, smallConfig(), ChannelSet::all());
  double speed2 = 0.0, power = 0.0;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const double v = 0.5 * static_cast<double>(j + 1);
    speed2 += v * v;
    power += v * -2.0 * static_cast<double>(j + 1);
  }
  EXPECT_NEAR(m(0, 0), std::sqrt(speed2), 1e-9);
  EXPECT_NEAR(m(0, 1), 5.0 * power / kRate, 1e-9);  // 5 velocity samples in a window of 6
  EXPECT_NEAR(m(0, 2), -1.0, 1e-12);
  EXPECT_NEAR(m(0, 3), 0.0, 1e-12);  // the execution follows its plan exactly
}

TEST(MotionFeatures, OnlyJointsWithTorqueAndAngleCount) {
  ChannelSet c = ChannelSet::all();
  c.tau.reset(2);    // no tau3
  c.joint.reset(5);  // no q6
  const Recording x = makeRun(20, 0.0, 0.3);
  const Recording y = makeRun(20, 0.2, 0.0);
  Recording x2 = x;
  for (auto& f : x2.frames) {
    f.tau_ext[2] += 100.0;
    f.q[5] += 0.1 * f.t;
  }
  const FeatureMatrix a = extractMotionFeatures(x, y, smallConfig(), c);
  EXPECT_EQ(a, extractMotionFeatures(x2, y, smallConfig(), c));
  const auto h = handFeatures(x, y, 3, 6, {0, 1, 3, 4, 6});
  for (std::size_t k = 0; k < kMotionFeatureCount; ++k) EXPECT_NEAR(a(3, k), h[k], 1e-12);
  EXPECT_TRUE(hasMotionJoints(c));
  ChannelSet none = ChannelSet::all();
  none.joint.reset();
  EXPECT_FALSE(hasMotionJoints(none));
  EXPECT_THROW(MotionFeatureWindow(smallConfig(), none), InvalidArgument);
}

TEST(MotionFeatures, BadInputIsRejectedNamingTheProblem) {
  const Recording x = makeRun(20, 0.0, 0.3);
  const auto expectMessage = [](auto&& call, const std::string& part) {
    try {
      call();
      ADD_FAILURE() << "accepted: " << part;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  Recording empty;
  empty.channels = ChannelSet::all();
  expectMessage([&] { extractMotionFeatures(x, empty, smallConfig(), ChannelSet::all()); }, "no frames");
  Recording no_q = makeRun(20, 0.0, 0.0);
  no_q.channels.joint.reset();
  expectMessage([&] { extractMotionFeatures(x, no_q, smallConfig(), ChannelSet::all()); },
                "reference lacks channels q1");
  Recording nan = makeRun(20, 0.0, 0.0);
  nan.frames[7].tau_ext[3] = std::numeric_limits<double>::quiet_NaN();
  expectMessage([&] { extractMotionFeatures(nan, x, smallConfig(), ChannelSet::all()); }, "tau4 or q4 at sample 7");
  FeatureConfig bad = smallConfig();
  bad.window = 1;
  EXPECT_THROW(extractMotionFeatures(x, x, bad, ChannelSet::all()), InvalidArgument);
  FeatureMatrix a(3, 2), b(4, 1);
  expectMessage([&] { appendColumns(a, b); }, "3 rows and 4 rows");
}

TEST(MotionFeatures, AppendColumnsPutsTheSecondMatrixAfterTheFirst) {
  FeatureMatrix a(2, 2), b(2, 1);
  a(0, 0) = 1, a(0, 1) = 2, a(1, 0) = 3, a(1, 1) = 4, b(0, 0) = 5, b(1, 0) = 6;
  const FeatureMatrix c = appendColumns(a, b);
  ASSERT_EQ(c.cols(), 3u);
  EXPECT_EQ(c.data(), (std::vector<double>{1, 2, 5, 3, 4, 6}));
}

}  // namespace
}  // namespace cep
