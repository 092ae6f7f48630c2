#include "cep/core/training_set.hpp"

#include <algorithm>
#include <string>
#include <vector>

#include "cep/core/error.hpp"

namespace cep {

std::size_t TrainingSet::count(ContactClass c) const noexcept {
  return static_cast<std::size_t>(std::count(y.begin(), y.end(), toId(c)));
}

std::optional<ContactClass> recordingClass(const Recording& r) {
  switch (r.kind().value_or(RecordingKind::kMixed)) {
    case RecordingKind::kFreeAir: return ContactClass::kNone;
    case RecordingKind::kTaskContact: return ContactClass::kTaskContact;
    case RecordingKind::kControlContact: return ContactClass::kControlContact;
    case RecordingKind::kCollision: return ContactClass::kCollision;
    case RecordingKind::kMixed: return std::nullopt;  // the per-sample labels tell
  }
  return std::nullopt;
}

bool isTaskReference(const Recording& r) { return r.hasReferenceRole() && referenceHasTaskContacts(r); }

bool referenceHasTaskContacts(const Recording& reference) {
  return reference.kind().value_or(RecordingKind::kFreeAir) != RecordingKind::kFreeAir;
}

void appendEventWindows(TrainingSet& set, const Recording& recording, const FeatureMatrix& features,
                        std::size_t first_sample, std::span<const ContactEvent> events,
                        std::optional<ContactClass> recording_class, std::size_t stride, std::size_t group,
                        bool skip_unlabelled_contact, std::size_t contact_horizon, std::size_t contact_tail) {
  if (stride == 0) throw InvalidArgument("training windows: stride must be at least 1");
  if (features.rows() + first_sample > recording.frames.size()) {
    throw InvalidArgument("training windows: " + std::to_string(features.rows()) + " feature rows from sample " +
                          std::to_string(first_sample) + " do not fit a recording of " +
                          std::to_string(recording.frames.size()) + " samples");
  }
  const bool has_labels = !recording.labels.empty();
  const bool has_events = !recording.events.empty();
  const std::size_t end_sample = first_sample + features.rows();
  // Start of the contact run each sample belongs to (same event id and label), for the horizon.
  std::vector<std::size_t> run_start;
  if (contact_horizon > 0 && (has_labels || has_events)) {
    run_start.resize(recording.frames.size());
    for (std::size_t s = 0; s < run_start.size(); ++s) {
      const bool same = s > 0 && (!has_events || recording.events[s] == recording.events[s - 1]) &&
                        (!has_labels || recording.labels[s] == recording.labels[s - 1]);
      run_start[s] = same ? run_start[s - 1] : s;
    }
  }
  for (const ContactEvent& e : events) {
    const std::size_t begin = std::max(e.begin, first_sample);
    for (std::size_t s = begin; s < std::min(e.end, end_sample); s += stride) {
      std::optional<ContactClass> label = recording_class;
      std::size_t from = s;  // the sample whose ground truth labels the window
      if (has_labels || has_events) {
        const auto in_contact = [&](std::size_t k) {
          return has_events ? recording.events[k] != 0
                            : (recording.labels[k].has_value() && *recording.labels[k] != ContactClass::kNone);
        };
        // s itself, or in a contact's tail the newest contact sample the window still holds.
        std::size_t back = 0;
        while (!in_contact(s - back) && back < contact_tail && back < s) ++back;
        from = s - back;
        if (!in_contact(from)) {
          label = ContactClass::kNone;
        } else if (has_labels && recording.labels[from].has_value()) {
          label = *recording.labels[from];
        } else if (has_labels && skip_unlabelled_contact) {
          continue;
        }
      }
      if (!label) continue;
      if (contact_horizon > 0 && (*label == ContactClass::kTaskContact || *label == ContactClass::kControlContact)) {
        const std::size_t start = run_start.empty() ? e.begin : run_start[from];
        if (from - start >= contact_horizon) continue;
      }
      set.x.appendRow(features.row(s - first_sample));
      set.y.push_back(toId(*label));
      set.group.push_back(group);
      set.sample.push_back(s);
    }
  }
}

}  // namespace cep
