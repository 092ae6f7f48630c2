#include "cep/core/verdict_filter.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "cep/core/error.hpp"

namespace cep {

void VerdictFilterConfig::validate() const {
  if (!std::isfinite(time_constant_s) || time_constant_s < 0.0) {
    throw InvalidArgument("verdict filter: time_constant_s must be finite and >= 0, got " + std::to_string(time_constant_s));
  }
  if (!std::isfinite(decision_delay_s) || decision_delay_s < 0.0) {
    throw InvalidArgument("verdict filter: decision_delay_s must be finite and >= 0, got " + std::to_string(decision_delay_s));
  }
  if (mode != VerdictFilterMode::kEvidence && mode != VerdictFilterMode::kVote) {
    throw InvalidArgument("verdict filter: unknown mode " + std::to_string(static_cast<int>(mode)));
  }
  if (std::isnan(impact_window_s) || !(impact_window_s > 0.0)) {
    throw InvalidArgument(
        "verdict filter: impact_window_s must be > 0 (infinite: collisions always stop at once), got " +
        std::to_string(impact_window_s));
  }
  if (std::isfinite(impact_window_s) && !collision_immediate) {
    throw InvalidArgument("verdict filter: a finite impact_window_s needs collision_immediate (it limits it)");
  }
  if (std::isfinite(impact_window_s) && mode == VerdictFilterMode::kEvidence && time_constant_s <= 0.0) {
    throw InvalidArgument("verdict filter: a finite impact_window_s needs time_constant_s > 0 (or the vote mode)");
  }
  if (decision_delay_s > 0.0 && mode == VerdictFilterMode::kEvidence && time_constant_s <= 0.0) {
    throw InvalidArgument("verdict filter: decision_delay_s needs time_constant_s > 0 (or the vote mode)");
  }
}

VerdictFilter::VerdictFilter(const VerdictFilterConfig& config, double sample_rate_hz, std::span<const int> classes)
    : config_((config.validate(), config)) {
  if (!(std::isfinite(sample_rate_hz) && sample_rate_hz > 0.0)) {
    throw InvalidArgument("verdict filter: sample rate must be positive, got " + std::to_string(sample_rate_hz));
  }
  first_known_ = kContactClassCount;
  for (int c : classes) {
    if (c < 0 || static_cast<std::size_t>(c) >= kContactClassCount) {
      throw InvalidArgument("verdict filter: " + std::to_string(c) + " is not a class id");
    }
    known_[static_cast<std::size_t>(c)] = true;
    first_known_ = std::min(first_known_, static_cast<std::size_t>(c));
  }
  if (first_known_ == kContactClassCount) throw InvalidArgument("verdict filter: no class");
  const double dt = 1.0 / sample_rate_hz;
  decay_ = config_.time_constant_s > 0.0 ? std::exp(-dt / config_.time_constant_s) : 0.0;
  delay_frames_ = static_cast<std::size_t>(std::llround(config_.decision_delay_s / dt));
  // A window longer than any stream (1e6 s) is no limit; it also keeps llround in range.
  impact_frames_ = config_.impact_window_s < 1e6
                       ? std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(config_.impact_window_s / dt)))
                       : std::numeric_limits<std::size_t>::max();
}

ContactClass VerdictFilter::update(ContactClass frame_verdict,
                                   const std::array<double, kContactClassCount>& probability) noexcept {
  const bool vote = config_.mode == VerdictFilterMode::kVote;
  if (!vote && config_.time_constant_s <= 0.0) return frame_verdict;
  ++event_frames_;
  const auto own = static_cast<std::size_t>(toId(frame_verdict));
  if (vote) {
    if (frame_verdict != ContactClass::kNone && own < kContactClassCount && known_[own]) evidence_[own] += 1.0;
  } else {
    for (std::size_t c = 0; c < kContactClassCount; ++c) {
      if (known_[c]) evidence_[c] = decay_ * evidence_[c] + std::log(std::max(probability[c], 1e-9));
    }
  }
  if (config_.collision_immediate && frame_verdict == ContactClass::kCollision && event_frames_ <= impact_frames_) {
    return frame_verdict;
  }
  std::size_t best = first_known_;
  if (vote) {
    // The most-named class other than none; none while no window has named one.
    best = toId(ContactClass::kNone);
    double most = 0.0;
    for (std::size_t c = 0; c < kContactClassCount; ++c) {
      if (known_[c] && c != static_cast<std::size_t>(toId(ContactClass::kNone)) && evidence_[c] > most) {
        most = evidence_[c];
        best = c;
      }
    }
  } else {
    for (std::size_t c = first_known_ + 1; c < kContactClassCount; ++c) {
      if (known_[c] && evidence_[c] > evidence_[best]) best = c;
    }
  }
  const auto verdict = static_cast<ContactClass>(best);
  if (event_frames_ <= delay_frames_ && verdict != ContactClass::kCollision) return ContactClass::kNone;
  return verdict;
}

void VerdictFilter::endEvent() noexcept {
  evidence_.fill(0.0);
  event_frames_ = 0;
}

}  // namespace cep
