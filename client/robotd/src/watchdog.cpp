#include "cep/robotd/watchdog.hpp"

#include "cep/core/error.hpp"

namespace cep::robotd {

Watchdog::Watchdog(std::chrono::microseconds deadline, std::size_t capacity) : deadline_(deadline) {
  if (deadline.count() <= 0) throw InvalidArgument("watchdog: the deadline must be > 0");
  if (capacity == 0) throw InvalidArgument("watchdog: the capacity must be > 0");
  ring_.resize(capacity);
}

void Watchdog::sent(std::uint64_t seq, Clock::time_point sent) {
  if (count_ == ring_.size()) {
    overflowed_ = true;
    return;
  }
  ring_[(head_ + count_) % ring_.size()] = Entry{seq, sent};
  ++count_;
}

std::chrono::microseconds Watchdog::answered(std::uint64_t seq, Clock::time_point now) {
  std::chrono::microseconds wait{-1};
  while (count_ > 0 && ring_[head_].seq <= seq) {
    if (ring_[head_].seq == seq) wait = std::chrono::duration_cast<std::chrono::microseconds>(now - ring_[head_].sent);
    head_ = (head_ + 1) % ring_.size();
    --count_;
  }
  return wait;
}

bool Watchdog::expired(Clock::time_point now) const noexcept {
  return overflowed_ || (count_ > 0 && now - ring_[head_].sent > deadline_);
}

std::chrono::microseconds Watchdog::oldestWait(Clock::time_point now) const noexcept {
  if (count_ == 0) return std::chrono::microseconds{0};
  return std::chrono::duration_cast<std::chrono::microseconds>(now - ring_[head_].sent);
}

void Watchdog::clear() noexcept {
  head_ = 0;
  count_ = 0;
  overflowed_ = false;
}

}  // namespace cep::robotd
