#pragma once
/// @file
/// The twin's joint impedance controller (thesis eq. 2.2) and how the reactions of SPEC §1
/// act on it. The dynamics terms (gravity, Coriolis, inertia) come from the controller's own,
/// deliberately imperfect model; the twin evaluates them and passes them in.

#include "cep/core/reaction_policy.hpp"
#include "cep/sim/scenario.hpp"

namespace cep::sim {

/// tau = K (q_d - q) + D (qd_d - qd) + feedforward, each joint saturated at ±tau_max.
/// feedforward is the model's c̃(q, qd) + g̃(q) [+ M̃ qdd_d]. Pure; [N·m], [rad], [rad/s].
Joints impedanceTorque(const Joints& stiffness, const Joints& damping, const Joints& q_d, const Joints& qd_d,
                       const Joints& q, const Joints& qd, const Joints& feedforward, const Joints& tau_max) noexcept;

/// Joint damping D_j = 2 ζ sqrt(K_j m_jj) for stiffness K_j [N·m/rad] and the joint-space
/// inertia diagonal m_jj [kg·m²]; [N·m·s/rad]. Pure.
Joints impedanceDamping(const Joints& stiffness, double damping_ratio, const Joints& inertia_diagonal) noexcept;

/// What the reference of the controller is doing.
enum class MotionMode : std::uint8_t {
  kTracking,    ///< following the taught trajectory (trajectory time advances)
  kHolding,     ///< stopped: holding a fixed joint position, trajectory time frozen
  kRetracting,  ///< backing off along a joint direction, trajectory time frozen
};

/// The desired joint motion of one control cycle.
struct JointTarget {
  Joints q{};    ///< [rad]
  Joints qd{};   ///< [rad/s]
  Joints qdd{};  ///< [rad/s²]
};

/// Turns ReactionCommands into the controller's reference: freezes and resumes the trajectory
/// time, holds, retracts, scales the stiffness. Plain state machine, not thread-safe.
///
/// - kStop while tracking: brake (the target follows the measured position, so only the
///   damping acts and the arm does not spring back into what it hit) until every joint is
///   slower than kBrakeReleaseRadS, then hold the position reached. While retracting or
///   holding: hold the current target.
/// - kRetract: the target moves along retract_direction at retract_speed_rad_s for as long as
///   kRetract commands arrive (the policy sends them for its retract duration), then a kStop holds.
///   A joint whose target would pass kRetractLimitMarginRad inside its position limit
///   (kJointLimitRad) stops there while the others go on; a target already beyond it is not
///   moved further out (nor pulled back).
/// - kContinue / kCompliant while holding or retracting: resume the trajectory from the time it
///   was frozen at; the offset between the hold position and the trajectory fades out over
///   kResumeBlendS. kCompliant sets the stiffness scale, every other command resets it to 1.
class ReactionGovernor {
 public:
  /// Fade time of the hold-to-trajectory offset after a resume [s].
  static constexpr double kResumeBlendS = 0.5;
  /// A retract keeps joint targets this far inside the position limits [rad] (5°, a software
  /// limit inside the mechanical one, as robot controllers set them).
  static constexpr double kRetractLimitMarginRad = 0.08726646259971647;
  /// Joint speed below which a braking stop latches its hold position [rad/s].
  static constexpr double kBrakeReleaseRadS = 0.05;

  /// Applies a command given the measured joint angles [rad]. Throws InvalidArgument (state
  /// unchanged) for a non-finite field, stiffness_scale outside (0, 1] or a negative speed.
  void apply(const ReactionCommand& command, const Joints& q_measured);

  /// The target for this cycle: `trajectory` is the taught trajectory's state at
  /// trajectoryTime() (ignored unless tracking), q and qd the measured joint angles [rad] and
  /// speeds [rad/s]. Then advances the governor by dt [s].
  JointTarget step(const JointTarget& trajectory, const Joints& q, const Joints& qd, double dt) noexcept;
  /// True while a stop is braking (before its hold position is latched).
  bool braking() const noexcept { return braking_; }

  /// Trajectory time [s]: advances only while tracking.
  double trajectoryTime() const noexcept { return trajectory_time_; }
  /// Current mode.
  MotionMode mode() const noexcept { return mode_; }
  /// Stiffness scale in (0, 1] of the last command.
  double stiffnessScale() const noexcept { return stiffness_scale_; }

 private:
  MotionMode mode_ = MotionMode::kTracking;
  double trajectory_time_ = 0.0;
  double stiffness_scale_ = 1.0;
  Joints hold_q_{};
  Joints retract_velocity_{};
  Joints resume_offset_{};
  double resume_left_s_ = 0.0;
  bool braking_ = false;
  bool resume_pending_ = false;  // offset to be computed from the first trajectory sample after a resume
};

}  // namespace cep::sim
