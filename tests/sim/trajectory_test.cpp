#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/sim/trajectory.hpp"

namespace cep::sim {
namespace {

// Random waypoints: times with uneven gaps, joints within ±1 rad, a repeated pose (a pause).
std::vector<Waypoint> randomWaypoints(std::uint32_t seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> gap(0.3, 2.0);
  std::uniform_real_distribution<double> angle(-1.0, 1.0);
  std::vector<Waypoint> w(n);
  for (std::size_t i = 0; i < n; ++i) {
    w[i].t_s = i == 0 ? 0.0 : w[i - 1].t_s + gap(rng);
    for (double& q : w[i].q_rad) q = angle(rng);
  }
  if (n > 4) w[3].q_rad = w[2].q_rad;
  return w;
}

// Per joint non-decreasing (joints 1-4) or non-increasing (joints 5-7) waypoints with plateaus.
std::vector<Waypoint> monotoneWaypoints(std::uint32_t seed, std::size_t n) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> gap(0.2, 2.5);
  std::uniform_real_distribution<double> step(0.0, 0.5);
  std::vector<Waypoint> w(n);
  for (std::size_t i = 1; i < n; ++i) {
    w[i].t_s = w[i - 1].t_s + gap(rng);
    for (std::size_t j = 0; j < kJointCount; ++j) {
      const double d = (i % 4 == 2) ? 0.0 : step(rng) * (j % 3 == 0 ? 0.01 : 1.0);  // plateaus and tiny steps
      w[i].q_rad[j] = w[i - 1].q_rad[j] + (j < 4 ? d : -d);
    }
  }
  return w;
}

double maxAbs(const Joints& a) {
  double m = 0.0;
  for (double x : a) m = std::max(m, std::abs(x));
  return m;
}

TEST(TrajectoryPath, PassesExactlyThroughEveryWaypoint) {
  const auto w = randomWaypoints(1, 9);
  const Trajectory traj(w);
  for (const Waypoint& p : w) {
    const JointState st = traj.at(p.t_s);
    for (std::size_t j = 0; j < kJointCount; ++j) EXPECT_EQ(st.q[j], p.q_rad[j]) << "t=" << p.t_s << " joint " << j;
  }
  EXPECT_EQ(traj.duration(), w.back().t_s);
  EXPECT_EQ(traj.waypoints(), w);
}

TEST(TrajectoryPath, StartsAndEndsAtRest) {
  const auto w = randomWaypoints(2, 6);
  const Trajectory traj(w);
  const JointState a = traj.at(0.0);
  const JointState b = traj.at(traj.duration());
  EXPECT_EQ(maxAbs(a.qd) + maxAbs(a.qdd) + maxAbs(b.qd) + maxAbs(b.qdd), 0.0);
  // Approaching the ends, velocity vanishes like t^2 and acceleration like t (a rest-to-rest start).
  const double eps = 1e-4;
  const double end = traj.duration();
  EXPECT_LT(maxAbs(traj.at(eps).qd), 1e-3);
  EXPECT_LT(maxAbs(traj.at(eps).qd), maxAbs(traj.at(10 * eps).qd) / 50);   // ~ t^2: 1/100
  EXPECT_LT(maxAbs(traj.at(eps).qdd), maxAbs(traj.at(10 * eps).qdd) / 5);  // ~ t: 1/10
  EXPECT_LT(maxAbs(traj.at(end - eps).qd), maxAbs(traj.at(end - 10 * eps).qd) / 50);
  EXPECT_LT(maxAbs(traj.at(end - eps).qdd), maxAbs(traj.at(end - 10 * eps).qdd) / 5);
}

TEST(TrajectoryPath, HoldsFirstBeforeAndLastAfter) {
  const auto w = randomWaypoints(3, 4);
  const Trajectory traj(w);
  for (double t : {traj.duration() + 1e-9, traj.duration() + 5.0, 1e9}) {
    const JointState st = traj.at(t);
    EXPECT_EQ(st.q, w.back().q_rad);
    EXPECT_EQ(st.qd, Joints{});
    EXPECT_EQ(st.qdd, Joints{});
  }
  for (double t : {-1.0, -1e-12, std::numeric_limits<double>::quiet_NaN()}) {
    const JointState st = traj.at(t);
    EXPECT_EQ(st.q, w.front().q_rad);
    EXPECT_EQ(st.qd, Joints{});
  }
}

TEST(TrajectoryPath, IsC2ContinuousAtEveryKnot) {
  for (std::uint32_t seed = 10; seed < 15; ++seed) {
    const auto w = randomWaypoints(seed, 8);
    const Trajectory traj(w);
    const double eps = 1e-9;
    for (std::size_t k = 1; k + 1 < w.size(); ++k) {
      const JointState l = traj.at(w[k].t_s - eps);
      const JointState r = traj.at(w[k].t_s + eps);
      for (std::size_t j = 0; j < kJointCount; ++j) {
        // Differences of order eps × the next derivative (bounded): a jump would be O(1).
        EXPECT_NEAR(l.q[j], r.q[j], 1e-7);
        EXPECT_NEAR(l.qd[j], r.qd[j], 1e-6);
        EXPECT_NEAR(l.qdd[j], r.qdd[j], 1e-4) << "seed " << seed << " knot " << k << " joint " << j;
      }
    }
  }
}

TEST(TrajectoryPath, DerivativesMatchFiniteDifferences) {
  const auto w = randomWaypoints(20, 7);
  const Trajectory traj(w);
  const double h = 1e-5;
  for (double t = 0.01; t < traj.duration(); t += 0.0731) {
    const JointState a = traj.at(t - h);
    const JointState b = traj.at(t + h);
    const JointState c = traj.at(t);
    for (std::size_t j = 0; j < kJointCount; ++j) {
      EXPECT_NEAR((b.q[j] - a.q[j]) / (2 * h), c.qd[j], 1e-6 * (1.0 + std::abs(c.qd[j]))) << "t=" << t;
      EXPECT_NEAR((b.qd[j] - a.qd[j]) / (2 * h), c.qdd[j], 1e-5 * (1.0 + std::abs(c.qdd[j]))) << "t=" << t;
    }
  }
}

TEST(TrajectoryPath, MonotoneDataNeverOvershoots) {
  for (std::uint32_t seed = 30; seed < 40; ++seed) {
    const auto w = monotoneWaypoints(seed, 10);
    const Trajectory traj(w);
    JointState prev = traj.at(0.0);
    for (std::size_t k = 0; k + 1 < w.size(); ++k) {
      for (int n = 1; n <= 400; ++n) {
        const double t = w[k].t_s + (w[k + 1].t_s - w[k].t_s) * n / 400.0;
        const JointState st = traj.at(t);
        for (std::size_t j = 0; j < kJointCount; ++j) {
          const double lo = std::min(w[k].q_rad[j], w[k + 1].q_rad[j]);
          const double hi = std::max(w[k].q_rad[j], w[k + 1].q_rad[j]);
          ASSERT_GE(st.q[j], lo - 1e-12) << "seed " << seed << " segment " << k << " joint " << j;
          ASSERT_LE(st.q[j], hi + 1e-12) << "seed " << seed << " segment " << k << " joint " << j;
          if (j < 4)
            ASSERT_GE(st.q[j], prev.q[j] - 1e-12);  // non-decreasing joints stay so
          else
            ASSERT_LE(st.q[j], prev.q[j] + 1e-12);
        }
        prev = st;
      }
    }
  }
}

TEST(TrajectoryPath, AnyDataStaysWithinEachSegmentsWaypoints) {
  // Velocity is zero at local extrema, so even non-monotone data never leaves the segment's range.
  const auto w = randomWaypoints(50, 12);
  const Trajectory traj(w);
  for (std::size_t k = 0; k + 1 < w.size(); ++k) {
    for (int n = 0; n <= 200; ++n) {
      const JointState st = traj.at(w[k].t_s + (w[k + 1].t_s - w[k].t_s) * n / 200.0);
      for (std::size_t j = 0; j < kJointCount; ++j) {
        EXPECT_GE(st.q[j], std::min(w[k].q_rad[j], w[k + 1].q_rad[j]) - 1e-12);
        EXPECT_LE(st.q[j], std::max(w[k].q_rad[j], w[k + 1].q_rad[j]) + 1e-12);
      }
    }
  }
}

TEST(TrajectoryPath, TwoWaypointsGiveTheMinimumJerkProfile) {
  Joints q1{};
  for (std::size_t j = 0; j < kJointCount; ++j) q1[j] = 0.1 * static_cast<double>(j) - 0.3;
  const double T = 2.5;
  const Trajectory traj({{0.0, Joints{}}, {T, q1}});
  for (double t = 0.0; t <= T; t += 0.1) {
    const double s = t / T;
    const JointState st = traj.at(t);
    for (std::size_t j = 0; j < kJointCount; ++j) {
      // Flash & Hogan: q = q1 (10 s^3 - 15 s^4 + 6 s^5), peak speed 1.875 q1 / T at s = 1/2.
      EXPECT_NEAR(st.q[j], q1[j] * (10 * std::pow(s, 3) - 15 * std::pow(s, 4) + 6 * std::pow(s, 5)), 1e-14);
      EXPECT_NEAR(st.qd[j], q1[j] / T * (30 * s * s - 60 * s * s * s + 30 * std::pow(s, 4)), 1e-13);
    }
  }
  EXPECT_NEAR(traj.at(T / 2).qd[0], 1.875 * q1[0] / T, 1e-14);
}

TEST(TrajectoryPath, MovesAtConstantSpeedThroughCollinearWaypoints) {
  std::vector<Waypoint> w;
  for (int i = 0; i < 5; ++i) {
    Joints q{};
    q.fill(0.2 * i);
    w.push_back({1.0 * i, q});
  }
  const Trajectory traj(w);
  for (double t = 1.0; t <= 3.0; t += 0.05) {
    const JointState st = traj.at(t);
    EXPECT_NEAR(st.qd[2], 0.2, 1e-12) << t;
    EXPECT_NEAR(st.qdd[2], 0.0, 1e-10) << t;
  }
}

TEST(TrajectoryPath, RepeatedWaypointIsAnExactPause) {
  Joints a{};
  Joints b{};
  b.fill(0.5);
  const Trajectory traj({{0.0, a}, {1.0, b}, {2.5, b}, {3.0, a}});
  for (double t = 1.0; t <= 2.5; t += 0.01) {
    const JointState st = traj.at(t);
    EXPECT_EQ(st.q, b) << t;
    EXPECT_EQ(st.qd, Joints{}) << t;
  }
}

TEST(TrajectoryPath, RejectsBadWaypoints) {
  EXPECT_THROW(Trajectory({}), InvalidArgument);
  EXPECT_THROW(Trajectory({{0.0, Joints{}}}), InvalidArgument);
  EXPECT_THROW(Trajectory({{0.0, Joints{}}, {0.0, Joints{}}}), InvalidArgument);
  EXPECT_THROW(Trajectory({{1.0, Joints{}}, {0.5, Joints{}}}), InvalidArgument);
  Joints bad{};
  bad[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Trajectory({{0.0, Joints{}}, {1.0, bad}}), InvalidArgument);
  EXPECT_THROW(Trajectory({{0.0, Joints{}}, {std::numeric_limits<double>::infinity(), Joints{}}}), InvalidArgument);
}

// ---------------------------------------------------------------------------------------
// Force profiles

Interaction push(double start, double rise, double duration, double peak) {
  Interaction i;
  i.type = InteractionType::kPush;
  i.start_s = start;
  i.rise_s = rise;
  i.duration_s = duration;
  i.peak_n = peak;
  i.direction = {0.0, 3.0, 4.0};
  return i;
}

TEST(ForceProfile, IsZeroOutsideTheInteraction) {
  const Interaction i = push(2.0, 0.3, 1.5, 20.0);
  for (double t : {-1.0, 0.0, 1.999999, 2.0, 3.5, 3.5000001, 100.0}) EXPECT_EQ(forceMagnitude(i, t), 0.0) << t;
  EXPECT_EQ(interactionForce(i, 1.0), (Vec3{0.0, 0.0, 0.0}));
  EXPECT_GT(forceMagnitude(i, 2.001), 0.0);
  EXPECT_GT(forceMagnitude(i, 3.499), 0.0);
}

TEST(ForceProfile, RisesAsRaisedCosineToAFlatPeak) {
  const Interaction i = push(1.0, 0.4, 2.0, 25.0);
  EXPECT_NEAR(forceMagnitude(i, 1.2), 12.5, 1e-12);  // half-way up
  EXPECT_NEAR(forceMagnitude(i, 1.1), 25.0 * 0.5 * (1 - std::cos(std::numbers::pi * 0.25)), 1e-12);
  for (double t = 1.4; t <= 2.6; t += 0.05) EXPECT_DOUBLE_EQ(forceMagnitude(i, t), 25.0) << t;
  EXPECT_NEAR(forceMagnitude(i, 2.8), 12.5, 1e-12);  // half-way down
  double max = 0.0;
  for (double t = 0.0; t < 4.0; t += 1e-3) max = std::max(max, forceMagnitude(i, t));
  EXPECT_DOUBLE_EQ(max, 25.0);
}

TEST(ForceProfile, IsSmoothWithBoundedSlope) {
  const Interaction i = push(1.0, 0.25, 1.0, 30.0);
  const double h = 1e-5;
  const double max_slope = 30.0 * std::numbers::pi / (2 * 0.25);  // of the raised cosine
  double prev_slope = 0.0;
  for (double t = 0.9; t < 2.1; t += h) {
    const double slope = (forceMagnitude(i, t + h) - forceMagnitude(i, t)) / h;
    EXPECT_LE(std::abs(slope), max_slope * (1 + 1e-6)) << t;
    EXPECT_LT(std::abs(slope - prev_slope), 0.02 * max_slope) << t;  // no kink: the slope is continuous
    prev_slope = slope;
  }
}

TEST(ForceProfile, TapIsAHannWindowWithoutFlatPart) {
  Interaction i = push(0.5, 0.3, 0.1, 10.0);  // rise_s is ignored by a tap
  i.type = InteractionType::kTap;
  EXPECT_NEAR(forceMagnitude(i, 0.55), 10.0, 1e-12);  // the peak is only reached at the middle
  EXPECT_NEAR(forceMagnitude(i, 0.525), 5.0, 1e-12);
  EXPECT_NEAR(forceMagnitude(i, 0.575), 5.0, 1e-12);
  EXPECT_LT(forceMagnitude(i, 0.54), 10.0);
  EXPECT_EQ(forceMagnitude(i, 0.6), 0.0);
}

TEST(ForceProfile, RiseLongerThanHalfTheDurationIsClamped) {
  const Interaction i = push(0.0, 5.0, 1.0, 8.0);
  EXPECT_NEAR(forceMagnitude(i, 0.5), 8.0, 1e-12);
  EXPECT_NEAR(forceMagnitude(i, 0.25), 4.0, 1e-12);
}

TEST(ForceProfile, PushFollowsAndPullOpposesTheNormalisedDirection) {
  Interaction i = push(0.0, 0.2, 1.0, 10.0);
  const Vec3 f = interactionForce(i, 0.5);
  EXPECT_NEAR(f[0], 0.0, 1e-12);
  EXPECT_NEAR(f[1], 6.0, 1e-12);
  EXPECT_NEAR(f[2], 8.0, 1e-12);
  i.type = InteractionType::kPull;
  const Vec3 g = interactionForce(i, 0.5);
  EXPECT_NEAR(g[1], -6.0, 1e-12);
  EXPECT_NEAR(g[2], -8.0, 1e-12);
  i.direction = {0.0, 0.0, 0.0};
  EXPECT_EQ(interactionForce(i, 0.5), (Vec3{0.0, 0.0, 0.0}));
}

TEST(ForceProfile, GuideTurnsAboutWorldZKeepingMagnitude) {
  Interaction i = push(1.0, 0.3, 2.0, 15.0);
  i.type = InteractionType::kGuide;
  i.direction = {1.0, 0.0, 1.0};
  i.turn_rad = std::numbers::pi / 4;
  double prev_angle = -1.0;
  for (double t = 1.001; t < 3.0; t += 0.01) {
    const Vec3 f = interactionForce(i, t);
    const double m = forceMagnitude(i, t);
    EXPECT_NEAR(std::hypot(f[0], f[1], f[2]), m, 1e-12) << t;
    EXPECT_NEAR(f[2], m / std::sqrt(2.0), 1e-12) << t;  // the z part is untouched
    const double angle = std::atan2(f[1], f[0]);
    EXPECT_GE(angle, prev_angle - 1e-12);  // turns one way, never back
    EXPECT_LE(angle, std::numbers::pi / 4 + 1e-12);
    prev_angle = angle;
  }
  const Vec3 mid = interactionForce(i, 2.0);  // smoothstep(1/2) = 1/2: half the turn
  EXPECT_NEAR(std::atan2(mid[1], mid[0]), std::numbers::pi / 8, 1e-12);
  EXPECT_GT(prev_angle, 0.99 * std::numbers::pi / 4);
  const Vec3 early = interactionForce(i, 1.01);
  EXPECT_NEAR(std::atan2(early[1], early[0]), 0.0, 1e-4);
}

}  // namespace
}  // namespace cep::sim
