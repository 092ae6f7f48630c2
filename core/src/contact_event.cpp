#include "cep/core/contact_event.hpp"

namespace cep {
namespace {

template <typename Flags>
std::vector<ContactEvent> groupFlags(const Flags& flags, std::size_t merge_gap) {
  std::vector<ContactEvent> events;
  for (std::size_t i = 0; i < flags.size(); ++i) {
    if (!flags[i]) continue;
    if (!events.empty() && i - events.back().end < merge_gap) {
      events.back().end = i + 1;  // bridge the short gap
    } else if (!events.empty() && i == events.back().end) {
      events.back().end = i + 1;
    } else {
      events.push_back({i, i + 1});
    }
  }
  return events;
}

}  // namespace

std::vector<ContactEvent> eventsFromFlags(std::span<const bool> flags, std::size_t merge_gap) {
  return groupFlags(flags, merge_gap);
}

std::vector<ContactEvent> eventsFromFlags(const std::vector<bool>& flags, std::size_t merge_gap) {
  return groupFlags(flags, merge_gap);
}

}  // namespace cep
