#pragma once
/// @file
/// Kinematics of the twin's arm on the geometry of cep/sim/arm_geometry.hpp (the joint
/// conventions of docs/scenarios.md): forward kinematics of a joint vector, the planner's
/// closed-form "tool pointing down" poses, and a numerical inverse kinematics of a tool pose.
/// Pure functions, thread-safe; no MuJoCo.

#include <array>
#include <optional>

#include "cep/sim/scenario.hpp"

namespace cep::sim {

/// A rotation matrix, row-major (columns = the rotated frame's axes in the base frame).
using Mat3 = std::array<double, 9>;
/// A unit quaternion (w, x, y, z).
using Quat = std::array<double, 4>;

/// The default stylus' length, flange to tool tip (ToolParams' default) [m].
inline constexpr double kStylusLengthM = 0.12;

/// Points and frames of the arm in the base frame [m] for one joint vector.
struct ArmPoints {
  std::array<Vec3, kJointCount> link{};  ///< origin of link1..link7 (joint 1..7) [m]
  std::array<Mat3, kJointCount> rot{};   ///< orientation of link1..link7 (link7's is the flange's and the tool's)
  Vec3 flange{};                         ///< flange centre (the wrist F/T sensor) [m]
  Vec3 gripper{};                        ///< gripper centre, half its length beyond the flange [m]
  Vec3 tip{};                            ///< tool tip, `tool_length_m` beyond the flange [m]
  Vec3 tool_mid{};                       ///< middle of the tool, between the gripper's end and the tip [m]
};

/// Forward kinematics: the arm's points for joint angles q [rad] and a tool whose tip is
/// `tool_length_m` [m] beyond the flange along the flange's z (the `tool_tip` site of the MJCF).
ArmPoints armPoints(const Joints& q, double tool_length_m);

/// The flange's (and the tool's) orientation as a unit quaternion (w, x, y, z) with w >= 0.
Quat toolOrientation(const ArmPoints& a);

/// Elbow-up joint angles that put the tool tip at (x, y, z) [m] with the tool pointing down,
/// tilted by `tilt` [rad] from the vertical in the arm's plane (positive: the tool leans back
/// towards the base); q3 = q5 = 0 and q7 = `yaw` [rad]. Throws InvalidArgument when the point
/// is out of reach.
Joints toolDown(double x, double y, double z, double yaw = 0.0, double tool_length_m = kStylusLengthM,
                double tilt = 0.0);

/// The pose of toolDown with the elbow swung out of the arm's plane: joint 3 at `swing` [rad]
/// and joints 1, 2, 4, 5, 6 solved (Gauss-Newton from the planar pose, the swing reached in
/// steps) so that the tool tip and the tool's axis are where toolDown puts them; q7 = yaw. A
/// 7-DoF arm holds a pose with its elbow anywhere on a circle, and a person teaching it leaves
/// the elbow where it falls. swing = 0 is toolDown itself. Throws InvalidArgument when no such
/// pose exists or it turns a joint past its limit less a margin.
Joints toolDownSwung(double x, double y, double z, double yaw, double tool_length_m, double tilt, double swing);

/// A solution of solveToolPose.
struct IkSolution {
  Joints q{};                          ///< joint angles [rad], each within kJointLimitRad
  double position_error_m = 0.0;       ///< |tip - goal| [m]
  double orientation_error_rad = 0.0;  ///< angle between the tool's and the goal orientation [rad] (0 without one)
};

/// Inverse kinematics of a tool pose: joint angles that put the tool tip (`tool_length_m` [m]
/// beyond the flange) at `position` [m] and, when given, the tool's frame at `orientation`
/// (unit quaternion w, x, y, z; normalised here). Damped least squares from `start` and a few
/// fixed starts; of the solutions within the joint limits the one nearest `start` is returned.
/// Throws InvalidArgument when the pose is out of the arm's reach, when the descent reached it
/// only with a joint beyond its limit (naming the joint and the angle of that solution; a
/// solution within the limits may exist from another start), or when no start converges
/// (quoting the best residual), and for non-finite inputs.
IkSolution solveToolPose(const Vec3& position, const std::optional<Quat>& orientation, double tool_length_m,
                         const Joints& start = kHomeQ);

}  // namespace cep::sim
