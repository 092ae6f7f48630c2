#pragma once
/// @file
/// Planned-motion features (beyond SPEC §4, off by default): how the external joint torques of a
/// window relate to the motion the robot was told to make, read from the task's reference run at
/// the same trajectory time (the DBM alignment, deviationFrame). A collision is the robot moving
/// into something: the torque it feels opposes its planned joint velocity, and it cannot happen
/// while the plan stands still. A person's push or pull comes from any side, at any time.
///
/// Over the window of the last N samples, with q_ref the reference's joint angles,
/// q̇_ref,i = (q_ref,i − q_ref,i−1) / Δt and Δτ_i = tau_ext,i − tau_ext,ref,i, summed over the
/// joints j the channel set has both tau_ext and q of, and over i = 2..n as the work sums of SPEC §4:
/// | name | definition |
/// |---|---|
/// | `plan_speed` | ‖q̇_ref‖₂ at the newest sample [rad/s] |
/// | `plan_work`  | Σ_i q̇_ref,i · Δτ_i · Δt [J], the work of the deviation torques along the plan |
/// | `plan_cos`   | Σ_i q̇_ref,i · Δτ_i / sqrt(Σ_i ‖q̇_ref,i‖² · Σ_i ‖Δτ_i‖²), 0 where either sum is 0 |
/// | `deviation_work` | Σ_i (q̇_i − q̇_ref,i) · Δτ_i · Δt [J], q̇ the execution's: the work off the plan |
/// The reference is held at its last frame past its end (q̇_ref = 0 there), as in the DBM. Like
/// the speed and work features of SPEC §4, the differences assume equally spaced frames: the
/// pipeline takes the reference frame at the same trajectory time, so a dropped or repeated
/// stream frame makes that step's q̇_ref doubled or 0, as it does the execution's own q̇.

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "cep/core/feature_extractor.hpp"
#include "cep/core/feature_matrix.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/recording.hpp"

namespace cep {

/// Number of planned-motion features.
inline constexpr std::size_t kMotionFeatureCount = 4;

/// `plan_speed`, `plan_work`, `plan_cos`, `deviation_work`. Pure function.
std::vector<std::string> motionFeatureNames();

/// The classifier's feature names: featureNames(channels), then motionFeatureNames() when
/// `motion`. Pure function.
std::vector<std::string> classifierFeatureNames(const ChannelSet& channels, bool motion);

/// The channels the planned-motion features read: tau_ext and q of every joint `channels` has
/// both of.
ChannelSet motionChannels(const ChannelSet& channels) noexcept;

/// True when `channels` has at least one joint with both tau_ext and q (the planned-motion
/// features need one).
bool hasMotionJoints(const ChannelSet& channels) noexcept;

/// Throws InvalidArgument ("planned-motion features: the <what> ...") when `r` lacks one of
/// motionChannels(channels) or holds a non-finite value there in one of its first `frames` frames.
void requireMotionInput(const Recording& r, const ChannelSet& channels, const std::string& what,
                        std::size_t frames = static_cast<std::size_t>(-1));

/// Per-stream planned-motion features over a ring buffer of the last N (execution, reference)
/// frame pairs. Not thread-safe; one per stream. push() never allocates.
class MotionFeatureWindow {
 public:
  /// Throws InvalidArgument for an invalid config or a channel set without a joint that has
  /// both tau_ext and q.
  MotionFeatureWindow(const FeatureConfig& config, const ChannelSet& channels);

  /// Forgets the window: the next N-1 pushes return false.
  void reset() noexcept;
  /// Adds the execution frame and its reference frame at the same trajectory time (the caller
  /// has checked both are finite). Returns true when the window is full and features() is for
  /// the window ending at this frame, as FeatureExtractor::push.
  bool push(const Frame& execution, const Frame& reference) noexcept;
  /// motionFeatureNames() order; valid after push() returned true.
  const std::array<double, kMotionFeatureCount>& features() const noexcept { return features_; }

 private:
  void compute() noexcept;

  FeatureConfig config_;
  std::array<bool, kJointCount> used_{};
  std::vector<std::array<double, kJointCount>> q_ref_;  ///< ring of the last N reference angles
  std::vector<std::array<double, kJointCount>> q_;      ///< ring of the last N execution angles
  std::vector<std::array<double, kJointCount>> dtau_;   ///< ring of the last N torque deviations
  std::size_t next_ = 0;                                ///< ring slot of the next push
  std::size_t count_ = 0;                               ///< frames pushed since reset, capped at N
  std::array<double, kMotionFeatureCount> features_{};
};

/// MotionFeatureWindow over a recording and its reference (frame i against reference frame
/// min(i, last), deviationRecording's alignment): row r for the window ending at sample
/// r + N - 1, the rows of extractFeatures. Throws InvalidArgument for an invalid config, an
/// empty reference, a recording or reference lacking tau_ext or q of a used joint, or a
/// non-finite value there.
FeatureMatrix extractMotionFeatures(const Recording& execution, const Recording& reference, const FeatureConfig& config,
                                    const ChannelSet& channels);

/// [a | b]: the rows of `a` with the columns of `b` appended. Throws InvalidArgument when the
/// row counts differ.
FeatureMatrix appendColumns(const FeatureMatrix& a, const FeatureMatrix& b);

}  // namespace cep
