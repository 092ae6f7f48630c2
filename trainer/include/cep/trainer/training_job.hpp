#pragma once
/// @file
/// A training job: the specification, the computation from recordings to a model (thesis
/// Alg. 1 with SPEC §5–§6), and the registry job that loads recordings, trains, and publishes
/// the model as `staged` (optionally activating it when it beats the active model).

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

namespace cep::trainer {

/// How cross-validation folds are drawn (SPEC §6).
enum class CvKind : std::uint8_t {
  kRandomWindows = 0,       ///< thesis-style: windows shuffled into folds (optimistic: neighbours overlap)
  kGroupedByRecording = 1,  ///< all windows of a recording in one fold (honest)
};
/// "random", "grouped".
std::string_view toString(CvKind k) noexcept;
std::optional<CvKind> parseCvKind(std::string_view s) noexcept;

/// Everything a training run needs besides the recordings. JSON form: see toJson().
struct TrainingSpec {
  /// tbm: TBM detector, classes {none, task, control, collision}; dbm: DBM detector, classes
  /// {none, control, collision}; hybrid: the DBM model plus a TBM detector (SPEC §5).
  DetectionMethod method = DetectionMethod::kTbm;
  FeatureConfig features;               ///< N, kappa, omega_max; sample rate is taken from the recordings
  double tbm_k = 8.0;                   ///< TBM threshold in free-air standard deviations (SPEC §5)
  std::size_t merge_gap = 50;           ///< [samples] gaps bridged between flagged runs
  std::size_t min_segment = 10;         ///< [samples] shortest changepoint segment (DBM)
  double dbm_none_factor = 0.5;         ///< DBM `none` windows from detections at this fraction of the threshold (see labelling.hpp)
  double dbm_threshold_factor = 1.0;    ///< see LabellingConfig::dbm_threshold_factor (1: SPEC §5)
  bool dbm_repeatability_scales = false;  ///< see LabellingConfig::dbm_repeatability_scales (false: SPEC §5)
  double dbm_relative_tolerance = 0.0;    ///< see LabellingConfig::dbm_relative_tolerance (0: SPEC §5)
  bool train_unlabelled_contact = true;  ///< see LabellingConfig::train_unlabelled_contact
  double contact_horizon_s = 0.0;        ///< [s] see LabellingConfig::contact_horizon_s (0: whole event)
  bool label_contact_tails = false;      ///< see LabellingConfig::label_contact_tails (false: SPEC §6)
  bool motion_features = false;  ///< see LabellingConfig::motion_features (false: SPEC §4); stored in the model
  /// With motion_features: the planned-motion features are normalised to [0, motion_weight]
  /// instead of [0, 1] (Normalizer::weighted), so the RBF kernel does not drown 4 features among
  /// 184. In [1, 100]; docs/training.md has the measured choice.
  double motion_weight = 10.0;
  /// DBM/HYBRID classifier windows from the recordings or from their deviation from the reference
  /// run (see ClassifierInput; default kSensors, the thesis). Stored in the model artifact.
  ClassifierInput classifier_input = ClassifierInput::kSensors;
  std::size_t stride = 10;              ///< [samples] between training windows inside an event (20 ms at 500 Hz)
  bool balance_classes = true;          ///< weight C per class by (rows / (classes * rows of class))
  int folds = 10;                       ///< k of the k-fold cross-validation
  std::vector<double> log2_c{-3, -1, 1, 3, 5, 7};          ///< grid of log2 C
  std::vector<double> log2_gamma{-9, -7, -5, -3, -1, 1};   ///< grid of log2 gamma (features scaled to [0, 1])
  CvKind select_by = CvKind::kGroupedByRecording;  ///< CV whose grid picks (C, gamma)
  bool full_grid_both = false;          ///< also run the whole grid for the other CV kind (else only the chosen cell)
  std::string split = "train";          ///< registry recordings used: "train", "test", or "" (all)
  std::vector<std::int64_t> recording_ids;  ///< explicit registry ids (overrides split when non-empty)
  std::uint64_t seed = 1;               ///< fold assignment, subsampling
  unsigned threads = 0;                 ///< worker threads for CV (0 = all cores)
  bool analysis = false;                ///< parameter sweep of N, kappa, omega_max and MRMR/ReliefF rankings
  /// Activate when the grouped-CV mean recall beats the active model's by this much (only against
  /// an active model of the same method: the class sets differ between methods).
  std::optional<double> auto_activate_margin;
  std::string actor = "trainer";        ///< recorded in the audit log on auto-activation
  std::string reviewed_segments_csv;    ///< corrected `cep-trainer segments` output (TBM review step), "" = none

  /// Throws InvalidArgument naming the field for out-of-range values (folds < 2, empty grid,
  /// stride 0, non-positive k, ...).
  void validate() const;
};

/// Parses a JSON object (every field optional, unknown fields rejected). Throws InvalidArgument
/// with the JSON path of the problem.
TrainingSpec parseTrainingSpec(std::string_view json);
/// The JSON object of all fields (pretty = indented).
std::string toJson(const TrainingSpec& spec, bool pretty = false);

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
