#pragma once
/// @file
/// Contact events: runs of flagged samples found by a contact event detector (CED).

#include <cstddef>
#include <span>
#include <vector>

namespace cep {

/// A contact event as a half-open range of sample indices [begin, end).
struct ContactEvent {
  std::size_t begin = 0;  ///< index of the first flagged sample
  std::size_t end = 0;    ///< one past the last flagged sample
  std::size_t length() const noexcept { return end - begin; }
  bool operator==(const ContactEvent&) const = default;
};

/// Groups flagged samples into events. Gaps of fewer than `merge_gap` unflagged samples
/// between two runs are bridged (merge_gap = 0 bridges nothing).
std::vector<ContactEvent> eventsFromFlags(std::span<const bool> flags, std::size_t merge_gap);
std::vector<ContactEvent> eventsFromFlags(const std::vector<bool>& flags, std::size_t merge_gap);

}  // namespace cep
