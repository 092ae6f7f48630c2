#pragma once
/// @file
/// A simulation scenario (docs/scenarios.md): robot and tool, world, taught trajectory,
/// controller gains, sensing errors, human interactions, seed and duration. Loaded from
/// JSON; the same scenario and seed give the same recording bit for bit.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "cep/core/frame.hpp"
#include "cep/core/recording_kind.hpp"

namespace cep::sim {

using Joints = std::array<double, kJointCount>;
using Vec3 = std::array<double, 3>;

/// Joint position limits of the arm [rad]: ±170° for joints 1, 3, 5, 7 and ±120° for 2, 4, 6.
inline constexpr Joints kJointLimitRad{2.9670597283903604, 2.0943951023931957, 2.9670597283903604, 2.0943951023931957,
                                       2.9670597283903604, 2.0943951023931957, 2.9670597283903604};
/// Joint speed limits of the arm [rad/s] (KUKA LWR-IV+: 110, 110, 128, 128, 204, 184, 184 °/s);
/// parseScenario rejects a taught trajectory that would exceed them.
inline constexpr Joints kJointSpeedLimitRadPerS{1.9198621771937625, 1.9198621771937625, 2.2340214425527418,
                                                2.2340214425527418, 3.5604716740684319, 3.2114058236695664,
                                                3.2114058236695664};
/// A ready pose with the tool pointing down over the table (elbow up; see docs/scenarios.md
/// for the joint conventions): the default taught trajectory holds it [rad].
inline constexpr Joints kHomeQ{0.0, 0.5, 0.0, 1.4, 0.0, 1.2415926535897931, 0.0};
/// Names of the robot bodies a hand interaction can act on.
inline constexpr std::array<std::string_view, 9> kInteractionBodies{"link1", "link2", "link3",   "link4", "link5",
                                                                    "link6", "link7", "gripper", "tool"};

/// Exchangeable tools mounted on the gripper (kNone: no tool; the other ToolParams are then unused).
enum class ToolKind : std::uint8_t { kNone, kStylus, kRoller };

/// The tool on the gripper. JSON: `robot_params/tool`.
struct ToolParams {
  ToolKind kind = ToolKind::kStylus;  ///< which tool is mounted
  double mass_kg = 0.25;              ///< true tool mass [kg]
  Vec3 com_m{0.0, 0.0, 0.06};         ///< true centre of mass in the flange frame [m]
  double length_m = 0.12;             ///< flange to tool tip along the flange z axis [m]

  bool operator==(const ToolParams&) const = default;
};

/// The arm (KUKA LWR-IV+-like; its geometry is fixed: cep/sim/arm_geometry.hpp).
struct RobotParams {
  Joints link_mass_kg{2.7, 2.7, 2.7, 2.7, 1.7, 1.6, 0.3};  ///< true link masses [kg]
  double gripper_mass_kg = 1.2;                            ///< [kg]
  ToolParams tool;                                         ///< the mounted tool

  bool operator==(const RobotParams&) const = default;
};

/// Joint impedance controller with gravity and Coriolis compensation (thesis eq. 2.2).
struct ControllerParams {
  Joints stiffness_nm_per_rad{1000, 1000, 800, 800, 300, 200, 100};  ///< nominal K_j [N·m/rad]
  double damping_ratio = 0.7;       ///< D_j from K_j and the joint-space inertia diagonal
  double physics_rate_hz = 1000.0;  ///< physics and control rate [Hz], >= 1000

  bool operator==(const ControllerParams&) const = default;
};

/// Sensing as a real arm does: documented defaults in docs/simulation.md.
struct SensingParams {
  double sample_rate_hz = 500.0;                                  ///< frame output rate [Hz]
  Joints tau_noise_nm{0.08, 0.08, 0.06, 0.06, 0.04, 0.03, 0.03};  ///< white noise of tau_ext [N·m]
  Joints tau_bias_nm{0.15, -0.2, 0.1, 0.08, -0.05, 0.03, 0.02};   ///< constant bias of tau_ext [N·m]
  double model_mass_error = 0.03;                                 ///< relative link-mass error of the estimator's model
  double model_com_error_m = 0.005;                               ///< COM offset error of the estimator's model [m]
  Joints friction_coulomb_nm{0.4, 0.4, 0.3, 0.3, 0.15, 0.1, 0.1};       ///< unmodelled Coulomb friction [N·m]
  Joints friction_viscous_nms{0.2, 0.2, 0.15, 0.15, 0.05, 0.05, 0.03};  ///< unmodelled viscous friction [N·m·s/rad]
  double tau_filter_hz = 60.0;                                          ///< first-order low-pass of tau_ext [Hz]
  double q_noise_rad = 2e-5;                                            ///< encoder noise [rad]
  double ft_force_noise_n = 0.25;                                       ///< wrist force noise [N]
  double ft_torque_noise_nm = 0.015;                                    ///< wrist torque noise [N·m]
  Vec3 ft_force_bias_n{0.3, -0.2, 0.4};                                 ///< initial force bias [N]
  double ft_bias_drift_n_per_s = 0.01;  ///< random-walk rate of the force bias [N/sqrt(s)]
  double tool_mass_error = 0.04;        ///< relative error of the identified tool+gripper mass
  double tool_com_error_m = 0.004;      ///< error of the identified tool+gripper COM [m]
  double ft_filter_hz = 100.0;          ///< first-order low-pass of the wrench [Hz]

  bool operator==(const SensingParams&) const = default;
};

/// One waypoint of the taught trajectory.
struct Waypoint {
  double t_s = 0.0;  ///< time of passage [s], strictly increasing
  Joints q_rad{};    ///< joint angles [rad]

  bool operator==(const Waypoint&) const = default;
};

/// The table in front of the robot (along +x). JSON: `table`.
struct TableSpec {
  bool enabled = true;                ///< false: no table in the world
  Vec3 center_m{0.55, 0.0, 0.0};      ///< centre of the table top surface [m]
  Vec3 half_size_m{0.35, 0.5, 0.02};  ///< half extents of the top [m]
  double friction = 0.5;              ///< sliding friction coefficient

  bool operator==(const TableSpec&) const = default;
};

/// A movable box on the table (task contacts: pushing objects). JSON: `boxes[i]`.
struct BoxSpec {
  std::string name;                    ///< unique, 1 to 128 of [A-Za-z0-9_.-]
  Vec3 pos_m{};                        ///< initial centre [m]
  Vec3 half_size_m{0.04, 0.04, 0.04};  ///< [m]
  double mass_kg = 0.5;                ///< [kg], typically 0.2..1
  double friction = 0.6;               ///< sliding friction coefficient

  bool operator==(const BoxSpec&) const = default;
};

/// How the dummy is held in place.
enum class DummyMount : std::uint8_t {
  kFixed,   ///< rigidly fixed, as in the thesis
  kSpring,  ///< on a damped spring: yields like a person stepping back
};

/// A human-like dummy (head, shoulder, upper arm) with soft, tissue-like contact.
struct DummySpec {
  bool enabled = false;                      ///< false: no dummy in the world
  Vec3 pos_m{0.5, 0.4, 0.5};                 ///< shoulder centre [m]
  double yaw_rad = 0.0;                      ///< facing direction about z [rad]
  DummyMount mount = DummyMount::kFixed;     ///< how the dummy is held
  double spring_n_per_m = 1500.0;            ///< mount stiffness (kSpring) [N/m]
  double spring_damping_ns_per_m = 80.0;     ///< mount damping (kSpring) [N·s/m]
  double tissue_stiffness_n_per_m = 8000.0;  ///< contact stiffness of the soft cover [N/m]
  double tissue_damping_ratio = 1.0;         ///< damping ratio of the soft cover contact

  bool operator==(const DummySpec&) const = default;
};

/// Human hand interactions (control contacts): a force applied at a point of a robot body.
enum class InteractionType : std::uint8_t {
  kPush,   ///< force along `direction`
  kPull,   ///< force against `direction`
  kTap,    ///< short push (0.05–0.2 s)
  kGuide,  ///< slowly turning push (guiding the arm)
};

/// One hand interaction (profile: cep::sim::forceMagnitude). JSON: `interactions[i]`.
struct Interaction {
  InteractionType type = InteractionType::kPush;  ///< profile and sign of the force
  std::string body = "link4";                     ///< link1..link7, gripper or tool
  Vec3 point_m{};                                 ///< application point in the body frame [m]
  Vec3 direction{1.0, 0.0, 0.0};                  ///< world direction (normalised on load)
  double start_s = 1.0;                           ///< onset [s]
  double rise_s = 0.3;                            ///< smooth rise and fall time [s] (kTap: unused, rise = duration/2)
  double duration_s = 1.0;                        ///< total duration [s]
  double peak_n = 20.0;                           ///< peak force [N]
  double turn_rad = 0.7853981633974483;  ///< kGuide only: total turn of the direction about world z [rad], |.| <= 45°

  bool operator==(const Interaction&) const = default;
};

/// A complete scenario. JSON: the top-level object; docs/scenarios.md lists every field.
struct Scenario {
  std::string name = "scenario";    ///< recording name (cep::requireValidName's rule; used in file names)
  std::string robot = "lwr4-twin";  ///< robot metadata of the recording
  std::string task = "task";        ///< task metadata; runs of the same task share a reference
  RecordingKind kind = RecordingKind::kFreeAir;  ///< metadata `kind` (SPEC §3); JSON: its SPEC §3 name
  std::string reference;            ///< name of the task's reference run (metadata), may be empty
  /// Metadata `role`: cep::kReferenceRole ("reference") marks this run as the one its task's
  /// executions are compared with (DBM); "" (the default) for any other run.
  std::string role;
  std::string description;          ///< free text for the reader of the file, may be empty
  std::uint64_t seed = 1;           ///< seeds every random draw of the run (noise, drift)
  /// Seeds the estimator's model errors (the robot's identification: link masses and COMs, the
  /// identified tool) apart from the run, so that runs of one robot in one session (a task's
  /// executions and its reference) share them; 0: drawn from `seed` like the rest.
  std::uint64_t model_seed = 0;
  double duration_s = 10.0;         ///< recorded time [s], (0, 600]
  RobotParams robot_params;         ///< true robot and tool parameters
  ControllerParams controller;      ///< joint impedance gains and physics rate
  SensingParams sensing;            ///< output rate, noise and model errors
  std::vector<Waypoint> trajectory{{0.0, kHomeQ},
                                   {1.0, kHomeQ}};  ///< >= 2 waypoints, first at t = 0; held at the last one afterwards
  TableSpec table;                                  ///< the table
  std::vector<BoxSpec> boxes;                       ///< movable boxes, may be empty
  DummySpec dummy;                                  ///< the human-like dummy
  std::vector<Interaction> interactions;            ///< hand interactions, may be empty

  bool operator==(const Scenario&) const = default;
};

/// Parses scenario JSON. Missing fields take the defaults above; interaction directions are
/// normalised. Throws cep::InvalidArgument whose message starts with `<source>: <JSON pointer>: `
/// (e.g. `scenario: /interactions/2/peak_n: must be in [0, 200] N, got 250`): malformed JSON
/// (with line and column), duplicate key, unknown field, wrong type, joint array not of 7
/// numbers, unknown enum or body name, and everything validateScenario rejects.
/// Thread-safe (no shared state).
Scenario parseScenario(std::string_view json_text, const std::string& source = "scenario");
/// Checks the ranges and cross-field rules of docs/scenarios.md on a scenario built in code
/// (parseScenario calls it). Throws cep::InvalidArgument with the JSON pointer of the first
/// offending field, as parseScenario does. Thread-safe.
void validateScenario(const Scenario& s, const std::string& source = "scenario");
/// Reads and parses a scenario file; `source` in messages is the path. Throws
/// cep::InvalidArgument if the file cannot be read or is invalid.
Scenario loadScenario(const std::filesystem::path& path);
/// Canonical JSON of a scenario: every field, in declaration order, 2-space indent, doubles in
/// shortest round-trip form. parseScenario(toJson(s)) == s for every s that parseScenario
/// returns; the same s always gives the same bytes. Does not validate. Thread-safe.
std::string toJson(const Scenario& s);

}  // namespace cep::sim
