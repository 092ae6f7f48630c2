#pragma once
/// @file
/// Clearance between the twin's arm and the bodies of a scenario's world (table, boxes, the
/// dummy's head, shoulder and arm), measured on the MuJoCo model of the scenario with MuJoCo's
/// own collision detection (contact distances within a detection margin). The world stands where
/// the scenario puts it at t = 0; only the arm moves. Used to place dummies and poses
/// (`cep-sim pose clearance`).

#include <string>
#include <vector>

#include "cep/sim/scenario.hpp"

namespace cep::sim {

/// Pairs farther apart than this are not reported by default [m].
inline constexpr double kClearanceRangeM = 1.0;

/// The smallest distance between one body of the arm and one body of the world.
struct BodyClearance {
  std::string arm_body;     ///< link1..link7, gripper, tool or tool_roller
  std::string world_body;   ///< table, box_<name>, dummy_head, dummy_shoulder or dummy_arm
  std::string arm_geom;     ///< the arm's geom of the closest pair
  std::string world_geom;   ///< the world's geom of the closest pair
  double distance_m = 0.0;  ///< between their surfaces [m]; negative: they overlap by that much
  double t_s = 0.0;         ///< trajectoryClearance: trajectory time of the smallest distance [s]; else 0

  bool operator==(const BodyClearance&) const = default;
};

/// Clearance of every (arm body, world body) pair closer than `range_m` [m] with the arm at
/// joint angles q [rad], sorted by distance (smallest first). Throws InvalidArgument for a
/// non-positive or non-finite range, or a non-finite q; ModelError if MuJoCo rejects the model.
std::vector<BodyClearance> armClearance(const Scenario& scenario, const Joints& q, double range_m = kClearanceRangeM);

/// The smallest clearance of every pair along the scenario's taught trajectory, sampled every
/// `step_s` [s] from 0 to duration_s (and at duration_s), with the time it occurs; sorted by
/// distance. Throws as armClearance, and InvalidArgument for a non-positive step.
std::vector<BodyClearance> trajectoryClearance(const Scenario& scenario, double step_s = 0.01,
                                               double range_m = kClearanceRangeM);

}  // namespace cep::sim
