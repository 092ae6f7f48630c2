#pragma once
/// @file
/// The robot twin: a MuJoCo simulation of the scenario's arm and world behind
/// cep::RobotInterface, with the simulator's own ground truth, and an open-loop recorder.

#include <memory>
#include <optional>
#include <vector>

#include "cep/core/contact_class.hpp"
#include "cep/core/recording.hpp"
#include "cep/core/robot_interface.hpp"
#include "cep/sim/controller.hpp"
#include "cep/sim/scenario.hpp"

namespace cep::sim {

/// Ground truth of one frame from the simulator's knowledge (SPEC §3, §7).
struct GroundTruth {
  /// Class of the frame: robot touching the dummy → collision (only the first
  /// kCollisionLabelS of a collision event; the rest of that event is nullopt = unlabelled);
  /// a hand force → control_contact; table or boxes → task_contact; priority
  /// collision > control > task; none without contact.
  std::optional<ContactClass> label = ContactClass::kNone;
  int event = 0;                 ///< contact episode id (any class) counted from 1; 0 = no contact
  double contact_force_n = 0.0;  ///< |total robot–environment contact force| + |hand forces| [N]

  bool operator==(const GroundTruth&) const = default;
};

/// Length of the labelled initial impact of a collision event [s] (SPEC §7).
inline constexpr double kCollisionLabelS = 0.2;
/// Contact gaps shorter than this keep the same event id [s] (a bouncing impact is one event).
inline constexpr double kEventGapS = 0.05;
/// A contact class is active while its normal force exceeds this [N] (a hand force: > 0).
inline constexpr double kContactActiveN = 0.2;

/// The MuJoCo twin of a 7-DoF cobot running one scenario: joint impedance control with
/// gravity/Coriolis compensation from an imperfect model, unmodelled friction in the plant,
/// sensing as a real arm (tau_ext estimate, wrist F/T with compensation errors, noise, bias,
/// filters), human hand forces and reactions. Deterministic for a given scenario and seed.
/// Not thread-safe; one Twin per thread (Twins are independent).
class Twin final : public RobotInterface {
 public:
  /// Builds and compiles the models. Throws InvalidArgument for a scenario the twin cannot run
  /// (physics rate not an integer multiple of the sample rate, fewer than 2 waypoints, an
  /// interaction on a body the model lacks, a dummy that overlaps the arm at t = 0: the message
  /// names the dummy's body and geom, the arm's, and the depth [mm]) and ModelError if MuJoCo
  /// rejects the model.
  explicit Twin(const Scenario& scenario);
  ~Twin() override;
  Twin(const Twin&) = delete;
  Twin& operator=(const Twin&) = delete;

  /// Every channel of SPEC §2.
  ChannelSet channels() const override;
  /// The scenario's sample rate [Hz].
  double sampleRateHz() const override;
  /// Simulates up to the next sample and returns its frame (t = simulated time [s]).
  /// Throws Error if the simulation diverges (non-finite state).
  Frame readFrame() override;
  /// Applies a reaction from the next control cycle on (see ReactionGovernor). Throws InvalidArgument.
  void apply(const ReactionCommand& command) override;
  /// False once the simulated time reaches the scenario's duration.
  bool running() const override;
  /// Trajectory time over the taught trajectory's duration, in [0, 1] (it stands still while
  /// the arm is stopped or retracting).
  std::optional<double> taskProgress() const override;

  /// Ground truth of the last frame returned by readFrame().
  const GroundTruth& groundTruth() const noexcept;
  /// The controller's reference state machine (mode, trajectory time, stiffness scale).
  const ReactionGovernor& governor() const noexcept;
  /// True joint velocities [rad/s] of the plant now (not measured: simulator knowledge).
  Joints jointVelocity() const noexcept;
  /// True position of the tool tip in the base frame now [m].
  Vec3 toolTipPosition() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Runs a whole scenario open loop (no reactions) and returns its recording: every channel,
/// label/event/contact_force columns, metadata robot, task, kind, sample_rate_hz, contacts
/// (number of events), interactions (events a person takes part in), reference (if set), seed,
/// duration_s, scenario, and role (if the scenario sets it). Throws as Twin.
Recording runScenario(const Scenario& scenario);

/// One contact event of a recording's ground truth (its `event` column).
struct ContactEpisode {
  int event = 0;                       ///< event id (1, 2, ...)
  std::vector<ContactClass> classes;   ///< the labels its samples carry, in order of first appearance
  double start_s = 0.0;                ///< time of its first sample [s]
  double end_s = 0.0;                  ///< time of its last sample [s]
  double peak_force_n = 0.0;           ///< largest `contact_force` in it [N] (0 without that column)

  bool operator==(const ContactEpisode&) const = default;
};

/// The contact events of a recording, in order of their ids: when each starts and ends, its
/// classes and its peak contact force. Empty when the recording has no `event` column.
std::vector<ContactEpisode> contactEpisodes(const Recording& recording);

/// Gives the samples of a short contact gap inside one event (0 between two runs of the same
/// id) that event's id, and its label when the label is the same on both sides. runScenario
/// applies it; it is exposed for tests.
void bridgeEventGaps(Recording& recording);

}  // namespace cep::sim
