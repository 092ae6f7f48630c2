#include "cep/sim/kinematics.hpp"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/sim/arm_geometry.hpp"
#include "cep/sim/mjcf_builder.hpp"
#include "cep/sim/sensing.hpp"

namespace cep::sim {
namespace {

std::string messageOf(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return "<no InvalidArgument>";
}

double distance(const Vec3& a, const Vec3& b) {
  return std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
}

// Angle between two unit quaternions [rad] (q and -q are the same rotation).
double angleBetween(const Quat& a, const Quat& b) {
  const double dot = std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]);
  return 2.0 * std::acos(std::min(1.0, dot));
}

const std::vector<Joints>& samplePoses() {
  static const std::vector<Joints> poses{kHomeQ,
                                         {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
                                         {0.4, -0.7, 1.1, 1.3, -0.6, 0.9, 2.0},
                                         {-1.2, 0.3, -0.4, -1.5, 2.1, -1.0, -0.5},
                                         {2.5, 1.9, 2.8, -2.0, -2.7, 1.7, 2.9}};
  return poses;
}

// The kinematic model and the MuJoCo model are built from one geometry table; MuJoCo's own
// forward kinematics of the compiled MJCF must give the same joints, flange and tool tip.
TEST(ArmKinematics, ForwardKinematicsMatchesTheMujocoModel) {
  for (double tool : {0.12, 0.15, 0.3}) {
    Scenario s;
    s.robot_params.tool.length_m = tool;
    mjModel* m = compileMjcf(buildMjcf(s, {false, {}}));
    mjData* d = mj_makeData(m);
    for (const Joints& q : samplePoses()) {
      for (std::size_t i = 0; i < kJointCount; ++i) d->qpos[i] = q[i];
      mj_kinematics(m, d);
      const ArmPoints a = armPoints(q, tool);
      for (std::size_t i = 0; i < kJointCount; ++i) {
        const int b = mj_name2id(m, mjOBJ_BODY, ("link" + std::to_string(i + 1)).c_str());
        const Vec3 p{d->xpos[3 * b], d->xpos[3 * b + 1], d->xpos[3 * b + 2]};
        EXPECT_LT(distance(a.link[i], p), 1e-12) << "joint " << i + 1;
      }
      const int g = mj_name2id(m, mjOBJ_BODY, "gripper");
      EXPECT_LT(distance(a.flange, {d->xpos[3 * g], d->xpos[3 * g + 1], d->xpos[3 * g + 2]}), 1e-12);
      const int tip = mj_name2id(m, mjOBJ_SITE, "tool_tip");
      EXPECT_LT(distance(a.tip, {d->site_xpos[3 * tip], d->site_xpos[3 * tip + 1], d->site_xpos[3 * tip + 2]}), 1e-12);
      std::array<double, 9> r{};
      for (std::size_t k = 0; k < 9; ++k) r[k] = d->site_xmat[9 * tip + static_cast<int>(k)];
      EXPECT_LT(angleBetween(toolOrientation(a), continuousQuaternion(r, {1, 0, 0, 0})), 1e-7);
    }
    mj_deleteData(d);
    mj_deleteModel(m);
  }
}

TEST(ArmKinematics, GeometryTableGivesTheDocumentedLengths) {
  EXPECT_DOUBLE_EQ(kShoulderHeightM, 0.31);
  EXPECT_DOUBLE_EQ(kUpperArmM, 0.40);
  EXPECT_DOUBLE_EQ(kForearmM, 0.39);
  EXPECT_DOUBLE_EQ(kFlangeM, 0.078);
  // The arm pointing straight up: the tip at 0.31 + 0.40 + 0.39 + 0.078 + tool.
  const ArmPoints up = armPoints({0, 0, 0, 0, 0, 0, 0}, 0.12);
  EXPECT_NEAR(up.tip[2], 1.298, 1e-12);
  EXPECT_NEAR(up.link[3][2], 0.71, 1e-12);  // the elbow (joint 4)
  // docs/scenarios.md: kHomeQ puts the stylus tip at (0.561, 0, 0.337) m.
  const ArmPoints home = armPoints(kHomeQ, kStylusLengthM);
  EXPECT_NEAR(home.tip[0], 0.561, 5e-4);
  EXPECT_NEAR(home.tip[1], 0.0, 1e-12);
  EXPECT_NEAR(home.tip[2], 0.337, 5e-4);
}

TEST(ToolDown, PutsTheTipAtThePointWithTheToolPointingDown) {
  for (const Vec3& p : {Vec3{0.45, 0.2, 0.03}, Vec3{0.6, -0.3, 0.15}, Vec3{0.4, 0.0, 0.42}}) {
    for (double tilt : {0.0, 0.2, -0.2}) {
      const Joints q = toolDown(p[0], p[1], p[2], 0.5, 0.15, tilt);
      const ArmPoints a = armPoints(q, 0.15);
      EXPECT_LT(distance(a.tip, p), 1e-12);
      const double down = -a.rot[6][8];  // -(tool axis . z)
      EXPECT_NEAR(down, std::cos(tilt), 1e-12);
    }
  }
  EXPECT_NE(messageOf([] { toolDown(1.5, 0.0, 0.1); }).find("out of reach"), std::string::npos);
}

TEST(ToolDown, SwungElbowKeepsTipAndAxisAndTurnsJoint3) {
  const Joints planar = toolDown(0.5, 0.1, 0.02, 0.3, kStylusLengthM, 0.1);
  const Joints swung = toolDownSwung(0.5, 0.1, 0.02, 0.3, kStylusLengthM, 0.1, 0.5);
  EXPECT_DOUBLE_EQ(swung[2], 0.5);
  const ArmPoints a = armPoints(planar, kStylusLengthM), b = armPoints(swung, kStylusLengthM);
  EXPECT_LT(distance(a.tip, b.tip), 1e-7);
  EXPECT_LT(distance({a.rot[6][2], a.rot[6][5], a.rot[6][8]}, {b.rot[6][2], b.rot[6][5], b.rot[6][8]}), 1e-6);
  EXPECT_GT(distance(a.link[3], b.link[3]), 0.05);  // the elbow moved off the plane
  EXPECT_EQ(toolDownSwung(0.5, 0.1, 0.02, 0.3, kStylusLengthM, 0.1, 0.0), planar);
}

TEST(SolveToolPose, ReachesPosesThatForwardKinematicsGives) {
  for (const Joints& q : samplePoses()) {
    const ArmPoints goal = armPoints(q, 0.12);
    if (goal.tip[2] < 0.0) continue;
    const IkSolution s = solveToolPose(goal.tip, toolOrientation(goal), 0.12);
    const ArmPoints got = armPoints(s.q, 0.12);
    EXPECT_LT(distance(got.tip, goal.tip), 1e-6);
    EXPECT_LT(angleBetween(toolOrientation(got), toolOrientation(goal)), 1e-6);
    EXPECT_LT(s.position_error_m, 1e-6);
    EXPECT_LT(s.orientation_error_rad, 1e-6);
    for (std::size_t j = 0; j < kJointCount; ++j) EXPECT_LE(std::abs(s.q[j]), kJointLimitRad[j]);
  }
}

TEST(SolveToolPose, PositionOnlyStaysNearTheStart) {
  const Vec3 p{0.5, 0.1, 0.2};
  const IkSolution s = solveToolPose(p, std::nullopt, 0.12, kHomeQ);
  EXPECT_LT(distance(armPoints(s.q, 0.12).tip, p), 1e-6);
  EXPECT_EQ(s.orientation_error_rad, 0.0);
  double moved = 0.0;
  for (std::size_t j = 0; j < kJointCount; ++j) moved = std::max(moved, std::abs(s.q[j] - kHomeQ[j]));
  EXPECT_LT(moved, 0.6);  // the tip moved 10 cm: no joint swings far
}

TEST(SolveToolPose, RefusesUnreachablePosesAndJointLimitViolations) {
  const std::string far = messageOf([] { solveToolPose({1.5, 0.0, 0.3}, std::nullopt, 0.12); });
  EXPECT_NE(far.find("out of reach"), std::string::npos) << far;
  EXPECT_NE(far.find("reaches 0.988 m"), std::string::npos) << far;
  // Pointing up 1.3 m high: the wrist would be beyond the 0.79 m of upper arm and forearm.
  const std::string wrist = messageOf([] { solveToolPose({0.2, 0.0, 1.3}, Quat{1, 0, 0, 0}, 0.12); });
  EXPECT_NE(wrist.find("the wrist (joint 6)"), std::string::npos) << wrist;
  // Straight behind the base, tool down: joint 1 cannot turn by pi, joint 2 cannot bend back enough.
  const std::string behind = messageOf([] { solveToolPose({-0.3, 0.0, 0.2}, Quat{0, 0, 1, 0}, 0.12); });
  EXPECT_NE(behind.find("beyond its limit"), std::string::npos) << behind;
  EXPECT_NE(messageOf([] { solveToolPose({0.5, NAN, 0.2}, std::nullopt, 0.12); }).find("finite"), std::string::npos);
  EXPECT_NE(messageOf([] {
              solveToolPose({0.5, 0.0, 0.2}, Quat{0, 0, 0, 0}, 0.12);
            }).find("non-zero quaternion"),
            std::string::npos);
}

}  // namespace
}  // namespace cep::sim
