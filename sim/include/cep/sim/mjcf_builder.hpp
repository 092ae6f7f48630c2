#pragma once
/// @file
/// Builds the project-authored MJCF of the twin: a KUKA LWR-IV+-like 7-DoF arm on the geometry
/// table of cep/sim/arm_geometry.hpp (base-to-joint-2 0.31 m, upper arm 0.40 m, forearm 0.39 m,
/// flange 0.078 m) with a wrist F/T site, gripper and tool, and the world of a scenario (table,
/// boxes, dummy).
///
/// Names in the model: bodies link1..link7, gripper, tool, table, box_<name>, dummy_head,
/// dummy_shoulder, dummy_arm; joints j1..j7; motors m1..m7; geoms link<i>_geom; sites ft_site,
/// tool_tip; sensors ft_force, ft_torque.

#include <array>
#include <string>

#include "cep/sim/scenario.hpp"

struct mjModel_;

namespace cep::sim {

/// Motor torque limits [N·m] (the motors' ctrlrange).
inline constexpr Joints kTorqueLimitNm{176, 176, 100, 100, 100, 38, 38};

/// Deliberate model errors of a controller's or estimator's own model of the arm.
struct ModelErrors {
  Joints link_mass_scale{1, 1, 1, 1, 1, 1, 1};        ///< multiplies each link mass (1 = exact)
  std::array<Vec3, kJointCount> link_com_offset_m{};  ///< added to each link's COM [m]
  double payload_mass_scale = 1.0;                    ///< multiplies gripper and tool masses
  Vec3 payload_com_offset_m{};                        ///< added to the gripper and tool COMs [m]
};

/// What buildMjcf emits.
struct MjcfOptions {
  bool with_world = true;  ///< table, boxes and dummy (false: the arm alone, a dynamics model)
  ModelErrors errors;      ///< applied to the arm's inertial parameters
};

/// MJCF text of the scenario's arm (and world, unless options.with_world is false), with
/// timestep 1 / controller.physics_rate_hz. Pure function; throws InvalidArgument for a
/// non-positive physics rate, mass or size.
std::string buildMjcf(const Scenario& scenario, const MjcfOptions& options = {});

/// Compiles MJCF text with MuJoCo (through an in-memory virtual file). The caller owns the
/// model (free it with mj_deleteModel). Throws ModelError with MuJoCo's message on failure.
/// Installs the error handler below first.
mjModel_* compileMjcf(const std::string& xml);

/// Replaces MuJoCo's default error handler (print, then exit the process) with one that throws
/// ModelError("MuJoCo: <message>"). Idempotent and thread-safe; compileMjcf calls it.
void installMujocoErrorHandler();

}  // namespace cep::sim
