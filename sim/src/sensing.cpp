#include "cep/sim/sensing.hpp"

#include <cmath>
#include <numbers>

namespace cep::sim {

template <std::size_t N>
LowPass<N>::LowPass(double cutoff_hz, double dt_s) noexcept
    : alpha_(cutoff_hz > 0.0 ? 1.0 - std::exp(-2.0 * std::numbers::pi * cutoff_hz * dt_s) : 1.0) {}

template <std::size_t N>
const std::array<double, N>& LowPass<N>::update(const std::array<double, N>& x) noexcept {
  if (!started_) {
    y_ = x;
    started_ = true;
    return y_;
  }
  for (std::size_t i = 0; i < N; ++i) y_[i] += alpha_ * (x[i] - y_[i]);
  return y_;
}

template class LowPass<kJointCount>;
template class LowPass<kWrenchDim>;

Wrench payloadGravityWrench(double mass_kg, const Vec3& c, const std::array<double, 9>& r) noexcept {
  // Gravity in the sensor frame: R^T (0, 0, -m g); the third row of R holds the world-z components.
  const double g = 9.81;
  const Vec3 f{-mass_kg * g * r[6], -mass_kg * g * r[7], -mass_kg * g * r[8]};
  return {f[0], f[1], f[2], c[1] * f[2] - c[2] * f[1], c[2] * f[0] - c[0] * f[2], c[0] * f[1] - c[1] * f[0]};
}

std::array<double, 4> continuousQuaternion(const std::array<double, 9>& m,
                                           const std::array<double, 4>& previous) noexcept {
  std::array<double, 4> q{};
  const double tr = m[0] + m[4] + m[8];
  if (tr > 0.0) {
    const double s = std::sqrt(tr + 1.0) * 2.0;
    q = {0.25 * s, (m[7] - m[5]) / s, (m[2] - m[6]) / s, (m[3] - m[1]) / s};
  } else if (m[0] > m[4] && m[0] > m[8]) {
    const double s = std::sqrt(1.0 + m[0] - m[4] - m[8]) * 2.0;
    q = {(m[7] - m[5]) / s, 0.25 * s, (m[1] + m[3]) / s, (m[2] + m[6]) / s};
  } else if (m[4] > m[8]) {
    const double s = std::sqrt(1.0 + m[4] - m[0] - m[8]) * 2.0;
    q = {(m[2] - m[6]) / s, (m[1] + m[3]) / s, 0.25 * s, (m[5] + m[7]) / s};
  } else {
    const double s = std::sqrt(1.0 + m[8] - m[0] - m[4]) * 2.0;
    q = {(m[3] - m[1]) / s, (m[2] + m[6]) / s, (m[5] + m[7]) / s, 0.25 * s};
  }
  double n = 0.0, dot = 0.0;
  for (std::size_t i = 0; i < 4; ++i) {
    n += q[i] * q[i];
    dot += q[i] * previous[i];
  }
  const double scale = (dot < 0.0 ? -1.0 : 1.0) / std::sqrt(n);
  for (double& v : q) v *= scale;
  return q;
}

}  // namespace cep::sim
