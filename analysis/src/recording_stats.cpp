#include "cep/analysis/recording_stats.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "cep/core/error.hpp"
#include "cep/core/training_set.hpp"

namespace cep::analysis {
namespace {

void checkGroundTruthSizes(const Recording& r, const char* who) {
  const std::size_t n = r.frames.size();
  auto check = [&](std::size_t size, const char* column) {
    if (size != 0 && size != n) {
      throw InvalidArgument(std::string(who) + ": the recording's " + column + " column has " + std::to_string(size) +
                            " values for " + std::to_string(n) + " frames");
    }
  };
  check(r.labels.size(), "label");
  check(r.events.size(), "event");
  check(r.contact_force.size(), "contact_force");
}

/// Time at which contact_force first reaches `level` at sample i (f[i] >= level, f[i-1] < level
/// when i > 0), interpolated linearly between samples i-1 and i.
double crossingTime(const Recording& r, std::size_t i, double level) {
  const auto& f = r.contact_force;
  if (i == 0 || !(f[i - 1] < level) || !(f[i] > f[i - 1])) return r.frames[i].t;
  const double a = (level - f[i - 1]) / (f[i] - f[i - 1]);
  return r.frames[i - 1].t + a * (r.frames[i].t - r.frames[i - 1].t);
}

struct ForceRise {
  double peak = 0.0;
  std::optional<double> onset_to_peak, rise_10_90;
};

/// Peak of contact_force over [begin, end) and the rise times to it (definitions in the header).
ForceRise riseOver(const Recording& r, std::size_t begin, std::size_t end, double onset_force_n) {
  const auto& cf = r.contact_force;
  const auto peak_it =
      std::max_element(cf.begin() + static_cast<std::ptrdiff_t>(begin), cf.begin() + static_cast<std::ptrdiff_t>(end));
  const auto peak = static_cast<std::size_t>(peak_it - cf.begin());
  ForceRise out;
  out.peak = *peak_it;
  if (out.peak > onset_force_n) {
    std::size_t i = begin;
    while (!(cf[i] > onset_force_n)) ++i;
    // crossingTime wants f[i-1] < level <= f[i]; with a strict onset the level is nudged up.
    const double level = std::nextafter(onset_force_n, out.peak);
    out.onset_to_peak = std::max(0.0, r.frames[peak].t - crossingTime(r, i, level));
  }
  if (out.peak > 0.0) {
    const double l10 = 0.1 * out.peak, l90 = 0.9 * out.peak;
    std::size_t i90 = begin;
    while (cf[i90] < l90) ++i90;
    std::size_t i10 = i90;
    while (i10 > begin && cf[i10 - 1] >= l10) --i10;
    out.rise_10_90 = std::max(0.0, crossingTime(r, i90, l90) - crossingTime(r, i10, l10));
  }
  return out;
}

/// One past the first peak of f over [from, end): the first running maximum m after which f
/// falls below (1 - drop) * f[m] before it exceeds f[m]; `end` when there is no such peak (the
/// force only rises, or its dips are shallower than `drop`).
std::size_t firstPeakEnd(const std::vector<double>& f, std::size_t from, std::size_t end, double drop) {
  if (from >= end) return end;
  std::size_t m = from;
  for (std::size_t i = from + 1; i < end; ++i) {
    if (f[i] > f[m]) {
      m = i;
    } else if (f[i] < (1.0 - drop) * f[m]) {
      return m + 1;
    }
  }
  return end;
}

}  // namespace

std::vector<TrueContactEvent> trueContactEvents(const Recording& r, std::size_t merge_gap) {
  checkGroundTruthSizes(r, "contact events");
  std::vector<TrueContactEvent> out;
  const std::size_t n = r.events.size();
  for (std::size_t i = 0; i < n;) {
    if (r.events[i] == 0) {
      ++i;
      continue;
    }
    TrueContactEvent e;
    e.id = r.events[i];
    e.begin = i;
    while (i < n && r.events[i] == e.id) ++i;
    e.end = i;
    if (!out.empty() && out.back().id == e.id && e.begin - out.back().end < merge_gap) {
      out.back().end = e.end;  // only zeros lie between: the same contact, interrupted
    } else {
      out.push_back(e);
    }
  }
  const auto kind = recordingClass(r);
  for (auto& e : out) {
    for (std::size_t s = e.begin; s < e.end && !e.cls && !r.labels.empty(); ++s) {
      if (r.labels[s] && *r.labels[s] != ContactClass::kNone) e.cls = *r.labels[s];
    }
    if (!e.cls && kind && *kind != ContactClass::kNone) e.cls = kind;
  }
  return out;
}

std::size_t eventOnset(const Recording& r, const TrueContactEvent& e, double onset_force_n) {
  if (r.contact_force.size() != r.frames.size()) return e.begin;
  for (std::size_t s = e.begin; s < e.end; ++s) {
    if (r.contact_force[s] > onset_force_n) return s;
  }
  return e.begin;
}

ResidualStats freeAirResiduals(const Recording& r) {
  checkGroundTruthSizes(r, "free-air residuals");
  const auto kind = recordingClass(r);
  const bool free_air = kind && *kind == ContactClass::kNone;
  const bool has_events = !r.events.empty();
  const bool has_labels = !r.labels.empty();
  ResidualStats st;
  std::array<double, kJointCount> tau_sq{}, tau_sum{};
  std::array<double, kWrenchDim> w_sq{}, w_sum{};
  for (std::size_t i = 0; i < r.frames.size(); ++i) {
    if (!free_air) {
      if (!has_events && !has_labels) break;
      if (has_events && r.events[i] != 0) continue;
      if (has_labels) {
        const auto& l = r.labels[i];
        if (l && *l != ContactClass::kNone) continue;
        if (!has_events && !l) continue;  // with labels only, "none" is the evidence of no contact
      }
    }
    const Frame& f = r.frames[i];
    ++st.samples;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      tau_sq[j] += f.tau_ext[j] * f.tau_ext[j];
      tau_sum[j] += f.tau_ext[j];
    }
    for (std::size_t d = 0; d < kWrenchDim; ++d) {
      w_sq[d] += f.w[d] * f.w[d];
      w_sum[d] += f.w[d];
    }
  }
  if (st.samples == 0) return st;
  const double n = static_cast<double>(st.samples);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (!r.channels.tau[j]) continue;
    st.tau_rms[j] = std::sqrt(tau_sq[j] / n);
    st.tau_mean[j] = tau_sum[j] / n;
  }
  for (std::size_t d = 0; d < kWrenchDim; ++d) {
    if (!r.channels.wrench[d]) continue;
    st.wrench_rms[d] = std::sqrt(w_sq[d] / n);
    st.wrench_mean[d] = w_sum[d] / n;
  }
  return st;
}

ResidualStats poolResiduals(std::span<const ResidualStats> parts) {
  ResidualStats out;
  for (const auto& p : parts) out.samples += p.samples;
  if (out.samples == 0) return out;
  const double total = static_cast<double>(out.samples);
  for (const auto& p : parts) {
    const double w = static_cast<double>(p.samples) / total;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      out.tau_rms[j] += w * p.tau_rms[j] * p.tau_rms[j];
      out.tau_mean[j] += w * p.tau_mean[j];
    }
    for (std::size_t d = 0; d < kWrenchDim; ++d) {
      out.wrench_rms[d] += w * p.wrench_rms[d] * p.wrench_rms[d];
      out.wrench_mean[d] += w * p.wrench_mean[d];
    }
  }
  for (auto& v : out.tau_rms) v = std::sqrt(v);
  for (auto& v : out.wrench_rms) v = std::sqrt(v);
  return out;
}

std::vector<EventStats> eventStats(const Recording& r, std::size_t recording_index, const EventStatsOptions& options) {
  if (!(options.impact_window_s > 0.0) || !std::isfinite(options.impact_window_s)) {
    throw InvalidArgument("event statistics: impact_window_s must be a positive number of seconds");
  }
  if (!(options.impact_peak_drop > 0.0 && options.impact_peak_drop < 1.0)) {
    throw InvalidArgument("event statistics: impact_peak_drop must be in (0, 1)");
  }
  const auto events = trueContactEvents(r, options.merge_gap);
  std::vector<EventStats> out;
  if (events.empty()) return out;
  const double rate = r.sampleRateHz();
  const bool has_force = r.contact_force.size() == r.frames.size() && !r.frames.empty();
  for (const auto& e : events) {
    if (!e.cls) continue;
    EventStats st;
    st.recording = recording_index;
    st.id = e.id;
    st.cls = *e.cls;
    st.begin = e.begin;
    st.end = e.end;
    st.duration_s = static_cast<double>(e.end - e.begin) / rate;
    for (std::size_t s = e.begin; s < e.end; ++s) {
      const Frame& f = r.frames[s];
      double tau2 = 0.0, force2 = 0.0;
      for (std::size_t j = 0; j < kJointCount; ++j) {
        if (r.channels.tau[j]) tau2 += f.tau_ext[j] * f.tau_ext[j];
      }
      for (std::size_t d = 0; d < 3; ++d) {
        if (r.channels.wrench[d]) force2 += f.w[d] * f.w[d];
      }
      st.peak_tau_norm = std::max(st.peak_tau_norm, std::sqrt(tau2));
      st.peak_wrist_force = std::max(st.peak_wrist_force, std::sqrt(force2));
    }
    if (has_force) {
      const auto& cf = r.contact_force;
      const ForceRise whole = riseOver(r, e.begin, e.end, options.onset_force_n);
      st.peak_force_n = whole.peak;
      st.rise_onset_to_peak_s = whole.onset_to_peak;
      st.rise_10_90_s = whole.rise_10_90;
      const std::size_t onset = eventOnset(r, e, options.onset_force_n);
      const auto n_impact = static_cast<std::size_t>(std::ceil(options.impact_window_s * rate - 1e-9));
      const std::size_t impact_end = std::min(e.end, onset + std::max<std::size_t>(n_impact, 1));
      const ForceRise impact =
          riseOver(r, e.begin, firstPeakEnd(cf, onset, impact_end, options.impact_peak_drop), options.onset_force_n);
      st.impact_peak_force_n = impact.peak;
      st.impact_rise_onset_to_peak_s = impact.onset_to_peak;
      st.impact_rise_10_90_s = impact.rise_10_90;
      const std::size_t len = e.end - e.begin;
      std::size_t lo = e.begin + len / 4, hi = e.begin + (3 * len) / 4;
      if (hi <= lo) hi = lo + 1;
      std::vector<double> mid(cf.begin() + static_cast<std::ptrdiff_t>(lo),
                              cf.begin() + static_cast<std::ptrdiff_t>(hi));
      st.steady_force_n = percentile(mid, 0.5);
    }
    out.push_back(st);
  }
  return out;
}

double percentile(std::span<const double> values, double q) {
  if (values.empty()) throw InvalidArgument("percentile: no values");
  if (!(q >= 0.0 && q <= 1.0)) throw InvalidArgument("percentile: q = " + std::to_string(q) + " is outside [0, 1]");
  std::vector<double> v(values.begin(), values.end());
  for (double x : v) {
    if (!std::isfinite(x)) throw InvalidArgument("percentile: a value is NaN or infinite");
  }
  std::sort(v.begin(), v.end());
  const double h = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(h));
  if (lo + 1 >= v.size()) return v.back();
  return v[lo] + (h - static_cast<double>(lo)) * (v[lo + 1] - v[lo]);
}

Distribution distributionOf(std::span<const double> values) {
  Distribution d;
  d.count = values.size();
  if (values.empty()) return d;
  d.p10 = percentile(values, 0.1);
  d.median = percentile(values, 0.5);
  d.p90 = percentile(values, 0.9);
  return d;
}

std::vector<ClassStats> aggregateByClass(std::span<const EventStats> events) {
  std::vector<ClassStats> out;
  for (ContactClass c : kAllContactClasses) {
    std::vector<double> peak, onset_peak, r1090, dur, steady, tau, wrist, ipeak, ionset, i1090;
    std::size_t n = 0;
    for (const auto& e : events) {
      if (e.cls != c) continue;
      ++n;
      if (e.peak_force_n) peak.push_back(*e.peak_force_n);
      if (e.rise_onset_to_peak_s) onset_peak.push_back(*e.rise_onset_to_peak_s);
      if (e.rise_10_90_s) r1090.push_back(*e.rise_10_90_s);
      if (e.impact_peak_force_n) ipeak.push_back(*e.impact_peak_force_n);
      if (e.impact_rise_onset_to_peak_s) ionset.push_back(*e.impact_rise_onset_to_peak_s);
      if (e.impact_rise_10_90_s) i1090.push_back(*e.impact_rise_10_90_s);
      if (e.steady_force_n) steady.push_back(*e.steady_force_n);
      dur.push_back(e.duration_s);
      tau.push_back(e.peak_tau_norm);
      wrist.push_back(e.peak_wrist_force);
    }
    if (n == 0) continue;
    ClassStats cs;
    cs.cls = c;
    cs.events = n;
    cs.peak_force_n = distributionOf(peak);
    cs.rise_onset_to_peak_s = distributionOf(onset_peak);
    cs.rise_10_90_s = distributionOf(r1090);
    cs.impact_peak_force_n = distributionOf(ipeak);
    cs.impact_rise_onset_to_peak_s = distributionOf(ionset);
    cs.impact_rise_10_90_s = distributionOf(i1090);
    cs.duration_s = distributionOf(dur);
    cs.steady_force_n = distributionOf(steady);
    cs.peak_tau_norm = distributionOf(tau);
    cs.peak_wrist_force = distributionOf(wrist);
    out.push_back(cs);
  }
  return out;
}

}  // namespace cep::analysis
