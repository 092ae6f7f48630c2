#pragma once
/// @file
/// The reaction stage of the Contact Event Pipeline (SPEC §1, thesis §2.1.1): turns the
/// per-frame contact verdicts of one stream into commands for the robot — continue,
/// compliant (lowered joint stiffness), stop, or retract (back off, then hold) — and
/// recognises a short tap while stopped as "resume".
///
/// CEP runs on top of the robot's certified safety functions and never replaces them:
/// these commands make the robot react earlier and more appropriately, but the robot's own
/// power and force limiting and collision thresholds stay enabled.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "cep/core/contact_class.hpp"
#include "cep/core/frame.hpp"

namespace cep {

/// What the robot should do (SPEC §1 reaction column).
enum class Reaction : std::uint8_t {
  kContinue = 0,   ///< keep executing the task with nominal stiffness
  kCompliant = 1,  ///< keep executing with joint stiffness lowered to ReactionCommand::stiffness_scale
  kStop = 2,       ///< stop and hold the current position
  kRetract = 3,    ///< move along ReactionCommand::retract_direction, then hold
};

/// The stable names: continue, compliant, stop, retract.
constexpr std::string_view toString(Reaction r) noexcept {
  switch (r) {
    case Reaction::kContinue: return "continue";
    case Reaction::kCompliant: return "compliant";
    case Reaction::kStop: return "stop";
    case Reaction::kRetract: return "retract";
  }
  return "unknown";
}

/// Parses a name written by toString(Reaction); nullopt for anything else.
constexpr std::optional<Reaction> parseReaction(std::string_view name) noexcept {
  for (Reaction r : {Reaction::kContinue, Reaction::kCompliant, Reaction::kStop, Reaction::kRetract}) {
    if (toString(r) == name) return r;
  }
  return std::nullopt;
}

/// How a stream reacts to each contact class. Plain value; validate() before use
/// (the ReactionPolicy constructor does).
struct ReactionPolicyConfig {
  Reaction on_collision = Reaction::kStop;     ///< kStop or kRetract
  Reaction on_control = Reaction::kCompliant;  ///< kCompliant or kContinue
  Reaction on_task = Reaction::kContinue;      ///< kContinue, or kStop for cells that forbid task contact
  double compliant_stiffness_scale = 0.2;      ///< fraction of nominal joint stiffness while compliant, (0, 1]
  double compliant_hold_s = 0.5;   ///< [s] stay compliant this long after the last control_contact verdict, >= 0
  double retract_duration_s = 0.2;     ///< [s] length of the back-off motion before holding, > 0
  double retract_speed_rad_s = 0.1;    ///< [rad/s] joint-space speed of the back-off, > 0
  double retract_min_torque_nm = 0.5;  ///< [Nm] below this norm of tau_ext no relief direction exists: plain stop, >= 0
  bool tap_to_resume = true;           ///< a short control contact while stopped resumes the task
  double tap_max_s = 0.3;              ///< [s] a tap is a control_contact verdict run shorter than this, > 0
  double tap_min_s = 0.0;              ///< [s] and at least this long (debounce), in [0, tap_max_s)

  /// Throws InvalidArgument naming the first field that is out of range or not finite.
  void validate() const;

  bool operator==(const ReactionPolicyConfig&) const = default;
};

/// State of a ReactionPolicy.
enum class PolicyState : std::uint8_t {
  kNominal = 0,     ///< executing with nominal stiffness
  kCompliant = 1,   ///< executing with lowered stiffness (a control contact is on or just ended)
  kRetracting = 2,  ///< backing off after a collision
  kStopped = 3,     ///< holding after a collision (or a forbidden task contact); waits for a tap or reset()
};

/// The stable names: nominal, compliant, retracting, stopped.
constexpr std::string_view toString(PolicyState s) noexcept {
  switch (s) {
    case PolicyState::kNominal: return "nominal";
    case PolicyState::kCompliant: return "compliant";
    case PolicyState::kRetracting: return "retracting";
    case PolicyState::kStopped: return "stopped";
  }
  return "unknown";
}

/// The command for one frame. Plain value.
struct ReactionCommand {
  Reaction reaction = Reaction::kContinue;
  double stiffness_scale = 1.0;  ///< multiply the nominal joint stiffness by this, (0, 1]
  std::array<double, kJointCount> retract_direction{};  ///< unit joint-space direction (only for kRetract), relieving tau_ext
  double retract_speed_rad_s = 0.0;  ///< [rad/s] speed along retract_direction (only for kRetract), else 0
  bool resumed = false;  ///< true on the one update where a stop was released by a tap

  bool operator==(const ReactionCommand&) const = default;
};

/// The reaction state machine of one robot stream.
///
/// - Nominal: none → continue; task_contact → on_task; control_contact → on_control
///   (kCompliant enters Compliant); collision → on_collision.
/// - Compliant: control verdicts keep it compliant; compliant_hold_s after the last one it
///   returns to Nominal. Collision (or a task contact with on_task = kStop) stops as from Nominal.
/// - Collision with on_collision = kRetract and |tau_ext| >= retract_min_torque_nm: Retracting
///   for retract_duration_s along tau_ext / |tau_ext| (latched at the collision frame: moving
///   with the external torque yields to the contact), then Stopped. Otherwise straight to Stopped.
///   Verdicts during the back-off do not extend or redirect it.
/// - Stopped: every verdict gives kStop, except a tap, which resumes (resumed = true, Nominal,
///   kContinue). A tap is a run of control_contact verdicts preceded by a none/task_contact
///   verdict received while Stopped and ended by the next none/task_contact verdict; its length
///   (from its first control verdict to the verdict that ends it) must be in
///   [tap_min_s, tap_max_s). Requiring a quiet verdict first means neither the verdict that
///   caused the stop nor a control-looking tail of the same collision can count as a tap. A
///   collision while stopped cancels a tap in progress and requires a quiet verdict again.
///
/// Not thread-safe (one object per stream); update() allocates nothing except when it throws.
class ReactionPolicy {
 public:
  /// Throws InvalidArgument when the configuration is invalid (see ReactionPolicyConfig::validate).
  explicit ReactionPolicy(const ReactionPolicyConfig& config = {});

  /// Feeds the verdict for the frame at time t [s] (non-decreasing across calls) with that
  /// frame's tau_ext [Nm]; returns the command for the robot. Throws InvalidArgument, leaving
  /// the state unchanged, when t or tau_ext is not finite or t is earlier than the previous t.
  ReactionCommand update(double t, ContactClass verdict, const std::array<double, kJointCount>& tau_ext);

  /// Current state.
  PolicyState state() const noexcept { return state_; }

  /// Back to Nominal with no history (also forgets the last time, so a new stream may start
  /// at any t). This is the operator's explicit resume when tap_to_resume is off.
  void reset() noexcept;
  /// Into Stopped, as after a collision: kStop until a tap (which needs a quiet verdict first)
  /// or reset(). For a stream that must not set the robot moving by itself (a daemon
  /// reconnecting after a fail-safe stop).
  void hold() noexcept;

  /// The configuration this policy was built with.
  const ReactionPolicyConfig& config() const noexcept { return config_; }

 private:
  ReactionCommand fromNominal(double t, ContactClass verdict, const std::array<double, kJointCount>& tau_ext);
  ReactionCommand fromCompliant(double t, ContactClass verdict, const std::array<double, kJointCount>& tau_ext);
  ReactionCommand fromRetracting(double t);
  ReactionCommand fromStopped(double t, ContactClass verdict);
  ReactionCommand startStop(double t, Reaction reaction, const std::array<double, kJointCount>& tau_ext);
  ReactionCommand enterStopped();
  ReactionCommand compliantCommand() const;
  ReactionCommand retractCommand() const;

  ReactionPolicyConfig config_;
  PolicyState state_ = PolicyState::kNominal;
  bool has_time_ = false;
  double last_t_ = 0.0;                                  ///< [s] time of the previous update
  double last_control_t_ = 0.0;                          ///< [s] last control verdict (Compliant)
  double retract_start_t_ = 0.0;                         ///< [s] collision frame that started the back-off
  std::array<double, kJointCount> retract_direction_{};  ///< unit direction latched at retract_start_t_
  bool tap_armed_ = false;        ///< a quiet verdict was seen while Stopped, so a tap may start
  bool tap_in_progress_ = false;  ///< a control run that started while armed is under way
  double tap_start_t_ = 0.0;      ///< [s] first control verdict of that run
};

}  // namespace cep
