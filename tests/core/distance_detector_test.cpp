#include "cep/core/distance_detector.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/threshold_detector.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_data.hpp"

namespace cep {
namespace {

using Scales = std::array<double, kDistanceDimCount>;

Scales onesScales() {
  Scales s;
  s.fill(1.0);
  return s;
}

// A frame with arbitrary but reproducible values in every field and a unit quaternion.
Frame randomFrame(std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Frame f;
  for (auto& v : f.p) v = g(rng);
  double norm = 0.0;
  for (auto& v : f.o) {
    v = g(rng);
    norm += v * v;
  }
  for (auto& v : f.o) v /= std::sqrt(norm);
  for (auto& v : f.tau_ext) v = g(rng);
  for (auto& v : f.w) v = g(rng);
  for (auto& v : f.q) v = g(rng);
  return f;
}

// Independent spelling of SPEC §5: explicit fields, std::pow, sign alignment by the dot product.
double handDistance(const Frame& x, const Frame& y, const Scales& s) {
  double dot = 0.0;
  for (std::size_t i = 0; i < 4; ++i) dot += x.o[i] * y.o[i];
  const double sign = dot < 0.0 ? -1.0 : 1.0;
  double d = 0.0;
  for (std::size_t i = 0; i < 3; ++i) d += std::pow(std::abs((x.p[i] - y.p[i]) / s[i]), 1.5);
  for (std::size_t i = 0; i < 4; ++i) d += std::pow(std::abs((x.o[i] - sign * y.o[i]) / s[3 + i]), 1.5);
  for (std::size_t i = 0; i < 7; ++i) d += std::pow(std::abs((x.tau_ext[i] - y.tau_ext[i]) / s[7 + i]), 1.5);
  for (std::size_t i = 0; i < 6; ++i) d += std::pow(std::abs((x.w[i] - y.w[i]) / s[14 + i]), 1.5);
  for (std::size_t i = 0; i < 7; ++i) d += std::pow(std::abs((x.q[i] - y.q[i]) / s[20 + i]), 1.5);
  return d;
}

Scales variedScales() {
  Scales s;
  for (std::size_t k = 0; k < kDistanceDimCount; ++k) s[k] = 0.1 + 0.05 * static_cast<double>(k);
  return s;
}

TEST(DistanceDetector, DistanceMatchesHandComputation) {
  std::mt19937 rng(1);
  const DistanceDetector det(ChannelSet::all(), variedScales(), 1.0);
  for (int i = 0; i < 50; ++i) {
    const Frame x = randomFrame(rng);
    const Frame y = randomFrame(rng);
    const double expected = handDistance(x, y, variedScales());
    EXPECT_NEAR(det.distance(x, y), expected, 1e-12 * expected);
  }
  // One dimension by hand: fz differs by 0.6 with scale 0.3 -> 2^1.5.
  Frame a, b;
  b.w[2] = 0.6;
  Scales s = onesScales();
  s[16] = 0.3;
  EXPECT_NEAR(DistanceDetector(ChannelSet::all(), s, 1.0).distance(a, b), std::pow(2.0, 1.5), 1e-12);
}

// The terms name the deviating dimension: one dimension by hand, zeros elsewhere and for
// absent dimensions, and on random frames (with a tolerance) they sum to the distance.
TEST(DistanceDetector, TermsAreThePerDimensionPartsOfTheDistance) {
  Frame a, b;
  b.w[4] = 0.6;  // my, dimension 18
  Scales s = onesScales();
  s[18] = 0.3;
  const auto t = DistanceDetector(ChannelSet::all(), s, 1.0).terms(a, b);
  for (std::size_t k = 0; k < kDistanceDimCount; ++k) {
    EXPECT_NEAR(t[k], k == 18 ? std::pow(2.0, 1.5) : 0.0, 1e-12) << kDistanceDimNames[k];
  }
  ChannelSet no_wrench = ChannelSet::all();
  no_wrench.wrench.reset();
  EXPECT_EQ(DistanceDetector(no_wrench, s, 1.0).terms(a, b)[18], 0.0);
  std::mt19937 rng(5);
  const DistanceDetector det(ChannelSet::all(), variedScales(), 1.0, 0.25);
  for (int i = 0; i < 20; ++i) {
    const Frame x = randomFrame(rng);
    const Frame y = randomFrame(rng);
    const auto terms = det.terms(x, y);
    double sum = 0.0;
    for (double v : terms) {
      EXPECT_GE(v, 0.0);
      sum += v;
    }
    EXPECT_NEAR(sum, det.distance(x, y), 1e-12 * sum);
  }
}

// A relative tolerance α widens the wrench scales by α times the reference's load,
// |(w − w_ref) / (s + α |w_ref|)|^1.5; p, o, tau_ext and q terms are SPEC's; α = 0 is SPEC's.
TEST(DistanceDetector, RelativeToleranceWidensTheSensorScalesByTheReferencesLoad) {
  Scales s = onesScales();
  s[16] = 0.3;  // fz
  s[0] = 0.1;   // px
  Frame x, y;
  y.w[2] = -10.0;  // the reference presses with 10 N
  x.w[2] = -10.6;  // the execution 0.6 N more
  const double spec = std::pow(0.6 / 0.3, 1.5);
  EXPECT_NEAR(DistanceDetector(ChannelSet::all(), s, 1.0).distance(x, y), spec, 1e-12);
  const DistanceDetector tolerant(ChannelSet::all(), s, 1.0, 0.1);
  EXPECT_EQ(tolerant.relativeTolerance(), 0.1);
  EXPECT_NEAR(tolerant.distance(x, y), std::pow(0.6 / (0.3 + 0.1 * 10.0), 1.5), 1e-12);
  // Where the reference carries no load the tolerance changes nothing (a contact in free air).
  Frame free_x, free_y;
  free_x.w[2] = 0.6;
  EXPECT_NEAR(tolerant.distance(free_x, free_y), spec, 1e-12);
  // A pose or joint-torque deviation keeps its scale, however large the reference's values.
  Frame px, py;
  py.p[0] = 5.0;
  px.p[0] = 5.2;
  py.tau_ext[1] = 10.0;
  px.tau_ext[1] = 11.0;  // tau2, scale 1
  EXPECT_NEAR(tolerant.distance(px, py), std::pow(2.0, 1.5) + 1.0, 1e-12);
  // Random frames: the hand computation with the widened scales.
  std::mt19937 rng(3);
  const DistanceDetector det(ChannelSet::all(), variedScales(), 1.0, 0.25);
  for (int i = 0; i < 20; ++i) {
    const Frame a = randomFrame(rng);
    const Frame b = randomFrame(rng);
    double expected = 0.0;
    const Scales v = variedScales();
    for (std::size_t k = 0; k < 3; ++k) expected += std::pow(std::abs(a.p[k] - b.p[k]) / v[k], 1.5);
    const double sign = a.o[0] * b.o[0] + a.o[1] * b.o[1] + a.o[2] * b.o[2] + a.o[3] * b.o[3] < 0.0 ? -1.0 : 1.0;
    for (std::size_t k = 0; k < 4; ++k) expected += std::pow(std::abs(a.o[k] - sign * b.o[k]) / v[3 + k], 1.5);
    for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
      const double yb = sensorChannel(b, c);
      const double widen = c < kJointCount ? 0.0 : 0.25 * std::abs(yb);  // the wrench only
      expected += std::pow(std::abs(sensorChannel(a, c) - yb) / (v[7 + c] + widen), 1.5);
    }
    for (std::size_t k = 0; k < kJointCount; ++k) expected += std::pow(std::abs(a.q[k] - b.q[k]) / v[20 + k], 1.5);
    EXPECT_NEAR(det.distance(a, b), expected, 1e-12 * expected);
  }
  for (double bad : {-0.1, 10.5, std::numeric_limits<double>::quiet_NaN()}) {
    EXPECT_THROW(DistanceDetector(ChannelSet::all(), s, 1.0, bad), InvalidArgument) << bad;
  }
}

TEST(DistanceDetector, QuaternionSignDoesNotChangeTheDistance) {
  std::mt19937 rng(2);
  const DistanceDetector det(ChannelSet::all(), variedScales(), 1.0);
  for (int i = 0; i < 20; ++i) {
    const Frame x = randomFrame(rng);
    Frame y = randomFrame(rng);
    const double d = det.distance(x, y);
    for (auto& v : y.o) v = -v;
    EXPECT_NEAR(det.distance(x, y), d, 1e-12 * d);
  }
  // The same orientation written as q and -q is no deviation at all.
  const Frame x = randomFrame(rng);
  Frame flipped = x;
  for (auto& v : flipped.o) v = -v;
  EXPECT_EQ(det.distance(x, flipped), 0.0);
}

TEST(DistanceDetector, IdenticalFramesHaveZeroDistance) {
  std::mt19937 rng(3);
  const DistanceDetector det(ChannelSet::all(), variedScales(), 1.0);
  const Frame x = randomFrame(rng);
  EXPECT_EQ(det.distance(x, x), 0.0);
  EXPECT_FALSE(det.flag(x, x));
}

TEST(DistanceDetector, OnlyDimensionsOfTheChannelSetCount) {
  ChannelSet no_wrench = ChannelSet::all();
  no_wrench.wrench.reset();
  no_wrench.joint.reset(6);
  const DistanceDetector det(no_wrench, onesScales(), 1.0);
  Frame a, b;
  b.w = {5.0, 5.0, 5.0, 5.0, 5.0, 5.0};
  b.q[6] = 3.0;
  EXPECT_EQ(det.distance(a, b), 0.0);
  b.q[5] = 4.0;
  EXPECT_NEAR(det.distance(a, b), 8.0, 1e-12);  // 4^1.5
}

TEST(DistanceDetector, FlagsAboveTheThresholdOnly) {
  const DistanceDetector det(ChannelSet::all(), onesScales(), 8.0);
  Frame a, b;
  b.tau_ext[0] = 4.0;  // d = 4^1.5 = 8 exactly: not above
  EXPECT_FALSE(det.flag(a, b));
  b.tau_ext[0] = 4.001;
  EXPECT_TRUE(det.flag(a, b));
  b.tau_ext[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(det.flag(a, b));  // a sensor fault is treated as a contact
}

TEST(DistanceDetector, DistanceAndFlagAllocateNothing) {
  std::mt19937 rng(4);
  const DistanceDetector det(ChannelSet::all(), variedScales(), 30.0);
  const Frame x = randomFrame(rng);
  const Frame y = randomFrame(rng);
  double sum = 0.0;
  test::AllocationScope scope;
  for (int i = 0; i < 1000; ++i) sum += det.distance(x, y) + (det.flag(x, y) ? 1.0 : 0.0);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_GT(sum, 0.0);
}

TEST(DistanceDetector, FitScalesArePopulationStdFlooredAt1e6) {
  ChannelSet set;
  set.position = true;
  set.orientation = true;
  set.tau.set(0);
  Recording r1, r2;
  r1.channels = r2.channels = ChannelSet::all();
  // px: {0, 1, 2} and {5}: mean 2, population variance (4 + 1 + 0 + 9) / 4.
  // The orientation alternates between q and −q: after sign alignment it is constant.
  // tau1 is constant: floored at 1e-6.
  const std::array<double, 4> q = {0.5, 0.5, 0.5, 0.5};
  for (double px : {0.0, 1.0, 2.0}) {
    Frame f;
    f.p[0] = px;
    const double sign = px == 1.0 ? -1.0 : 1.0;
    for (std::size_t i = 0; i < 4; ++i) f.o[i] = sign * q[i];
    f.tau_ext[0] = 3.0;
    r1.frames.push_back(f);
  }
  Frame last;
  last.p[0] = 5.0;
  for (std::size_t i = 0; i < 4; ++i) last.o[i] = -q[i];  // opposite sign to r1's first sample
  last.tau_ext[0] = 3.0;
  r2.frames.push_back(last);
  const std::vector<Recording> free_air = {r1, r2};
  const Scales s = DistanceDetector::fitScales(free_air, set);
  EXPECT_NEAR(s[0], std::sqrt(14.0 / 4.0), 1e-12);
  EXPECT_EQ(s[1], 1e-6);  // py constant 0
  for (std::size_t i = 3; i < 7; ++i) EXPECT_EQ(s[i], 1e-6) << kDistanceDimNames[i];
  EXPECT_EQ(s[7], 1e-6);                    // tau1 constant
  EXPECT_EQ(s[8], 1.0);                     // tau2 not in the set
  EXPECT_EQ(s[kDistanceDimCount - 1], 1.0);  // q7 not in the set
}

TEST(DistanceDetector, FitScalesOfSensorChannelsEqualTheTbmSigma) {
  const std::vector<Recording> free_air = {test::syntheticRecording(3.0, 500.0, 21), test::syntheticRecording(2.0, 500.0, 22)};
  const Scales s = DistanceDetector::fitScales(free_air, ChannelSet::all());
  const auto tbm = ThresholdDetector::fit(free_air);
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    EXPECT_NEAR(s[7 + c], tbm.stddev()[c], 1e-12 * tbm.stddev()[c]) << kSensorChannelNames[c];
  }
  for (std::size_t k = 0; k < kDistanceDimCount; ++k) EXPECT_GE(s[k], 1e-6) << kDistanceDimNames[k];
}

TEST(DistanceDetector, FitScalesRejectsBadInput) {
  EXPECT_THROW(DistanceDetector::fitScales(std::vector<Recording>{}, ChannelSet::all()), InvalidArgument);
  Recording empty;
  empty.channels = ChannelSet::all();
  EXPECT_THROW(DistanceDetector::fitScales(std::vector<Recording>{empty}, ChannelSet::all()), InvalidArgument);
  Recording no_q = test::syntheticRecording(0.1, 500.0, 1);
  no_q.channels.joint.reset();
  try {
    DistanceDetector::fitScales(std::vector<Recording>{no_q}, ChannelSet::all());
    FAIL() << "missing q accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("q1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(DistanceDetector::fitScales(std::vector<Recording>{no_q}, ChannelSet{}), InvalidArgument);
}

// Repeatability scales: 1.4826 times the median absolute deviation of execution − reference at
// the same trajectory time, over every frame of every pair (the two "contact" frames of 100 do
// not move it); p, o, q and absent dimensions keep the base scales. Checked against a sort.
TEST(DistanceDetector, FitRepeatabilityScalesAreTheMadOfTheDeviationFromTheReference) {
  ChannelSet set = ChannelSet::all();
  set.tau.reset(6);  // tau7 absent: keeps its base scale
  auto run = [&](const std::vector<double>& tau1, const std::vector<double>& fz) {
    Recording r;
    r.channels = ChannelSet::all();
    for (std::size_t i = 0; i < tau1.size(); ++i) {
      Frame f;
      f.t = 0.002 * static_cast<double>(i + 1);
      f.tau_ext[0] = tau1[i];
      f.w[2] = fz[i];
      f.q[1] = 0.1 * static_cast<double>(i);
      r.frames.push_back(f);
    }
    return r;
  };
  // Pair A: 5 frames against a 5-frame reference; pair B: 2 frames against a 1-frame reference
  // (its last frame is held). Deviations of tau1: A {-2, -1, 0, 1, 2}, B {100, 100}; of fz:
  // A {0.5, 0.5, 0.5, 0.5, 0.5}, B {0.5, 4.5}.
  const Recording a_exec = run({1, 3, 5, 7, 9}, {1, 1, 1, 1, 1});
  const Recording a_ref = run({3, 4, 5, 6, 7}, {0.5, 0.5, 0.5, 0.5, 0.5});
  const Recording b_exec = run({100, 100}, {0.5, 4.5});
  const Recording b_ref = run({0}, {0});
  const std::vector<DistanceDetector::RunPair> runs = {{&a_exec, &a_ref}, {&b_exec, &b_ref}};
  Scales base{};
  base.fill(0.25);
  const Scales s = DistanceDetector::fitRepeatabilityScales(runs, set, base);
  auto mad = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const double med = v[v.size() / 2];
    for (double& x : v) x = std::abs(x - med);
    std::sort(v.begin(), v.end());
    return 1.4826 * v[v.size() / 2];
  };
  EXPECT_NEAR(s[7], mad({-2, -1, 0, 1, 2, 100, 100}), 1e-12);  // tau1: median 1, MAD 2
  EXPECT_NEAR(s[7], 1.4826 * 2.0, 1e-12);
  EXPECT_EQ(s[8], 1e-6);   // tau2: the deviation is 0 everywhere, floored
  EXPECT_EQ(s[13], 0.25);  // tau7 absent: the base scale
  EXPECT_EQ(s[16], 1e-6);  // fz: six of seven deviations are 0.5, MAD 0
  for (std::size_t k : {0, 1, 2, 3, 6, 20, 21, 26}) EXPECT_EQ(s[k], 0.25) << kDistanceDimNames[k];  // p, o, q
}

TEST(DistanceDetector, FitRepeatabilityScalesRejectsBadInput) {
  const Scales base =
      DistanceDetector::fitScales(std::vector<Recording>{test::syntheticRecording(1.0, 500.0, 3)}, ChannelSet::all());
  EXPECT_THROW(DistanceDetector::fitRepeatabilityScales({}, ChannelSet::all(), base), InvalidArgument);
  const Recording r = test::syntheticRecording(0.2, 500.0, 4);
  const std::vector<DistanceDetector::RunPair> null_ref = {{&r, nullptr}};
  EXPECT_THROW(DistanceDetector::fitRepeatabilityScales(null_ref, ChannelSet::all(), base), InvalidArgument);
  Recording empty;
  empty.channels = ChannelSet::all();
  const std::vector<DistanceDetector::RunPair> no_frames = {{&empty, &r}};
  EXPECT_THROW(DistanceDetector::fitRepeatabilityScales(no_frames, ChannelSet::all(), base), InvalidArgument);
  Recording no_w = r;
  no_w.channels.wrench.reset();
  const std::vector<DistanceDetector::RunPair> missing = {{&r, &r}, {&r, &no_w}};
  try {
    DistanceDetector::fitRepeatabilityScales(missing, ChannelSet::all(), base);
    FAIL() << "missing wrench accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("pair 1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("fx"), std::string::npos) << e.what();
  }
}

TEST(DistanceDetector, RejectsInvalidParameters) {
  EXPECT_THROW(DistanceDetector(ChannelSet{}, onesScales(), 1.0), InvalidArgument);
  EXPECT_THROW(DistanceDetector(ChannelSet::all(), onesScales(), -1.0), InvalidArgument);
  EXPECT_THROW(DistanceDetector(ChannelSet::all(), onesScales(), std::numeric_limits<double>::quiet_NaN()), InvalidArgument);
  Scales bad = onesScales();
  bad[15] = 0.0;  // fy
  try {
    DistanceDetector(ChannelSet::all(), bad, 1.0);
    FAIL() << "scale 0 accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("fy"), std::string::npos) << e.what();
  }
  ChannelSet no_wrench = ChannelSet::all();
  no_wrench.wrench.reset();
  const DistanceDetector ok(no_wrench, bad, 0.0);
  EXPECT_EQ(ok.scales()[15], 1.0);
  EXPECT_EQ(ok.threshold(), 0.0);
}

TEST(DistanceDetector, DistancesHoldTheLastReferenceFrame) {
  const Recording exec = test::syntheticRecording(0.2, 500.0, 1);  // 100 frames
  Recording ref = test::syntheticRecording(0.2, 500.0, 2);
  ref.frames.resize(60);
  const DistanceDetector det(ChannelSet::all(), variedScales(), 1.0);
  const auto d = det.distances(exec, ref);
  ASSERT_EQ(d.size(), exec.frames.size());
  EXPECT_EQ(d[10], det.distance(exec.frames[10], ref.frames[10]));
  EXPECT_EQ(d[59], det.distance(exec.frames[59], ref.frames[59]));
  EXPECT_EQ(d[60], det.distance(exec.frames[60], ref.frames[59]));
  EXPECT_EQ(d[99], det.distance(exec.frames[99], ref.frames[59]));
  // A longer reference is simply cut.
  EXPECT_EQ(det.distances(ref, exec).size(), 60u);
  Recording no_frames = ref;
  no_frames.frames.clear();
  EXPECT_THROW(det.distances(exec, no_frames), InvalidArgument);
  EXPECT_TRUE(det.distances(no_frames, exec).empty());
  // The term series is aligned the same way: frame 99 against the held reference frame 59.
  const auto t = det.termSeries(exec, ref);
  ASSERT_EQ(t.size(), exec.frames.size());
  EXPECT_EQ(t[99], det.terms(exec.frames[99], ref.frames[59]));
  EXPECT_EQ(t[10], det.terms(exec.frames[10], ref.frames[10]));
  EXPECT_THROW(det.termSeries(exec, no_frames), InvalidArgument);
  EXPECT_TRUE(det.termSeries(no_frames, exec).empty());
}

TEST(DistanceDetector, DistancesRejectRecordingsMissingAChannel) {
  const DistanceDetector det(ChannelSet::all(), onesScales(), 1.0);
  const Recording full = test::syntheticRecording(0.1, 500.0, 1);
  Recording partial = full;
  partial.channels.orientation = false;
  partial.channels.tau.reset(6);
  for (const auto* which : {"execution", "reference"}) {
    try {
      if (std::string(which) == "execution") {
        det.distances(partial, full);
      } else {
        det.distances(full, partial);
      }
      FAIL() << which << " without qw and tau7 accepted";
    } catch (const InvalidArgument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(which), std::string::npos) << what;
      EXPECT_NE(what.find("qw"), std::string::npos) << what;
      EXPECT_NE(what.find("tau7"), std::string::npos) << what;
    }
  }
}

TEST(DistanceDetector, ThresholdIsTheMeanDistanceAtTheChangepoints) {
  const std::vector<std::vector<double>> d = {{0.0, 1.0, 2.0, 3.0, 4.0, 5.0}, {10.0, 20.0, 30.0}};
  const std::vector<std::vector<std::size_t>> cps = {{2, 5}, {1}};
  EXPECT_DOUBLE_EQ(DistanceDetector::thresholdFromChangepoints(d, cps), (2.0 + 5.0 + 20.0) / 3.0);
  const std::vector<std::vector<std::size_t>> none = {{}, {}};
  EXPECT_THROW(DistanceDetector::thresholdFromChangepoints(d, none), InvalidArgument);
  const std::vector<std::vector<std::size_t>> outside = {{2}, {3}};
  EXPECT_THROW(DistanceDetector::thresholdFromChangepoints(d, outside), InvalidArgument);
  const std::vector<std::vector<std::size_t>> one_list = {{2}};
  EXPECT_THROW(DistanceDetector::thresholdFromChangepoints(d, one_list), InvalidArgument);
}

TEST(DistanceDetector, EventsFromChangepointsPairConsecutiveChangepoints) {
  const std::vector<std::size_t> cps = {10, 20, 35, 60};
  EXPECT_EQ(DistanceDetector::eventsFromChangepoints(cps), (std::vector<ContactEvent>{{10, 20}, {35, 60}}));
  EXPECT_TRUE(DistanceDetector::eventsFromChangepoints(std::vector<std::size_t>{}).empty());
  EXPECT_THROW(DistanceDetector::eventsFromChangepoints(std::vector<std::size_t>{10, 20, 30}), InvalidArgument);
  EXPECT_THROW(DistanceDetector::eventsFromChangepoints(std::vector<std::size_t>{10, 10}), InvalidArgument);
  EXPECT_THROW(DistanceDetector::eventsFromChangepoints(std::vector<std::size_t>{30, 20}), InvalidArgument);
}

// Execution with two contacts against a free-air reference of the same task (same motion,
// other noise), as in the thesis pipeline: scales from free air, offline labelling by
// changepoints, online threshold from the changepoints, online detection.
class DistanceDetectorPipeline : public ::testing::Test {
 protected:
  static constexpr double kRate = 500.0;
  void SetUp() override {
    test::SyntheticContact a;
    a.start_s = 2.0;
    a.duration_s = 0.6;
    a.amplitude = 8.0;
    test::SyntheticContact b = a;
    b.start_s = 5.5;
    b.duration_s = 1.0;
    b.label = ContactClass::kCollision;
    execution_ = test::syntheticRecording(8.0, kRate, 31, {a, b});
    reference_ = test::syntheticRecording(8.0, kRate, 32);
    free_air_ = {test::syntheticRecording(8.0, kRate, 33), test::syntheticRecording(8.0, kRate, 34)};
  }
  // True events from the ground-truth `event` column.
  std::vector<ContactEvent> truth() const {
    std::vector<bool> in(execution_.events.size());
    for (std::size_t i = 0; i < in.size(); ++i) in[i] = execution_.events[i] != 0;
    return eventsFromFlags(in, 0);
  }
  Recording execution_, reference_;
  std::vector<Recording> free_air_;
};

TEST_F(DistanceDetectorPipeline, OfflineLabellingFindsTheContacts) {
  const Scales scales = DistanceDetector::fitScales(free_air_, ChannelSet::all());
  const DistanceDetector det(ChannelSet::all(), scales, 1.0);
  const auto d = det.distances(execution_, reference_);
  const auto events = DistanceDetector::eventsFromDistances(d, 2);
  const auto expected = truth();
  ASSERT_EQ(expected.size(), 2u);
  ASSERT_EQ(events.size(), 2u);
  for (std::size_t e = 0; e < 2; ++e) {
    // The bump rises over 0.1 s (50 samples); the changepoints fall inside the ramps.
    EXPECT_NEAR(static_cast<double>(events[e].begin), static_cast<double>(expected[e].begin), 50.0) << e;
    EXPECT_NEAR(static_cast<double>(events[e].end), static_cast<double>(expected[e].end), 50.0) << e;
  }
}

TEST_F(DistanceDetectorPipeline, OnlineThresholdDetectsTheContactsAndNotFreeAir) {
  const Scales scales = DistanceDetector::fitScales(free_air_, ChannelSet::all());
  const DistanceDetector unit(ChannelSet::all(), scales, 1.0);
  const auto d = unit.distances(execution_, reference_);
  const auto cps = findChangepoints(d, 4);
  const std::vector<std::vector<double>> ds = {d};
  const std::vector<std::vector<std::size_t>> cs = {cps.changepoints};
  const double threshold = DistanceDetector::thresholdFromChangepoints(ds, cs);
  double mean = 0.0;
  for (std::size_t c : cps.changepoints) mean += d[c];
  EXPECT_DOUBLE_EQ(threshold, mean / 4.0);

  const DistanceDetector det(ChannelSet::all(), scales, threshold);
  const auto events = det.detect(execution_, reference_, 25);
  const auto expected = truth();
  ASSERT_EQ(events.size(), 2u);
  for (std::size_t e = 0; e < 2; ++e) {
    EXPECT_GE(events[e].begin, expected[e].begin) << e;
    EXPECT_LE(events[e].end, expected[e].end) << e;
    EXPECT_GT(events[e].length(), expected[e].length() / 2) << e;
  }
  // A contact-free run of the same task raises nothing.
  EXPECT_TRUE(det.detect(test::syntheticRecording(8.0, kRate, 35), reference_, 25).empty());
}

TEST_F(DistanceDetectorPipeline, SameSeedReferenceIsZeroOutsideTheContacts) {
  // Same seed: identical motion and noise, so the distance is exactly 0 off contact.
  const Recording same = test::syntheticRecording(8.0, kRate, 31);
  const DistanceDetector det(ChannelSet::all(), DistanceDetector::fitScales(free_air_, ChannelSet::all()), 1.0);
  const auto d = det.distances(execution_, same);
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (execution_.events[i] == 0) {
      ASSERT_EQ(d[i], 0.0) << i;
    } else if (execution_.contact_force[i] > 0.0) {
      ASSERT_GT(d[i], 0.0) << i;
    }
  }
  // The changepoint search copes with the exact zeros (the ε floor) and finds the edges.
  const auto events = DistanceDetector::eventsFromDistances(d, 2);
  const auto expected = truth();
  ASSERT_EQ(events.size(), 2u);
  for (std::size_t e = 0; e < 2; ++e) {
    EXPECT_NEAR(static_cast<double>(events[e].begin), static_cast<double>(expected[e].begin), 3.0) << e;
    EXPECT_NEAR(static_cast<double>(events[e].end), static_cast<double>(expected[e].end), 3.0) << e;
  }
}

TEST(Deviation, FrameSubtractsTheReferencesSensorChannelsOnly) {
  std::mt19937 rng(7);
  const Frame x = randomFrame(rng), y = randomFrame(rng);
  const Frame d = deviationFrame(x, y);
  for (std::size_t j = 0; j < kJointCount; ++j) EXPECT_EQ(d.tau_ext[j], x.tau_ext[j] - y.tau_ext[j]);
  for (std::size_t k = 0; k < kWrenchDim; ++k) EXPECT_EQ(d.w[k], x.w[k] - y.w[k]);
  EXPECT_EQ(d.t, x.t);
  EXPECT_EQ(d.p, x.p);
  EXPECT_EQ(d.o, x.o);
  EXPECT_EQ(d.q, x.q);
  // Torque only: the wrench as measured.
  const Frame t = deviationFrame(x, y, DeviationOf::kTorque);
  EXPECT_EQ(t.tau_ext, d.tau_ext);
  EXPECT_EQ(t.w, x.w);
  // A frame's deviation from itself is zero in every sensor channel.
  const Frame z = deviationFrame(x, x);
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) EXPECT_EQ(sensorChannel(z, c), 0.0);
}

TEST(Deviation, RecordingIsAlignedAsTheDistanceAndHoldsTheReferencesLastFrame) {
  std::mt19937 rng(11);
  Recording x, y;
  for (int i = 0; i < 6; ++i) x.frames.push_back(randomFrame(rng));
  for (int i = 0; i < 4; ++i) y.frames.push_back(randomFrame(rng));
  x.labels.assign(6, ContactClass::kControlContact);
  x.events = {0, 1, 1, 1, 0, 0};
  x.contact_force = {0, 1, 2, 3, 0, 0};
  x.metadata = {{"kind", "control_contact"}};
  const Recording d = deviationRecording(x, y);
  ASSERT_EQ(d.frames.size(), 6U);
  for (std::size_t i = 0; i < 6; ++i) {
    const Frame& ref = y.frames[std::min<std::size_t>(i, 3)];  // held past the reference's end
    for (std::size_t j = 0; j < kJointCount; ++j)
      EXPECT_EQ(d.frames[i].tau_ext[j], x.frames[i].tau_ext[j] - ref.tau_ext[j]);
    for (std::size_t k = 0; k < kWrenchDim; ++k) EXPECT_EQ(d.frames[i].w[k], x.frames[i].w[k] - ref.w[k]);
    EXPECT_EQ(d.frames[i].q, x.frames[i].q);
  }
  EXPECT_EQ(d.labels, x.labels);
  EXPECT_EQ(d.events, x.events);
  EXPECT_EQ(d.contact_force, x.contact_force);
  EXPECT_EQ(d.metadata, x.metadata);
  const Recording t = deviationRecording(x, y, DeviationOf::kTorque);
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(t.frames[i].tau_ext, d.frames[i].tau_ext);
    EXPECT_EQ(t.frames[i].w, x.frames[i].w);
  }
  EXPECT_THROW(deviationRecording(x, Recording{}), InvalidArgument);
  EXPECT_TRUE(deviationRecording(Recording{}, Recording{}).frames.empty());
}

}  // namespace
}  // namespace cep
