#pragma once
/// @file
/// The daemon's fail-safe clock: every frame sent must get its verdict within a deadline, or
/// the robot is stopped. Pure logic on caller-given times, so tests drive it with any clock.

#include <chrono>
#include <cstdint>
#include <vector>

namespace cep::robotd {

/// Tracks the frames sent and not yet answered, oldest first, in a fixed ring (no allocation
/// after construction). Not thread-safe: the daemon's control thread owns it.
class Watchdog {
 public:
  using Clock = std::chrono::steady_clock;

  /// `deadline`: the longest a frame may wait for its verdict (> 0). `capacity`: how many
  /// unanswered frames it can track (> 0); a frame sent while that many are unanswered
  /// counts as expired, since the server is at least that far behind.
  Watchdog(std::chrono::microseconds deadline, std::size_t capacity);

  /// Frame `seq` (strictly increasing) was handed to the link at `sent`.
  void sent(std::uint64_t seq, Clock::time_point sent);
  /// The verdict for `seq` arrived: it and every earlier frame are answered (the server
  /// answers in order). Returns the wait of `seq` if it was tracked, else a negative duration.
  std::chrono::microseconds answered(std::uint64_t seq, Clock::time_point now);
  /// True when the oldest unanswered frame has waited longer than the deadline at `now`, or
  /// the ring overflowed.
  bool expired(Clock::time_point now) const noexcept;
  /// How long the oldest unanswered frame has waited at `now` (0 when none waits).
  std::chrono::microseconds oldestWait(Clock::time_point now) const noexcept;
  /// Frames sent and not answered yet.
  std::size_t pending() const noexcept { return count_; }
  /// Forgets every pending frame (after the link was replaced).
  void clear() noexcept;

  std::chrono::microseconds deadline() const noexcept { return deadline_; }

 private:
  struct Entry {
    std::uint64_t seq = 0;
    Clock::time_point sent{};
  };
  std::chrono::microseconds deadline_;
  std::vector<Entry> ring_;
  std::size_t head_ = 0;
  std::size_t count_ = 0;
  bool overflowed_ = false;
};

}  // namespace cep::robotd
