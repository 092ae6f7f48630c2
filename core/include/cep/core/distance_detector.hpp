#pragma once
/// @file
/// Distance-based contact event detector (DBM, SPEC §5): the execution is compared with the
/// free-air reference run of the same task at the same trajectory time.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "cep/core/changepoints.hpp"
#include "cep/core/contact_event.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/recording.hpp"

namespace cep {

/// Dimensions of the distance: p (3), o (4), tau_ext (7), w (6), q (7).
inline constexpr std::size_t kDistanceDimCount = 27;

/// Names of the distance dimensions in their fixed order (the CSV column names).
inline constexpr std::array<std::string_view, kDistanceDimCount> kDistanceDimNames = {
    "px",   "py",   "pz",   "qw",   "qx",   "qy", "qz", "tau1", "tau2", "tau3", "tau4", "tau5", "tau6", "tau7",
    "fx",   "fy",   "fz",   "mx",   "my",   "mz", "q1", "q2",   "q3",   "q4",   "q5",   "q6",   "q7"};

/// d_t = Σ_k |(x_k − y_k) / s_k|^1.5 over the distance dimensions present in the channel set,
/// with the reference quaternion sign-aligned to the execution's (q and −q are the same
/// orientation). With a relative tolerance α > 0 (beyond SPEC §5) the wrist wrench terms are
/// |(w_k − w_ref,k) / (s_k + α |w_ref,k|)|^1.5: where the reference itself carries a load at the
/// tool (the task's own contact forces) a deviation of α times that load weighs as one scale, as
/// a task's forces vary from run to run; where it carries none the distance is SPEC's. The
/// tau_ext terms keep their scales (a reference's tau_ext holds model error as well as load).
/// Immutable after construction; all const member functions are thread-safe.
class DistanceDetector {
 public:
  /// `scales` s_k in kDistanceDimNames order, in the unit of each dimension ([m], [1], [Nm],
  /// [N], [rad]); entries of absent dimensions are ignored and stored as 1. `threshold` is the
  /// online flag level on d [1]; `relative_tolerance` α [1] (0: SPEC §5). Throws
  /// InvalidArgument when the channel set has no distance dimension, a present dimension's scale
  /// is not a positive finite number (the message names it), the threshold is negative or not
  /// finite, or α is outside [0, 10].
  DistanceDetector(const ChannelSet& channels, std::array<double, kDistanceDimCount> scales, double threshold,
                   double relative_tolerance = 0.0);

  /// Per-dimension scales from free-air runs: s_k = population std of dimension k over all
  /// stacked samples, floored at 1e-6. For the sensor channels this is the TBM sigma (the
  /// noise level); for p, o and q it is the spread of the free-air motion, so a pose deviation
  /// is measured relative to how far the task moves. Quaternions are made sign-continuous
  /// within each recording and aligned with the first recording's first sample before
  /// stacking. Absent dimensions get 1. Throws InvalidArgument when there are no recordings
  /// or no samples, `channels` has no distance dimension, or a recording lacks a channel of
  /// `channels` (the message names the recording index and the channels).
  static std::array<double, kDistanceDimCount> fitScales(std::span<const Recording> free_air, const ChannelSet& channels);

  /// An execution and the reference run of its task (both non-null).
  struct RunPair {
    const Recording* execution = nullptr;
    const Recording* reference = nullptr;
  };

  /// Scales from repeat runs (training option `dbm_repeatability_scales`, beyond SPEC §5): for
  /// the tau_ext and w dimensions, s_k = 1.4826 · median |e_k − median e_k| of the deviation
  /// e = execution − reference at the same trajectory time (deviationRecording) over every frame
  /// of every pair (of an even count, the upper of the two middle values). That is the
  /// run-to-run repeatability of the signal, robust to the contacts the executions contain as
  /// long as they fill fewer than half of the frames; floored at 1e-6. The p, o and q
  /// dimensions keep `base`'s scales (the spread of the motion). Throws InvalidArgument when
  /// there are no pairs or no frames, a pointer is null, or a run lacks a channel of `channels`
  /// (the message names the pair).
  static std::array<double, kDistanceDimCount> fitRepeatabilityScales(
      std::span<const RunPair> runs, const ChannelSet& channels, const std::array<double, kDistanceDimCount>& base);

  /// Distance of execution frame `x` from reference frame `reference` [1]. No allocation.
  double distance(const Frame& x, const Frame& reference) const noexcept;
  /// The terms of that distance, one per dimension in kDistanceDimNames order (0 for absent
  /// dimensions); distance() is their sum. For finding which dimension deviates.
  std::array<double, kDistanceDimCount> terms(const Frame& x, const Frame& reference) const noexcept;
  /// d for every execution frame, aligned by sample index (same trajectory time); when the
  /// reference is shorter its last frame is held. Throws InvalidArgument when either recording
  /// lacks a channel of the detector (message lists them) or the reference has no frames
  /// while the execution has some.
  std::vector<double> distances(const Recording& execution, const Recording& reference) const;
  /// terms() for every execution frame, aligned as distances(), which throws as this does.
  std::vector<std::array<double, kDistanceDimCount>> termSeries(const Recording& execution,
                                                                const Recording& reference) const;
  /// Online flag: d > threshold, or d is NaN (a sensor fault is treated as a contact).
  bool flag(const Frame& x, const Frame& reference) const noexcept { return !(distance(x, reference) <= threshold_); }
  /// Contact events of `execution` from the online flags, grouped by
  /// eventsFromFlags(…, merge_gap) [samples]. Throws as distances().
  std::vector<ContactEvent> detect(const Recording& execution, const Recording& reference, std::size_t merge_gap) const;

  /// Online threshold (SPEC §5): the mean of d at the changepoint indices found in the
  /// training recordings; distances[r] and changepoints[r] belong to recording r.
  /// Throws InvalidArgument when the spans differ in length, an index is outside its
  /// series, there are no changepoints at all, or the mean is not finite.
  static double thresholdFromChangepoints(std::span<const std::vector<double>> distances,
                                          std::span<const std::vector<std::size_t>> changepoints);
  /// Offline labelling: consecutive changepoint pairs (cp[0], cp[1]), (cp[2], cp[3]), … enclose
  /// the contact events, as ContactEvent{cp[2i], cp[2i+1]}. Throws InvalidArgument when the
  /// count is odd or the list is not strictly ascending.
  static std::vector<ContactEvent> eventsFromChangepoints(std::span<const std::size_t> changepoints);
  /// Offline labelling of a distance series known to hold `contacts` events: findChangepoints
  /// with K = 2·contacts, then eventsFromChangepoints. Throws as findChangepoints.
  static std::vector<ContactEvent> eventsFromDistances(std::span<const double> d, std::size_t contacts,
                                                       const ChangepointOptions& options = {});

  /// Channels the detector compares.
  const ChannelSet& channels() const noexcept { return channels_; }
  /// Per-dimension scales s_k, kDistanceDimNames order; 1 for absent dimensions.
  const std::array<double, kDistanceDimCount>& scales() const noexcept { return scales_; }
  /// Relative tolerance α of the wrench terms (0: SPEC §5).
  double relativeTolerance() const noexcept { return relative_tolerance_; }
  /// Online flag level on d [1].
  double threshold() const noexcept { return threshold_; }

 private:
  // The kDistanceDimCount terms of d into term[0..kDistanceDimCount).
  void fillTerms(const Frame& x, const Frame& reference, double* term) const noexcept;

  ChannelSet channels_;
  std::array<double, kDistanceDimCount> scales_{};
  double threshold_ = 0.0;
  double relative_tolerance_ = 0.0;
  std::array<double, kDistanceDimCount> inv_scale_{};  // 1 / s_k, 0 for absent dimensions
  std::array<bool, kDistanceDimCount> present_{};      // dimension k is compared
};

/// Which sensor channels a deviation frame takes relative to the reference.
enum class DeviationOf : std::uint8_t {
  kTorqueAndWrench = 0,  ///< tau_ext and w minus the reference's
  kTorque = 1,           ///< tau_ext minus the reference's, w as measured
};

/// The deviation of an execution frame from the reference frame at the same trajectory time
/// (the classifier inputs `deviation` and `tau_deviation`, ClassifierInput): tau_ext (and w,
/// unless `of` is kTorque) minus the reference's; t, p, o, q as measured. Pure.
Frame deviationFrame(const Frame& execution, const Frame& reference,
                     DeviationOf of = DeviationOf::kTorqueAndWrench) noexcept;

/// deviationFrame of every frame of `execution`, aligned as DistanceDetector::distances()
/// (sample i against reference sample min(i, last)); metadata, labels, events and contact
/// force are kept. Throws InvalidArgument if the execution has frames and the reference none.
Recording deviationRecording(const Recording& execution, const Recording& reference,
                             DeviationOf of = DeviationOf::kTorqueAndWrench);

}  // namespace cep
