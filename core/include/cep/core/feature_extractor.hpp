#pragma once
/// @file
/// The window features of SPEC §4: 12 statistics per sensor channel, end-effector speed and
/// acceleration, the spectral norm derivative per sensor channel and the work in the joints and
/// at the wrist sensor — 184 features with all 13 sensor channels.
///
/// Numerical conventions beyond SPEC §4 (so that any two implementations agree to rounding;
/// tests/reference/features_reference.py implements the same ones):
/// - "A std is 0": std(y) of y in {x, dx, ddx} counts as 0 when std(y) <= kFeatureDegenerateTolerance
///   · s, s = max_i |x_i| of the window. Rounding makes the std of a constant window or the std(dx)
///   of a ramp a tiny non-zero number; without a tolerance, Hjorth, skewness and autocorrelation
///   of such windows would be ratios of rounding noise. The std feature itself reports 0 then.
/// - FFT dominant bin: bins whose |X_k| is within kFeatureDegenerateTolerance · n · s of the
///   largest count as tied (smallest k wins). When even the largest |X_k| (k >= 1) is within that
///   bound the window has no oscillation: phase and amplitude are 0.
/// - X_0 and X_{n/2} (even n) of a real window are real: their imaginary part is +0, so a
///   negative real dominant bin has phase +pi.
/// - Entropy is ln E − (Σ x_i² ln x_i²) / E with E = Σ x_i² (the same value as −Σ p_i ln p_i),
///   clamped at 0; 0 for an all-zero window.
/// - SND is evaluated as Σ_k (|X_k(t)| − |X_k(t−1)|) / Δt over the band, each difference as
///   (|X|² − |Y|²) / (|X| + |Y|) with the numerator (Re X − Re Y)(Re X + Re Y) + (Im X − Im Y)(Im X + Im Y)
///   (0 where |X| + |Y| = 0), the DC difference as x_newest − x_evicted (the window sums telescope) and
///   X_k, k >= 1, from the mean-removed window (the same value, without the rounding of a large offset).
///   It is the same number as (S(t) − S(t−1)) / Δt, without the cancellation of two large sums.
/// Features depend only on the window contents (and the previous window for SND): the same frames
/// give bit-identical features in any extractor with the same config and channel set.

#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "cep/core/feature_matrix.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/recording.hpp"

namespace cep {

/// Largest accepted window [samples]; the DFT tables grow with N².
inline constexpr std::size_t kMaxFeatureWindow = 4096;
/// Relative tolerance of the degenerate-window rules above (std counts as 0, FFT ties).
inline constexpr double kFeatureDegenerateTolerance = 1e-10;
/// Number of features with every channel of SPEC §2: 12·13 + 2 + 13 + 7 + 6.
inline constexpr std::size_t kFullFeatureCount = 184;

/// Feature parameters (thesis Tab. 3.1), stored in every model.
struct FeatureConfig {
  std::size_t window = 85;        ///< N, samples per window (4 <= N <= kMaxFeatureWindow)
  std::size_t lag = 10;           ///< kappa, autocorrelation lag [samples] (1 <= lag < window)
  double omega_max_hz = 110.0;    ///< upper frequency of the spectral norm band [Hz] (> 0)
  double sample_rate_hz = 500.0;  ///< nominal sample rate [Hz] (> 0); dt = 1/rate
  /// Throws InvalidArgument naming the bad field (window, lag, omega_max_hz, sample_rate_hz).
  void validate() const;
  bool operator==(const FeatureConfig&) const = default;
};

/// Stable feature names for a channel set, in the fixed order: the blocks mean, std, max, range,
/// median, hjorth, entropy, energy, skew, autocorr, fft_phase, fft_amp (each `<feature>_<ch>` over
/// the present sensor channels in kSensorChannelNames order), then `speed`, `accel` (if position),
/// `snd_<ch>` per present sensor channel, `work_j1..7` (joint j iff tau[j] and joint[j]),
/// `work_fx..fz` (iff wrench[d] and position), `work_mx..mz` (iff wrench[d] and orientation).
/// Pure function; thread-safe.
std::vector<std::string> featureNames(const ChannelSet& channels);

/// Per-stream feature computation over a ring buffer of the last N frames (SPEC §4).
/// Not thread-safe; one per stream. All memory is allocated in the constructor; push() never
/// allocates (except to build the message of an exception it throws). Copyable and movable; a
/// moved-from extractor may only be destroyed or assigned to.
class FeatureExtractor {
 public:
  /// Throws InvalidArgument for an invalid config or a channel set without any sensor channel.
  explicit FeatureExtractor(const FeatureConfig& config, const ChannelSet& channels = ChannelSet::all());
  ~FeatureExtractor();
  FeatureExtractor(const FeatureExtractor& other);
  FeatureExtractor& operator=(const FeatureExtractor& other);
  FeatureExtractor(FeatureExtractor&& other) noexcept;
  FeatureExtractor& operator=(FeatureExtractor&& other) noexcept;

  /// The parameters this extractor was built with.
  const FeatureConfig& config() const noexcept { return config_; }
  /// The channels whose features are computed (the others of a frame are ignored).
  const ChannelSet& channels() const noexcept { return channels_; }
  /// featureNames(channels()), in the order of features().
  const std::vector<std::string>& names() const noexcept { return names_; }
  /// Number of features per window (184 with all channels).
  std::size_t featureCount() const noexcept { return names_.size(); }

  /// Forgets the window: the next N-1 pushes return false and the next window's SND is 0 again.
  void reset() noexcept;

  /// Adds a frame; returns true when the window is full and features() is for the window ending
  /// at this frame. Throws InvalidArgument (and leaves the state unchanged) when a channel it uses
  /// is NaN or infinite. Frames are taken to be equally spaced at config().sample_rate_hz.
  /// Cost O(N²) per frame for the exact DFT (about 8 µs for all 184 features at N = 85).
  bool push(const Frame& frame);

  /// The features of the latest full window (names() order); valid after push() returned true.
  std::span<const double> features() const noexcept { return {features_.data(), features_.size()}; }

 private:
  struct Workspace;  ///< ring buffer, tables and scratch (Eigen types, defined in the .cpp)

  void requireFinite(const Frame& frame) const;
  void computeWindowFeatures();

  FeatureConfig config_;
  ChannelSet channels_;
  std::vector<std::string> names_;
  std::vector<double> features_;
  std::unique_ptr<Workspace> ws_;
};

/// Runs a fresh extractor over a recording with its channel set: one row per sample that has a
/// full window, row r for the window ending at sample r + N - 1. `first_index`, if given, receives
/// N - 1 (the sample index of row 0). Throws InvalidArgument for an invalid config, a recording
/// whose sample rate (Recording::sampleRateHz) differs from config.sample_rate_hz by more than 1 %,
/// or a non-finite value in a used channel. Thread-safe (no shared state).
FeatureMatrix extractFeatures(const Recording& recording, const FeatureConfig& config,
                              std::size_t* first_index = nullptr);

/// As above, with the features of `channels` (e.g. a model's) instead of the recording's own.
/// Throws InvalidArgument if the recording lacks one of `channels` (naming the columns).
FeatureMatrix extractFeatures(const Recording& recording, const FeatureConfig& config, const ChannelSet& channels);

}  // namespace cep
