#include "cep/analysis/separability.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <set>
#include <string>

#include "cep/core/error.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/analysis/recording_stats.hpp"

namespace cep::analysis {
namespace {

std::string className(ContactClass c) {
  return std::string(toString(c));
}

/// Checks a, b and the summaries; returns the number of values per summary.
std::size_t checkSet(std::span<const EventSummary> events, ContactClass a, ContactClass b, const char* who) {
  if (a == b) throw InvalidArgument(std::string(who) + ": the two classes must differ (both " + className(a) + ")");
  std::size_t na = 0, nb = 0;
  std::optional<std::size_t> width;
  for (const auto& e : events) {
    if (e.cls != a && e.cls != b) continue;
    (e.cls == a ? na : nb) += 1;
    if (!width) width = e.values.size();
    if (e.values.size() != *width) {
      throw InvalidArgument(std::string(who) + ": event summaries differ in length (" + std::to_string(*width) +
                            " and " + std::to_string(e.values.size()) + " values)");
    }
  }
  if (na == 0) throw InvalidArgument(std::string(who) + ": no " + className(a) + " events");
  if (nb == 0) throw InvalidArgument(std::string(who) + ": no " + className(b) + " events");
  return *width;
}

void checkFeatures(std::span<const std::size_t> features, std::size_t width, const char* who) {
  for (std::size_t f : features) {
    if (f >= width) {
      throw InvalidArgument(std::string(who) + ": feature index " + std::to_string(f) + " is out of range (" +
                            std::to_string(width) + " values per event)");
    }
  }
}

/// Midpoint of lo < hi that lies in [lo, hi): then "v > cut" puts lo below and hi above.
double cutBetween(double lo, double hi) {
  const double m = 0.5 * lo + 0.5 * hi;
  return (m >= lo && m < hi) ? m : lo;
}

/// Exact best rule of one feature over the A/B events; nullopt without a finite value.
std::optional<ThresholdRule> bestRuleOf(std::span<const EventSummary> events, ContactClass a, ContactClass b,
                                        std::size_t feature) {
  std::vector<std::pair<double, bool>> v;  // value, is A
  double na = 0.0, nb = 0.0;
  for (const auto& e : events) {
    if (e.cls != a && e.cls != b) continue;
    const bool is_a = e.cls == a;
    (is_a ? na : nb) += 1.0;
    const double x = e.values[feature];
    if (!std::isnan(x)) v.emplace_back(x, is_a);
  }
  std::sort(v.begin(), v.end(), [](const auto& l, const auto& r) { return l.first < r.first; });
  double a_total = 0.0, b_total = 0.0;
  for (const auto& [x, is_a] : v) (is_a ? a_total : b_total) += 1.0;
  if (v.empty()) return std::nullopt;
  // The degenerate cut below every value (all finite values on one side) first: with NaNs it can
  // beat every split; a real split of equal score replaces it (gap -1).
  ThresholdRule best;
  best.feature = feature;
  best.cut = -std::numeric_limits<double>::infinity();
  best.greater_is_a = a_total / na >= b_total / nb;
  best.balanced_accuracy = 0.5 * std::max(a_total / na, b_total / nb);
  double best_gap = -1.0;
  double a_below = 0.0, b_below = 0.0;
  for (std::size_t k = 0; k + 1 < v.size(); ++k) {
    (v[k].second ? a_below : b_below) += 1.0;
    if (!(v[k + 1].first > v[k].first)) continue;
    const double a_above = a_total - a_below, b_above = b_total - b_below;
    const double up = 0.5 * (a_above / na + b_below / nb);    // A iff v > cut
    const double down = 0.5 * (a_below / na + b_above / nb);  // A iff v <= cut
    ThresholdRule r;
    r.feature = feature;
    r.greater_is_a = up >= down;
    r.balanced_accuracy = std::max(up, down);
    const double gap = v[k + 1].first - v[k].first;
    if (r.balanced_accuracy > best.balanced_accuracy ||
        (r.balanced_accuracy == best.balanced_accuracy && gap > best_gap)) {
      r.cut = cutBetween(v[k].first, v[k + 1].first);
      best = r;
      best_gap = gap;
    }
  }
  return best;
}

}  // namespace

std::vector<std::string> summaryNames(const ChannelSet& channels, bool motion) {
  auto names = classifierFeatureNames(channels, motion);
  names.insert(names.end(),
               {"event_peak_tau_norm", "event_peak_wrist_force", "event_rise_10_90_s", "event_duration_s"});
  return names;
}

std::vector<EventSummary> summariseEvents(const Recording& r, std::size_t recording_index,
                                          const SeparabilityOptions& options, std::size_t* skipped,
                                          const Recording* reference) {
  if (!(options.decision_window_s > 0.0) || !std::isfinite(options.decision_window_s)) {
    throw InvalidArgument("separability: decision_window_s must be a positive number of seconds");
  }
  if (!std::isfinite(options.onset_force_n)) throw InvalidArgument("separability: onset_force_n must be finite");
  if (skipped) *skipped = 0;
  const auto events = trueContactEvents(r, options.merge_gap);
  std::vector<EventSummary> out;
  if (events.empty()) return out;
  FeatureConfig config = options.features;
  config.sample_rate_hz = r.sampleRateHz();
  config.validate();
  EventStatsOptions so;
  so.onset_force_n = options.onset_force_n;
  so.merge_gap = options.merge_gap;
  const auto stats = eventStats(r, recording_index, so);  // the classified events, in the same order
  FeatureExtractor fx(config, r.channels);
  // The planned-motion features of every window of the recording (rows as extractFeatures').
  FeatureMatrix motion;
  if (options.motion_features) {
    bool classified = false;
    for (const auto& e : events) classified = classified || e.cls.has_value();
    if (classified && reference == nullptr) {
      throw InvalidArgument("separability: the planned-motion features need the recording's reference run");
    }
    if (classified) motion = extractMotionFeatures(r, *reference, config, r.channels);
  }
  const std::size_t n_motion = options.motion_features ? kMotionFeatureCount : 0;
  const std::size_t n_window = config.window;
  const std::size_t n_decision =
      static_cast<std::size_t>(std::ceil(options.decision_window_s * config.sample_rate_hz - 1e-9));
  const std::size_t n_features = fx.featureCount();
  std::size_t k = 0;
  std::vector<double> rows, column;
  for (const auto& e : events) {
    if (!e.cls) {
      if (skipped) ++*skipped;
      continue;
    }
    const EventStats& st = stats.at(k++);  // eventStats keeps exactly the classified events, in order
    const std::size_t onset = eventOnset(r, e, options.onset_force_n);
    const std::size_t lo = std::max(onset, n_window - 1);
    const std::size_t hi = std::min(e.end, onset + std::max<std::size_t>(n_decision, 1));
    if (lo >= hi) {
      if (skipped) ++*skipped;
      continue;
    }
    // Start one window early so the first used window has its predecessor (SND), as in a stream.
    const std::size_t start = lo >= n_window ? lo - n_window : 0;
    fx.reset();
    rows.clear();
    for (std::size_t s = start; s < hi; ++s) {
      if (fx.push(r.frames[s]) && s >= lo) {
        const auto f = fx.features();
        rows.insert(rows.end(), f.begin(), f.end());
        if (n_motion > 0) {
          const auto m = motion.row(s - (n_window - 1));
          rows.insert(rows.end(), m.begin(), m.end());
        }
      }
    }
    EventSummary sum;
    sum.cls = *e.cls;
    sum.recording = recording_index;
    sum.id = e.id;
    const std::size_t width = n_features + n_motion;
    sum.windows = rows.size() / width;
    sum.values.resize(width + kEventDescriptorCount);
    column.resize(sum.windows);
    for (std::size_t j = 0; j < width; ++j) {
      for (std::size_t w = 0; w < sum.windows; ++w) column[w] = rows[w * width + j];
      sum.values[j] = percentile(column, 0.5);
    }
    sum.values[width + 0] = st.peak_tau_norm;
    sum.values[width + 1] = st.peak_wrist_force;
    sum.values[width + 2] = st.rise_10_90_s ? *st.rise_10_90_s : std::nan("");
    sum.values[width + 3] = st.duration_s;
    out.push_back(std::move(sum));
  }
  return out;
}

double balancedAccuracy(const ThresholdRule& rule, std::span<const EventSummary> events, ContactClass a,
                        ContactClass b) {
  const std::size_t width = checkSet(events, a, b, "balanced accuracy");
  if (rule.feature >= width) {
    throw InvalidArgument("balanced accuracy: feature index " + std::to_string(rule.feature) + " is out of range (" +
                          std::to_string(width) + " values per event)");
  }
  double na = 0, nb = 0, ca = 0, cb = 0;
  for (const auto& e : events) {
    const double v = e.values[rule.feature];
    if (e.cls == a) {
      na += 1;
      ca += rule.predictsA(v) ? 1 : 0;
    } else if (e.cls == b) {
      nb += 1;
      cb += rule.predictsB(v) ? 1 : 0;
    }
  }
  return 0.5 * (ca / na + cb / nb);
}

std::vector<ThresholdRule> bestSingleThresholdRules(std::span<const EventSummary> events, ContactClass a,
                                                    ContactClass b, std::size_t top,
                                                    std::span<const std::size_t> features) {
  const std::size_t width = checkSet(events, a, b, "threshold rules");
  checkFeatures(features, width, "threshold rules");
  std::vector<std::size_t> candidates(features.begin(), features.end());
  if (features.empty()) {
    candidates.resize(width);
    std::iota(candidates.begin(), candidates.end(), std::size_t{0});
  }
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  std::vector<ThresholdRule> rules;
  for (std::size_t f : candidates) {
    if (auto r = bestRuleOf(events, a, b, f)) rules.push_back(*r);
  }
  std::stable_sort(rules.begin(), rules.end(), [](const ThresholdRule& l, const ThresholdRule& r) {
    return l.balanced_accuracy > r.balanced_accuracy;
  });
  if (rules.size() > top) rules.resize(top);
  return rules;
}

namespace {

/// One fold: the best rule found on the events outside the fold, scored on the events inside.
template <class InFold>
void scoreFold(std::span<const EventSummary> events, ContactClass a, ContactClass b,
               std::span<const std::size_t> features, InFold in_fold, HeldOutAccuracy& res) {
  ++res.folds;
  std::vector<EventSummary> train;
  bool has_a = false, has_b = false;
  for (const auto& e : events) {
    if (in_fold(e) || (e.cls != a && e.cls != b)) continue;
    has_a = has_a || e.cls == a;
    has_b = has_b || e.cls == b;
    train.push_back(e);
  }
  std::optional<ThresholdRule> rule;
  if (has_a && has_b) {
    const auto rules = bestSingleThresholdRules(train, a, b, 1, features);
    if (!rules.empty()) rule = rules.front();
  }
  if (!rule) ++res.folds_without_rule;
  for (const auto& e : events) {
    if (!in_fold(e)) continue;
    if (e.cls == a) {
      ++res.events_a;
      res.correct_a += (rule && rule->predictsA(e.values[rule->feature])) ? 1 : 0;
    } else if (e.cls == b) {
      ++res.events_b;
      res.correct_b += (rule && rule->predictsB(e.values[rule->feature])) ? 1 : 0;
    }
  }
}

double balanced(const HeldOutAccuracy& res) {
  const auto ratio = [](std::size_t ok, std::size_t n) {
    return n == 0 ? 0.0 : static_cast<double>(ok) / static_cast<double>(n);
  };
  return 0.5 * (ratio(res.correct_a, res.events_a) + ratio(res.correct_b, res.events_b));
}

}  // namespace

HeldOutAccuracy leaveOneRecordingOut(std::span<const EventSummary> events, ContactClass a, ContactClass b,
                                     std::span<const std::size_t> features) {
  const std::size_t width = checkSet(events, a, b, "leave-one-recording-out");
  checkFeatures(features, width, "leave-one-recording-out");
  std::set<std::size_t> groups;
  for (const auto& e : events) {
    if (e.cls == a || e.cls == b) groups.insert(e.recording);
  }
  HeldOutAccuracy res;
  for (std::size_t g : groups) {
    scoreFold(events, a, b, features, [g](const EventSummary& e) { return e.recording == g; }, res);
  }
  res.balanced_accuracy = balanced(res);
  return res;
}

HeldOutAccuracy heldOutRecordings(std::span<const EventSummary> events, std::span<const std::size_t> test_recordings,
                                  ContactClass a, ContactClass b, std::span<const std::size_t> features) {
  const std::size_t width = checkSet(events, a, b, "held-out recordings");
  checkFeatures(features, width, "held-out recordings");
  const std::set<std::size_t> test(test_recordings.begin(), test_recordings.end());
  HeldOutAccuracy res;
  scoreFold(events, a, b, features, [&test](const EventSummary& e) { return test.count(e.recording) != 0; }, res);
  if (res.events_a == 0 || res.events_b == 0) {
    throw InvalidArgument("held-out recordings: the test recordings have no event of " +
                          std::string(toString(res.events_a == 0 ? a : b)));
  }
  res.balanced_accuracy = balanced(res);
  return res;
}

}  // namespace cep::analysis
