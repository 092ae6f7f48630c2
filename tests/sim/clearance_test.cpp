#include "cep/sim/clearance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "cep/core/error.hpp"
#include "cep/sim/arm_geometry.hpp"
#include "cep/sim/kinematics.hpp"

namespace cep::sim {
namespace {

const BodyClearance* find(const std::vector<BodyClearance>& v, const std::string& arm, const std::string& world) {
  for (const BodyClearance& c : v)
    if (c.arm_body == arm && c.world_body == world) return &c;
  return nullptr;
}

// The dummy's shoulder sphere (radius 0.08 m) beside the gripper's capsule (radius 0.045 m) at
// the home pose, `gap_m` from touching it, horizontally along +x; the rest of the dummy away.
Scenario shoulderBesideTheGripper(double gap_m) {
  Scenario s;
  const ArmPoints a = armPoints(kHomeQ, s.robot_params.tool.length_m);
  s.dummy.enabled = true;
  s.dummy.yaw_rad = 3.14159 / 2;  // the head away from the arm, towards +x
  s.dummy.pos_m = {a.gripper[0] + kGripperRadiusM + 0.08 + gap_m, a.gripper[1], a.gripper[2]};
  s.table.enabled = false;
  return s;
}

// The stylus points down at the home pose: its tip sphere is the tool's lowest point, so the
// tool's clearance to the table top (z = 0) is the tip's height.
TEST(ArmClearance, ToolToTableIsTheTipHeight) {
  const Scenario s;
  const std::vector<BodyClearance> c = armClearance(s, kHomeQ);
  const BodyClearance* tool = find(c, "tool", "table");
  ASSERT_NE(tool, nullptr);
  EXPECT_NEAR(tool->distance_m, armPoints(kHomeQ, kStylusLengthM).tip[2], 1e-9);
  EXPECT_EQ(tool->world_geom, "table_geom");
  for (std::size_t i = 1; i < c.size(); ++i) EXPECT_LE(c[i - 1].distance_m, c[i].distance_m);  // closest first
  for (const BodyClearance& p : c) EXPECT_LE(p.distance_m, kClearanceRangeM);
}

TEST(ArmClearance, DummyBesideTheGripperIsAtItsSurfaceDistanceOrOverlaps) {
  for (double gap : {0.005, 0.03, -0.004}) {
    const std::vector<BodyClearance> c = armClearance(shoulderBesideTheGripper(gap), kHomeQ);
    const BodyClearance* g = find(c, "gripper", "dummy_shoulder");
    ASSERT_NE(g, nullptr) << gap;
    EXPECT_NEAR(g->distance_m, gap, 1e-9);
    EXPECT_EQ(g->arm_geom, "gripper_geom");
    EXPECT_EQ(g->world_geom, "dummy_shoulder_geom");
  }
}

TEST(ArmClearance, RangeLimitsThePairsListed) {
  const Scenario s = shoulderBesideTheGripper(0.01);
  const std::vector<BodyClearance> near = armClearance(s, kHomeQ, 0.05);
  ASSERT_FALSE(near.empty());
  for (const BodyClearance& c : near) EXPECT_LT(c.distance_m, 0.05);
  EXPECT_GT(armClearance(s, kHomeQ, 2.0).size(), near.size());
  EXPECT_THROW(armClearance(s, kHomeQ, 0.0), InvalidArgument);
}

// The arm sweeps joint 1 from 0 to 1 rad past a dummy placed beside the gripper's path at
// 0.5 rad: the smallest distance is found at the time the trajectory passes there.
TEST(TrajectoryClearance, FindsTheClosestApproachAndItsTime) {
  Scenario s;
  s.table.enabled = false;
  s.duration_s = 2.0;
  Joints end = kHomeQ;
  end[0] = 1.0;
  s.trajectory = {{0.0, kHomeQ}, {2.0, end}};  // minimum jerk: q1 = 0.5 at t = 1 s
  Joints mid = kHomeQ;
  mid[0] = 0.5;
  const ArmPoints a = armPoints(mid, kStylusLengthM);
  const double r = std::hypot(a.gripper[0], a.gripper[1]) + kGripperRadiusM + 0.08 + 0.02;
  s.dummy.enabled = true;
  s.dummy.yaw_rad = 0.5 + 3.14159 / 2;
  s.dummy.pos_m = {r * std::cos(0.5), r * std::sin(0.5), a.gripper[2]};
  const std::vector<BodyClearance> c = trajectoryClearance(s, 0.01);
  const BodyClearance* g = find(c, "gripper", "dummy_shoulder");
  ASSERT_NE(g, nullptr);
  EXPECT_NEAR(g->distance_m, 0.02, 1e-6);
  EXPECT_NEAR(g->t_s, 1.0, 1e-9);
  EXPECT_THROW(trajectoryClearance(s, 0.0), InvalidArgument);
}

}  // namespace
}  // namespace cep::sim
