#pragma once
/// @file
/// The taught trajectory (the stand-in for kinesthetic teaching) and the force profiles of
/// human hand interactions. Pure functions of their inputs: no state, no randomness.

#include <vector>

#include "cep/sim/scenario.hpp"

namespace cep::sim {

/// Commanded joint state at one instant.
struct JointState {
  Joints q{};    ///< joint angles [rad]
  Joints qd{};   ///< joint velocities [rad/s]
  Joints qdd{};  ///< joint accelerations [rad/s^2]

  bool operator==(const JointState&) const = default;
};

/// Smooth time-parametrised path through waypoints: per joint, one quintic Hermite segment
/// between consecutive waypoints, with the knot velocity from a monotone (PCHIP-like) rule
/// and zero knot acceleration. Properties (tested): C2-continuous (position, velocity and
/// acceleration continuous); zero velocity and acceleration at the first and last waypoint;
/// passes exactly through every waypoint at its time; per joint, every segment is monotone,
/// so the path never leaves [min, max] of the segment's two waypoints (no overshoot; a
/// repeated waypoint is an exact pause); a two-waypoint path is the minimum-jerk profile.
/// Before the first waypoint it holds the first, after the last it holds the last (zero
/// velocity and acceleration). Immutable after construction, so thread-safe.
class Trajectory {
 public:
  /// Throws cep::InvalidArgument for fewer than 2 waypoints, non-finite values or times
  /// that do not strictly increase (the message names the waypoint index).
  explicit Trajectory(std::vector<Waypoint> waypoints);

  /// State at time t [s]; NaN is treated as before the start. Allocation-free.
  JointState at(double t_s) const noexcept;
  /// Time of the last waypoint [s] (the path ends there and holds).
  double duration() const noexcept;
  /// The waypoints, as given.
  const std::vector<Waypoint>& waypoints() const noexcept;

 private:
  std::vector<Waypoint> waypoints_;
  std::vector<Joints> knot_qd_;  ///< velocity at each waypoint [rad/s]
};

/// Hand force magnitude of an interaction at time t [N]: 0 before start_s and from
/// start_s + duration_s on, a raised-cosine rise over rise_s to peak_n, flat at peak_n, a
/// raised-cosine fall over rise_s (continuous with continuous first derivative). kTap uses
/// rise = duration/2 (no flat part); a rise_s longer than duration/2 is treated as
/// duration/2. kGuide has the same magnitude profile. Never negative. Thread-safe.
double forceMagnitude(const Interaction& i, double t_s) noexcept;

/// World-frame force vector [N]: forceMagnitude × the normalised direction (kPull: −direction;
/// kGuide: the direction turns about world z by turn_rad × a quintic smoothstep of the
/// interaction's elapsed fraction, so it turns smoothly by the full turn_rad over the
/// interaction). Zero when the direction has zero length. Thread-safe.
Vec3 interactionForce(const Interaction& i, double t_s) noexcept;

}  // namespace cep::sim
