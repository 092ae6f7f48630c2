#include "pacing.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "cep/core/error.hpp"

namespace cep::load {

PacingSchedule::PacingSchedule(double rate_hz, std::size_t batch, std::size_t robots, double seconds,
                               std::size_t phase_groups)
    : rate_hz_(rate_hz), batch_(batch), robots_(robots), groups_(std::min(robots, phase_groups)), frames_(0) {
  std::ostringstream why;
  if (!(std::isfinite(rate_hz) && rate_hz > 0.0)) why << "rate " << rate_hz << " Hz is not positive";
  else if (batch == 0) why << "batch size 0";
  else if (robots == 0) why << "robot count 0";
  else if (phase_groups == 0) why << "phase group count 0";
  else if (!(std::isfinite(seconds) && seconds > 0.0)) why << "duration " << seconds << " s is not positive";
  if (!why.str().empty()) throw InvalidArgument("load schedule: " + why.str());
  // Frames i with i / rate < seconds; a product within rounding of an integer n holds n frames.
  const double product = rate_hz * seconds;
  const double nearest = std::round(product);
  frames_ = static_cast<std::uint64_t>(std::abs(product - nearest) < 1e-9 * std::max(1.0, product) ? nearest
                                                                                                    : std::ceil(product));
  if (frames_ == 0) throw InvalidArgument("load schedule: no frame is due within " + std::to_string(seconds) + " s");
}

std::chrono::nanoseconds PacingSchedule::phase(std::size_t robot) const noexcept {
  return std::chrono::nanoseconds(
      std::llround(static_cast<double>(robot % groups_) * 1e9 / (static_cast<double>(groups_) * rate_hz_)));
}

std::chrono::nanoseconds PacingSchedule::frameDue(std::size_t robot, std::uint64_t frame) const noexcept {
  return phase(robot) + std::chrono::nanoseconds(std::llround(static_cast<double>(frame) * 1e9 / rate_hz_));
}

std::size_t PacingSchedule::batchSize(std::uint64_t index) const noexcept {
  const std::uint64_t first = batchFirstFrame(index);
  if (first >= frames_) return 0;
  return static_cast<std::size_t>(std::min<std::uint64_t>(batch_, frames_ - first));
}

std::chrono::nanoseconds PacingSchedule::batchDue(std::size_t robot, std::uint64_t index) const noexcept {
  const std::uint64_t last = std::min(batchFirstFrame(index) + batch_, frames_) - 1;
  return frameDue(robot, last);
}

}  // namespace cep::load
