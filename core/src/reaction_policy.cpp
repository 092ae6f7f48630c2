#include "cep/core/reaction_policy.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "cep/core/error.hpp"

namespace cep {
namespace {

[[noreturn]] void badField(const char* field, const char* requirement, double value) {
  std::ostringstream msg;
  msg << "ReactionPolicyConfig." << field << " must be " << requirement << ", got " << value;
  throw InvalidArgument(msg.str());
}

[[noreturn]] void badReaction(const char* field, const char* allowed, Reaction value) {
  throw InvalidArgument(std::string("ReactionPolicyConfig.") + field + " must be " + allowed + ", got " +
                        std::string(toString(value)));
}

void requireFinite(const char* field, double v) {
  if (!std::isfinite(v)) badField(field, "finite", v);
}

void requireNonNegative(const char* field, double v) {
  requireFinite(field, v);
  if (!(v >= 0.0)) badField(field, ">= 0", v);
}

void requirePositive(const char* field, double v) {
  requireFinite(field, v);
  if (!(v > 0.0)) badField(field, "> 0", v);
}

// Norm scaled by the largest magnitude so that neither huge nor tiny torques over/underflow.
double euclideanNorm(const std::array<double, kJointCount>& v) noexcept {
  double largest = 0.0;
  for (double x : v) largest = std::max(largest, std::abs(x));
  if (largest == 0.0) return 0.0;
  double sum = 0.0;
  for (double x : v) sum += (x / largest) * (x / largest);
  return largest * std::sqrt(sum);
}

ReactionCommand continueCommand() { return ReactionCommand{}; }

ReactionCommand stopCommand() {
  ReactionCommand cmd;
  cmd.reaction = Reaction::kStop;
  return cmd;
}

}  // namespace

void ReactionPolicyConfig::validate() const {
  if (on_collision != Reaction::kStop && on_collision != Reaction::kRetract) {
    badReaction("on_collision", "stop or retract", on_collision);
  }
  if (on_control != Reaction::kCompliant && on_control != Reaction::kContinue) {
    badReaction("on_control", "compliant or continue", on_control);
  }
  if (on_task != Reaction::kContinue && on_task != Reaction::kStop) {
    badReaction("on_task", "continue or stop", on_task);
  }
  requirePositive("compliant_stiffness_scale", compliant_stiffness_scale);
  if (compliant_stiffness_scale > 1.0) badField("compliant_stiffness_scale", "in (0, 1]", compliant_stiffness_scale);
  requireNonNegative("compliant_hold_s", compliant_hold_s);
  requirePositive("retract_duration_s", retract_duration_s);
  requirePositive("retract_speed_rad_s", retract_speed_rad_s);
  requireNonNegative("retract_min_torque_nm", retract_min_torque_nm);
  requirePositive("tap_max_s", tap_max_s);
  requireNonNegative("tap_min_s", tap_min_s);
  if (!(tap_min_s < tap_max_s)) {
    std::ostringstream msg;
    msg << "ReactionPolicyConfig.tap_min_s must be < tap_max_s (" << tap_max_s << "), got " << tap_min_s;
    throw InvalidArgument(msg.str());
  }
}

ReactionPolicy::ReactionPolicy(const ReactionPolicyConfig& config) : config_(config) { config_.validate(); }

void ReactionPolicy::reset() noexcept {
  state_ = PolicyState::kNominal;
  has_time_ = false;
  last_t_ = 0.0;
  last_control_t_ = 0.0;
  retract_start_t_ = 0.0;
  retract_direction_ = {};
  tap_armed_ = false;
  tap_in_progress_ = false;
  tap_start_t_ = 0.0;
}

void ReactionPolicy::hold() noexcept {
  state_ = PolicyState::kStopped;
  tap_armed_ = false;
  tap_in_progress_ = false;
}

ReactionCommand ReactionPolicy::update(double t, ContactClass verdict, const std::array<double, kJointCount>& tau_ext) {
  if (!std::isfinite(t)) {
    throw InvalidArgument("ReactionPolicy::update: time t is " + std::string(std::isnan(t) ? "NaN" : "infinite"));
  }
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (!std::isfinite(tau_ext[j])) {
      std::ostringstream msg;
      msg << "ReactionPolicy::update at t=" << t << " s: tau_ext[" << j << "] (tau" << j + 1 << ") is "
          << (std::isnan(tau_ext[j]) ? "NaN" : "infinite");
      throw InvalidArgument(msg.str());
    }
  }
  if (has_time_ && t < last_t_) {
    std::ostringstream msg;
    msg << "ReactionPolicy::update: time went backwards from t=" << last_t_ << " s to t=" << t << " s";
    throw InvalidArgument(msg.str());
  }
  has_time_ = true;
  last_t_ = t;

  switch (state_) {
    case PolicyState::kNominal: return fromNominal(t, verdict, tau_ext);
    case PolicyState::kCompliant: return fromCompliant(t, verdict, tau_ext);
    case PolicyState::kRetracting: return fromRetracting(t);
    case PolicyState::kStopped: return fromStopped(t, verdict);
  }
  return stopCommand();  // unreachable; the safe answer if the enum were ever corrupted
}

ReactionCommand ReactionPolicy::fromNominal(double t, ContactClass verdict,
                                            const std::array<double, kJointCount>& tau_ext) {
  switch (verdict) {
    case ContactClass::kNone: return continueCommand();
    case ContactClass::kTaskContact:
      return config_.on_task == Reaction::kStop ? startStop(t, Reaction::kStop, tau_ext) : continueCommand();
    case ContactClass::kControlContact:
      if (config_.on_control != Reaction::kCompliant) return continueCommand();
      state_ = PolicyState::kCompliant;
      last_control_t_ = t;
      return compliantCommand();
    case ContactClass::kCollision: return startStop(t, config_.on_collision, tau_ext);
  }
  return startStop(t, Reaction::kStop, tau_ext);  // unknown verdict id: fail safe
}

ReactionCommand ReactionPolicy::fromCompliant(double t, ContactClass verdict,
                                              const std::array<double, kJointCount>& tau_ext) {
  switch (verdict) {
    case ContactClass::kControlContact:
      last_control_t_ = t;
      return compliantCommand();
    case ContactClass::kCollision: return startStop(t, config_.on_collision, tau_ext);
    case ContactClass::kTaskContact:
      if (config_.on_task == Reaction::kStop) return startStop(t, Reaction::kStop, tau_ext);
      break;
    case ContactClass::kNone: break;
    default: return startStop(t, Reaction::kStop, tau_ext);  // unknown verdict id: fail safe
  }
  if (t - last_control_t_ < config_.compliant_hold_s) return compliantCommand();
  state_ = PolicyState::kNominal;
  return continueCommand();
}

ReactionCommand ReactionPolicy::fromRetracting(double t) {
  if (t - retract_start_t_ < config_.retract_duration_s) return retractCommand();
  return enterStopped();
}

ReactionCommand ReactionPolicy::fromStopped(double t, ContactClass verdict) {
  switch (verdict) {
    case ContactClass::kCollision:
      tap_armed_ = false;
      tap_in_progress_ = false;
      return stopCommand();
    case ContactClass::kControlContact:
      if (tap_armed_ && !tap_in_progress_) {
        tap_in_progress_ = true;
        tap_start_t_ = t;
      }
      return stopCommand();
    case ContactClass::kNone:
    case ContactClass::kTaskContact: break;
    default:  // unknown verdict id: treat like a collision
      tap_armed_ = false;
      tap_in_progress_ = false;
      return stopCommand();
  }
  if (tap_in_progress_) {
    tap_in_progress_ = false;
    const double length = t - tap_start_t_;
    if (config_.tap_to_resume && length < config_.tap_max_s && length >= config_.tap_min_s) {
      state_ = PolicyState::kNominal;
      tap_armed_ = false;
      ReactionCommand cmd = continueCommand();
      cmd.resumed = true;
      return cmd;
    }
  }
  tap_armed_ = true;
  return stopCommand();
}

ReactionCommand ReactionPolicy::startStop(double t, Reaction reaction, const std::array<double, kJointCount>& tau_ext) {
  if (reaction == Reaction::kRetract) {
    const double norm = euclideanNorm(tau_ext);
    if (norm > 0.0 && norm >= config_.retract_min_torque_nm) {
      for (std::size_t j = 0; j < kJointCount; ++j) retract_direction_[j] = tau_ext[j] / norm;
      retract_start_t_ = t;
      state_ = PolicyState::kRetracting;
      return retractCommand();
    }
  }
  return enterStopped();
}

ReactionCommand ReactionPolicy::enterStopped() {
  state_ = PolicyState::kStopped;
  tap_armed_ = false;
  tap_in_progress_ = false;
  retract_direction_ = {};
  return stopCommand();
}

ReactionCommand ReactionPolicy::compliantCommand() const {
  ReactionCommand cmd;
  cmd.reaction = Reaction::kCompliant;
  cmd.stiffness_scale = config_.compliant_stiffness_scale;
  return cmd;
}

ReactionCommand ReactionPolicy::retractCommand() const {
  ReactionCommand cmd;
  cmd.reaction = Reaction::kRetract;
  cmd.retract_direction = retract_direction_;
  cmd.retract_speed_rad_s = config_.retract_speed_rad_s;
  return cmd;
}

}  // namespace cep
