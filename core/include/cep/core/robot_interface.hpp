#pragma once
/// @file
/// The seam between CEP and a robot: the robot daemon reads frames and applies reactions
/// through this interface only. The MuJoCo twin (`cep::sim::Twin`) implements it, and so
/// would an adapter for a real arm (libfranka, KUKA FRI, ...). Tests fake it.

#include <optional>

#include "cep/core/frame.hpp"
#include "cep/core/reaction_policy.hpp"

namespace cep {

/// A robot executing a task. Implementations are not required to be thread-safe: one
/// daemon thread owns the robot. Units as in Frame and ReactionCommand.
class RobotInterface {
 public:
  virtual ~RobotInterface() = default;

  /// Channels the robot provides (a robot without a wrist sensor has no wrench).
  virtual ChannelSet channels() const = 0;
  /// Rate at which readFrame() delivers frames [Hz].
  virtual double sampleRateHz() const = 0;
  /// Waits for (real robot) or simulates up to (twin) the next sample and returns it.
  /// Throws cep::Error if the robot fails.
  virtual Frame readFrame() = 0;
  /// Applies a reaction to the robot's controller from the next control cycle on:
  /// continue, compliant (stiffness scale), stop and hold, retract along a direction.
  /// Throws InvalidArgument for a non-finite or out-of-range command.
  virtual void apply(const ReactionCommand& command) = 0;
  /// False once the task's trajectory is finished (or the robot was shut down).
  virtual bool running() const = 0;
  /// How far the task has come, in [0, 1], if the robot knows (for the operator's display).
  virtual std::optional<double> taskProgress() const { return std::nullopt; }
};

}  // namespace cep
