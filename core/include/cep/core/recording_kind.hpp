#pragma once
/// @file
/// What a recording is (metadata `kind`, SPEC §3), which half of a dataset it belongs to
/// (metadata and registry `split`), and the role a task's reference run plays (metadata `role`).

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace cep {

/// Metadata `kind` of a recording (SPEC §3).
enum class RecordingKind : std::uint8_t {
  kFreeAir = 0,         ///< free-air motion, no contact (TBM thresholds, DBM scales, references)
  kTaskContact = 1,     ///< the task's own contacts
  kControlContact = 2,  ///< a person's intended contacts
  kCollision = 3,       ///< unintended impacts or clamping
  kMixed = 4,           ///< several classes in one run (the per-sample labels tell which)
};

inline constexpr std::array<RecordingKind, 5> kAllRecordingKinds = {
    RecordingKind::kFreeAir, RecordingKind::kTaskContact, RecordingKind::kControlContact, RecordingKind::kCollision,
    RecordingKind::kMixed};

/// The SPEC §3 name: free_air, task_contact, control_contact, collision, mixed.
constexpr std::string_view toString(RecordingKind k) noexcept {
  switch (k) {
    case RecordingKind::kFreeAir: return "free_air";
    case RecordingKind::kTaskContact: return "task_contact";
    case RecordingKind::kControlContact: return "control_contact";
    case RecordingKind::kCollision: return "collision";
    case RecordingKind::kMixed: return "mixed";
  }
  return "unknown";
}

/// Parses a name written by toString() (case-sensitive); nullopt for anything else.
constexpr std::optional<RecordingKind> parseRecordingKind(std::string_view name) noexcept {
  for (RecordingKind k : kAllRecordingKinds) {
    if (toString(k) == name) return k;
  }
  return std::nullopt;
}

/// The half of a dataset a recording belongs to (thesis: recordings split half/half, SPEC §8).
enum class Split : std::uint8_t {
  kUnassigned = 0,  ///< "" (no split given)
  kTrain = 1,       ///< "train"
  kTest = 2,        ///< "test"
};

inline constexpr std::array<Split, 3> kAllSplits = {Split::kUnassigned, Split::kTrain, Split::kTest};

/// "", "train", "test".
constexpr std::string_view toString(Split s) noexcept {
  switch (s) {
    case Split::kUnassigned: return "";
    case Split::kTrain: return "train";
    case Split::kTest: return "test";
  }
  return "unknown";
}

/// Parses "", "train" or "test"; nullopt for anything else.
constexpr std::optional<Split> parseSplit(std::string_view name) noexcept {
  for (Split s : kAllSplits) {
    if (toString(s) == name) return s;
  }
  return std::nullopt;
}

/// Metadata `role: reference` marks the run a task's executions are compared with (SPEC §5,
/// DBM): a free-air run of the task, or a contact run that shows the task's own contacts.
inline constexpr std::string_view kReferenceRole = "reference";

}  // namespace cep
