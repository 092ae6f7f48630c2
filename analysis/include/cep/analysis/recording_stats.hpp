#pragma once
/// @file
/// Descriptive statistics of recordings for the realism report of the robot twin (issue 3,
/// acceptance 2): free-air residual levels of tau_ext and the wrist wrench, and per contact
/// event its force profile (peak, rise times, duration, steady force), aggregated per class.
///
/// Conventions (written down so that a report can state them):
/// - A true contact event is a maximal run of samples with one non-zero `event` id (optionally
///   bridging short same-id gaps, see trueContactEvents). Its class is
///   its first labelled non-none sample, else the recording's `kind` (as cep::evaluate does).
/// - Times come from the frames' `t`. A level crossing of `contact_force` is interpolated
///   linearly between the two samples around it (the first sample of the event counts as crossing
///   at its own time), so rise times resolve below one sample period.
/// - Rise time 10→90 %: from the last upward crossing of 10 % of the event's peak force that
///   precedes the first crossing of 90 %, to that 90 % crossing (the main rising edge; a small
///   precursor touch does not lengthen it).
/// - Rise time onset→peak: from the crossing of `onset_force_n` (1 N, the onset of SPEC §7) to the
///   sample of the peak force.
/// - Impact phase: the same peak and rise times over [event start, end of the first peak], where
///   the first peak is the first local maximum of contact_force after the onset within
///   [onset, onset + impact_window_s) (200 ms, the window SPEC §7 labels as collision) that is
///   followed, still inside that window, by a drop of at least impact_peak_drop (10 %) of it
///   before the force exceeds it again; without such a drop (a force that only builds up) the
///   maximum over the window. This is the impact transient of a collision, not the clamping or
///   pushing force that may build up after it.
/// - Duration: number of event samples / sample rate [s].
/// - Steady force: median contact_force over the middle 50 % of the event's samples
///   [begin + L/4, begin + 3L/4), L = event length (meaningful for task contacts).
/// - Percentiles interpolate linearly between order statistics (numpy's default, "type 7").
/// Every function is pure and thread-safe.

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "cep/core/contact_class.hpp"
#include "cep/core/frame.hpp"
#include "cep/core/recording.hpp"

namespace cep::analysis {

/// One true contact event of a recording (a maximal run of one non-zero `event` id).
struct TrueContactEvent {
  int id = 0;                       ///< the `event` id
  std::size_t begin = 0;            ///< first sample index
  std::size_t end = 0;              ///< one past the last sample index
  std::optional<ContactClass> cls;  ///< first labelled non-none sample, else recording kind; nullopt if neither
  bool operator==(const TrueContactEvent&) const = default;
};

/// The true contact events of `r`, in time order; empty when it has no `event` column. Two runs
/// of the same id separated by fewer than `merge_gap` samples of event 0 are one event (a contact
/// that chatters for a few samples); merge_gap = 0 merges nothing, as cep::evaluate counts events.
/// Throws InvalidArgument if the label or event column does not have one value per frame.
std::vector<TrueContactEvent> trueContactEvents(const Recording& r, std::size_t merge_gap = 0);

/// Sample index of the true onset of `e`: the first sample with contact_force > onset_force_n [N],
/// else e.begin (also without a contact_force column).
std::size_t eventOnset(const Recording& r, const TrueContactEvent& e, double onset_force_n = 1.0);

/// Free-air residual levels of one recording.
struct ResidualStats {
  std::size_t samples = 0;                       ///< contact-free samples used
  std::array<double, kJointCount> tau_rms{};     ///< RMS of tau_ext per joint [Nm] (0 for absent joints)
  std::array<double, kJointCount> tau_mean{};    ///< mean (bias) of tau_ext per joint [Nm]
  std::array<double, kWrenchDim> wrench_rms{};   ///< RMS of fx fy fz [N], mx my mz [Nm]
  std::array<double, kWrenchDim> wrench_mean{};  ///< mean (bias) of the wrench [N, Nm]
};

/// Residual RMS and mean of tau_ext and the wrench over the contact-free samples of `r`: all
/// samples for kind `free_air`; otherwise those with `event` == 0 and no contact label (label
/// none or unlabelled) — with only a label column, those labelled none. A recording of another
/// kind without ground truth has no contact-free samples (samples = 0, all levels 0).
/// Throws InvalidArgument if a ground-truth column does not have one value per frame.
ResidualStats freeAirResiduals(const Recording& r);

/// Pools per-recording residuals into one: RMS over all their samples (sqrt of the
/// sample-weighted mean square), mean likewise.
ResidualStats poolResiduals(std::span<const ResidualStats> parts);

/// Force profile of one true contact event.
struct EventStats {
  std::size_t recording = 0;               ///< caller's recording index
  int id = 0;                              ///< `event` id
  ContactClass cls = ContactClass::kNone;  ///< event class (see trueContactEvents)
  std::size_t begin = 0, end = 0;          ///< sample range [begin, end)
  double duration_s = 0.0;                 ///< (end - begin) / sample rate [s]
  double peak_tau_norm = 0.0;              ///< max over the event of ||tau_ext||_2 (present joints) [Nm]
  double peak_wrist_force = 0.0;           ///< max over the event of ||(fx, fy, fz)||_2 (present axes) [N]
  std::optional<double> peak_force_n;      ///< max contact_force [N]; nullopt without the column
  std::optional<double>
      rise_onset_to_peak_s;  ///< onset_force_n crossing to the peak sample [s]; nullopt if the peak <= onset_force_n
  std::optional<double> rise_10_90_s;    ///< 10 % → 90 % of the peak [s]; nullopt if the peak is 0 or no column
  std::optional<double> steady_force_n;  ///< median contact_force over the middle 50 % [N]; nullopt without the column
  /// The same three over the impact phase only: from the event start to the first peak (see the file comment).
  std::optional<double> impact_peak_force_n;
  std::optional<double> impact_rise_onset_to_peak_s;
  std::optional<double> impact_rise_10_90_s;
};

/// Options of the event statistics.
struct EventStatsOptions {
  double onset_force_n = 1.0;    ///< [N] force of the true onset (SPEC §7)
  std::size_t merge_gap = 0;     ///< [samples] bridge same-id gaps shorter than this (trueContactEvents)
  double impact_window_s = 0.2;  ///< [s] impact phase after the onset (SPEC §7 labels 200 ms of a collision)
  double impact_peak_drop = 0.1;  ///< relative drop after a local maximum that makes it the first peak, in (0, 1)
};

/// Statistics of every classified true contact event of `r` (events without a class are left out).
/// Throws InvalidArgument for mismatched ground-truth column sizes or an invalid sample rate.
std::vector<EventStats> eventStats(const Recording& r, std::size_t recording_index,
                                   const EventStatsOptions& options = {});

/// Median and 10 / 90 % percentiles of a sample of values.
struct Distribution {
  std::size_t count = 0;  ///< number of values (0: the percentiles are 0)
  double p10 = 0.0;
  double median = 0.0;
  double p90 = 0.0;
};

/// Percentile q in [0, 1] of `values` with linear interpolation between order statistics
/// (numpy "linear"). Throws InvalidArgument for no values, q outside [0, 1] or a non-finite value.
double percentile(std::span<const double> values, double q);

/// count, p10, median and p90 of `values` (all zero for no values). Throws InvalidArgument for a
/// non-finite value.
Distribution distributionOf(std::span<const double> values);

/// Per-class aggregate of EventStats (each optional statistic over the events that have it).
struct ClassStats {
  ContactClass cls = ContactClass::kNone;
  std::size_t events = 0;
  Distribution peak_force_n;
  Distribution rise_onset_to_peak_s;
  Distribution rise_10_90_s;
  Distribution impact_peak_force_n;
  Distribution impact_rise_onset_to_peak_s;
  Distribution impact_rise_10_90_s;
  Distribution duration_s;
  Distribution steady_force_n;
  Distribution peak_tau_norm;
  Distribution peak_wrist_force;
};

/// One ClassStats per class that has events, in class-id order.
std::vector<ClassStats> aggregateByClass(std::span<const EventStats> events);

}  // namespace cep::analysis
