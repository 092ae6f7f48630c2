#pragma once
/// @file
/// A training job: the computation from recordings to a model (thesis Alg. 1 with SPEC §5–§6)
/// for a TrainingSpec (training_spec.hpp), and the registry job that loads recordings, trains,
/// and publishes the model as `staged` (optionally activating it when it beats the active model).

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/model_artifact.hpp"
#include "cep/core/recording.hpp"
#include "cep/registry/registry.hpp"
#include "cep/trainer/training_spec.hpp"

namespace cep::trainer {

/// A training job was cancelled (JobControl::cancelled() turned true).
class JobCancelled : public Error {
 public:
  using Error::Error;
};

/// How a job that stops because it was asked to ends in the registry.
struct StopRequest {
  /// kCancelled (someone cancelled it) or kInterrupted (its trainer shuts down).
  registry::JobState state = registry::JobState::kCancelled;
  /// Who and why, stored as the job's error: "cancelled by <actor>: <reason>",
  /// "interrupted: the trainer shut down"; "" = the JobCancelled message.
  std::string reason;
};

/// What a running job reports to, and how it learns that it should stop. Implementations must
/// be thread-safe (progress may be reported from CV worker threads).
class JobControl {
 public:
  virtual ~JobControl() = default;
  /// Overall progress in [0, 1] and the current stage ("labelling 12/40", "grid 37/360").
  virtual void progress(double fraction, const std::string& stage) = 0;
  /// One log line (no trailing newline).
  virtual void log(const std::string& line) = 0;
  /// True once the job should stop; the job then throws JobCancelled at its next checkpoint.
  virtual bool cancelled() const = 0;
  /// How the job ends once it stopped because cancelled() turned true (read after it stopped).
  virtual StopRequest stopRequest() const { return {}; }
};

/// A recording given to train(): its registry id (0 if none), name and content.
struct TrainingRecording {
  std::int64_t id = 0;
  std::string name;
  const Recording* recording = nullptr;
};

/// Results of one cross-validation.
struct CvSummary {
  CvKind kind = CvKind::kRandomWindows;
  int folds = 0;
  double log2_c = 0.0, log2_gamma = 0.0;
  std::vector<int> classes;                          ///< class ids, ascending
  std::vector<std::vector<std::size_t>> confusion;   ///< [truth][predicted] in `classes` order
  double accuracy = 0.0;                             ///< pooled over all rows
  /// Mean of the per-class recalls over the scored classes: those with at least
  /// max(2 x folds, 2 % of the windows) windows (the selection metric).
  double mean_recall = 0.0;
};

/// What train() produces.
struct TrainingOutcome {
  ModelArtifact artifact;
  std::vector<std::int64_t> recording_ids;           ///< ids of the recordings used (those with id != 0)
  CvSummary selected;                                ///< CV that picked (C, gamma), at the chosen cell
  CvSummary other;                                   ///< the other CV kind at the chosen cell
  std::size_t windows = 0;                           ///< training rows
  std::vector<std::size_t> windows_per_class;        ///< by class id (kContactClassCount entries)
  std::size_t support_vectors = 0;
  double seconds_labelling = 0, seconds_cv = 0, seconds_fit = 0, seconds_analysis = 0;  ///< [s] wall clock
  std::string params_json;                           ///< registry params (spec + chosen C, gamma)
  std::string metrics_json;                          ///< both CVs, grids, counts, timings
  std::string analysis_json;                         ///< sweep and rankings ("{}" without analysis)
  std::string report_html;                           ///< self-contained report
};

/// Trains a model from `recordings` (free-air runs give TBM thresholds / DBM scales; contact
/// recordings give windows; DBM executions find their reference by metadata `reference` among
/// `recordings`). Throws InvalidArgument (naming the recording) when the data cannot make a
/// model: no free-air recording, fewer than two classes of windows, mixed sample rates or
/// channel sets without a common model channel, a DBM recording whose reference is missing;
/// JobCancelled when cancelled.
TrainingOutcome train(const TrainingSpec& spec, std::span<const TrainingRecording> recordings, JobControl& control);

/// [0, 1] default quality floor of a published model: grouped-CV mean recall (docs/training.md
/// says why 0.5).
inline constexpr double kDefaultMinGroupedRecall = 0.5;

/// How runTrainingJob() treats the model it trained.
struct RunOptions {
  /// [0, 1] quality gate: a model whose grouped-CV mean recall (CvSummary::mean_recall of the
  /// grouped CV) is below this is published held (NewModel::hold_reason: staged, never
  /// auto-activated, activated only by force). 0 = no gate.
  double min_grouped_recall = kDefaultMinGroupedRecall;
};

/// Runs registry job `job_id` (kind "train", spec_json a TrainingSpec): loads the recordings
/// from the registry, trains, publishes the model with its report (the job becomes succeeded
/// in the same transaction) — held with the reason when it fails the quality gate of `options`
/// — and, with auto_activate_margin, activates it when it wins. On failure the job ends failed
/// (or as control.stopRequest() says, when stopped) with the reason, and nothing is published.
/// Returns the published version, or nullopt when the job did not succeed (see the job row).
/// Throws InvalidArgument for a min_grouped_recall outside [0, 1], NotFoundError for an
/// unknown job.
std::optional<std::int64_t> runTrainingJob(registry::Registry& registry, std::int64_t job_id, JobControl& control,
                                           const RunOptions& options = {});

}  // namespace cep::trainer
