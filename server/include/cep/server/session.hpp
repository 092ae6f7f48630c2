#pragma once
/// @file
/// One robot stream of the classifier server, without the gRPC around it: the frame layout
/// the robot declared, its ContactEventPipeline, sequence accounting, the hot swap (a new
/// model's pipeline runs in shadow on the live frames until its window is full, then takes
/// over at a frame boundary, once the running reaction policy is nominal or in the same state
/// as the new one, so a swap never releases a stop), and the contact events and reaction changes Watch reports.
///
/// Not thread-safe: one thread at a time (the stream's reactor holds the session's own lock).
/// The counters in `stats()` may be read from any thread. process() allocates nothing and does
/// no I/O on an accepted frame; a rejected frame allocates its error text, and adopting a new
/// model builds its pipeline once.

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>

#include "cep/core/contact_event_pipeline.hpp"
#include "cep/core/frame_layout.hpp"
#include "cep/core/reaction_policy.hpp"
#include "cep/server/served_model.hpp"

namespace cep::server {

/// What a robot declares when it opens a stream (after the server checked it).
struct SessionSpec {
  std::string session_id;
  std::string robot_id;
  std::string task;        ///< "" = none
  FrameLayout layout;      ///< the order of each frame's values
  double sample_rate_hz = 0.0;  ///< [Hz]
  bool pinned = false;     ///< keep the first model; never swap
  ReactionPolicyConfig policy;
  bool start_stopped = false;  ///< the policy starts Stopped (ReactionPolicy::hold())
};

/// One frame as it arrives.
struct FrameIn {
  std::uint64_t seq = 0;
  double t = 0.0;                    ///< [s]
  std::span<const double> values;    ///< in SessionSpec::layout order
};

/// The server's answer for one frame.
struct SessionVerdict {
  std::uint64_t seq = 0;
  double t = 0.0;                    ///< [s] the frame's time
  PipelineStep step;                 ///< label, probabilities, detection, reaction (the last accepted frame's when rejected)
  PolicyState policy_state = PolicyState::kNominal;
  std::int64_t model_version = 0;    ///< the version that made the verdict
  std::uint64_t dropped_before = 0;  ///< sequence numbers skipped just before this frame
  std::string error;                 ///< non-empty: the frame was rejected, why
};

/// A run of frames the detector flags (Watch's contact events).
struct ContactEventInfo {
  std::uint64_t start_seq = 0;
  double start_t = 0.0;              ///< [s] first flagged frame
  std::uint64_t end_seq = 0;         ///< last flagged frame so far
  double end_t = 0.0;                ///< [s]
  ContactClass label = ContactClass::kNone;  ///< first verdict other than none in the event
  double onset_to_verdict_s = -1.0;  ///< [s] from start_t to that verdict; -1 = none yet
  double peak_tau_ext_norm_nm = 0.0; ///< [Nm] largest ‖τ_ext‖
  double peak_force_n = 0.0;         ///< [N] largest ‖(fx, fy, fz)‖
  double peak_torque_nm = 0.0;       ///< [Nm] largest ‖(mx, my, mz)‖
  Reaction reaction = Reaction::kContinue;  ///< strongest reaction during the event
};

/// A completed model switch of a session.
struct ModelSwitch {
  std::int64_t from_version = 0;
  std::int64_t to_version = 0;
  std::uint64_t at_seq = 0;              ///< first verdict by to_version
  std::uint64_t shadow_started_seq = 0;  ///< the new pipeline saw every frame from this one
};

/// What a session reports besides verdicts. Called on the session's thread, rarely (events,
/// not frames); implementations must not block.
class SessionObserver {
 public:
  virtual ~SessionObserver() = default;
  virtual void contactStarted(const ContactEventInfo& event) = 0;
  virtual void contactEnded(const ContactEventInfo& event) = 0;
  virtual void reactionChanged(const SessionVerdict& verdict, Reaction from) = 0;
  virtual void modelSwitched(const ModelSwitch& change) = 0;
  /// A new version cannot run on this session (channels, reference); the old one keeps serving.
  virtual void switchRefused(std::int64_t version, const std::string& why) = 0;
};

/// Counters of one session, readable from any thread (relaxed; exact once the session is idle).
struct SessionStats {
  std::atomic<std::uint64_t> frames{0};
  std::atomic<std::uint64_t> rejected{0};
  std::atomic<std::uint64_t> dropped{0};
  std::array<std::atomic<std::uint64_t>, kContactClassCount> verdicts{};  ///< accepted frames by label
  std::array<std::atomic<std::uint64_t>, 4> reactions{};                 ///< accepted frames by Reaction
  std::atomic<std::int64_t> model_version{0};
  std::atomic<std::uint8_t> policy_state{0};
  std::atomic<std::uint8_t> label{0};
  std::atomic<std::uint8_t> reaction{0};
  std::atomic<double> frame_rate_hz{0.0};  ///< [Hz] over the last second of robot time
};

class Session {
 public:
  /// Builds the session's pipeline for `model`. `source` (may be null, and is ignored when
  /// pinned) tells of newer active versions; `reference` is the task's reference run (null
  /// when the task has none; required by DBM/HYBRID models); `observer` may be null.
  /// Throws InvalidArgument when the model cannot run on the stream (missing channels, sample
  /// rate, reference), naming why.
  Session(SessionSpec spec, std::shared_ptr<const ServedModel> model, const ModelSource* source,
          std::shared_ptr<const TaskReference> reference, SessionObserver* observer);

  /// Answers one frame into `out` (see SessionVerdict). Never throws for bad frames.
  void process(const FrameIn& in, SessionVerdict& out);
  /// An operator's resume: re-arms the reaction policy (the window is kept). Returns the
  /// policy state it released.
  PolicyState resume() noexcept;
  /// The running pipeline's policy state.
  PolicyState policyState() const noexcept;
  /// The switch made by the last process() call, if any (then cleared).
  std::optional<ModelSwitch> takeSwitch() noexcept;
  /// The contact event in progress, if any (a stream that ends inside one reports it ended).
  std::optional<ContactEventInfo> openEvent() const noexcept;

  const SessionSpec& spec() const noexcept { return spec_; }
  const ServedModel& model() const noexcept { return *model_; }
  const TaskReference* reference() const noexcept { return reference_.get(); }
  const SessionStats& stats() const noexcept { return stats_; }

 private:
  std::unique_ptr<ContactEventPipeline> makePipeline(const ServedModel& model) const;
  void reject(SessionVerdict& out, std::string why);
  void adoptNewerModel(std::uint64_t seq);
  void advanceShadow(std::uint64_t seq);
  void track(const SessionVerdict& out);

  SessionSpec spec_;
  std::shared_ptr<const ServedModel> model_;
  std::unique_ptr<ContactEventPipeline> pipeline_;
  const ModelSource* source_;
  std::uint64_t seen_generation_ = 0;
  std::shared_ptr<const TaskReference> reference_;
  SessionObserver* observer_;

  std::shared_ptr<const ServedModel> shadow_model_;
  std::unique_ptr<ContactEventPipeline> shadow_;
  std::uint64_t shadow_started_seq_ = 0;
  std::int64_t refused_version_ = 0;  // a version this stream cannot run (reported once)
  std::optional<ModelSwitch> switched_;

  Frame frame_;
  bool have_seq_ = false;
  std::uint64_t last_seq_ = 0;
  bool started_ = false;   // an accepted frame was seen
  double t0_ = 0.0;        // [s] the first accepted frame's time (reference alignment origin)
  bool in_event_ = false;
  ContactEventInfo event_;
  Reaction last_reaction_ = Reaction::kContinue;
  double rate_window_t_ = 0.0;
  std::uint64_t rate_window_frames_ = 0;
  SessionStats stats_;
};

}  // namespace cep::server
