#include "cep/core/contact_event_pipeline.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cep/core/error.hpp"

namespace cep {

ContactTypeClassifier::ContactTypeClassifier(const Normalizer& normalizer, const SvmModelData& svm)
    : normalizer_(normalizer), svm_(svm) {
  if (svm_.featureCount() != normalizer_.size()) {
    throw ModelError("classifier: SVM expects " + std::to_string(svm_.featureCount()) + " features, normaliser has " +
                     std::to_string(normalizer_.size()));
  }
}

ContactTypeClassifier::Workspace ContactTypeClassifier::makeWorkspace() const {
  Workspace ws{std::vector<double>(normalizer_.size(), 0.0),
               std::vector<double>(static_cast<std::size_t>(svm_.classCount()), 0.0), svm_.makeWorkspace()};
  return ws;
}

ContactClass ContactTypeClassifier::classify(std::span<const double> features, Workspace& ws,
                                             std::array<double, kContactClassCount>& probability) const {
  if (features.size() != normalizer_.size()) {
    throw InvalidArgument("classifier: got " + std::to_string(features.size()) + " features, the model needs " +
                          std::to_string(normalizer_.size()));
  }
  std::copy(features.begin(), features.end(), ws.scaled.begin());
  normalizer_.apply(std::span<double>(ws.scaled));
  const int label = svm_.predictProbability(ws.scaled, ws.svm, ws.probability);
  probability.fill(0.0);
  const auto& labels = svm_.labels();
  for (std::size_t i = 0; i < labels.size(); ++i) {
    probability[static_cast<std::size_t>(labels[i])] = ws.probability[i];
  }
  // Labels were checked to be class ids when the artifact was validated.
  return static_cast<ContactClass>(label);
}

PipelineModel::PipelineModel(ModelArtifact artifact)
    : artifact_((artifact.validate(), std::move(artifact))), classifier_(artifact_.normalizer, artifact_.svm) {}

ContactEventPipeline::ContactEventPipeline(std::shared_ptr<const PipelineModel> model, const ChannelSet& stream,
                                           const ReactionPolicyConfig& policy,
                                           std::shared_ptr<const Recording> reference)
    : model_(model ? std::move(model) : throw InvalidArgument("pipeline: model is null")),
      reference_(std::move(reference)),
      extractor_(model_->artifact().features, model_->artifact().channels),
      workspace_(model_->classifier().makeWorkspace()),
      policy_(policy),
      filter_(VerdictFilterConfig{}, model_->artifact().features.sample_rate_hz, model_->artifact().svm.label) {
  const ModelArtifact& a = model_->artifact();
  hold_ = a.merge_gap > 1 ? a.merge_gap - 1 : 0;
  if (!stream.covers(a.channels)) {
    throw InvalidArgument("pipeline: the stream lacks channels the model needs: " + stream.missing(a.channels));
  }
  if (a.dbm) {
    if (!reference_) {
      throw InvalidArgument(std::string("pipeline: a ") + std::string(toString(a.method)) +
                            " model needs the task's reference run");
    }
    if (reference_->frames.empty()) throw InvalidArgument("pipeline: the reference run has no frames");
    if (!reference_->channels.covers(a.dbm->channels())) {
      throw InvalidArgument("pipeline: the reference run lacks channels " + reference_->channels.missing(a.dbm->channels()));
    }
    if (a.motion_features) {
      // The stream's frames are checked as they come; the reference's once, here.
      try {
        requireMotionInput(*reference_, a.channels, "reference run");
      } catch (const InvalidArgument& e) {
        throw InvalidArgument("pipeline: " + reason(e));
      }
      motion_.emplace(a.features, a.channels);
      classifier_features_.assign(extractor_.featureCount() + kMotionFeatureCount, 0.0);
    }
    reference_rate_hz_ = reference_->sampleRateHz();
    if (std::abs(reference_rate_hz_ - a.features.sample_rate_hz) > 1e-6 * a.features.sample_rate_hz) {
      throw InvalidArgument("pipeline: the reference run is sampled at " + std::to_string(reference_rate_hz_) +
                            " Hz, the model at " + std::to_string(a.features.sample_rate_hz) + " Hz");
    }
  }
}

void ContactEventPipeline::setVerdictFilter(const VerdictFilterConfig& filter) {
  filter_ = VerdictFilter(filter, model_->artifact().features.sample_rate_hz, model_->artifact().svm.label);
}

void ContactEventPipeline::reset() noexcept {
  extractor_.reset();
  if (motion_) motion_->reset();
  policy_.reset();
  step_ = PipelineStep{};
  started_ = false;
  origin_.reset();
  tbm_since_ = kNever;
  dbm_since_ = kNever;
  filter_.endEvent();
}

const PipelineStep& ContactEventPipeline::process(const Frame& frame) {
  const ModelArtifact& a = model_->artifact();
  validateFrame(frame, a.channels);
  if (started_ && !(frame.t > last_t_)) {
    throw InvalidArgument("pipeline: frame time " + std::to_string(frame.t) + " s does not increase (previous " +
                          std::to_string(last_t_) + " s)");
  }
  // Everything that can reject the frame has been checked: from here on the state changes.
  if (!started_) {
    started_ = true;
    t0_ = origin_.value_or(frame.t);
  }
  last_t_ = frame.t;

  PipelineStep& s = step_;
  s.t = frame.t;
  // Same trajectory time in the reference run; its last frame is held past its end.
  const Frame* ref = nullptr;
  if (a.dbm) {
    const double idx = std::round((frame.t - t0_) * reference_rate_hz_);
    const std::size_t last = reference_->frames.size() - 1;
    const std::size_t i = idx <= 0.0 ? 0 : (idx >= static_cast<double>(last) ? last : static_cast<std::size_t>(idx));
    ref = &reference_->frames[i];
  }
  s.window_ready = a.classifier_input == ClassifierInput::kSensors
                       ? extractor_.push(frame)
                       : extractor_.push(deviationFrame(frame, *ref, deviationOf(a.classifier_input)));
  if (motion_) motion_->push(frame, *ref);  // same window length: ready together with the extractor
  s.classified = false;
  s.probability.fill(0.0);
  s.distance = 0.0;

  bool tbm_flag = false;
  bool dbm_flag = false;
  if (a.tbm) tbm_flag = a.tbm->flag(frame);
  if (a.dbm) {
    s.distance = a.dbm->distance(frame, *ref);
    dbm_flag = s.distance > a.dbm->threshold();
  }

  // Online hold (see the class comment): a flag stays on for hold_ frames after the last one.
  const auto held = [this](bool flag, std::size_t& since) {
    if (flag) since = 0;
    else if (since != kNever) since = since >= hold_ ? kNever : since + 1;
    return since != kNever;
  };
  tbm_flag = held(tbm_flag, tbm_since_);
  dbm_flag = held(dbm_flag, dbm_since_);
  s.detected = tbm_flag || dbm_flag;
  s.verdict = ContactClass::kNone;
  s.frame_verdict = ContactClass::kNone;
  const bool run_classifier = a.method == DetectionMethod::kHybrid ? dbm_flag : s.detected;
  if (run_classifier && s.window_ready) {
    std::span<const double> features = extractor_.features();
    if (motion_) {
      std::copy(features.begin(), features.end(), classifier_features_.begin());
      std::copy(motion_->features().begin(), motion_->features().end(),
                classifier_features_.begin() + static_cast<std::ptrdiff_t>(features.size()));
      features = classifier_features_;
    }
    s.frame_verdict = model_->classifier().classify(features, workspace_, s.probability);
    s.verdict = filter_.update(s.frame_verdict, s.probability);
    s.classified = true;
    // HYBRID: a deviation the DBM classifier rejects as no human contact, while the threshold
    // detector sees contact, is the task's own contact (thesis, future work).
    if (a.method == DetectionMethod::kHybrid && s.verdict == ContactClass::kNone && tbm_flag) {
      s.verdict = ContactClass::kTaskContact;
    }
  } else if (a.method == DetectionMethod::kHybrid && tbm_flag && !dbm_flag) {
    s.verdict = ContactClass::kTaskContact;  // a deviation the reference run explains: part of the task
  }
  if (!s.classified) filter_.endEvent();  // the event (as the classifier sees it) is over
  // Joints the model does not use may hold anything; the relief direction ignores them.
  std::array<double, kJointCount> tau{};
  for (std::size_t j = 0; j < kJointCount; ++j) tau[j] = a.channels.tau[j] ? frame.tau_ext[j] : 0.0;
  s.command = policy_.update(frame.t, s.verdict, tau);
  return s;
}

}  // namespace cep
