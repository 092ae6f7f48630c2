#pragma once
/// @file
/// The metrics of SPEC §7, computed from a recording's ground truth and the pipeline's
/// per-frame verdicts and reactions. Used by the CLI demo, benchmarks and reports.

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <vector>

#include "cep/core/contact_class.hpp"
#include "cep/core/reaction_policy.hpp"
#include "cep/core/recording.hpp"

namespace cep::analysis {

/// Outcome for one true contact event (a run of samples with the same non-zero `event` id).
struct EventOutcome {
  int id = 0;                           ///< event id from the recording
  ContactClass truth = ContactClass::kNone;
  std::size_t begin = 0, end = 0;       ///< sample range [begin, end)
  std::optional<ContactClass> first_verdict;  ///< first non-none verdict inside the event
  /// The verdict in force at decision time, onset + EvaluationOptions::decision_time_s: the
  /// latest non-none verdict from the event's start up to then (the decision point of the
  /// single-threshold rules of cep::separability, for a like-for-like comparison).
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
  double decision_time_s = 0.3;         ///< [s] after onset: when EventOutcome::decision_verdict is read (>= 0)
};

/// Scores one recording. `verdicts` and `reactions` have one entry per frame. The class of
/// an event is its first labelled non-none sample, else the recording's `kind`. Throws
/// InvalidArgument if sizes differ or the recording has no ground truth.
Evaluation evaluate(const Recording& recording, std::span<const ContactClass> verdicts,
                    std::span<const Reaction> reactions, const EvaluationOptions& options = {});

}  // namespace cep::analysis
