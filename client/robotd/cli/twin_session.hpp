#pragma once
// The twin as cep-robotd's robot: a cep::sim::Twin in closed loop that also keeps what the
// simulator knows (frames, ground truth, the commands applied), for the run's contact summary.

#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cep/core/recording.hpp"
#include "cep/robotd/robot_daemon.hpp"
#include "cep/sim/twin.hpp"

namespace cep::robotd::cli {

class TwinSession final : public RobotInterface {
 public:
  explicit TwinSession(const sim::Scenario& scenario);

  ChannelSet channels() const override { return twin_.channels(); }
  double sampleRateHz() const override { return twin_.sampleRateHz(); }
  Frame readFrame() override;
  void apply(const ReactionCommand& command) override;
  bool running() const override { return twin_.running(); }
  std::optional<double> taskProgress() const override { return twin_.taskProgress(); }

  const std::string& task() const noexcept { return scenario_.task; }
  /// Frames with the simulator's labels, events and contact forces so far.
  Recording recording() const;
  /// One line per contact event: its true class, when it started, the reactions applied
  /// during it (and 0.5 s after) with their delay from its onset, its peak contact force.
  void printContacts(const DaemonSummary& summary, std::ostream& out) const;
  nlohmann::json contactsJson(const DaemonSummary& summary) const;

 private:
  struct Applied {
    double t = 0.0;
    Reaction reaction = Reaction::kContinue;
  };
  sim::Scenario scenario_;
  sim::Twin twin_;
  Recording recording_;
  double last_t_ = 0.0;
  std::vector<Applied> changes_;  // reaction changes as applied, with the robot time
};

}  // namespace cep::robotd::cli
