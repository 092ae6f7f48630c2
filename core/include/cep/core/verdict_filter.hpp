#pragma once
/// @file
/// The event filter of the contact type classifier: how the verdicts of consecutive windows of
/// one detected contact event are combined. A contact's type does not change from one 2 ms frame
/// to the next, but the SVM's verdicts on heavily overlapping windows flicker; the filter turns
/// them into one running decision per event (a leaky sum of log-probabilities, that is a
/// geometric mean of the window probabilities over about one time constant), without ever
/// delaying a collision window. Beyond the thesis, whose verdict is each window's own.

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>

#include "cep/core/contact_class.hpp"

namespace cep {

/// How the windows of an event are combined.
enum class VerdictFilterMode : std::uint8_t {
  kEvidence = 0,  ///< leaky sum of log-probabilities (time_constant_s)
  kVote = 1,      ///< the class most windows of the event have named so far (none not counted)
};

/// Plain value; validate() before use (VerdictFilter's constructor does).
struct VerdictFilterConfig {
  /// kEvidence (default) or kVote: the verdict is the non-`none` class the event's windows have
  /// named most often so far (ties: the lower class id; `none` while no window has named a
  /// class). time_constant_s is not used by kVote.
  VerdictFilterMode mode = VerdictFilterMode::kEvidence;
  /// Time constant of the leaky evidence sum [s]: on every classified frame of an event each
  /// class's evidence E_c <- lambda * E_c + ln max(p_c, 1e-9), lambda = exp(-dt / time_constant_s),
  /// and the verdict is argmax E_c (ties: the lower class id). 0 = no filter: the verdict is each
  /// window's own (thesis Alg. 2). >= 0.
  double time_constant_s = 0.1;
  /// A window the SVM calls a collision is a collision verdict at once, whatever the evidence
  /// so far: the filter never delays a stop.
  bool collision_immediate = true;
  /// With collision_immediate: a collision window stops at once only this long after the
  /// classifier starts on an event [s] (the impact, SPEC §7's first 200 ms of a collision);
  /// later in the event a collision verdict comes from the evidence like any other class, so
  /// one window of a long push or pull held against the arm cannot stop it alone. Infinite
  /// (the default): always at once. Needs an active filter when finite. > 0.
  double impact_window_s = std::numeric_limits<double>::infinity();
  /// For this long after the classifier starts on an event [s], a task or control verdict is
  /// held back (reported as `none`) while the evidence gathers; collisions are not held back.
  /// Needs an active filter (kVote, or time_constant_s > 0). >= 0.
  double decision_delay_s = 0.0;

  /// Throws InvalidArgument naming the field that is out of range or not finite.
  void validate() const;
  bool operator==(const VerdictFilterConfig&) const = default;
};

/// One stream's event filter (state: the evidence of the current event). No allocation.
class VerdictFilter {
 public:
  /// `classes`: the class ids the model knows (others never win). Throws InvalidArgument for an
  /// invalid config, a non-positive sample rate, or no class.
  VerdictFilter(const VerdictFilterConfig& config, double sample_rate_hz, std::span<const int> classes);

  /// One classified frame of the current event: the window's own verdict and its probabilities
  /// by class id. Returns the filtered verdict.
  ContactClass update(ContactClass frame_verdict, const std::array<double, kContactClassCount>& probability) noexcept;
  /// The event is over (the detector's held flag dropped): forget its evidence.
  void endEvent() noexcept;

  const VerdictFilterConfig& config() const noexcept { return config_; }
  /// E_c of the current event, by class id (0 for classes the model does not know); kVote: the
  /// number of windows that named each class.
  const std::array<double, kContactClassCount>& evidence() const noexcept { return evidence_; }

 private:
  VerdictFilterConfig config_;
  std::array<bool, kContactClassCount> known_{};
  std::size_t first_known_ = 0;
  double decay_ = 0.0;             // lambda per frame
  std::size_t delay_frames_ = 0;   // decision delay [frames]
  std::size_t impact_frames_ = 0;  // frames of the impact window (SIZE_MAX: unlimited)
  std::size_t event_frames_ = 0;   // classified frames of the current event
  std::array<double, kContactClassCount> evidence_{};
};

}  // namespace cep
