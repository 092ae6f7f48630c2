#include "support/test_data.hpp"

#include <cmath>
#include <numbers>
#include <random>

namespace cep::test {

Recording syntheticRecording(double duration_s, double rate_hz, std::uint32_t seed,
                             const std::vector<SyntheticContact>& contacts) {
  Recording rec;
  rec.channels = ChannelSet::all();
  rec.setMeta("robot", "synthetic");
  rec.setMeta("task", "synthetic");
  rec.setMeta("sample_rate_hz", std::to_string(rate_hz));
  rec.setMeta("seed", std::to_string(seed));
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const auto n = static_cast<std::size_t>(duration_s * rate_hz);
  const bool labelled = !contacts.empty();
  rec.frames.resize(n);
  if (labelled) {
    rec.labels.assign(n, ContactClass::kNone);
    rec.events.assign(n, 0);
    rec.contact_force.assign(n, 0.0);
  }
  for (std::size_t i = 0; i < n; ++i) {
    Frame& f = rec.frames[i];
    f.t = static_cast<double>(i) / rate_hz;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      f.q[j] = 0.5 * std::sin(0.3 * (static_cast<double>(j) + 1.0) * f.t + static_cast<double>(j));
      f.tau_ext[j] = 0.3 * std::sin(1.1 * f.t + static_cast<double>(j)) + 0.05 * noise(rng);
    }
    for (std::size_t d = 0; d < kWrenchDim; ++d) {
      f.w[d] = (d < 3 ? 0.2 : 0.02) * noise(rng);
    }
    f.p = {0.5 + 0.1 * std::cos(f.q[0]), 0.1 * std::sin(f.q[0]), 0.6 + 0.05 * f.q[1]};
    const double half = 0.5 * f.q[6];
    f.o = {std::cos(half), 0.0, 0.0, std::sin(half)};
    for (std::size_t c = 0; c < contacts.size(); ++c) {
      const auto& k = contacts[c];
      const double s = f.t - k.start_s;
      if (s < 0.0 || s > k.duration_s) continue;
      // Smooth rise and fall (raised cosine), flat top in between.
      double shape = 1.0;
      if (s < k.rise_s) shape = 0.5 - 0.5 * std::cos(std::numbers::pi * s / k.rise_s);
      if (k.duration_s - s < k.rise_s) shape = 0.5 - 0.5 * std::cos(std::numbers::pi * (k.duration_s - s) / k.rise_s);
      const double a = k.amplitude * shape;
      f.tau_ext[1] += a;
      f.tau_ext[3] += 0.5 * a;
      f.w[2] += 2.0 * a;
      rec.labels[i] = k.label;
      rec.events[i] = static_cast<int>(c + 1);
      rec.contact_force[i] = 2.0 * a;
    }
  }
  return rec;
}

Recording sixJointRecording() {
  const Recording full = syntheticRecording(0.5, 200.0, 3);
  Recording r;
  r.metadata = {{"robot", "six-joint"}, {"sample_rate_hz", "200"}};
  r.channels.tau.set();
  r.channels.joint.set();
  r.channels.tau[6] = false;
  r.channels.joint[6] = false;
  for (const Frame& src : full.frames) {
    Frame f;  // absent channels keep their defaults, as the reader fills them
    f.t = src.t;
    for (std::size_t j = 0; j < 6; ++j) {
      f.tau_ext[j] = src.tau_ext[j];
      f.q[j] = src.q[j];
    }
    r.frames.push_back(f);
  }
  return r;
}

}  // namespace cep::test
