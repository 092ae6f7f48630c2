#pragma once
// Who owns each geom of the twin's MuJoCo model, and what MuJoCo's collision detection says about
// the arm and the world (internal to cep_sim: the twin's ground truth, its start-up check, and
// cep/sim/clearance.hpp).

#include <mujoco/mujoco.h>

#include <cstdint>
#include <string>
#include <vector>

namespace cep::sim {

/// The part of the scene a geom belongs to.
enum class GeomOwner : std::uint8_t { kOther, kRobot, kTask, kDummy };

/// Owner of every geom of `m` by its body's name (mjcf_builder.hpp): link*, gripper, tool* are
/// the robot; table and box_* the task world; dummy* the dummy.
std::vector<GeomOwner> geomOwners(const mjModel* m);

/// The distance between one arm geom and one world geom.
struct GeomGap {
  int arm_geom = -1;
  int world_geom = -1;
  double distance_m = 0.0;  ///< [m]; negative: penetration depth
};

/// The smallest distance of every (arm geom, world geom) pair among the contacts in `d` (those
/// MuJoCo's collision detection found: closer than the geoms' margin).
std::vector<GeomGap> armWorldGaps(const mjData* d, const std::vector<GeomOwner>& owners);

/// Throws InvalidArgument naming the dummy's body and geom, the arm's, and the penetration [mm]
/// when a contact in `d` has a dummy geom inside an arm geom (the scenario's initial pose).
void refuseDummyOverlap(const mjModel* m, const mjData* d, const std::vector<GeomOwner>& owners);

/// Name of object `id` of `type`, "" when it has none.
std::string mujocoName(const mjModel* m, int type, int id);

}  // namespace cep::sim
