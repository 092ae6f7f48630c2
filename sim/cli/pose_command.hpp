#pragma once
// `cep-sim pose`: the arm's kinematics for people who place poses and dummies in scenarios.
//   pose fk Q1..Q7             forward kinematics: tool pose and the joints' positions
//   pose ik X Y Z [--quat ...] inverse kinematics of a tool pose
//   pose clearance SCENARIO    distances between the arm and the world's bodies

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace cep::sim::cli {

/// The options of `cep-sim pose` and its three subcommands, filled by CLI11.
struct PoseOptions {
  CLI::App* pose = nullptr;
  CLI::App* fk = nullptr;
  CLI::App* ik = nullptr;
  CLI::App* clearance = nullptr;
  std::vector<double> q;         ///< fk: joint angles [rad]
  std::vector<double> position;  ///< ik: tool tip [m]
  std::vector<double> quat;      ///< ik: tool orientation (w, x, y, z), optional
  std::vector<double> start;     ///< ik: start joint angles [rad], optional
  double tool_length_m = -1.0;   ///< fk, ik: flange to tool tip [m]; < 0: the scenario's or the default stylus
  std::string tool_scenario;     ///< fk, ik: take the tool from this scenario
  std::string scenario;          ///< clearance: the scenario
  std::vector<double> at_q;      ///< clearance: at these joint angles [rad]
  double at_t = -1.0;            ///< clearance: at this trajectory time [s]; < 0: over the whole trajectory
  double step_s = 0.01;          ///< clearance: sampling step over the trajectory [s]
  double range_m = 1.0;          ///< clearance: pairs farther apart are not listed [m]
  bool json = false;             ///< machine-readable output
};

/// Adds `pose` and its subcommands to `app`.
void addPoseCommand(CLI::App& app, PoseOptions& o);

/// Runs the pose subcommand that was parsed; prints to stdout. Returns the exit code; throws
/// cep::InvalidArgument for poses out of reach or beyond the joint limits and bad scenarios.
int runPoseCommand(const PoseOptions& o);

}  // namespace cep::sim::cli
