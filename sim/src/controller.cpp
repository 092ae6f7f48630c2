#include "cep/sim/controller.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "cep/core/error.hpp"

namespace cep::sim {

Joints impedanceTorque(const Joints& stiffness, const Joints& damping, const Joints& q_d, const Joints& qd_d,
                       const Joints& q, const Joints& qd, const Joints& feedforward, const Joints& tau_max) noexcept {
  Joints tau{};
  for (std::size_t i = 0; i < kJointCount; ++i) {
    const double t = stiffness[i] * (q_d[i] - q[i]) + damping[i] * (qd_d[i] - qd[i]) + feedforward[i];
    tau[i] = std::clamp(t, -tau_max[i], tau_max[i]);
  }
  return tau;
}

Joints impedanceDamping(const Joints& stiffness, double damping_ratio, const Joints& inertia_diagonal) noexcept {
  Joints d{};
  for (std::size_t i = 0; i < kJointCount; ++i) {
    d[i] = 2.0 * damping_ratio * std::sqrt(std::max(0.0, stiffness[i] * inertia_diagonal[i]));
  }
  return d;
}

void ReactionGovernor::apply(const ReactionCommand& c, const Joints& q_measured) {
  if (!std::isfinite(c.stiffness_scale) || !(c.stiffness_scale > 0.0) || c.stiffness_scale > 1.0) {
    throw InvalidArgument("reaction command: stiffness_scale must be in (0, 1]");
  }
  if (!std::isfinite(c.retract_speed_rad_s) || c.retract_speed_rad_s < 0.0) {
    throw InvalidArgument("reaction command: retract_speed_rad_s must be finite and >= 0");
  }
  double norm2 = 0.0;
  for (double v : c.retract_direction) {
    if (!std::isfinite(v)) throw InvalidArgument("reaction command: retract_direction must be finite");
    norm2 += v * v;
  }
  for (double v : q_measured) {
    if (!std::isfinite(v)) throw InvalidArgument("reaction governor: measured q must be finite");
  }
  const bool moving = mode_ == MotionMode::kTracking;
  switch (c.reaction) {
    case Reaction::kContinue:
    case Reaction::kCompliant:
      stiffness_scale_ = c.reaction == Reaction::kCompliant ? c.stiffness_scale : 1.0;
      if (!moving) {
        mode_ = MotionMode::kTracking;
        braking_ = false;
        resume_pending_ = true;
      }
      break;
    case Reaction::kStop:
      stiffness_scale_ = 1.0;
      if (moving) {
        hold_q_ = q_measured;
        braking_ = true;
      }
      mode_ = MotionMode::kHolding;
      break;
    case Reaction::kRetract: {
      stiffness_scale_ = 1.0;
      if (moving) hold_q_ = q_measured;
      braking_ = false;
      const double norm = std::sqrt(norm2);
      if (norm < 1e-9 || c.retract_speed_rad_s == 0.0) {
        mode_ = MotionMode::kHolding;
        break;
      }
      for (std::size_t i = 0; i < kJointCount; ++i)
        retract_velocity_[i] = c.retract_direction[i] / norm * c.retract_speed_rad_s;
      mode_ = MotionMode::kRetracting;
      break;
    }
  }
}

JointTarget ReactionGovernor::step(const JointTarget& trajectory, const Joints& q, const Joints& qd,
                                   double dt) noexcept {
  JointTarget target;
  switch (mode_) {
    case MotionMode::kTracking: {
      target = trajectory;
      if (resume_pending_) {
        for (std::size_t i = 0; i < kJointCount; ++i) resume_offset_[i] = hold_q_[i] - trajectory.q[i];
        resume_left_s_ = kResumeBlendS;
        resume_pending_ = false;
      }
      if (resume_left_s_ > 0.0) {
        // Offset weight w = (1 + cos(pi s)) / 2 with s running 0 -> 1: smooth fade to the trajectory.
        const double s = 1.0 - resume_left_s_ / kResumeBlendS;
        const double w = 0.5 * (1.0 + std::cos(std::numbers::pi * s));
        const double dw = -0.5 * std::numbers::pi * std::sin(std::numbers::pi * s) / kResumeBlendS;
        for (std::size_t i = 0; i < kJointCount; ++i) {
          target.q[i] += w * resume_offset_[i];
          target.qd[i] += dw * resume_offset_[i];
        }
        resume_left_s_ -= dt;
      }
      trajectory_time_ += dt;
      break;
    }
    case MotionMode::kHolding:
      if (braking_) {
        double fastest = 0.0;
        for (double v : qd) fastest = std::max(fastest, std::abs(v));
        hold_q_ = q;
        braking_ = fastest >= kBrakeReleaseRadS;
      }
      target.q = hold_q_;
      break;
    case MotionMode::kRetracting:
      for (std::size_t i = 0; i < kJointCount; ++i) {
        // Software limit: a joint that would pass it stops there; the others go on.
        const double bound = kJointLimitRad[i] - kRetractLimitMarginRad;
        const double next = hold_q_[i] + retract_velocity_[i] * dt;
        if ((retract_velocity_[i] > 0.0 && next > bound) || (retract_velocity_[i] < 0.0 && next < -bound)) {
          hold_q_[i] = std::abs(hold_q_[i]) >= bound ? hold_q_[i] : std::copysign(bound, retract_velocity_[i]);
          retract_velocity_[i] = 0.0;
        }
      }
      target.q = hold_q_;
      target.qd = retract_velocity_;
      for (std::size_t i = 0; i < kJointCount; ++i) hold_q_[i] += retract_velocity_[i] * dt;
      break;
  }
  return target;
}

}  // namespace cep::sim
