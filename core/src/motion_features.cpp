#include "cep/core/motion_features.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "cep/core/error.hpp"

namespace cep {

std::vector<std::string> motionFeatureNames() {
  return {"plan_speed", "plan_work", "plan_cos", "deviation_work"};
}

std::vector<std::string> classifierFeatureNames(const ChannelSet& channels, bool motion) {
  std::vector<std::string> names = featureNames(channels);
  if (motion) {
    for (auto& n : motionFeatureNames()) names.push_back(std::move(n));
  }
  return names;
}

ChannelSet motionChannels(const ChannelSet& channels) noexcept {
  ChannelSet m;
  m.tau = channels.tau & channels.joint;
  m.joint = m.tau;
  return m;
}

bool hasMotionJoints(const ChannelSet& channels) noexcept {
  return motionChannels(channels).tau.any();
}

void requireMotionInput(const Recording& r, const ChannelSet& channels, const std::string& what, std::size_t frames) {
  const ChannelSet needed = motionChannels(channels);
  if (!r.channels.covers(needed)) {
    throw InvalidArgument("planned-motion features: the " + what + " lacks channels " + r.channels.missing(needed));
  }
  for (std::size_t i = 0; i < std::min(frames, r.frames.size()); ++i) {
    const Frame& f = r.frames[i];
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (needed.tau[j] && !(std::isfinite(f.tau_ext[j]) && std::isfinite(f.q[j]))) {
        std::ostringstream msg;
        msg << "planned-motion features: the " << what << " has a non-finite tau" << (j + 1) << " or q" << (j + 1)
            << " at sample " << i;
        throw InvalidArgument(msg.str());
      }
    }
  }
}

MotionFeatureWindow::MotionFeatureWindow(const FeatureConfig& config, const ChannelSet& channels)
    : config_((config.validate(), config)) {
  if (!hasMotionJoints(channels)) {
    throw InvalidArgument("planned-motion features: the channel set has no joint with both tau_ext and q");
  }
  const ChannelSet used = motionChannels(channels);
  for (std::size_t j = 0; j < kJointCount; ++j) used_[j] = used.tau[j];
  q_ref_.assign(config_.window, {});
  q_.assign(config_.window, {});
  dtau_.assign(config_.window, {});
}

void MotionFeatureWindow::reset() noexcept {
  next_ = 0;
  count_ = 0;
  features_.fill(0.0);
}

bool MotionFeatureWindow::push(const Frame& execution, const Frame& reference) noexcept {
  auto& q = q_ref_[next_];
  auto& qe = q_[next_];
  auto& d = dtau_[next_];
  for (std::size_t j = 0; j < kJointCount; ++j) {
    q[j] = used_[j] ? reference.q[j] : 0.0;
    qe[j] = used_[j] ? execution.q[j] : 0.0;
    d[j] = used_[j] ? execution.tau_ext[j] - reference.tau_ext[j] : 0.0;
  }
  next_ = next_ + 1 == config_.window ? 0 : next_ + 1;
  if (count_ < config_.window) ++count_;
  if (count_ < config_.window) return false;
  compute();
  return true;
}

void MotionFeatureWindow::compute() noexcept {
  const std::size_t n = config_.window;
  const double rate = config_.sample_rate_hz;
  const double dt = 1.0 / rate;
  // next_ is the oldest slot of the full ring.
  double dot = 0.0, vv = 0.0, tt = 0.0, newest_speed2 = 0.0, off_plan = 0.0;
  for (std::size_t k = 1; k < n; ++k) {
    const std::size_t i = (next_ + k) % n, h = (next_ + k - 1) % n;
    const auto& prev = q_ref_[h];
    const auto& cur = q_ref_[i];
    const auto& d = dtau_[i];
    double speed2 = 0.0;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      if (!used_[j]) continue;
      const double v = (cur[j] - prev[j]) * rate;
      const double ve = (q_[i][j] - q_[h][j]) * rate;
      dot += v * d[j];
      off_plan += (ve - v) * d[j];
      speed2 += v * v;
      tt += d[j] * d[j];
    }
    vv += speed2;
    if (k + 1 == n) newest_speed2 = speed2;
  }
  features_[0] = std::sqrt(newest_speed2);
  features_[1] = dot * dt;
  features_[2] = vv > 0.0 && tt > 0.0 ? std::clamp(dot / std::sqrt(vv * tt), -1.0, 1.0) : 0.0;
  features_[3] = off_plan * dt;
}

FeatureMatrix extractMotionFeatures(const Recording& execution, const Recording& reference, const FeatureConfig& config,
                                    const ChannelSet& channels) {
  MotionFeatureWindow window(config, channels);
  if (reference.frames.empty()) throw InvalidArgument("planned-motion features: the reference recording has no frames");
  requireMotionInput(execution, channels, "recording");
  // The reference frames the execution is aligned with (its last is held past its end).
  requireMotionInput(reference, channels, "reference", execution.frames.size());
  const std::size_t n = config.window;
  const std::size_t frames = execution.frames.size();
  FeatureMatrix out(frames >= n ? frames - n + 1 : 0, kMotionFeatureCount);
  const std::size_t last = reference.frames.size() - 1;
  for (std::size_t i = 0; i < frames; ++i) {
    const Frame& e = execution.frames[i];
    const Frame& y = reference.frames[std::min(i, last)];
    if (window.push(e, y)) {
      const auto& f = window.features();
      std::copy(f.begin(), f.end(), out.row(i + 1 - n).begin());
    }
  }
  return out;
}

FeatureMatrix appendColumns(const FeatureMatrix& a, const FeatureMatrix& b) {
  if (a.rows() != b.rows()) {
    throw InvalidArgument("appendColumns: " + std::to_string(a.rows()) + " rows and " + std::to_string(b.rows()) +
                          " rows");
  }
  FeatureMatrix out(a.rows(), a.cols() + b.cols());
  for (std::size_t i = 0; i < a.rows(); ++i) {
    auto r = out.row(i);
    std::copy(a.row(i).begin(), a.row(i).end(), r.begin());
    std::copy(b.row(i).begin(), b.row(i).end(), r.begin() + static_cast<std::ptrdiff_t>(a.cols()));
  }
  return out;
}

}  // namespace cep
