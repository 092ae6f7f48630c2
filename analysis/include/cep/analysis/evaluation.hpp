#pragma once
/// @file
/// The metrics of SPEC §7, computed from a recording's ground truth and the pipeline's
/// per-frame verdicts and reactions, and their summary per class as `cep-trainer evaluate`
/// prints it. Used by the CLIs, benchmarks and reports.

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "cep/core/contact_class.hpp"
#include "cep/core/reaction_policy.hpp"
#include "cep/core/recording.hpp"

namespace cep::analysis {

/// [s] The default decision horizon: the verdict in force this long after an event's onset is
/// the one compared with a single-threshold rule, which decides on the windows of the same
/// 300 ms after onset (SeparabilityOptions::decision_window_s). About the thesis' reaction
/// time (0.17 s window + the SVM, SPEC §8) plus the event filter's time constant.
inline constexpr double kDefaultDecisionHorizonS = 0.3;

/// Outcome for one true contact event (a run of samples with the same non-zero `event` id).
struct EventOutcome {
  int id = 0;                           ///< event id from the recording
  ContactClass truth = ContactClass::kNone;
  std::size_t begin = 0, end = 0;       ///< sample range [begin, end)
  std::optional<ContactClass> first_verdict;  ///< first non-none verdict inside the event
  /// The verdict in force at the decision horizon, onset + EvaluationOptions::decision_horizon_s:
  /// the latest non-none verdict from the event's start up to then (the decision point of the
  /// single-threshold rules of cep::analysis separability, for a like-for-like comparison).
  std::optional<ContactClass> decision_verdict;
  double labelled_accuracy = 0.0;       ///< share of the event's labelled samples classified correctly
  bool stop_issued = false;             ///< a STOP/RETRACT was commanded inside the event
  bool correct = false;                 ///< strict event accuracy (SPEC §7)
  std::optional<double> latency_s;      ///< onset (contact force > 1 N) to the first correct verdict / stop [s]
};

/// Summary over one or more recordings.
struct Evaluation {
  std::size_t labelled_samples = 0;
  std::size_t correct_samples = 0;
  /// confusion[truth][verdict] over labelled samples, by class id.
  std::array<std::array<std::size_t, kContactClassCount>, kContactClassCount> confusion{};
  std::vector<EventOutcome> events;
  std::size_t false_stops = 0;          ///< STOP/RETRACT onsets while no collision event is under way
  std::size_t missed_collisions = 0;    ///< collision events without a STOP/RETRACT

  double instanceAccuracy() const noexcept;
  double eventAccuracy() const noexcept;
  /// Event accuracy over the events of one true class; nullopt when there are none.
  std::optional<double> eventAccuracy(ContactClass c) const noexcept;
  /// Adds another evaluation's counts and events.
  void merge(const Evaluation& other);
};

/// Options of the metrics.
struct EvaluationOptions {
  double onset_force_n = 1.0;           ///< [N] true onset: first event sample with contact_force above this
  double min_labelled_accuracy = 0.9;   ///< task/control events need this share of labelled samples right
  /// [s] after onset: when EventOutcome::decision_verdict is read (finite, >= 0).
  double decision_horizon_s = kDefaultDecisionHorizonS;
};

/// Scores one recording. `verdicts` and `reactions` have one entry per frame. The class of
/// an event is its first labelled non-none sample, else the recording's `kind`. Throws
/// InvalidArgument if sizes differ or the recording has no ground truth.
Evaluation evaluate(const Recording& recording, std::span<const ContactClass> verdicts,
                    std::span<const Reaction> reactions, const EvaluationOptions& options = {});

/// A count of right answers out of a total, with its share.
struct Tally {
  std::size_t right = 0;
  std::size_t total = 0;
  /// right / total; 0 for no total.
  double fraction() const noexcept;
  bool operator==(const Tally&) const = default;
};

/// The events of one true class.
struct ClassEvents {
  ContactClass truth = ContactClass::kNone;
  Tally strict;                          ///< strict event accuracy (SPEC §7)
  Tally first_verdict;                   ///< the first non-none verdict is the true class
  Tally decision_verdict;                ///< the verdict at onset + decision horizon is the true class
  /// [s] median (mean of the two middle values for an even count) of the events' latencies;
  /// nullopt when no event of the class has one.
  std::optional<double> median_latency_s;
};

/// A two-way question read off the decision verdicts (onset + decision horizon), as balanced
/// accuracy (the mean of the two recalls), the way the single-threshold rules are scored.
struct TwoWayDecision {
  ContactClass a = ContactClass::kNone;  ///< events of class a ...
  Tally a_right;                         ///< ... whose verdict counts as right for a
  ContactClass b = ContactClass::kNone;
  Tally b_right;
  /// Mean of the two recalls.
  double balanced() const noexcept { return (a_right.fraction() + b_right.fraction()) / 2.0; }
};

/// What `cep-trainer evaluate` reports of an Evaluation, computed in one place.
struct EvaluationSummary {
  double decision_horizon_s = kDefaultDecisionHorizonS;  ///< [s] the horizon the decision verdicts were read at
  std::vector<ClassEvents> classes;                  ///< the classes that have events, in class-id order
  Tally task_and_control;                            ///< strict accuracy of task and control events together
  /// Task vs control as balanced accuracy of the first verdicts and of the decision verdicts;
  /// nullopt unless both classes have events.
  std::optional<double> first_verdict_task_control_balanced;
  std::optional<double> decision_task_control_balanced;
  /// Task contact against a person's contact: a task event is right if called task, a control
  /// event if called control or collision (a human contact either way). nullopt unless both have events.
  std::optional<TwoWayDecision> task_vs_human;
  /// Control contact against collision as the stop decision: a collision is right if called
  /// collision, a control event if called anything else (the robot does not stop).
  std::optional<TwoWayDecision> control_vs_collision;

  /// The entry of class `c`, or nullptr when it has no events.
  const ClassEvents* of(ContactClass c) const noexcept;
};

/// Summarises `e`, whose decision verdicts were read at `decision_horizon_s` (for the report).
EvaluationSummary summarise(const Evaluation& e, double decision_horizon_s = kDefaultDecisionHorizonS);

}  // namespace cep::analysis
