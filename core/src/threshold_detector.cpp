#include "cep/core/threshold_detector.hpp"

#include <cmath>
#include <sstream>
#include <string>

#include "cep/core/error.hpp"

namespace cep {
namespace {

ChannelSet sensorPart(const ChannelSet& channels) {
  ChannelSet s;
  s.tau = channels.tau;
  s.wrench = channels.wrench;
  return s;
}

std::string channelName(std::size_t c) { return std::string(kSensorChannelNames[c]); }

}  // namespace

ThresholdDetector::ThresholdDetector(const ChannelSet& channels, std::array<double, kSensorChannelCount> mu,
                                     std::array<double, kSensorChannelCount> sigma, double k)
    : channels_(sensorPart(channels)), k_(k) {
  if (channels_.sensorCount() == 0) {
    throw InvalidArgument("threshold detector: the channel set has no sensor channel (tau_ext or wrench)");
  }
  if (!(k > 0.0) || !std::isfinite(k)) {
    throw InvalidArgument("threshold detector: k must be a positive finite number, got " + std::to_string(k));
  }
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    if (!channels_.hasSensor(c)) {
      mu_[c] = 0.0;
      sigma_[c] = 1.0;
      continue;
    }
    if (!std::isfinite(mu[c])) {
      throw InvalidArgument("threshold detector: mean of channel " + channelName(c) + " is not finite");
    }
    if (!(sigma[c] > 0.0) || !std::isfinite(sigma[c])) {
      throw InvalidArgument("threshold detector: std of channel " + channelName(c) +
                            " must be a positive finite number, got " + std::to_string(sigma[c]));
    }
    mu_[c] = mu[c];
    sigma_[c] = sigma[c];
    band_[present_count_] = k * sigma[c];
    present_[present_count_++] = c;
  }
}

ThresholdDetector ThresholdDetector::fit(std::span<const Recording> free_air, double k) {
  if (free_air.empty()) throw InvalidArgument("threshold detector: no free-air recordings to fit");
  ChannelSet channels = sensorPart(free_air.front().channels);
  std::size_t samples = 0;
  for (const auto& r : free_air) {
    channels.tau &= r.channels.tau;
    channels.wrench &= r.channels.wrench;
    samples += r.frames.size();
  }
  if (samples == 0) throw InvalidArgument("threshold detector: the free-air recordings have no samples");
  if (channels.sensorCount() == 0) {
    throw InvalidArgument("threshold detector: the free-air recordings share no sensor channel (tau_ext or wrench)");
  }
  // Two passes in long double: the mean first, then the centred sum of squares.
  std::array<long double, kSensorChannelCount> sum{};
  for (const auto& r : free_air) {
    for (const auto& f : r.frames) {
      for (std::size_t c = 0; c < kSensorChannelCount; ++c) sum[c] += sensorChannel(f, c);
    }
  }
  std::array<double, kSensorChannelCount> mu{};
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) mu[c] = static_cast<double>(sum[c] / samples);
  std::array<long double, kSensorChannelCount> ss{};
  for (const auto& r : free_air) {
    for (const auto& f : r.frames) {
      for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
        const long double dev = static_cast<long double>(sensorChannel(f, c)) - mu[c];
        ss[c] += dev * dev;
      }
    }
  }
  std::array<double, kSensorChannelCount> sigma{};
  for (std::size_t c = 0; c < kSensorChannelCount; ++c) {
    sigma[c] = static_cast<double>(std::sqrt(ss[c] / samples));
    if (channels.hasSensor(c) && std::isfinite(sigma[c]) && !(sigma[c] > 0.0)) {
      throw InvalidArgument("threshold detector: channel " + channelName(c) +
                            " is constant in the free-air recordings (std 0); a band cannot be fitted");
    }
  }
  return ThresholdDetector(channels, mu, sigma, k);
}

bool ThresholdDetector::flag(const Frame& f) const noexcept {
  for (std::size_t i = 0; i < present_count_; ++i) {
    const std::size_t c = present_[i];
    // Written as !(… <= …) so that a NaN reading flags.
    if (!(std::abs(sensorChannel(f, c) - mu_[c]) <= band_[i])) return true;
  }
  return false;
}

std::vector<bool> ThresholdDetector::flags(const Recording& r) const {
  if (!r.channels.covers(channels_)) {
    throw InvalidArgument("threshold detector: recording lacks channel(s) " + r.channels.missing(channels_) +
                          " needed by the detector");
  }
  std::vector<bool> out(r.frames.size());
  for (std::size_t i = 0; i < r.frames.size(); ++i) out[i] = flag(r.frames[i]);
  return out;
}

std::vector<ContactEvent> ThresholdDetector::detect(const Recording& r, std::size_t merge_gap) const {
  return eventsFromFlags(flags(r), merge_gap);
}

}  // namespace cep
