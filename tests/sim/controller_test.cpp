#include "cep/sim/controller.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "cep/core/error.hpp"
#include "cep/sim/mjcf_builder.hpp"

namespace cep::sim {
namespace {

TEST(ControllerImpedance, TorqueIsSpringDamperPlusFeedforwardSaturatedAtLimits) {
  const Joints k{1000, 1000, 800, 800, 300, 200, 100};
  const Joints d{50, 40, 30, 20, 10, 5, 2};
  const Joints qd_des{0.1, -0.05, 0, 0, 0.2, 0, 0};
  const Joints q_des{0.01, -0.02, 0.03, 0, 0.5, 0, -0.1};
  const Joints q{0, 0, 0, 0, 0, 0, 0};
  const Joints qd{0, 0.05, 0, 0, 0, 0, 0};
  const Joints ff{1, 2, 3, 4, 5, 6, 7};
  const Joints tau = impedanceTorque(k, d, q_des, qd_des, q, qd, ff, kTorqueLimitNm);
  EXPECT_DOUBLE_EQ(tau[0], 1000 * 0.01 + 50 * 0.1 + 1);
  EXPECT_DOUBLE_EQ(tau[1], 1000 * -0.02 + 40 * -0.1 + 2);
  EXPECT_DOUBLE_EQ(tau[2], 800 * 0.03 + 3);
  EXPECT_DOUBLE_EQ(tau[4], 100.0);  // 300 * 0.5 + 10 * 0.2 + 5 = 157 saturates at 100
  EXPECT_DOUBLE_EQ(tau[6], 100 * -0.1 + 7);
}

TEST(ControllerImpedance, DampingGivesTheRequestedDampingRatio) {
  const Joints k{1000, 1000, 800, 800, 300, 200, 100};
  const Joints m{2.5, 2.0, 0.4, 0.8, 0.1, 0.05, 0.02};
  const Joints d = impedanceDamping(k, 0.7, m);
  for (std::size_t i = 0; i < kJointCount; ++i) {
    // Critical damping of the joint's mass-spring: zeta = d / (2 sqrt(k m)).
    EXPECT_NEAR(d[i] / (2.0 * std::sqrt(k[i] * m[i])), 0.7, 1e-12);
  }
}

JointTarget sampleAt(double t) {
  JointTarget j;
  for (std::size_t i = 0; i < kJointCount; ++i) {
    j.q[i] = 0.1 * static_cast<double>(i) + 0.2 * t;
    j.qd[i] = 0.2;
  }
  return j;
}

TEST(ControllerReactionGovernor, StopFreezesTrajectoryTimeAndHoldsMeasuredPosition) {
  ReactionGovernor g;
  const double dt = 0.001;
  for (int k = 0; k < 100; ++k) g.step(sampleAt(g.trajectoryTime()), {}, {}, dt);
  EXPECT_NEAR(g.trajectoryTime(), 0.1, 1e-12);
  const Joints measured{0.3, 0.2, 0.1, 0, 0, 0, 0};
  ReactionCommand stop;
  stop.reaction = Reaction::kStop;
  g.apply(stop, measured);
  EXPECT_EQ(g.mode(), MotionMode::kHolding);
  EXPECT_TRUE(g.braking());
  // Braking: the target follows the measured position (damping only) while the arm moves.
  Joints q = measured;
  Joints qd{0.0, 0.3, 0, 0, 0, 0, 0};
  JointTarget t = g.step(sampleAt(g.trajectoryTime()), q, qd, dt);
  EXPECT_EQ(t.q, q);
  EXPECT_TRUE(g.braking());
  q[1] += 0.01;
  qd[1] = 0.02;  // slower than kBrakeReleaseRadS: latches here
  t = g.step(sampleAt(g.trajectoryTime()), q, qd, dt);
  EXPECT_FALSE(g.braking());
  const Joints latched = q;
  for (int k = 0; k < 50; ++k) {
    t = g.step(sampleAt(g.trajectoryTime()), measured, Joints{}, dt);
    EXPECT_EQ(t.q, latched);
    EXPECT_EQ(t.qd, Joints{});
  }
  EXPECT_NEAR(g.trajectoryTime(), 0.1, 1e-12);
}

TEST(ControllerReactionGovernor, RetractMovesTargetAlongDirectionAtSpeedThenStopHoldsThere) {
  ReactionGovernor g;
  const Joints measured{};
  ReactionCommand r;
  r.reaction = Reaction::kRetract;
  r.retract_direction = {0, 2, 0, 0, 0, 0, 0};  // normalised by the governor
  r.retract_speed_rad_s = 0.1;
  g.apply(r, measured);
  EXPECT_EQ(g.mode(), MotionMode::kRetracting);
  JointTarget t;
  for (int k = 0; k < 200; ++k) t = g.step({}, {}, {}, 0.001);
  EXPECT_NEAR(t.qd[1], 0.1, 1e-12);
  EXPECT_NEAR(t.q[1], 0.1 * 0.199, 1e-9);
  ReactionCommand stop;
  stop.reaction = Reaction::kStop;
  g.apply(stop, Joints{9, 9, 9, 9, 9, 9, 9});  // already stopped: keeps the retracted target
  t = g.step({}, {}, {}, 0.001);
  EXPECT_NEAR(t.q[1], 0.02, 1e-9);
  EXPECT_EQ(t.qd, Joints{});
  EXPECT_DOUBLE_EQ(g.trajectoryTime(), 0.0);
}

TEST(ControllerReactionGovernor, RetractStopsEachJointAtItsSoftwareLimit) {
  ReactionGovernor g;
  const double bound2 = kJointLimitRad[1] - ReactionGovernor::kRetractLimitMarginRad;
  Joints near{};
  near[1] = bound2 - 0.01;   // joint 2: 0.01 rad before its software limit
  near[3] = -3.0;            // joint 4: already beyond its limit (-2.09 rad)
  ReactionCommand r;
  r.reaction = Reaction::kRetract;
  r.retract_direction = {0, 1, 0, -1, 0, 0, 1};
  r.retract_speed_rad_s = 0.1 * std::sqrt(3.0);  // 0.1 rad/s per joint
  g.apply(r, near);
  ASSERT_EQ(g.mode(), MotionMode::kRetracting);
  JointTarget t;
  for (int k = 0; k < 1000; ++k) t = g.step({}, near, Joints{1, 0, 0, 0, 0, 0, 0}, 0.001);  // 1 s: 0.1 rad per joint
  EXPECT_DOUBLE_EQ(t.q[1], bound2) << "joint 2 stops at its software limit";
  EXPECT_EQ(t.qd[1], 0.0);
  EXPECT_DOUBLE_EQ(t.q[3], -3.0) << "joint 4 is neither driven further out nor pulled back";
  EXPECT_EQ(t.qd[3], 0.0);
  EXPECT_NEAR(t.q[6], 0.1 * 0.999, 1e-9) << "joint 7 goes on";
  EXPECT_NEAR(t.qd[6], 0.1, 1e-12);
  for (std::size_t i = 0; i < kJointCount; ++i) EXPECT_LE(std::abs(t.q[i]), std::max(kJointLimitRad[i], 3.0));
}

TEST(ControllerReactionGovernor, ResumeContinuesFromFrozenTimeAndFadesTheOffset) {
  ReactionGovernor g;
  for (int k = 0; k < 100; ++k) g.step(sampleAt(g.trajectoryTime()), {}, {}, 0.001);
  ReactionCommand stop;
  stop.reaction = Reaction::kStop;
  const Joints held = sampleAt(0.1).q;
  Joints off = held;
  off[0] += 0.05;  // held 0.05 rad away from the trajectory (as after a retract)
  g.apply(stop, off);
  for (int k = 0; k < 100; ++k) g.step(sampleAt(g.trajectoryTime()), off, {}, 0.001);  // at rest: latches off
  ReactionCommand go;                                                                  // kContinue
  g.apply(go, off);
  EXPECT_EQ(g.mode(), MotionMode::kTracking);
  JointTarget t = g.step(sampleAt(g.trajectoryTime()), {}, {}, 0.001);
  EXPECT_NEAR(t.q[0], off[0], 1e-12);  // starts where it holds: no jump
  for (int k = 0; k < 600; ++k) t = g.step(sampleAt(g.trajectoryTime()), {}, {}, 0.001);
  EXPECT_NEAR(g.trajectoryTime(), 0.1 + 0.601, 1e-9);
  EXPECT_NEAR(t.q[0], sampleAt(0.1 + 0.6).q[0], 1e-12);  // offset gone after the blend
}

TEST(ControllerReactionGovernor, CompliantScalesStiffnessAndRejectsBadCommands) {
  ReactionGovernor g;
  ReactionCommand c;
  c.reaction = Reaction::kCompliant;
  c.stiffness_scale = 0.2;
  g.apply(c, {});
  EXPECT_DOUBLE_EQ(g.stiffnessScale(), 0.2);
  ReactionCommand bad = c;
  bad.stiffness_scale = 0.0;
  EXPECT_THROW(g.apply(bad, {}), InvalidArgument);
  bad.stiffness_scale = std::nan("");
  EXPECT_THROW(g.apply(bad, {}), InvalidArgument);
  ReactionCommand r;
  r.reaction = Reaction::kRetract;
  r.retract_speed_rad_s = -1.0;
  EXPECT_THROW(g.apply(r, {}), InvalidArgument);
  EXPECT_DOUBLE_EQ(g.stiffnessScale(), 0.2);  // unchanged by the rejected commands
  ReactionCommand cont;
  g.apply(cont, {});
  EXPECT_DOUBLE_EQ(g.stiffnessScale(), 1.0);
}

}  // namespace
}  // namespace cep::sim
