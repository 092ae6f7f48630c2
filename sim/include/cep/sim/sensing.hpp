#pragma once
/// @file
/// Signal-processing pieces of the twin's sensing (SPEC §2 frames as a real arm delivers them):
/// a first-order low-pass, the wrist sensor's tool gravity compensation and a sign-continuous
/// quaternion. The twin combines them with MuJoCo's state in twin.cpp.

#include <array>
#include <cstddef>

#include "cep/sim/scenario.hpp"

namespace cep::sim {

using Wrench = std::array<double, kWrenchDim>;

/// Discrete first-order low-pass y += a (x - y), a = 1 - exp(-2π fc dt), over N channels.
/// The first sample initialises the state (no start-up transient). Not thread-safe.
template <std::size_t N>
class LowPass {
 public:
  /// Cut-off fc [Hz] and sample period dt [s]; fc <= 0 passes the input through.
  LowPass(double cutoff_hz, double dt_s) noexcept;
  /// Filters one sample and returns the output.
  const std::array<double, N>& update(const std::array<double, N>& x) noexcept;
  /// Last output.
  const std::array<double, N>& value() const noexcept { return y_; }
  /// The smoothing factor a in (0, 1].
  double alpha() const noexcept { return alpha_; }

 private:
  double alpha_;
  bool started_ = false;
  std::array<double, N> y_{};
};

extern template class LowPass<kJointCount>;
extern template class LowPass<kWrenchDim>;

/// The wrench that gravity exerts on a payload of `mass_kg` [kg] with centre of mass
/// `com_sensor_m` [m] in the sensor frame, expressed in the sensor frame (force [N], torque
/// about the sensor origin [N·m]). `r_sensor` is the sensor frame's orientation in the world
/// (row-major 3×3, columns = sensor axes); gravity is -9.81 m/s² along world z. Pure.
Wrench payloadGravityWrench(double mass_kg, const Vec3& com_sensor_m, const std::array<double, 9>& r_sensor) noexcept;

/// Unit quaternion (w, x, y, z) of the row-major rotation matrix, with the sign chosen so that
/// its dot product with `previous` is non-negative (no jumps between q and -q). Pure.
std::array<double, 4> continuousQuaternion(const std::array<double, 9>& r,
                                           const std::array<double, 4>& previous) noexcept;

}  // namespace cep::sim
