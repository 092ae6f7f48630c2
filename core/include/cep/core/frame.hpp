#pragma once
/// @file
/// One sensor frame (SPEC §2) and the set of channels a robot provides.

#include <array>
#include <bitset>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace cep {

inline constexpr std::size_t kJointCount = 7;          ///< joints of the arm (tau_ext, q)
inline constexpr std::size_t kWrenchDim = 6;           ///< fx fy fz mx my mz
inline constexpr std::size_t kSensorChannelCount = 13; ///< tau1..tau7, fx..mz (SPEC §2)

/// Names of the 13 sensor channels in their fixed order: tau1..tau7, fx, fy, fz, mx, my, mz.
inline constexpr std::array<std::string_view, kSensorChannelCount> kSensorChannelNames = {
    "tau1", "tau2", "tau3", "tau4", "tau5", "tau6", "tau7", "fx", "fy", "fz", "mx", "my", "mz"};

/// One sample of the robot's state. Plain value; absent channels (see ChannelSet) hold 0.
struct Frame {
  double t{};                                 ///< time [s]
  std::array<double, 3> p{};                  ///< end-effector position in the base frame [m]
  std::array<double, 4> o{1.0, 0.0, 0.0, 0.0}; ///< end-effector orientation, unit quaternion (w, x, y, z)
  std::array<double, kJointCount> tau_ext{};  ///< estimated external joint torques [Nm]
  std::array<double, kWrenchDim> w{};         ///< wrist wrench fx fy fz [N], mx my mz [Nm], tool gravity compensated
  std::array<double, kJointCount> q{};        ///< joint angles [rad]

  bool operator==(const Frame&) const = default;
};

/// Sensor channel c (0..12) of a frame: tau_ext[0..6] then w[0..5].
inline double sensorChannel(const Frame& f, std::size_t c) noexcept {
  return c < kJointCount ? f.tau_ext[c] : f.w[c - kJointCount];
}

/// Which signals a robot or recording provides. A robot without a wrist sensor has no w
/// channels; a 6-joint arm has no tau7/q7. Stored in each model; a stream lacking a
/// channel the model needs is rejected.
struct ChannelSet {
  bool position = false;              ///< p (px py pz)
  bool orientation = false;           ///< o (qw qx qy qz)
  std::bitset<kJointCount> tau;       ///< tau1..tau7
  std::bitset<kWrenchDim> wrench;     ///< fx..mz
  std::bitset<kJointCount> joint;     ///< q1..q7

  /// Every channel of SPEC §2.
  static ChannelSet all() noexcept {
    ChannelSet s;
    s.position = s.orientation = true;
    s.tau.set();
    s.wrench.set();
    s.joint.set();
    return s;
  }
  /// Sensor channel c (0..12, order of kSensorChannelNames) is present.
  bool hasSensor(std::size_t c) const noexcept { return c < kJointCount ? tau[c] : wrench[c - kJointCount]; }
  /// Number of present sensor channels.
  std::size_t sensorCount() const noexcept { return tau.count() + wrench.count(); }
  /// True when every channel of `needed` is present here.
  bool covers(const ChannelSet& needed) const noexcept {
    return (position || !needed.position) && (orientation || !needed.orientation) &&
           (needed.tau & ~tau).none() && (needed.wrench & ~wrench).none() && (needed.joint & ~joint).none();
  }
  /// CSV column names of the present channels, in canonical order (px.. qw.. tau.. fx.. q..).
  std::vector<std::string> columnNames() const;
  /// Comma-separated column names of channels in `needed` that are absent here; empty if none.
  std::string missing(const ChannelSet& needed) const;
  /// The channels present both here and in `other` (what one model over both can use).
  ChannelSet common(const ChannelSet& other) const noexcept {
    ChannelSet c;
    c.position = position && other.position;
    c.orientation = orientation && other.orientation;
    c.tau = tau & other.tau;
    c.wrench = wrench & other.wrench;
    c.joint = joint & other.joint;
    return c;
  }

  bool operator==(const ChannelSet&) const = default;
};

/// Throws InvalidArgument when a present channel of `f` (or t) is NaN or infinite, or the
/// quaternion is not unit length within 1e-3; the message names the field and the time.
void validateFrame(const Frame& f, const ChannelSet& channels);

}  // namespace cep
