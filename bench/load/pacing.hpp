#pragma once
/// @file
/// The send schedule of the load generator: when each frame and each batch of each simulated
/// robot is due, as an absolute offset from the run's start (no accumulated drift).

#include <chrono>
#include <cstddef>
#include <cstdint>

namespace cep::load {

/// The pacing of K robots, each sending the frames due within `seconds` at `rate_hz`, `batch`
/// frames per message. The robots spread over one frame period in G = min(K, phase_groups)
/// groups: robot r is shifted by (r mod G) / (G · rate_hz), so the server sees a steady load
/// rather than K frames at the same instant, and the pacer wakes at most G times per period.
/// Plain value, thread-safe to read.
class PacingSchedule {
 public:
  /// Default of the most distinct send instants per frame period (robots beyond share one).
  static constexpr std::size_t kPhaseGroups = 8;

  /// Throws InvalidArgument for a rate that is not positive and finite, a batch, robot or group
  /// count of 0, or a duration that is not positive and finite or holds no frame.
  PacingSchedule(double rate_hz, std::size_t batch, std::size_t robots, double seconds,
                 std::size_t phase_groups = kPhaseGroups);

  /// [ns] frame `frame` (0-based) of robot `robot`, from the start: phase(robot) + frame / rate.
  /// Computed from the index (never by adding periods), so a late frame does not shift the next.
  std::chrono::nanoseconds frameDue(std::size_t robot, std::uint64_t frame) const noexcept;
  /// [ns] batch `index` of robot `robot`: due when its last frame is (a robot has a batch ready
  /// once its last sample exists).
  std::chrono::nanoseconds batchDue(std::size_t robot, std::uint64_t index) const noexcept;
  /// [ns] robot `robot`'s shift within one frame period: (robot mod G) / (G · rate).
  std::chrono::nanoseconds phase(std::size_t robot) const noexcept;
  /// First frame (0-based) of batch `index`.
  std::uint64_t batchFirstFrame(std::uint64_t index) const noexcept { return index * batch_; }
  /// Frames in batch `index` (`batch`, fewer in the last one).
  std::size_t batchSize(std::uint64_t index) const noexcept;

  /// Frames each robot sends: those due before `seconds` (frame / rate < seconds).
  std::uint64_t framesPerRobot() const noexcept { return frames_; }
  /// Batches each robot sends (the last may be partial).
  std::uint64_t batchesPerRobot() const noexcept { return (frames_ + batch_ - 1) / batch_; }
  /// [ns] one frame period, 1 / rate: a batch sent this much after it was due counts as late.
  std::chrono::nanoseconds period() const noexcept { return frameDue(0, 1); }

  double rateHz() const noexcept { return rate_hz_; }
  std::size_t batch() const noexcept { return batch_; }
  std::size_t robots() const noexcept { return robots_; }

 private:
  double rate_hz_;
  std::size_t batch_;
  std::size_t robots_;
  std::size_t groups_;  // min(robots, phase_groups)
  std::uint64_t frames_;
};

}  // namespace cep::load
