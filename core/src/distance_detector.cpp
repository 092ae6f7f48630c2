#include "cep/core/distance_detector.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cep/core/error.hpp"

namespace cep {
namespace {

constexpr std::size_t kOrientationBegin = 3;
constexpr std::size_t kTauBegin = 7;
constexpr std::size_t kWrenchBegin = 14;
constexpr std::size_t kJointBegin = 20;
constexpr double kScaleFloor = 1e-6;

bool dimPresent(const ChannelSet& c, std::size_t k) noexcept {
  if (k < kOrientationBegin) return c.position;
  if (k < kTauBegin) return c.orientation;
  if (k < kWrenchBegin) return c.tau[k - kTauBegin];
  if (k < kJointBegin) return c.wrench[k - kWrenchBegin];
  return c.joint[k - kJointBegin];
}

std::size_t dimCount(const ChannelSet& c) noexcept {
  std::size_t n = 0;
  for (std::size_t k = 0; k < kDistanceDimCount; ++k) n += dimPresent(c, k) ? 1 : 0;
  return n;
}

// The 27 distance dimensions of a frame; `o_sign` multiplies the quaternion (sign alignment).
std::array<double, kDistanceDimCount> gather(const Frame& f, double o_sign) noexcept {
  std::array<double, kDistanceDimCount> v{};
  std::copy(f.p.begin(), f.p.end(), v.begin());
  for (std::size_t i = 0; i < 4; ++i) v[kOrientationBegin + i] = o_sign * f.o[i];
  std::copy(f.tau_ext.begin(), f.tau_ext.end(), v.begin() + kTauBegin);
  std::copy(f.w.begin(), f.w.end(), v.begin() + kWrenchBegin);
  std::copy(f.q.begin(), f.q.end(), v.begin() + kJointBegin);
  return v;
}

double quatDot(const std::array<double, 4>& a, const std::array<double, 4>& b) noexcept {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
}

void requireChannels(const Recording& r, const ChannelSet& needed, const char* what) {
  if (!r.channels.covers(needed)) {
    throw InvalidArgument(std::string("distance detector: ") + what + " lacks channel(s) " + r.channels.missing(needed) +
                          " needed by the detector");
  }
}

}  // namespace

DistanceDetector::DistanceDetector(const ChannelSet& channels, std::array<double, kDistanceDimCount> scales,
                                   double threshold, double relative_tolerance)
    : channels_(channels), threshold_(threshold), relative_tolerance_(relative_tolerance) {
  if (dimCount(channels_) == 0) throw InvalidArgument("distance detector: the channel set has no channel to compare");
  if (!(relative_tolerance >= 0.0 && relative_tolerance <= 10.0)) {
    throw InvalidArgument("distance detector: relative tolerance must be in [0, 10], got " +
                          std::to_string(relative_tolerance));
  }
  if (!(threshold >= 0.0) || !std::isfinite(threshold)) {
    throw InvalidArgument("distance detector: threshold must be a non-negative finite number, got " +
                          std::to_string(threshold));
  }
  for (std::size_t k = 0; k < kDistanceDimCount; ++k) {
    if (!dimPresent(channels_, k)) {
      scales_[k] = 1.0;
      continue;
    }
    if (!(scales[k] > 0.0) || !std::isfinite(scales[k])) {
      throw InvalidArgument("distance detector: scale of " + std::string(kDistanceDimNames[k]) +
                            " must be a positive finite number, got " + std::to_string(scales[k]));
    }
    scales_[k] = scales[k];
    inv_scale_[k] = 1.0 / scales[k];
    present_[k] = true;
  }
}

std::array<double, kDistanceDimCount> DistanceDetector::fitScales(std::span<const Recording> free_air,
                                                                  const ChannelSet& channels) {
  if (free_air.empty()) throw InvalidArgument("distance detector: no free-air recordings to fit the scales");
  if (dimCount(channels) == 0) throw InvalidArgument("distance detector: the channel set has no channel to compare");
  std::size_t samples = 0;
  for (std::size_t r = 0; r < free_air.size(); ++r) {
    if (!free_air[r].channels.covers(channels)) {
      throw InvalidArgument("distance detector: free-air recording " + std::to_string(r) + " lacks channel(s) " +
                            free_air[r].channels.missing(channels));
    }
    samples += free_air[r].frames.size();
  }
  if (samples == 0) throw InvalidArgument("distance detector: the free-air recordings have no samples");

  // Sign-continuous quaternions: each aligned with its predecessor, each recording's first
  // sample with the very first one, so the stacked spread measures rotation, not sign flips.
  std::vector<std::array<double, kDistanceDimCount>> stacked;
  stacked.reserve(samples);
  bool have_anchor = false;
  std::array<double, 4> anchor{};
  for (const auto& rec : free_air) {
    std::array<double, 4> prev{};
    for (std::size_t i = 0; i < rec.frames.size(); ++i) {
      const Frame& f = rec.frames[i];
      const std::array<double, 4>& ref = i == 0 ? anchor : prev;
      const double sign = (i == 0 && !have_anchor) || quatDot(f.o, ref) >= 0.0 ? 1.0 : -1.0;
      stacked.push_back(gather(f, sign));
      for (std::size_t j = 0; j < 4; ++j) prev[j] = sign * f.o[j];
      if (!have_anchor) {
        anchor = prev;
        have_anchor = true;
      }
    }
  }
  std::array<long double, kDistanceDimCount> sum{};
  for (const auto& v : stacked) {
    for (std::size_t k = 0; k < kDistanceDimCount; ++k) sum[k] += v[k];
  }
  std::array<long double, kDistanceDimCount> mean{};
  for (std::size_t k = 0; k < kDistanceDimCount; ++k) mean[k] = sum[k] / static_cast<long double>(samples);
  std::array<long double, kDistanceDimCount> ss{};
  for (const auto& v : stacked) {
    for (std::size_t k = 0; k < kDistanceDimCount; ++k) {
      const long double dev = v[k] - mean[k];
      ss[k] += dev * dev;
    }
  }
  std::array<double, kDistanceDimCount> scales{};
  for (std::size_t k = 0; k < kDistanceDimCount; ++k) {
    const double s = static_cast<double>(std::sqrt(ss[k] / static_cast<long double>(samples)));
    scales[k] = dimPresent(channels, k) ? std::max(kScaleFloor, s) : 1.0;
    if (dimPresent(channels, k) && !std::isfinite(s)) {
      throw InvalidArgument("distance detector: free-air values of " + std::string(kDistanceDimNames[k]) +
                            " are not finite");
    }
  }
  return scales;
}

std::array<double, kDistanceDimCount> DistanceDetector::fitRepeatabilityScales(
    std::span<const RunPair> runs, const ChannelSet& channels, const std::array<double, kDistanceDimCount>& base) {
  if (runs.empty()) throw InvalidArgument("distance detector: no execution/reference pairs to fit the scales");
  constexpr std::size_t kSensorDims = kJointCount + kWrenchDim;  // tau1..tau7, fx..mz from kTauBegin
  std::array<std::vector<double>, kSensorDims> dev;
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const RunPair& run = runs[r];
    if (run.execution == nullptr || run.reference == nullptr) {
      throw InvalidArgument("distance detector: pair " + std::to_string(r) + " lacks its execution or reference");
    }
    for (const Recording* rec : {run.execution, run.reference}) {
      if (!rec->channels.covers(channels)) {
        throw InvalidArgument("distance detector: pair " + std::to_string(r) + " lacks channel(s) " +
                              rec->channels.missing(channels));
      }
    }
    if (run.execution->frames.empty()) continue;
    const Recording e = deviationRecording(*run.execution, *run.reference, DeviationOf::kTorqueAndWrench);
    for (const Frame& f : e.frames) {
      for (std::size_t c = 0; c < kSensorDims; ++c) dev[c].push_back(sensorChannel(f, c));
    }
  }
  if (dev[0].empty()) throw InvalidArgument("distance detector: the execution/reference pairs have no frames");
  auto median = [](std::vector<double>& v) {
    const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
  };
  std::array<double, kDistanceDimCount> scales = base;
  for (std::size_t c = 0; c < kSensorDims; ++c) {
    const std::size_t k = kTauBegin + c;
    if (!dimPresent(channels, k)) continue;
    std::vector<double>& v = dev[c];
    const double centre = median(v);
    for (double& x : v) x = std::abs(x - centre);
    const double s = 1.4826 * median(v);
    if (!std::isfinite(s)) {
      throw InvalidArgument("distance detector: deviations of " + std::string(kDistanceDimNames[k]) +
                            " are not finite");
    }
    scales[k] = std::max(kScaleFloor, s);
  }
  return scales;
}

void DistanceDetector::fillTerms(const Frame& x, const Frame& reference, double* term) const noexcept {
  const double o_sign = quatDot(x.o, reference.o) < 0.0 ? -1.0 : 1.0;
  const auto a = gather(x, 1.0);
  const auto b = gather(reference, o_sign);
  // Fixed-length loops the compiler vectorises; absent dimensions are masked (not multiplied
  // by 0) so that whatever they hold cannot leak in.
  for (std::size_t k = 0; k < kDistanceDimCount; ++k) {
    const double r = present_[k] ? std::abs(a[k] - b[k]) * inv_scale_[k] : 0.0;
    term[k] = r * std::sqrt(r);  // r^1.5
  }
  if (relative_tolerance_ > 0.0) {
    // The wrench (dimensions 14..19): the scale widened by α times the reference's load.
    for (std::size_t k = kWrenchBegin; k < kWrenchBegin + kWrenchDim; ++k) {
      if (!present_[k]) continue;
      const double r = std::abs(a[k] - b[k]) / (scales_[k] + relative_tolerance_ * std::abs(b[k]));
      term[k] = r * std::sqrt(r);
    }
  }
}

double DistanceDetector::distance(const Frame& x, const Frame& reference) const noexcept {
  std::array<double, kDistanceDimCount + 1> term{};  // the dimensions and a zero pad
  static_assert(term.size() % 4 == 0);
  fillTerms(x, reference, term.data());
  // Four partial sums break the add chain.
  double part[4] = {0.0, 0.0, 0.0, 0.0};
  for (std::size_t k = 0; k < term.size(); k += 4) {
    for (std::size_t j = 0; j < 4; ++j) part[j] += term[k + j];
  }
  return (part[0] + part[1]) + (part[2] + part[3]);
}

std::array<double, kDistanceDimCount> DistanceDetector::terms(const Frame& x, const Frame& reference) const noexcept {
  std::array<double, kDistanceDimCount> term{};
  fillTerms(x, reference, term.data());
  return term;
}

namespace {

// f(execution frame, reference frame at the same trajectory time) for every execution frame, in
// order, the reference's last frame held past its end (distances(), termSeries()).
template <class F>
void forEachAligned(const Recording& execution, const Recording& reference, F&& f) {
  if (execution.frames.empty()) return;
  if (reference.frames.empty()) throw InvalidArgument("distance detector: the reference recording has no frames");
  const std::size_t last = reference.frames.size() - 1;
  for (std::size_t i = 0; i < execution.frames.size(); ++i) f(execution.frames[i], reference.frames[std::min(i, last)]);
}

}  // namespace

std::vector<double> DistanceDetector::distances(const Recording& execution, const Recording& reference) const {
  requireChannels(execution, channels_, "execution");
  requireChannels(reference, channels_, "reference");
  std::vector<double> d;
  d.reserve(execution.frames.size());
  forEachAligned(execution, reference, [&](const Frame& x, const Frame& y) { d.push_back(distance(x, y)); });
  return d;
}

std::vector<std::array<double, kDistanceDimCount>> DistanceDetector::termSeries(const Recording& execution,
                                                                                const Recording& reference) const {
  requireChannels(execution, channels_, "execution");
  requireChannels(reference, channels_, "reference");
  std::vector<std::array<double, kDistanceDimCount>> t;
  t.reserve(execution.frames.size());
  forEachAligned(execution, reference, [&](const Frame& x, const Frame& y) { t.push_back(terms(x, y)); });
  return t;
}

std::vector<ContactEvent> DistanceDetector::detect(const Recording& execution, const Recording& reference,
                                                   std::size_t merge_gap) const {
  const auto d = distances(execution, reference);
  std::vector<bool> flags(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) flags[i] = !(d[i] <= threshold_);
  return eventsFromFlags(flags, merge_gap);
}

double DistanceDetector::thresholdFromChangepoints(std::span<const std::vector<double>> distances,
                                                   std::span<const std::vector<std::size_t>> changepoints) {
  if (distances.size() != changepoints.size()) {
    throw InvalidArgument("distance detector: " + std::to_string(distances.size()) + " distance series but " +
                          std::to_string(changepoints.size()) + " changepoint lists");
  }
  long double sum = 0.0L;
  std::size_t count = 0;
  for (std::size_t r = 0; r < distances.size(); ++r) {
    for (std::size_t c : changepoints[r]) {
      if (c >= distances[r].size()) {
        throw InvalidArgument("distance detector: changepoint " + std::to_string(c) + " of recording " +
                              std::to_string(r) + " is outside its " + std::to_string(distances[r].size()) +
                              " distances");
      }
      sum += distances[r][c];
      ++count;
    }
  }
  if (count == 0) throw InvalidArgument("distance detector: no changepoints to derive the threshold from");
  const double mean = static_cast<double>(sum / static_cast<long double>(count));
  if (!std::isfinite(mean)) throw InvalidArgument("distance detector: the distances at the changepoints are not finite");
  return mean;
}

std::vector<ContactEvent> DistanceDetector::eventsFromChangepoints(std::span<const std::size_t> changepoints) {
  if (changepoints.size() % 2 != 0) {
    throw InvalidArgument("distance detector: " + std::to_string(changepoints.size()) +
                          " changepoints cannot be paired into contact events (need an even count)");
  }
  for (std::size_t i = 1; i < changepoints.size(); ++i) {
    if (changepoints[i] <= changepoints[i - 1]) {
      throw InvalidArgument("distance detector: changepoints are not strictly ascending at position " +
                            std::to_string(i));
    }
  }
  std::vector<ContactEvent> events;
  events.reserve(changepoints.size() / 2);
  for (std::size_t i = 0; i < changepoints.size(); i += 2) events.push_back({changepoints[i], changepoints[i + 1]});
  return events;
}

std::vector<ContactEvent> DistanceDetector::eventsFromDistances(std::span<const double> d, std::size_t contacts,
                                                                const ChangepointOptions& options) {
  const auto result = findChangepoints(d, 2 * contacts, options);
  return eventsFromChangepoints(result.changepoints);
}

Frame deviationFrame(const Frame& execution, const Frame& reference, DeviationOf of) noexcept {
  Frame f = execution;
  for (std::size_t j = 0; j < kJointCount; ++j) f.tau_ext[j] -= reference.tau_ext[j];
  if (of == DeviationOf::kTorqueAndWrench) {
    for (std::size_t d = 0; d < kWrenchDim; ++d) f.w[d] -= reference.w[d];
  }
  return f;
}

Recording deviationRecording(const Recording& execution, const Recording& reference, DeviationOf of) {
  Recording out = execution;
  if (out.frames.empty()) return out;
  if (reference.frames.empty()) throw InvalidArgument("deviation: the reference recording has no frames");
  const std::size_t last = reference.frames.size() - 1;
  for (std::size_t i = 0; i < out.frames.size(); ++i)
    out.frames[i] = deviationFrame(execution.frames[i], reference.frames[std::min(i, last)], of);
  return out;
}

}  // namespace cep
