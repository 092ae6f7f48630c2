#pragma once
/// @file
/// The run-time Contact Event Pipeline (thesis Alg. 2): per frame, features over the
/// sliding window, contact event detection (TBM/DBM/HYBRID), contact type classification
/// by the SVM when a contact is flagged, and the reaction policy.
///
/// Split as in Pinocchio / TF Serving: a PipelineModel is immutable and shared by every
/// stream (hold it by shared_ptr so a hot swap never frees it under a running stream);
/// each stream owns a ContactEventPipeline built from it, which preallocates all its
/// scratch space, so process() allocates nothing.

#include <array>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "cep/core/contact_class.hpp"
#include "cep/core/fast_svm_predictor.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/model_artifact.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/reaction_policy.hpp"
#include "cep/core/recording.hpp"
#include "cep/core/verdict_filter.hpp"

namespace cep {

/// Contact type classifier (CTC): the normaliser plus the fast SVM of an artifact.
/// Immutable and thread-safe; each caller brings its own Workspace.
class ContactTypeClassifier {
 public:
  /// Per-caller scratch space (normalised features, SVM workspace, probabilities).
  struct Workspace {
    std::vector<double> scaled;
    std::vector<double> probability;
    FastSvmPredictor::Workspace svm;
  };

  /// Builds from an artifact's normaliser and SVM. Throws ModelError if inconsistent.
  ContactTypeClassifier(const Normalizer& normalizer, const SvmModelData& svm);
  Workspace makeWorkspace() const;
  /// Classifies one raw (un-normalised) feature vector; writes the probability of each
  /// class, indexed by class id (0 for classes the model does not know), into `probability`.
  /// No allocation. Throws InvalidArgument on a size mismatch.
  ContactClass classify(std::span<const double> features, Workspace& ws,
                        std::array<double, kContactClassCount>& probability) const;
  std::size_t featureCount() const noexcept { return normalizer_.size(); }

 private:
  Normalizer normalizer_;
  FastSvmPredictor svm_;
};

/// The immutable, shared part of a pipeline: the artifact and its compiled classifier.
class PipelineModel {
 public:
  /// Validates the artifact and compiles its classifier. Throws ModelError.
  explicit PipelineModel(ModelArtifact artifact);
  const ModelArtifact& artifact() const noexcept { return artifact_; }
  const ContactTypeClassifier& classifier() const noexcept { return classifier_; }

 private:
  ModelArtifact artifact_;
  ContactTypeClassifier classifier_;
};

/// What the pipeline says about one frame.
struct PipelineStep {
  double t = 0.0;                 ///< frame time [s]
  bool window_ready = false;      ///< the feature window is full
  /// The contact event detector flagged this frame, or flagged one of the previous
  /// merge_gap − 1 frames (the online hold, see ContactEventPipeline).
  bool detected = false;
  bool classified = false;        ///< the SVM ran on this frame
  /// The verdict the SVM gave this frame's window alone (kNone when not classified); `verdict`
  /// is this after the event filter (VerdictFilter).
  ContactClass frame_verdict = ContactClass::kNone;
  double distance = 0.0;          ///< DBM distance d_t (0 for TBM)
  ContactClass verdict = ContactClass::kNone;
  std::array<double, kContactClassCount> probability{};  ///< SVM probabilities of this window, by class id; zeros when not classified
  ReactionCommand command;        ///< what the robot should do now
};

/// One robot stream's pipeline. Not thread-safe; one per stream.
///
/// Online hold: offline, the training events are runs of detector flags with gaps shorter
/// than the artifact's `merge_gap` bridged (eventsFromFlags), and the classifier is trained
/// on every window of those events. Online, a detector's flag is therefore held for
/// merge_gap − 1 frames after its last flagged frame, so a flag that drops out inside a
/// contact for less than merge_gap samples does not turn the verdict to `none`; every gap
/// the offline grouping bridges is bridged online too (the hold also extends the end of an
/// event by up to merge_gap − 1 frames, which the offline events do not include). TBM and
/// DBM flags are held independently; merge_gap 0 or 1 means no hold.
class ContactEventPipeline {
 public:
  /// `stream` is the channel set the robot stream provides; a stream lacking a channel the
  /// model needs is rejected (SPEC §2). `reference` is the task's free-air run, required for
  /// DBM and HYBRID models (aligned by time since the stream's first frame). Throws
  /// InvalidArgument (naming the missing columns) if the stream or the reference lacks a
  /// channel, the reference is missing or empty, or its sample rate differs from the model's.
  ContactEventPipeline(std::shared_ptr<const PipelineModel> model, const ChannelSet& stream,
                       const ReactionPolicyConfig& policy = {}, std::shared_ptr<const Recording> reference = nullptr);

  /// Processes one frame. Throws InvalidArgument (naming the field) for a NaN/infinite
  /// value in a channel the model needs, or a time that does not increase; the pipeline's
  /// state is unchanged by a rejected frame. No heap allocation on the accepted path.
  const PipelineStep& process(const Frame& frame);
  /// Forgets the stream (window, reference alignment and time origin, reaction state).
  void reset() noexcept;
  /// Aligns the reference run by time since `t0` [s] instead of since the first frame this
  /// pipeline sees: a pipeline that joins a running stream (a hot swap) aligns as the stream's
  /// first pipeline does. Takes effect if called before the first frame (or after reset()).
  void setTimeOrigin(double t0) noexcept { origin_ = t0; }
  /// Re-arms the reaction policy only (an operator's explicit resume after a stop); the
  /// feature window and reference alignment are kept.
  void resumeReactions() noexcept { policy_.reset(); }
  /// Holds the reaction policy in Stopped (ReactionPolicy::hold()); the window is kept.
  void holdReactions() noexcept { policy_.hold(); }
  /// Overrides the online hold (default: the artifact's merge_gap − 1 frames; 0 = none), e.g.
  /// to measure its effect. Takes effect from the next frame.
  void setHoldFrames(std::size_t frames) noexcept { hold_ = frames; }
  std::size_t holdFrames() const noexcept { return hold_; }
  /// Sets the event filter (default: VerdictFilterConfig{}, tau = 0.1 s). Takes effect from the next frame; the evidence
  /// gathered so far is cleared. Throws InvalidArgument for an invalid config.
  void setVerdictFilter(const VerdictFilterConfig& filter);
  const VerdictFilterConfig& verdictFilter() const noexcept { return filter_.config(); }

  const PipelineModel& model() const noexcept { return *model_; }
  const PipelineStep& last() const noexcept { return step_; }
  PolicyState policyState() const noexcept { return policy_.state(); }

 private:
  std::shared_ptr<const PipelineModel> model_;
  std::shared_ptr<const Recording> reference_;
  double reference_rate_hz_ = 0.0;
  FeatureExtractor extractor_;
  std::optional<MotionFeatureWindow> motion_;  ///< the model's planned-motion features, if it has them
  std::vector<double> classifier_features_;    ///< window then planned-motion features (motion_ only)
  ContactTypeClassifier::Workspace workspace_;
  ReactionPolicy policy_;
  PipelineStep step_;
  bool started_ = false;
  std::size_t hold_ = 0;             // frames a flag is held after the last flagged frame
  VerdictFilter filter_;
  std::size_t tbm_since_ = kNever;   // frames since the last TBM flag (kNever: none yet)
  std::size_t dbm_since_ = kNever;   // frames since the last DBM flag
  static constexpr std::size_t kNever = static_cast<std::size_t>(-1);
  double t0_ = 0.0;
  std::optional<double> origin_;     // setTimeOrigin()
  double last_t_ = 0.0;
};

}  // namespace cep
