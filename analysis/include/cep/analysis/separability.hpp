#pragma once
/// @file
/// "Is the twin too easy?" (issue 3, acceptance 3): how well one feature and one threshold tell
/// two contact classes apart, per true contact event. If a single cut on a single feature already
/// separates task from control contacts, the data makes the problem trivial.
///
/// Event summaries: for each true contact event (see trueContactEvents in recording_stats.hpp),
/// every window feature of SPEC §4 (FeatureExtractor, the given config at the recording's own
/// sample rate) is summarised by its MEDIAN over the windows whose newest sample lies in the
/// decision window [onset, onset + decision_window_s) clipped to the event (onset = first event
/// sample with contact_force > onset_force_n, else the event start) — what a real-time classifier
/// sees before it must decide. Four whole-event descriptors follow (they are NOT available at
/// decision time; a report should say so): peak ||tau_ext||, peak wrist force ||(fx, fy, fz)||,
/// rise time 10→90 % of contact_force, duration (definitions as in recording_stats.hpp).
/// The features are bit-identical to a stream through the whole recording: the extractor is
/// started at least one window before the first needed window (so SND has its predecessor).
///
/// Threshold rules: a rule (feature f, cut c, direction) predicts class A for an event with
/// value v > c when greater_is_a, v <= c otherwise. A NaN value is never classified correctly.
/// Its score is the balanced accuracy (recall(A) + recall(B)) / 2 over the events of A and B.
/// The search is exact: per feature, every cut between two consecutive distinct values (their
/// midpoint) and both directions. All functions are pure and thread-safe.

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "cep/analysis/evaluation.hpp"
#include "cep/core/contact_class.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/recording.hpp"

namespace cep::analysis {

/// Number of whole-event descriptors after the window features in an EventSummary.
inline constexpr std::size_t kEventDescriptorCount = 4;

/// Parameters of the event summaries.
struct SeparabilityOptions {
  /// Window parameters; sample_rate_hz is ignored (each recording's own rate is used).
  FeatureConfig features{};
  /// [s] windows ending in [onset, onset + this) are summarised (> 0); the same horizon as the
  /// pipeline's decision verdict (EvaluationOptions::decision_horizon_s) by default.
  double decision_window_s = kDefaultDecisionHorizonS;
  double onset_force_n = 1.0;      ///< [N] true onset force (SPEC §7)
  std::size_t merge_gap = 0;       ///< [samples] bridge same-id event gaps shorter than this (trueContactEvents)
  /// Also summarise the planned-motion features (motion_features.hpp) against the recording's
  /// reference run, after the window features (summariseEvents then needs the reference).
  bool motion_features = false;
};

/// Summary of one true contact event: summaryNames() order.
struct EventSummary {
  ContactClass cls = ContactClass::kNone;  ///< event class
  std::size_t recording = 0;               ///< caller's recording index (the group of leave-one-out)
  int id = 0;                              ///< `event` id in that recording
  std::size_t windows = 0;                 ///< number of windows the medians are over
  std::vector<double> values;              ///< window-feature medians, then the descriptors
};

/// classifierFeatureNames(channels, motion), then `event_peak_tau_norm`, `event_peak_wrist_force`,
/// `event_rise_10_90_s`, `event_duration_s`. Pure function.
std::vector<std::string> summaryNames(const ChannelSet& channels, bool motion = false);

/// Summaries of the classified true contact events of `r` that have at least one window in their
/// decision window (an event that ends before the first full window has none). `skipped`, if
/// given, receives the number of events left out (no class, or no window). Throws InvalidArgument
/// for invalid options (naming the field), mismatched ground-truth sizes or non-finite values.
/// With options.motion_features the planned-motion features of each window against `reference`
/// (frame i against reference frame min(i, last), extractMotionFeatures) are summarised the same
/// way; InvalidArgument if `reference` is null while `r` has a classified event, or lacks the
/// channels they need.
std::vector<EventSummary> summariseEvents(const Recording& r, std::size_t recording_index,
                                          const SeparabilityOptions& options = {}, std::size_t* skipped = nullptr,
                                          const Recording* reference = nullptr);

/// One single-feature threshold rule and its balanced event accuracy on the set it was found on.
struct ThresholdRule {
  std::size_t feature = 0;         ///< index into EventSummary::values
  double cut = 0.0;                ///< threshold
  bool greater_is_a = true;        ///< A iff value > cut (else A iff value <= cut)
  double balanced_accuracy = 0.0;  ///< (recall(A) + recall(B)) / 2; >= 0.5 for a found rule unless values are NaN

  /// True when the rule assigns `value` to class A (NaN: to neither, returns false for both sides).
  bool predictsA(double value) const noexcept { return greater_is_a ? value > cut : value <= cut; }
  /// True when the rule assigns `value` to class B.
  bool predictsB(double value) const noexcept { return greater_is_a ? value <= cut : value > cut; }
};

/// Balanced accuracy of `rule` over the events of classes a and b in `events` (others ignored).
/// Throws InvalidArgument if a == b, a class has no event, or the feature index is out of range.
double balancedAccuracy(const ThresholdRule& rule, std::span<const EventSummary> events, ContactClass a,
                        ContactClass b);

/// The best rule of each candidate feature (`features`, empty = every column), sorted by balanced
/// accuracy descending (ties: lower feature index first), the first `top` of them. Within one
/// feature ties go to the cut with the widest gap between its neighbouring values, then the lower
/// cut. The degenerate cut -inf (every finite value on one side, score <= 0.5) is a candidate too,
/// so the optimum is exact also with NaN values; a feature whose values are all NaN yields no rule. Throws
/// InvalidArgument if a == b, a class has no event, the summaries differ in length, or a feature index is out of range.
std::vector<ThresholdRule> bestSingleThresholdRules(std::span<const EventSummary> events, ContactClass a,
                                                    ContactClass b, std::size_t top,
                                                    std::span<const std::size_t> features = {});

/// Result of the leave-one-recording-out evaluation of the best-rule search.
struct HeldOutAccuracy {
  double balanced_accuracy = 0.0;          ///< (recall(A) + recall(B)) / 2 over all held-out events
  std::size_t events_a = 0, events_b = 0;  ///< events of A and B scored
  std::size_t correct_a = 0, correct_b = 0;
  std::size_t folds = 0;               ///< recordings with A or B events (one fold each)
  std::size_t folds_without_rule = 0;  ///< folds whose training part lacks A or B: their events count as wrong
};

/// For each recording that has events of a or b: find the best rule (bestSingleThresholdRules,
/// top 1, over `features`) on the events of all other recordings, apply it to this recording's
/// events. Events of a fold without a rule count as misclassified. Throws InvalidArgument as
/// bestSingleThresholdRules does for the whole set.
HeldOutAccuracy leaveOneRecordingOut(std::span<const EventSummary> events, ContactClass a, ContactClass b,
                                     std::span<const std::size_t> features = {});

/// A train/test split by recording (the split a trained model is evaluated on): the best rule
/// (top 1, over `features`) is found on the events of the recordings NOT in `test_recordings`
/// and scored on the events of those in it (one fold; without a rule every test event counts as
/// wrong). Throws InvalidArgument as bestSingleThresholdRules does for the whole set, and if the
/// test recordings lack events of a or b.
HeldOutAccuracy heldOutRecordings(std::span<const EventSummary> events, std::span<const std::size_t> test_recordings,
                                  ContactClass a, ContactClass b, std::span<const std::size_t> features = {});

}  // namespace cep::analysis
