#pragma once
/// @file
/// The twin arm's geometry, in one table that the MJCF builder (the MuJoCo model) and the
/// kinematic model (cep/sim/kinematics.hpp, the dataset planner, `cep-sim pose`) both read:
/// a KUKA LWR-IV+-like 7-DoF arm with base-to-joint-2 0.31 m, upper arm 0.40 m, forearm 0.39 m,
/// joint 6 to flange 0.078 m, and a 0.07 m gripper on the flange.
///
/// Every link frame sits at its joint; in the zero configuration the arm points straight up
/// (+z) and every frame is aligned with the base frame. Joints 1, 3, 5, 7 turn about their
/// link's z axis, joints 2, 4, 6 about its y axis.

#include <array>
#include <cstdint>

#include "cep/sim/scenario.hpp"

namespace cep::sim {

/// The axis a joint turns about, in its link's frame.
enum class JointAxis : std::uint8_t {
  kZ,  ///< along the link (joints 1, 3, 5, 7)
  kY,  ///< across the link (joints 2, 4, 6)
};

/// One link in its own frame (the joint at the origin, the link along +z).
struct LinkGeometry {
  double next_z_m;      ///< position of the next joint along z (link7: the flange) [m]
  double capsule_z0_m;  ///< start of the link's collision capsule along z [m]
  double capsule_z1_m;  ///< end of the capsule along z [m]
  double radius_m;      ///< capsule radius [m]
  JointAxis axis;       ///< the axis of the link's joint
};

/// Links 1 to 7.
inline constexpr std::array<LinkGeometry, kJointCount> kArmLinks = {{
    {0.31, 0.06, 0.25, 0.070, JointAxis::kZ},   // link1: base to joint 2
    {0.20, 0.00, 0.20, 0.070, JointAxis::kY},   // link2: first half of the upper arm
    {0.20, 0.00, 0.18, 0.065, JointAxis::kZ},   // link3: second half (upper arm 0.40 m)
    {0.20, 0.00, 0.20, 0.065, JointAxis::kY},   // link4: first half of the forearm
    {0.19, 0.00, 0.17, 0.060, JointAxis::kZ},   // link5: second half (forearm 0.39 m)
    {0.00, -0.03, 0.03, 0.060, JointAxis::kY},  // link6: the wrist
    {0.078, 0.00, 0.06, 0.045, JointAxis::kZ},  // link7: to the flange
}};

/// Height of joint 2 above the base [m].
inline constexpr double kShoulderHeightM = kArmLinks[0].next_z_m;
/// Joint 2 to joint 4 [m].
inline constexpr double kUpperArmM = kArmLinks[1].next_z_m + kArmLinks[2].next_z_m;
/// Joint 4 to joint 6 [m].
inline constexpr double kForearmM = kArmLinks[3].next_z_m + kArmLinks[4].next_z_m;
/// Joint 6 to the flange [m].
inline constexpr double kFlangeM = kArmLinks[5].next_z_m + kArmLinks[6].next_z_m;
/// Flange to the gripper's tool mount [m]; the wrist F/T sensor sits at the flange.
inline constexpr double kGripperLengthM = 0.07;
/// Radius of the gripper's collision capsule [m].
inline constexpr double kGripperRadiusM = 0.045;
/// The gripper's capsule runs from this far above the flange to this far below the tool mount [m].
inline constexpr double kGripperCapsuleInsetM = 0.015;

}  // namespace cep::sim
