#pragma once
/// @file
/// A recording: metadata, channel set, frames and optional ground truth (SPEC §3).

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cep/core/contact_class.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/recording_kind.hpp"

namespace cep {

/// One recorded run. Ground-truth vectors are either empty (column absent) or frames.size() long.
struct Recording {
  /// `# key: value` lines in file order (robot, task, kind, sample_rate_hz, contacts, reference, seed, ...).
  std::vector<std::pair<std::string, std::string>> metadata;
  ChannelSet channels;                               ///< which signals the frames carry
  std::vector<Frame> frames;                         ///< one per sample, strictly increasing t
  std::vector<std::optional<ContactClass>> labels;   ///< `label` column; nullopt = unlabelled (ignored in scoring)
  std::vector<int> events;                           ///< `event` column: contact event id, 0 = none
  std::vector<double> contact_force;                 ///< `contact_force` column: true contact force magnitude [N]

  /// Value of metadata `key`, or nullopt.
  std::optional<std::string> meta(std::string_view key) const;
  /// Sets (or replaces) metadata `key`.
  void setMeta(const std::string& key, const std::string& value);
  /// Nominal sample rate [Hz]: metadata `sample_rate_hz` if present, else 1 / median time step.
  /// Throws InvalidArgument for fewer than 2 frames without metadata, or a non-positive rate.
  double sampleRateHz() const;
  /// Metadata `kind` (SPEC §3); nullopt when absent. Throws InvalidArgument for a value that is
  /// not a SPEC §3 kind (the CSV reader refuses such files, so this only concerns hand-made values).
  std::optional<RecordingKind> kind() const;
  /// True when metadata `kind` is free_air.
  bool isFreeAir() const { return kind() == RecordingKind::kFreeAir; }
  /// Metadata `split` ("", train, test); kUnassigned when absent. Throws InvalidArgument for another value.
  Split split() const;
  /// True when metadata `role` is `reference` (kReferenceRole): the run a task's executions are
  /// compared with. (training_set.hpp's isTaskReference() also asks that it holds task contacts.)
  bool hasReferenceRole() const { return meta("role") == kReferenceRole; }

  bool operator==(const Recording&) const = default;
};

}  // namespace cep
