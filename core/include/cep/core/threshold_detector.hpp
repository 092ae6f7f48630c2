#pragma once
/// @file
/// Threshold-based contact event detector (TBM, SPEC §5): a sample is a contact candidate
/// when a sensor channel leaves its free-air band mean ± k·std.

#include <array>
#include <cstddef>
#include <span>
#include <vector>

#include "cep/core/contact_event.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/recording.hpp"

namespace cep {

/// Per-sensor-channel free-air statistics and the band width k. Immutable after
/// construction; all const member functions are thread-safe.
class ThresholdDetector {
 public:
  /// `channels`: only its sensor channels (tau_ext, w) are used; `mu` and `sigma` are indexed
  /// in kSensorChannelNames order [Nm or N] (entries of absent channels are ignored and stored
  /// as 0 and 1); `k` is the band half-width in standard deviations.
  /// Throws InvalidArgument when no sensor channel is present, a present channel's mu is not
  /// finite or its sigma is not a positive finite number (the message names it), or k is not
  /// a positive finite number.
  ThresholdDetector(const ChannelSet& channels, std::array<double, kSensorChannelCount> mu,
                    std::array<double, kSensorChannelCount> sigma, double k);

  /// Fits mean and population std per channel over all samples of all `free_air` recordings
  /// stacked; the channel set is the intersection of the recordings' sensor channels.
  /// Throws InvalidArgument when there are no recordings or no samples, the intersection has
  /// no sensor channel, or a channel is constant (std 0) or non-finite in the free-air data.
  static ThresholdDetector fit(std::span<const Recording> free_air, double k = 8.0);

  /// True when any present channel has |x − mu| > k·sigma, or is NaN (a sensor fault is
  /// treated as a contact). Per frame, no allocation.
  bool flag(const Frame& f) const noexcept;
  /// flag() for every frame of `r`. Throws InvalidArgument when `r` lacks a channel this
  /// detector needs; the message lists the missing channels.
  std::vector<bool> flags(const Recording& r) const;
  /// Contact events of `r`: flags() grouped by eventsFromFlags(…, merge_gap) [samples].
  /// Throws as flags().
  std::vector<ContactEvent> detect(const Recording& r, std::size_t merge_gap) const;

  /// Sensor channels used (no p, o or q).
  const ChannelSet& channels() const noexcept { return channels_; }
  /// Free-air means, kSensorChannelNames order [Nm or N]; 0 for absent channels.
  const std::array<double, kSensorChannelCount>& mean() const noexcept { return mu_; }
  /// Free-air population standard deviations [Nm or N]; 1 for absent channels.
  const std::array<double, kSensorChannelCount>& stddev() const noexcept { return sigma_; }
  /// Band half-width in standard deviations.
  double k() const noexcept { return k_; }

 private:
  ChannelSet channels_;
  std::array<double, kSensorChannelCount> mu_{};
  std::array<double, kSensorChannelCount> sigma_{};
  double k_ = 0.0;
  std::array<double, kSensorChannelCount> band_{};            // k·sigma of each present channel
  std::array<std::size_t, kSensorChannelCount> present_{};    // indices of the present channels
  std::size_t present_count_ = 0;
};

}  // namespace cep
