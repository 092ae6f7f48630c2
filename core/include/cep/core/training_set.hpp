#pragma once
/// @file
/// Labelled training windows from recordings (thesis Alg. 1, SPEC §6).

#include <cstddef>
#include <optional>
#include <span>
#include <vector>

#include "cep/core/contact_class.hpp"
#include "cep/core/contact_event.hpp"
#include "cep/core/feature_matrix.hpp"
#include "cep/core/recording.hpp"

namespace cep {

/// Feature rows with their class ids, the recording each came from (for grouped CV)
/// and the sample index of the window's newest frame.
struct TrainingSet {
  FeatureMatrix x;
  std::vector<int> y;                  ///< contact class id per row
  std::vector<std::size_t> group;      ///< caller's recording index per row
  std::vector<std::size_t> sample;     ///< index of the window's newest sample in its recording

  std::size_t size() const noexcept { return y.size(); }
  /// Number of rows of class c.
  std::size_t count(ContactClass c) const noexcept;
};

/// The class a whole recording stands for, from its metadata `kind`
/// (free_air -> none, task_contact, control_contact, collision); nullopt for `mixed` or none.
std::optional<ContactClass> recordingClass(const Recording& r);

/// True for the reference run of a task that has contacts of its own (metadata `role:
/// reference` and a `kind` other than free_air): the task's nominal execution, run once without
/// human interaction (thesis §2.2). It serves as the DBM reference of the task's executions and
/// is not itself a labelled example: training and evaluation leave it out.
bool isTaskReference(const Recording& r);

/// True when `reference` contains the task's own contacts (its `kind` is not free_air): a DBM
/// distance to it does not see those contacts, only what deviates from the task.
bool referenceHasTaskContacts(const Recording& reference);

/// Appends the windows of `features` (rows from extractFeatures(): row i is the window
/// ending at sample first_sample + i) that end inside one of `events`, every `stride`-th
/// sample of each event. The label of a window ending at sample s:
///   - with ground truth (label or event column): `none` if s is not in true contact
///     (a detector false positive the classifier must learn to reject); otherwise the
///     ground-truth label at s if there is one, else `recording_class`;
///   - without ground truth: `recording_class`.
/// Windows whose label would be unknown (no class for a mixed recording) are skipped, and with
/// `skip_unlabelled_contact` so are windows in true contact whose ground-truth label is empty
/// (the part of a collision after its initial impact, SPEC §7, which the scoring ignores too).
/// With `contact_horizon` > 0 [samples], a window labelled task_contact or control_contact is
/// kept only if it ends within that many samples of the start of its contact: the run of
/// samples with the same ground-truth event id and label (without ground truth, the detected
/// event's start), so a hand contact that begins during a task contact has its own start.
/// `none` and `collision` windows are not limited.
/// With `contact_tail` > 0 [samples] (beyond SPEC §6, whose windows take the label of their
/// newest sample), a window whose newest sample is past a true contact, but which still holds
/// one of that contact's samples among its last `contact_tail` samples, is labelled as that
/// newest contact sample would be, instead of `none`: the windows just after a tap still show
/// the tap, and at run time the detector's hold keeps classifying them.
/// Throws InvalidArgument on stride 0 or a feature matrix that does not fit the recording.
void appendEventWindows(TrainingSet& set, const Recording& recording, const FeatureMatrix& features,
                        std::size_t first_sample, std::span<const ContactEvent> events,
                        std::optional<ContactClass> recording_class, std::size_t stride, std::size_t group,
                        bool skip_unlabelled_contact = false, std::size_t contact_horizon = 0,
                        std::size_t contact_tail = 0);

}  // namespace cep
