#include "pose_command.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>

#include "cep/core/error.hpp"
#include "cep/core/number_format.hpp"
#include "cep/sim/arm_geometry.hpp"
#include "cep/sim/clearance.hpp"
#include "cep/sim/kinematics.hpp"
#include "cep/sim/scenario.hpp"
#include "cep/sim/trajectory.hpp"

namespace cep::sim::cli {
namespace {

using nlohmann::ordered_json;

// Fixed-point text of v with `digits` decimals.
std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  const std::string out = buf;
  // A value that rounds to zero prints as 0, not -0.
  return out.find_first_not_of("-0.") == std::string::npos && out[0] == '-' ? out.substr(1) : out;
}

template <std::size_t N>
std::string fixedList(const std::array<double, N>& v, int digits) {
  std::string out;
  for (std::size_t i = 0; i < N; ++i) out += (i == 0 ? "" : " ") + fixed(v[i], digits);
  return out;
}

Joints toJoints(const std::vector<double>& v, const char* what) {
  if (v.size() != kJointCount) {
    throw InvalidArgument(std::string("cep-sim pose: ") + what + " needs 7 joint angles [rad], got " +
                          std::to_string(v.size()));
  }
  Joints q{};
  for (std::size_t i = 0; i < kJointCount; ++i) q[i] = v[i];
  return q;
}

void requireWithinLimits(const Joints& q, const char* what) {
  for (std::size_t i = 0; i < kJointCount; ++i) {
    if (!std::isfinite(q[i]) || std::abs(q[i]) > kJointLimitRad[i]) {
      throw InvalidArgument(std::string("cep-sim pose: ") + what + ": joint " + std::to_string(i + 1) + " at " +
                            toShortest(q[i]) + " rad is beyond its limit of ±" +
                            toShortest(std::round(kJointLimitRad[i] * 1e4) / 1e4) + " rad");
    }
  }
}

// Flange to tool tip [m]: --tool-length, else the tool of --scenario, else the default stylus.
double toolLength(const PoseOptions& o) {
  if (o.tool_length_m >= 0.0) return o.tool_length_m;
  if (o.tool_scenario.empty()) return kStylusLengthM;
  const ToolParams tool = loadScenario(o.tool_scenario).robot_params.tool;
  return tool.kind == ToolKind::kNone ? kGripperLengthM : tool.length_m;
}

ordered_json poseJson(const ArmPoints& a) {
  ordered_json joints = ordered_json::array();
  for (const Vec3& p : a.link) joints.push_back(p);
  return {{"tip_m", a.tip},
          {"orientation_wxyz", toolOrientation(a)},
          {"tool_axis", Vec3{a.rot[6][2], a.rot[6][5], a.rot[6][8]}},
          {"flange_m", a.flange},
          {"gripper_m", a.gripper},
          {"elbow_m", a.link[3]},
          {"joints_m", joints}};
}

void printPose(const ArmPoints& a) {
  std::cout << "tool tip      " << fixedList(a.tip, 4) << " m\n"
            << "orientation   " << fixedList(toolOrientation(a), 6) << " (w x y z)\n"
            << "tool axis     " << fixedList(Vec3{a.rot[6][2], a.rot[6][5], a.rot[6][8]}, 4) << "\n"
            << "flange        " << fixedList(a.flange, 4) << " m\n"
            << "gripper       " << fixedList(a.gripper, 4) << " m (centre)\n";
  for (std::size_t i = 0; i < kJointCount; ++i) {
    std::cout << "joint " << i + 1 << "       " << fixedList(a.link[i], 4) << " m" << (i == 3 ? " (elbow)" : "")
              << "\n";
  }
}

int runFk(const PoseOptions& o) {
  const Joints q = toJoints(o.q, "fk");
  requireWithinLimits(q, "fk");
  const double tool = toolLength(o);
  const ArmPoints a = armPoints(q, tool);
  if (o.json) {
    ordered_json j{{"q_rad", q}, {"tool_length_m", tool}};
    j.update(poseJson(a));
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << "q             " << fixedList(q, 4) << " rad, tool " << fixed(tool, 3) << " m\n";
  printPose(a);
  return 0;
}

int runIk(const PoseOptions& o) {
  if (o.position.size() != 3) throw InvalidArgument("cep-sim pose ik: needs the tool tip's x y z [m]");
  const Vec3 p{o.position[0], o.position[1], o.position[2]};
  std::optional<Quat> orientation;
  if (!o.quat.empty()) {
    if (o.quat.size() != 4) throw InvalidArgument("cep-sim pose ik: --quat needs w x y z");
    orientation = Quat{o.quat[0], o.quat[1], o.quat[2], o.quat[3]};
  }
  const Joints start = o.start.empty() ? kHomeQ : toJoints(o.start, "ik --start");
  const double tool = toolLength(o);
  const IkSolution sol = solveToolPose(p, orientation, tool, start);
  const ArmPoints a = armPoints(sol.q, tool);
  if (o.json) {
    ordered_json j{{"q_rad", sol.q},
                   {"position_error_m", sol.position_error_m},
                   {"orientation_error_rad", sol.orientation_error_rad},
                   {"tool_length_m", tool}};
    j.update(poseJson(a));
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << "q             " << fixedList(sol.q, 6) << " rad\n"
            << "residual      " << toShortest(sol.position_error_m) << " m"
            << (orientation ? ", " + toShortest(sol.orientation_error_rad) + " rad" : std::string(" (position only)"))
            << "\n";
  printPose(a);
  return 0;
}

int runClearance(const PoseOptions& o) {
  const Scenario s = loadScenario(o.scenario);
  std::vector<BodyClearance> pairs;
  std::string where;
  ordered_json at;
  if (!o.at_q.empty()) {
    const Joints q = toJoints(o.at_q, "clearance --q");
    requireWithinLimits(q, "clearance --q");
    pairs = armClearance(s, q, o.range_m);
    where = "at q = " + fixedList(q, 4) + " rad";
    at = {{"q_rad", q}};
  } else if (o.at_t >= 0.0) {
    pairs = armClearance(s, Trajectory(s.trajectory).at(o.at_t).q, o.range_m);
    where = "at t = " + toShortest(o.at_t) + " s of the trajectory";
    at = {{"t_s", o.at_t}};
  } else {
    pairs = trajectoryClearance(s, o.step_s, o.range_m);
    where = "over the trajectory (0 to " + toShortest(s.duration_s) + " s, every " + toShortest(o.step_s) + " s)";
    at = {{"trajectory_step_s", o.step_s}};
  }
  if (o.json) {
    ordered_json list = ordered_json::array();
    for (const BodyClearance& c : pairs) {
      list.push_back({{"arm_body", c.arm_body},
                      {"world_body", c.world_body},
                      {"distance_m", c.distance_m},
                      {"t_s", c.t_s},
                      {"arm_geom", c.arm_geom},
                      {"world_geom", c.world_geom}});
    }
    std::cout << ordered_json{{"scenario", o.scenario}, {"at", at}, {"range_m", o.range_m}, {"pairs", list}}.dump(2)
              << "\n";
    return 0;
  }
  std::cout << o.scenario << ": clearance of the arm to the world " << where << "; pairs within "
            << toShortest(o.range_m) << " m, closest first:\n";
  for (const BodyClearance& c : pairs) {
    char line[256];
    std::snprintf(line, sizeof(line), "  %-12s %-16s %9.4f m", c.arm_body.c_str(), c.world_body.c_str(), c.distance_m);
    std::cout << line;
    if (o.at_q.empty() && o.at_t < 0.0) std::cout << " at t = " << fixed(c.t_s, 2) << " s";
    std::cout << (c.distance_m < 0.0 ? "  OVERLAP" : "") << " (" << c.arm_geom << ", " << c.world_geom << ")\n";
  }
  if (pairs.empty()) std::cout << "  (no world body within range)\n";
  return 0;
}

}  // namespace

void addPoseCommand(CLI::App& app, PoseOptions& o) {
  o.pose = app.add_subcommand("pose", "The arm's kinematics: forward, inverse, and clearance to a scenario's world");
  o.pose->require_subcommand(1);
  o.fk = o.pose->add_subcommand("fk", "Forward kinematics: tool pose and joint positions of 7 joint angles [rad]");
  o.fk->add_option("q", o.q, "Joint angles q1..q7 [rad]")->required()->expected(7)->allow_extra_args(false);
  o.ik = o.pose->add_subcommand("ik", "Inverse kinematics: joint angles that put the tool tip at X Y Z [m]");
  o.ik->add_option("position", o.position, "Tool tip x y z [m] in the base frame")->required()->expected(3);
  o.ik->add_option("--quat", o.quat, "Tool orientation as a quaternion w x y z (default: any)")->expected(4);
  o.ik->add_option("--start", o.start, "Joint angles to start from and stay near [rad] (default: kHomeQ)")->expected(7);
  for (CLI::App* sub : {o.fk, o.ik}) {
    auto* length =
        sub->add_option("--tool-length", o.tool_length_m, "Flange to tool tip [m] (default 0.12, the stylus)");
    sub->add_option("--scenario", o.tool_scenario, "Take the tool from this scenario JSON")
        ->check(CLI::ExistingFile)
        ->excludes(length);
  }
  o.clearance = o.pose->add_subcommand(
      "clearance", "Distances between the arm's bodies and the world's (table, boxes, dummy) of a scenario");
  o.clearance->add_option("scenario", o.scenario, "Scenario JSON (docs/scenarios.md)")
      ->required()
      ->check(CLI::ExistingFile);
  auto* at_q = o.clearance->add_option("--q", o.at_q, "At these joint angles q1..q7 [rad]")->expected(7);
  o.clearance->add_option("--t", o.at_t, "At this time of the taught trajectory [s] (default: over all of it)")
      ->check(CLI::NonNegativeNumber)
      ->excludes(at_q);
  o.clearance->add_option("--step", o.step_s, "Sampling step over the trajectory [s]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  o.clearance->add_option("--range", o.range_m, "List pairs closer than this [m]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  for (CLI::App* sub : {o.fk, o.ik, o.clearance}) sub->add_flag("--json", o.json, "Machine-readable JSON output");
}

int runPoseCommand(const PoseOptions& o) {
  if (*o.fk) return runFk(o);
  if (*o.ik) return runIk(o);
  return runClearance(o);
}

}  // namespace cep::sim::cli
