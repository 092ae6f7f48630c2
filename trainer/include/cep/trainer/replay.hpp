#pragma once
/// @file
/// Held-out evaluation of a model (SPEC §7): recordings replayed frame by frame through the
/// run-time ContactEventPipeline, exactly as a robot stream would feed it, and scored against
/// their ground truth (instance and strict event accuracy, latency, false stops, missed
/// collisions).

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "cep/core/contact_event_pipeline.hpp"
#include "cep/analysis/evaluation.hpp"
#include "cep/core/reaction_policy.hpp"
#include "cep/trainer/labelling.hpp"

namespace cep::trainer {

/// One replayed recording.
struct ReplayResult {
  std::string name;
  analysis::Evaluation evaluation;
  /// Per frame, in recording order (for per-frame analyses such as `cep-trainer evaluate --dump`).
  std::vector<bool> detected;
  std::vector<ContactClass> verdicts;
  std::vector<ContactClass> frame_verdicts;  ///< each window's own SVM verdict, before the event filter
  std::vector<std::array<double, kContactClassCount>> probabilities;  ///< SVM probabilities (zeros: not classified)
  std::vector<Reaction> reactions;
};

struct ReplayOptions {
  ReactionPolicyConfig policy;         ///< reactions to score stops against
  /// Open loop: the recordings do not react, so after each recorded event the reaction policy
  /// is re-armed (an operator's resume), letting every event be scored on its own.
  bool resume_after_events = true;
  unsigned threads = 0;                ///< recordings replayed in parallel (0 = all cores)
  /// Online hold of the detector flags [frames]; nullopt = the pipeline's default (merge_gap − 1).
  std::optional<std::size_t> hold_frames;
  /// Event filter of the verdicts; nullopt = the pipeline's default (VerdictFilterConfig{}).
  std::optional<VerdictFilterConfig> filter;
  /// How the replayed verdicts are scored (SPEC §7; the decision horizon).
  analysis::EvaluationOptions evaluation;
};

/// Replays every input that has ground truth (inputs without label/event columns are skipped)
/// through its own pipeline; DBM and HYBRID models need each input's reference. Results are
/// in input order. Throws InvalidArgument naming the recording for a missing channel or
/// reference.
std::vector<ReplayResult> replayRecordings(std::shared_ptr<const PipelineModel> model,
                                           std::span<const LabellingInput> inputs, const ReplayOptions& options = {});

}  // namespace cep::trainer
