#include "cep/robotd/replay_robot.hpp"

#include <cmath>

#include "cep/core/error.hpp"

namespace cep::robotd {

ReplayRobot::ReplayRobot(Recording recording) : recording_(std::move(recording)) {
  if (recording_.frames.empty()) throw InvalidArgument("replay: the recording has no frames");
  if (recording_.channels.columnNames().empty()) throw InvalidArgument("replay: the recording has no channels");
  rate_hz_ = recording_.sampleRateHz();
  applied_.reserve(recording_.frames.size());
}

Frame ReplayRobot::readFrame() {
  if (next_ >= recording_.frames.size()) throw Error("replay: past the recording's last frame");
  return recording_.frames[next_++];
}

void ReplayRobot::apply(const ReactionCommand& command) {
  if (!std::isfinite(command.stiffness_scale) || command.stiffness_scale <= 0.0 || command.stiffness_scale > 1.0) {
    throw InvalidArgument("replay: stiffness_scale must be in (0, 1]");
  }
  if (!std::isfinite(command.retract_speed_rad_s) || command.retract_speed_rad_s < 0.0) {
    throw InvalidArgument("replay: retract_speed_rad_s must be finite and >= 0");
  }
  applied_.push_back(command);
}

std::optional<double> ReplayRobot::taskProgress() const {
  return static_cast<double>(next_) / static_cast<double>(recording_.frames.size());
}

}  // namespace cep::robotd
