#pragma once
/// @file
/// The training spec: everything a training run needs besides the recordings, its JSON form
/// (docs/training.md, "The training spec"), its limits, and the checks a job's spec passes
/// before it is queued.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cep/core/feature_extractor.hpp"
#include "cep/core/recording_kind.hpp"
#include "cep/core/model_artifact.hpp"

namespace cep::registry {
class Registry;
struct RecordingInfo;
}  // namespace cep::registry

namespace cep::trainer {

/// How cross-validation folds are drawn (SPEC §6).
enum class CvKind : std::uint8_t {
  kRandomWindows = 0,       ///< thesis-style: windows shuffled into folds (optimistic: neighbours overlap)
  kGroupedByRecording = 1,  ///< all windows of a recording in one fold (honest)
};
/// "random", "grouped".
std::string_view toString(CvKind k) noexcept;
/// Parses "random" or "grouped"; nullopt for anything else.
std::optional<CvKind> parseCvKind(std::string_view s) noexcept;

/// Most folds a spec may ask for.
inline constexpr int kMaxFolds = 100;
/// Most values on one axis of the (log2 C, log2 gamma) grid.
inline constexpr std::size_t kMaxGridValuesPerAxis = 64;
/// Most cells of the grid. Each cell costs `folds` libsvm trainings, and jobs run one at a time,
/// so this bounds how long one job can hold the queue (400 cells x 10 folds: 4000 trainings, on
/// the order of an hour on the paper set with two cores).
inline constexpr std::size_t kMaxGridCells = 400;
/// Largest |log2 C| and |log2 gamma|.
inline constexpr double kMaxGridLog2 = 30.0;
/// Most CV worker threads a spec may ask for.
inline constexpr unsigned kMaxThreads = 256;

/// Everything a training run needs besides the recordings. JSON form: see toJson().
struct TrainingSpec {
  /// tbm: TBM detector, classes {none, task, control, collision}; dbm: DBM detector, classes
  /// {none, control, collision}; hybrid: the DBM model plus a TBM detector (SPEC §5).
  DetectionMethod method = DetectionMethod::kTbm;
  FeatureConfig features;        ///< N, kappa, omega_max; sample rate is taken from the recordings
  double tbm_k = 8.0;            ///< TBM threshold in free-air standard deviations (SPEC §5)
  std::size_t merge_gap = 50;    ///< [samples] gaps bridged between flagged runs
  std::size_t min_segment = 10;  ///< [samples] shortest changepoint segment (DBM)
  double dbm_none_factor =
      0.5;  ///< DBM `none` windows from detections at this fraction of the threshold (see labelling.hpp)
  double dbm_threshold_factor = 1.0;      ///< see LabellingConfig::dbm_threshold_factor (1: SPEC §5)
  bool dbm_repeatability_scales = false;  ///< see LabellingConfig::dbm_repeatability_scales (false: SPEC §5)
  double dbm_relative_tolerance = 0.0;    ///< see LabellingConfig::dbm_relative_tolerance (0: SPEC §5)
  bool train_unlabelled_contact = true;   ///< see LabellingConfig::train_unlabelled_contact
  double contact_horizon_s = 0.0;         ///< [s] see LabellingConfig::contact_horizon_s (0: whole event)
  bool label_contact_tails = false;       ///< see LabellingConfig::label_contact_tails (false: SPEC §6)
  bool motion_features = false;  ///< see LabellingConfig::motion_features (false: SPEC §4); stored in the model
  /// With motion_features: the planned-motion features are normalised to [0, motion_weight]
  /// instead of [0, 1] (Normalizer::weighted), so the RBF kernel does not drown 4 features among
  /// 184. In [1, 100]; docs/training.md has the measured choice.
  double motion_weight = 10.0;
  /// DBM/HYBRID classifier windows from the recordings or from their deviation from the reference
  /// run (see ClassifierInput; default kSensors, the thesis). Stored in the model artifact.
  ClassifierInput classifier_input = ClassifierInput::kSensors;
  std::size_t stride = 10;      ///< [samples] between training windows inside an event (20 ms at 500 Hz)
  bool balance_classes = true;  ///< weight C per class by (rows / (classes * rows of class))
  int folds = 10;               ///< k of the k-fold cross-validation, in [2, kMaxFolds]
  std::vector<double> log2_c{-3, -1, 1, 3, 5, 7};         ///< grid of log2 C
  std::vector<double> log2_gamma{-9, -7, -5, -3, -1, 1};  ///< grid of log2 gamma (features scaled to [0, 1])
  CvKind select_by = CvKind::kGroupedByRecording;         ///< CV whose grid picks (C, gamma)
  bool full_grid_both = false;  ///< also run the whole grid for the other CV kind (else only the chosen cell)
  /// Registry recordings used: train (with those of no split), test, or nullopt = all. JSON
  /// "train", "test", "all" (or "", the same).
  std::optional<Split> split = Split::kTrain;
  std::vector<std::int64_t> recording_ids;  ///< explicit registry ids (overrides split when non-empty)
  std::uint64_t seed = 1;                   ///< fold assignment, subsampling
  unsigned threads = 0;                     ///< worker threads for CV (0 = all cores), at most kMaxThreads
  bool analysis = false;                    ///< parameter sweep of N, kappa, omega_max and MRMR/ReliefF rankings
  /// Activate when the grouped-CV mean recall beats the active model's by this much (only against
  /// an active model of the same method: the class sets differ between methods).
  std::optional<double> auto_activate_margin;
  std::string actor = "trainer";      ///< recorded in the audit log on auto-activation
  std::string reviewed_segments_csv;  ///< corrected `cep-trainer segments` output (TBM review step), "" = none

  /// Throws InvalidArgument naming the field and quoting the value for out-of-range values:
  /// folds outside [2, kMaxFolds], an empty grid axis or one longer than kMaxGridValuesPerAxis,
  /// more than kMaxGridCells cells, a grid value beyond ±kMaxGridLog2, stride 0, non-positive
  /// tbm_k, DBM-only options with method tbm, ...
  void validate() const;
};

/// "train", "test" or "all" (nullopt): a spec's split as JSON and in messages.
std::string splitName(const std::optional<Split>& split);

/// Parses a JSON object (every field optional; unknown fields and repeated keys rejected) and
/// validates it. Throws InvalidArgument with the JSON path of the problem ("$.folds") and an
/// escaped excerpt of the value given.
TrainingSpec parseTrainingSpec(std::string_view json);
/// The JSON object of all fields (pretty = indented).
std::string toJson(const TrainingSpec& spec, bool pretty = false);

/// The registry recordings a job of `spec` trains on: the recording_ids in their order, else
/// those of `split` (nullopt = all; a recording without a split counts as train) by id, plus for
/// DBM and HYBRID the references they name that are not selected yet. Throws InvalidArgument naming
/// the field and the value for an unknown or repeated recording id or a split that selects no
/// recording. Reads the registry (may throw its errors).
std::vector<registry::RecordingInfo> selectRecordings(const TrainingSpec& spec, const registry::Registry& registry);

/// What can be checked before a job is queued, against the registry it will run on: the
/// recordings selectRecordings() finds, at least one free_air run among them (the detector is
/// fitted on free-air runs), and folds at most the number of those recordings that can give
/// training windows (each is one group of the grouped CV; DBM skips free-air runs without a
/// reference and task-contact runs whose reference is a free-air run). Throws InvalidArgument
/// naming the field and the value. The job can still fail on the data (fewer recordings with
/// windows than folds, a single class of windows).
void checkSpecAgainstRegistry(const TrainingSpec& spec, const registry::Registry& registry);

}  // namespace cep::trainer
