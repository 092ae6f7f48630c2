#pragma once
/// @file
/// A recording played back as a robot (`cep-robotd run --replay R.csv`): frames come from
/// the file, reactions are recorded but move nothing. For testing a server without a robot.

#include <vector>

#include "cep/core/recording.hpp"
#include "cep/core/robot_interface.hpp"

namespace cep::robotd {

class ReplayRobot final : public RobotInterface {
 public:
  /// Throws InvalidArgument for a recording without frames or channels.
  explicit ReplayRobot(Recording recording);

  ChannelSet channels() const override { return recording_.channels; }
  /// The recording's own rate (what the stream declares; the daemon's speed paces it).
  double sampleRateHz() const override { return rate_hz_; }
  Frame readFrame() override;
  /// Records the command (validated as a robot would).
  void apply(const ReactionCommand& command) override;
  bool running() const override { return next_ < recording_.frames.size(); }
  std::optional<double> taskProgress() const override;

  /// The commands applied, one per apply() call.
  const std::vector<ReactionCommand>& applied() const noexcept { return applied_; }

 private:
  Recording recording_;
  double rate_hz_ = 0.0;
  std::size_t next_ = 0;
  std::vector<ReactionCommand> applied_;
};

}  // namespace cep::robotd
