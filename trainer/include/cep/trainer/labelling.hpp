#pragma once
/// @file
/// Labelling (thesis Alg. 1, SPEC §5–§6): from recordings to labelled training windows, with
/// the contact event detector the model will run online.
///   TBM: thresholds from the free-air runs; windows inside detected events are labelled with
///        the recording's class (or the ground truth), detections outside true contact `none`.
///   DBM: distance to the task's reference run; changepoints with K = 2 x `contacts` give the
///        events (windows slid between the boundaries); the online threshold is the mean
///        distance at the changepoints; detections outside those events (at dbm_none_factor
///        of the threshold) give `none`.

#include <cstddef>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "cep/core/changepoints.hpp"
#include "cep/core/contact_event.hpp"
#include "cep/core/distance_detector.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/model_artifact.hpp"
#include "cep/core/recording.hpp"
#include "cep/core/threshold_detector.hpp"
#include "cep/core/training_set.hpp"

namespace cep::trainer {

/// One recording to label, with the reference run of its task (DBM; may be null for TBM).
struct LabellingInput {
  std::string name;
  const Recording* recording = nullptr;
  const Recording* reference = nullptr;
};

/// One segment of the thesis' review step: a detected event of a recording with the label a
/// person gave it (`none` marks a false detection).
struct ReviewedSegment {
  std::string recording;         ///< recording name
  ContactEvent event;            ///< [begin, end) sample range
  ContactClass label = ContactClass::kNone;
};

struct LabellingConfig {
  DetectionMethod method = DetectionMethod::kTbm;
  FeatureConfig features;         ///< window N, kappa, omega_max, sample rate
  ChannelSet channels;            ///< channels of the model (features and detectors)
  double tbm_k = 8.0;             ///< TBM threshold in free-air standard deviations
  std::size_t merge_gap = 50;     ///< [samples]
  std::size_t stride = 10;        ///< [samples] between windows inside an event
  std::size_t min_segment = 10;   ///< [samples] changepoint minimum segment length
  /// DBM `none` windows: detections at this fraction of the online threshold outside the
  /// changepoint events (the near-threshold noise the classifier must learn to reject; at the
  /// full threshold a well-matched reference gives almost none). 1 = only real false detections.
  double dbm_none_factor = 0.5;
  /// The online DBM threshold is this times the mean distance at the training changepoints
  /// (1: SPEC §5). Below 1 the detector also flags softer deviations (light touches, slow
  /// ramps), which the classifier then has to sort out; docs/training.md has the measured effect.
  double dbm_threshold_factor = 1.0;
  /// DBM scales s_k of tau_ext and w: the run-to-run repeatability, fitted from every contact
  /// recording against its reference (DistanceDetector::fitRepeatabilityScales), instead of the
  /// free-air spread (fitScales, SPEC §5's stated choice). The free-air spread holds the
  /// estimator's model error over all motions, which a reference run of the same motion has
  /// too; docs/training.md has the measured effect.
  bool dbm_repeatability_scales = false;
  /// DBM relative tolerance α (DistanceDetector): the wrench terms of d are scaled by
  /// s_k + α |y_k|, y the reference, so a task's own contact forces may vary by α between runs
  /// (0: SPEC §5's distance). Stored in the model; docs/training.md has the measured effect.
  double dbm_relative_tolerance = 0.0;
  /// Train on windows in true contact whose ground-truth label is empty (the rest of a
  /// collision after its first 200 ms, SPEC §7) with the recording's class (SPEC §6), or skip
  /// them. Open-loop recordings keep pressing after a collision; a robot running CEP stops.
  /// Default: SPEC §6 (train them); docs/training.md has the measured trade-off.
  bool train_unlabelled_contact = true;
  /// Task and control windows only from the first this many seconds of each contact (0: the
  /// whole event, SPEC §6). The verdict that matters is the one early in a contact; training on
  /// long steady presses and pushes weighs the classifier towards their middle. docs/training.md
  /// has the measured effect.
  double contact_horizon_s = 0.0;
  /// Label the windows just past a true contact that still hold its samples (within the window
  /// length) as that contact, not `none` (false: SPEC §6, a window takes its newest sample's
  /// label). A tap of 0.05-0.2 s is over before most windows that show it end, and the
  /// detector's hold keeps classifying those windows at run time. docs/training.md has the
  /// measured effect.
  bool label_contact_tails = false;
  /// DBM: compute the windows from the recordings (kSensors, SPEC §4) or from their deviation
  /// from the reference run (kDeviation, deviationRecording). A recording without a reference
  /// has no DBM windows either way.
  ClassifierInput classifier_input = ClassifierInput::kSensors;
  /// DBM/HYBRID: append the planned-motion features (motion_features.hpp, against the
  /// recording's reference run) to every window (false: SPEC §4's features only).
  /// docs/training.md has the measured effect.
  bool motion_features = false;
  unsigned threads = 0;           ///< recordings labelled in parallel (0 = all cores)
  /// Reviewed segments (TBM): a recording named here takes its windows from these segments and
  /// their labels instead of the detector and its ground truth.
  std::vector<ReviewedSegment> reviewed;
};

/// Per-recording outcome of labelling.
struct LabelledRecording {
  std::string name;
  std::optional<ContactClass> recording_class;  ///< from `kind`
  std::vector<ContactEvent> events;             ///< events windows were taken from (detected / changepoints)
  std::size_t windows = 0;                      ///< rows added to the training set
  bool used = false;                            ///< false when skipped (see note)
  std::string note;                             ///< why skipped, or what was noteworthy
};

/// The labelled windows plus the detector the model will run.
struct Labelling {
  TrainingSet set;                              ///< group = index into the inputs
  std::optional<ThresholdDetector> tbm;
  std::optional<DistanceDetector> dbm;
  std::vector<LabelledRecording> recordings;    ///< one per input, same order
  std::vector<std::string> warnings;            ///< e.g. reviewed segments naming no input
};

/// Called after each recording with (done, total).
using LabellingProgress = std::function<void(std::size_t done, std::size_t total)>;

/// Labels `inputs` for `config.method` (kTbm or kDbm). Free-air recordings (kind free_air)
/// fit the detector (TBM thresholds; DBM scales) and, through the detector's false
/// positives, give `none` windows. For DBM, recordings of kind task_contact are skipped (their
/// reference has no task contact, so the DBM classes {none, control, collision} do not apply),
/// as are windows whose ground truth is task_contact; every contact recording needs a reference
/// and metadata `contacts`. Throws InvalidArgument naming the recording when there is no
/// free-air recording, a recording lacks a model channel, a DBM recording lacks its reference
/// or `contacts`, or its changepoints cannot be found.
Labelling labelRecordings(std::span<const LabellingInput> inputs, const LabellingConfig& config,
                          const LabellingProgress& progress = {});

/// The thesis' review step for recordings without ground truth: the segments the detector
/// found, as CSV rows `recording,event,begin_sample,end_sample,begin_s,end_s,label` (label =
/// the recording's class, to be corrected by a person; `none` makes it a false detection, trained as `none`).
std::string segmentsCsv(const Labelling& labelling, std::span<const LabellingInput> inputs);

/// Parses a corrected segments file (segmentsCsv() format). Throws InvalidArgument naming the
/// line for a malformed row, an unknown label, or begin >= end.
std::vector<ReviewedSegment> parseSegmentsCsv(std::string_view csv, const std::string& source);

}  // namespace cep::trainer
