#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/recording.hpp"

namespace cep {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Message of the InvalidArgument thrown by `fn`, or "" when nothing (or something else) is thrown.
template <typename Fn>
std::string invalidArgumentMessage(Fn&& fn) {
  try {
    fn();
  } catch (const InvalidArgument& e) {
    return e.what();
  } catch (...) {
    return "<other exception>";
  }
  return "";
}

ChannelSet randomChannelSet(std::mt19937& rng) {
  std::bernoulli_distribution coin(0.5);
  ChannelSet s;
  s.position = coin(rng);
  s.orientation = coin(rng);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    s.tau[j] = coin(rng);
    s.joint[j] = coin(rng);
  }
  for (std::size_t d = 0; d < kWrenchDim; ++d) s.wrench[d] = coin(rng);
  return s;
}

Recording withTimes(const std::vector<double>& times) {
  Recording r;
  r.channels = ChannelSet::all();
  for (double t : times) {
    Frame f;
    f.t = t;
    r.frames.push_back(f);
  }
  return r;
}

TEST(ChannelSet, AllListsThe27ColumnsInCanonicalOrder) {
  const std::vector<std::string> expected = {"px",   "py",   "pz",   "qw",   "qx",   "qy",   "qz",
                                             "tau1", "tau2", "tau3", "tau4", "tau5", "tau6", "tau7",
                                             "fx",   "fy",   "fz",   "mx",   "my",   "mz",   "q1",
                                             "q2",   "q3",   "q4",   "q5",   "q6",   "q7"};
  EXPECT_EQ(ChannelSet::all().columnNames(), expected);
  EXPECT_EQ(ChannelSet::all().sensorCount(), kSensorChannelCount);
}

TEST(ChannelSet, DefaultHasNoChannels) {
  const ChannelSet none;
  EXPECT_TRUE(none.columnNames().empty());
  EXPECT_EQ(none.sensorCount(), 0u);
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) EXPECT_FALSE(none.hasSensor(c));
}

TEST(ChannelSet, SubsetColumnNamesKeepCanonicalOrder) {
  ChannelSet s;
  s.joint[6] = true;
  s.wrench[2] = true;
  s.tau[2] = true;
  s.orientation = true;
  const std::vector<std::string> expected = {"qw", "qx", "qy", "qz", "tau3", "fz", "q7"};
  EXPECT_EQ(s.columnNames(), expected);
  EXPECT_EQ(s.sensorCount(), 2u);
  EXPECT_TRUE(s.hasSensor(2));   // tau3
  EXPECT_TRUE(s.hasSensor(9));   // fz = 7 + 2
  EXPECT_FALSE(s.hasSensor(7));  // fx
}

TEST(ChannelSet, MissingNamesNeededChannelsThatAreAbsent) {
  ChannelSet no_wrist;  // a robot without a wrist sensor and without a Cartesian pose
  no_wrist.tau.set();
  no_wrist.joint.set();
  EXPECT_EQ(no_wrist.missing(ChannelSet::all()), "px,py,pz,qw,qx,qy,qz,fx,fy,fz,mx,my,mz");
  EXPECT_EQ(ChannelSet::all().missing(no_wrist), "");

  ChannelSet six_joints = ChannelSet::all();
  six_joints.tau[6] = false;
  six_joints.joint[6] = false;
  EXPECT_EQ(six_joints.missing(ChannelSet::all()), "tau7,q7");
  // Channels absent here but not needed are not reported.
  ChannelSet needs_tau7;
  needs_tau7.tau[6] = true;
  EXPECT_EQ(no_wrist.missing(needs_tau7), "");
  EXPECT_EQ(six_joints.missing(needs_tau7), "tau7");
}

TEST(ChannelSet, CoversIsTheSubsetRelation) {
  ChannelSet six_joints = ChannelSet::all();
  six_joints.tau[6] = false;
  EXPECT_TRUE(ChannelSet::all().covers(six_joints));
  EXPECT_FALSE(six_joints.covers(ChannelSet::all()));
  EXPECT_TRUE(ChannelSet{}.covers(ChannelSet{}));
  EXPECT_TRUE(six_joints.covers(ChannelSet{}));
  ChannelSet only_position;
  only_position.position = true;
  EXPECT_FALSE(ChannelSet{}.covers(only_position));

  // Independent check on random sets: covers(n) holds exactly when every needed column name is present,
  // and agrees with missing(n) being empty.
  std::mt19937 rng(7);
  for (int trial = 0; trial < 500; ++trial) {
    const ChannelSet have = randomChannelSet(rng);
    const ChannelSet need = randomChannelSet(rng);
    const auto have_names = have.columnNames();
    const auto need_names = need.columnNames();
    const bool subset = std::all_of(need_names.begin(), need_names.end(), [&](const std::string& n) {
      return std::find(have_names.begin(), have_names.end(), n) != have_names.end();
    });
    EXPECT_EQ(have.covers(need), subset);
    EXPECT_EQ(have.covers(need), have.missing(need).empty());
  }
}

TEST(ChannelSet, CommonIsTheIntersection) {
  ChannelSet a = ChannelSet::all();
  a.orientation = false;
  a.tau.reset(6);
  a.wrench.reset();
  ChannelSet b;
  b.position = b.orientation = true;
  b.tau.set(0).set(6);
  b.wrench.set(2);
  b.joint.set(3);
  const ChannelSet c = a.common(b);
  EXPECT_TRUE(c.position);
  EXPECT_FALSE(c.orientation);
  EXPECT_EQ(c.tau.to_ulong(), 0b0000001u);
  EXPECT_TRUE(c.wrench.none());
  EXPECT_EQ(c.joint.to_ulong(), 0b0001000u);
  EXPECT_EQ(b.common(a), c);
  EXPECT_TRUE(a.covers(c));
  EXPECT_TRUE(b.covers(c));
  EXPECT_EQ(ChannelSet::all().common(b), b);
}

TEST(ValidateFrame, AcceptsFiniteFrameWithUnitQuaternion) {
  Frame f;
  f.t = 1.5;
  f.o = {std::cos(0.3), 0.0, std::sin(0.3), 0.0};
  f.tau_ext[3] = -12.0;
  EXPECT_NO_THROW(validateFrame(f, ChannelSet::all()));
}

TEST(ValidateFrame, NamesFieldColumnAndTimeOfNaN) {
  Frame f;
  f.t = 0.5;
  f.p[1] = kNaN;
  const std::string msg = invalidArgumentMessage([&] { validateFrame(f, ChannelSet::all()); });
  EXPECT_NE(msg.find("p[1] (py)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("NaN"), std::string::npos) << msg;
  EXPECT_NE(msg.find("t=0.5"), std::string::npos) << msg;
  EXPECT_EQ(msg.rfind("cep: ", 0), 0u) << msg;
}

TEST(ValidateFrame, NamesInfiniteWrenchAndJointValues) {
  Frame f;
  f.w[2] = -kInf;
  std::string msg = invalidArgumentMessage([&] { validateFrame(f, ChannelSet::all()); });
  EXPECT_NE(msg.find("w[2] (fz)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("infinite"), std::string::npos) << msg;

  Frame g;
  g.q[6] = kNaN;
  msg = invalidArgumentMessage([&] { validateFrame(g, ChannelSet::all()); });
  EXPECT_NE(msg.find("q[6] (q7)"), std::string::npos) << msg;

  Frame h;
  h.tau_ext[0] = kInf;
  msg = invalidArgumentMessage([&] { validateFrame(h, ChannelSet::all()); });
  EXPECT_NE(msg.find("tau_ext[0] (tau1)"), std::string::npos) << msg;
}

TEST(ValidateFrame, IgnoresAbsentChannels) {
  Frame f;
  f.w = {kNaN, kNaN, kNaN, kNaN, kNaN, kNaN};
  f.o = {2.0, 0.0, 0.0, 0.0};  // not unit, but orientation is absent
  f.p[0] = kInf;
  ChannelSet tau_only;
  tau_only.tau.set();
  EXPECT_NO_THROW(validateFrame(f, tau_only));
  f.tau_ext[6] = kNaN;
  tau_only.tau[6] = false;
  EXPECT_NO_THROW(validateFrame(f, tau_only));
  tau_only.tau[6] = true;
  EXPECT_THROW(validateFrame(f, tau_only), InvalidArgument);
}

TEST(ValidateFrame, RejectsNonFiniteTimeEvenWithoutChannels) {
  Frame f;
  f.t = kNaN;
  const std::string msg = invalidArgumentMessage([&] { validateFrame(f, ChannelSet{}); });
  EXPECT_NE(msg.find("time t is not finite"), std::string::npos) << msg;
}

TEST(ValidateFrame, RejectsQuaternionOffUnitNormBeyondTolerance) {
  Frame f;
  f.o = {1.01, 0.0, 0.0, 0.0};
  const std::string msg = invalidArgumentMessage([&] { validateFrame(f, ChannelSet::all()); });
  EXPECT_NE(msg.find("norm 1.01"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unit quaternion"), std::string::npos) << msg;

  f.o = {0.0, 0.0, 0.0, 0.9989};  // |1 - norm| = 1.1e-3
  EXPECT_THROW(validateFrame(f, ChannelSet::all()), InvalidArgument);
  f.o = {0.0, 0.0, 0.0, 0.9991};  // 0.9e-3: inside the tolerance
  EXPECT_NO_THROW(validateFrame(f, ChannelSet::all()));
  f.o = {0.5, 0.5, 0.5, 0.5004};
  EXPECT_NO_THROW(validateFrame(f, ChannelSet::all()));
  f.o = {kNaN, 0.0, 0.0, 1.0};
  EXPECT_NE(invalidArgumentMessage([&] { validateFrame(f, ChannelSet::all()); }).find("o[0] (qw)"),
            std::string::npos);
}

TEST(Recording, MetaReturnsValueOrNullopt) {
  Recording r;
  EXPECT_FALSE(r.meta("robot").has_value());
  r.metadata = {{"robot", "lwr"}, {"task", "painting"}};
  EXPECT_EQ(r.meta("task"), std::optional<std::string>("painting"));
  EXPECT_FALSE(r.meta("Task").has_value());  // keys are case-sensitive
}

TEST(Recording, SetMetaReplacesInPlaceOrAppends) {
  Recording r;
  r.setMeta("robot", "lwr");
  r.setMeta("task", "pressing");
  r.setMeta("robot", "iiwa");
  r.setMeta("seed", "3");
  const std::vector<std::pair<std::string, std::string>> expected = {
      {"robot", "iiwa"}, {"task", "pressing"}, {"seed", "3"}};
  EXPECT_EQ(r.metadata, expected);
}

TEST(Recording, SampleRateFromMetadataWinsOverTimeSteps) {
  Recording r = withTimes({0.0, 0.002, 0.004});
  r.setMeta("sample_rate_hz", "250");
  EXPECT_DOUBLE_EQ(r.sampleRateHz(), 250.0);
  Recording single = withTimes({0.0});
  single.setMeta("sample_rate_hz", "1e3");
  EXPECT_DOUBLE_EQ(single.sampleRateHz(), 1000.0);  // metadata needs no frames
}

TEST(Recording, SampleRateRejectsMalformedMetadata) {
  for (const char* bad : {"fast", "0", "-500", "500Hz", "", "nan", "inf"}) {
    Recording r = withTimes({0.0, 0.002});
    r.setMeta("sample_rate_hz", bad);
    const std::string msg = invalidArgumentMessage([&] { (void)r.sampleRateHz(); });
    EXPECT_NE(msg.find("sample_rate_hz '" + std::string(bad) + "'"), std::string::npos) << bad << ": " << msg;
    EXPECT_NE(msg.find("not a positive number"), std::string::npos) << msg;
  }
}

TEST(Recording, SampleRateFromMedianTimeStep) {
  // Odd number of steps, one dropped-sample gap: the median ignores the outlier.
  EXPECT_NEAR(withTimes({0.0, 0.002, 0.004, 0.1, 0.102, 0.104}).sampleRateHz(), 500.0, 1e-9);
  // Even number of steps 0.1, 0.2, 0.3, 0.4: median is the mean of the middle two, 0.25 s.
  EXPECT_NEAR(withTimes({0.0, 0.1, 0.3, 0.6, 1.0}).sampleRateHz(), 4.0, 1e-12);
  // Two frames: one step.
  EXPECT_NEAR(withTimes({1.0, 1.5}).sampleRateHz(), 2.0, 1e-12);

  // Cross-check against a sorted-copy median on jittered times.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> step(0.001, 0.003);
  for (std::size_t n : {50u, 51u}) {
    std::vector<double> times{0.0};
    for (std::size_t i = 1; i < n; ++i) times.push_back(times.back() + step(rng));
    std::vector<double> dt;
    for (std::size_t i = 1; i < n; ++i) dt.push_back(times[i] - times[i - 1]);
    std::sort(dt.begin(), dt.end());
    const double median = dt.size() % 2 ? dt[dt.size() / 2] : 0.5 * (dt[dt.size() / 2 - 1] + dt[dt.size() / 2]);
    EXPECT_NEAR(withTimes(times).sampleRateHz(), 1.0 / median, 1e-9) << n;
  }
}

TEST(Recording, SampleRateNeedsTwoFramesWithoutMetadata) {
  const std::string msg = invalidArgumentMessage([] { (void)withTimes({0.0}).sampleRateHz(); });
  EXPECT_NE(msg.find("1 frame(s)"), std::string::npos) << msg;
  EXPECT_THROW((void)withTimes({}).sampleRateHz(), InvalidArgument);
}

TEST(Recording, SampleRateRejectsNonPositiveMedianStep) {
  const std::string msg = invalidArgumentMessage([] { (void)withTimes({0.0, 0.0, 0.0, 1.0}).sampleRateHz(); });
  EXPECT_NE(msg.find("median time step is not positive"), std::string::npos) << msg;
}

TEST(Recording, EqualityComparesGroundTruthToo) {
  Recording a = withTimes({0.0, 0.002});
  a.labels = {ContactClass::kNone, std::nullopt};
  Recording b = a;
  EXPECT_EQ(a, b);
  b.labels[1] = ContactClass::kCollision;
  EXPECT_NE(a, b);
  b = a;
  b.frames[1].tau_ext[4] = 1e-12;
  EXPECT_NE(a, b);
}

}  // namespace
}  // namespace cep
