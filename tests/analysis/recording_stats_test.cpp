#include "cep/analysis/recording_stats.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "cep/core/error.hpp"

namespace cep::analysis {
namespace {

constexpr double kRate = 500.0;

/// n frames at kRate, all channels, zero signals, ground-truth columns allocated.
Recording blankRecording(std::size_t n, const char* kind) {
  Recording r;
  r.setMeta("kind", kind);
  r.setMeta("sample_rate_hz", "500");
  r.channels = ChannelSet::all();
  r.frames.resize(n);
  for (std::size_t i = 0; i < n; ++i) r.frames[i].t = static_cast<double>(i) / kRate;
  r.labels.assign(n, ContactClass::kNone);
  r.events.assign(n, 0);
  r.contact_force.assign(n, 0.0);
  return r;
}

void markEvent(Recording& r, std::size_t begin, std::size_t end, int id, std::optional<ContactClass> label) {
  for (std::size_t i = begin; i < end; ++i) {
    r.events[i] = id;
    r.labels[i] = label;
  }
}

TEST(RecordingStats, TrueEventsAreRunsOfOneIdWithLabelOrKindClass) {
  Recording r = blankRecording(100, "control_contact");
  markEvent(r, 10, 20, 1, ContactClass::kTaskContact);
  markEvent(r, 20, 30, 2, std::nullopt);  // adjacent, different id: a separate event; class from kind
  markEvent(r, 50, 60, 1, ContactClass::kCollision);
  r.labels[50] = std::nullopt;  // class from the first labelled non-none sample
  const auto ev = trueContactEvents(r);
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[0], (TrueContactEvent{1, 10, 20, ContactClass::kTaskContact}));
  EXPECT_EQ(ev[1], (TrueContactEvent{2, 20, 30, ContactClass::kControlContact}));
  EXPECT_EQ(ev[2], (TrueContactEvent{1, 50, 60, ContactClass::kCollision}));

  Recording mixed = blankRecording(40, "mixed");
  markEvent(mixed, 5, 15, 3, std::nullopt);
  const auto m = trueContactEvents(mixed);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_FALSE(m[0].cls.has_value());
  EXPECT_TRUE(eventStats(mixed, 0).empty());  // an unclassified event is left out
}

TEST(RecordingStats, MergeGapBridgesShortSameIdInterruptionsOnly) {
  Recording r = blankRecording(100, "task_contact");
  markEvent(r, 10, 20, 1, ContactClass::kTaskContact);
  markEvent(r, 23, 30, 1, ContactClass::kTaskContact);  // 3 zero samples after the first run
  markEvent(r, 30, 35, 2, ContactClass::kTaskContact);  // another id right after
  markEvent(r, 37, 40, 1, ContactClass::kTaskContact);  // id 1 again, but id 2 lies between
  EXPECT_EQ(trueContactEvents(r).size(), 4u);
  EXPECT_EQ(trueContactEvents(r, 3).size(), 4u);  // a gap of 3 is not fewer than 3
  const auto merged = trueContactEvents(r, 4);
  ASSERT_EQ(merged.size(), 3u);
  EXPECT_EQ(merged[0], (TrueContactEvent{1, 10, 30, ContactClass::kTaskContact}));
  EXPECT_EQ(merged[1].id, 2);
  EXPECT_EQ(merged[2].begin, 37u);
  EventStatsOptions o;
  o.merge_gap = 4;
  const auto st = eventStats(r, 0, o);
  ASSERT_EQ(st.size(), 3u);
  EXPECT_NEAR(st[0].duration_s, 20.0 / kRate, 1e-12);
}

TEST(RecordingStats, OnsetIsFirstSampleAboveOneNewtonElseEventStart) {
  Recording r = blankRecording(50, "task_contact");
  markEvent(r, 10, 30, 1, ContactClass::kTaskContact);
  r.contact_force[10] = 0.5;
  r.contact_force[11] = 1.0;  // not above 1 N
  r.contact_force[12] = 1.5;
  const auto ev = trueContactEvents(r);
  EXPECT_EQ(eventOnset(r, ev[0]), 12u);
  r.contact_force.clear();
  EXPECT_EQ(eventOnset(r, ev[0]), 10u);
}

TEST(RecordingStats, FreeAirResidualRmsAndMeanOfKnownSignals) {
  Recording r = blankRecording(200, "free_air");
  for (std::size_t i = 0; i < r.frames.size(); ++i) {
    r.frames[i].tau_ext[0] = (i % 2 == 0) ? 1.0 : -1.0;          // rms 1, mean 0
    r.frames[i].tau_ext[3] = 0.5 + ((i % 2 == 0) ? 0.3 : -0.3);  // rms sqrt(0.25 + 0.09), mean 0.5
    r.frames[i].w[2] = 2.0;                                      // rms 2, mean 2
  }
  const auto st = freeAirResiduals(r);
  EXPECT_EQ(st.samples, 200u);
  EXPECT_NEAR(st.tau_rms[0], 1.0, 1e-12);
  EXPECT_NEAR(st.tau_mean[0], 0.0, 1e-12);
  EXPECT_NEAR(st.tau_rms[3], std::sqrt(0.25 + 0.09), 1e-12);
  EXPECT_NEAR(st.tau_mean[3], 0.5, 1e-12);
  EXPECT_NEAR(st.wrench_rms[2], 2.0, 1e-12);
  EXPECT_NEAR(st.wrench_mean[2], 2.0, 1e-12);
  EXPECT_EQ(st.tau_rms[1], 0.0);
}

TEST(RecordingStats, ResidualsLeaveOutContactSamples) {
  Recording r = blankRecording(100, "collision");
  for (auto& f : r.frames) f.tau_ext[1] = 0.2;
  markEvent(r, 40, 60, 1, ContactClass::kCollision);
  r.labels[55] = std::nullopt;  // unlabelled tail of a collision is still inside the event
  for (std::size_t i = 40; i < 60; ++i) r.frames[i].tau_ext[1] = 30.0;
  r.labels[80] = ContactClass::kCollision;  // a contact label outside any event also excludes the sample
  r.frames[80].tau_ext[1] = 30.0;
  r.labels[90] = std::nullopt;  // unlabelled with event 0: free
  const auto st = freeAirResiduals(r);
  EXPECT_EQ(st.samples, 79u);
  EXPECT_NEAR(st.tau_rms[1], 0.2, 1e-12);

  // Only a label column: only samples labelled none count.
  r.events.clear();
  const auto lab = freeAirResiduals(r);
  // 100 - 19 labelled collision in the event - sample 80 - the unlabelled samples 55 and 90.
  EXPECT_EQ(lab.samples, 78u);
  EXPECT_NEAR(lab.tau_rms[1], 0.2, 1e-12);
}

TEST(RecordingStats, ResidualsWithoutGroundTruthOnlyForFreeAirKind) {
  Recording r = blankRecording(30, "task_contact");
  r.labels.clear();
  r.events.clear();
  r.contact_force.clear();
  EXPECT_EQ(freeAirResiduals(r).samples, 0u);
  r.setMeta("kind", "free_air");
  EXPECT_EQ(freeAirResiduals(r).samples, 30u);
}

TEST(RecordingStats, PooledResidualsEqualResidualsOfTheConcatenation) {
  Recording a = blankRecording(100, "free_air");
  Recording b = blankRecording(300, "free_air");
  for (std::size_t i = 0; i < a.frames.size(); ++i)
    a.frames[i].tau_ext[6] = 0.1 * std::sin(0.3 * static_cast<double>(i)) + 0.05;
  for (std::size_t i = 0; i < b.frames.size(); ++i) b.frames[i].w[4] = 0.02 * std::cos(0.7 * static_cast<double>(i));
  for (std::size_t i = 0; i < b.frames.size(); ++i) b.frames[i].tau_ext[6] = -0.3;
  Recording ab = a;
  for (std::size_t i = 0; i < b.frames.size(); ++i) {
    Frame f = b.frames[i];
    f.t = 1.0 + f.t;
    ab.frames.push_back(f);
  }
  ab.labels.assign(ab.frames.size(), ContactClass::kNone);
  ab.events.assign(ab.frames.size(), 0);
  ab.contact_force.assign(ab.frames.size(), 0.0);
  const std::vector<ResidualStats> parts = {freeAirResiduals(a), freeAirResiduals(b)};
  const auto pooled = poolResiduals(parts);
  const auto direct = freeAirResiduals(ab);
  EXPECT_EQ(pooled.samples, direct.samples);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    EXPECT_NEAR(pooled.tau_rms[j], direct.tau_rms[j], 1e-12) << j;
    EXPECT_NEAR(pooled.tau_mean[j], direct.tau_mean[j], 1e-12) << j;
  }
  for (std::size_t d = 0; d < kWrenchDim; ++d) EXPECT_NEAR(pooled.wrench_rms[d], direct.wrench_rms[d], 1e-12) << d;
}

TEST(RecordingStats, RiseTimesOfALinearRampAreExact) {
  // Force 0 at sample 99, then 20 N * k / 50 for k = 1..50 (a 0.1 s ramp), hold at 20 N, drop.
  Recording r = blankRecording(600, "task_contact");
  markEvent(r, 100, 400, 1, ContactClass::kTaskContact);
  for (std::size_t k = 1; k <= 50; ++k) r.contact_force[99 + k] = 20.0 * static_cast<double>(k) / 50.0;
  for (std::size_t i = 150; i < 400; ++i) r.contact_force[i] = 20.0;
  for (std::size_t i = 100; i < 400; ++i) {
    r.frames[i].tau_ext[0] = 3.0;
    r.frames[i].tau_ext[1] = 4.0;  // ||tau|| = 5
    r.frames[i].w[0] = 6.0;
    r.frames[i].w[2] = 8.0;    // force norm 10
    r.frames[i].w[4] = 100.0;  // a moment: not part of the wrist force
  }
  const auto st = eventStats(r, 7);
  ASSERT_EQ(st.size(), 1u);
  const EventStats& e = st[0];
  EXPECT_EQ(e.recording, 7u);
  EXPECT_EQ(e.cls, ContactClass::kTaskContact);
  EXPECT_NEAR(e.duration_s, 300.0 / kRate, 1e-12);
  EXPECT_NEAR(*e.peak_force_n, 20.0, 1e-12);
  // Ramp from t = 99/500 s at 200 N/s: 10 % (2 N) at +0.01 s, 90 % (18 N) at +0.09 s.
  EXPECT_NEAR(*e.rise_10_90_s, 0.08, 1e-9);
  // 1 N at +0.005 s; the peak sample (first 20 N) is sample 149 = +0.1 s.
  EXPECT_NEAR(*e.rise_onset_to_peak_s, 0.095, 1e-9);
  EXPECT_NEAR(*e.steady_force_n, 20.0, 1e-12);
  EXPECT_NEAR(e.peak_tau_norm, 5.0, 1e-12);
  EXPECT_NEAR(e.peak_wrist_force, 10.0, 1e-12);
}

TEST(RecordingStats, RiseTimeIgnoresAPrecursorTouch) {
  Recording r = blankRecording(400, "collision");
  markEvent(r, 100, 300, 1, ContactClass::kCollision);
  for (std::size_t i = 100; i < 110; ++i) r.contact_force[i] = 5.0;  // a light touch above 10 % of the peak
  // 110..149 zero force (still in the event), then 50 N in 10 samples: 5 N per sample.
  for (std::size_t k = 1; k <= 10; ++k) r.contact_force[149 + k] = 5.0 * static_cast<double>(k);
  for (std::size_t i = 160; i < 300; ++i) r.contact_force[i] = 50.0 - 0.1 * static_cast<double>(i - 160);
  const auto st = eventStats(r, 0);
  ASSERT_EQ(st.size(), 1u);
  // Main edge from sample 149 (0 N) at 2500 N/s: 5 N at +2 ms, 45 N at +18 ms.
  EXPECT_NEAR(*st[0].rise_10_90_s, 0.016, 1e-9);
  // 1 N of the precursor: it crosses from 0 (sample 99) to 5 N at sample 100, i.e. at +0.4 ms.
  EXPECT_NEAR(*st[0].rise_onset_to_peak_s, 159.0 / kRate - (99.0 + 0.2) / kRate, 1e-9);
}

TEST(RecordingStats, ImpactPhaseStatisticsSeeTheFirstPeakOnly) {
  Recording r = blankRecording(600, "collision");
  markEvent(r, 100, 500, 1, ContactClass::kCollision);
  for (std::size_t k = 1; k <= 10; ++k) r.contact_force[99 + k] = 10.0 * static_cast<double>(k);  // 100 N at 109
  for (std::size_t i = 110; i < 200; ++i) r.contact_force[i] = 60.0;
  for (std::size_t i = 200; i <= 400; ++i) r.contact_force[i] = 60.0 + 90.0 * static_cast<double>(i - 200) / 200.0;
  for (std::size_t i = 401; i < 500; ++i) r.contact_force[i] = 150.0;
  const auto st = eventStats(r, 0);
  ASSERT_EQ(st.size(), 1u);
  EXPECT_NEAR(*st[0].peak_force_n, 150.0, 1e-12);
  EXPECT_NEAR(*st[0].rise_onset_to_peak_s, (400.0 - 99.1) / kRate, 1e-9);
  // Impact window [100, 200): the 100 N peak at sample 109; 10 N at sample 100, 90 N at 108.
  EXPECT_NEAR(*st[0].impact_peak_force_n, 100.0, 1e-12);
  EXPECT_NEAR(*st[0].impact_rise_onset_to_peak_s, (109.0 - 99.1) / kRate, 1e-9);
  EXPECT_NEAR(*st[0].impact_rise_10_90_s, 8.0 / kRate, 1e-9);
  EventStatsOptions bad;
  bad.impact_window_s = 0.0;
  EXPECT_THROW(eventStats(r, 0, bad), InvalidArgument);
}

TEST(RecordingStats, ImpactPeakIsTheFirstLocalMaximumNotTheClampingForce) {
  Recording r = blankRecording(600, "collision");
  markEvent(r, 100, 500, 1, ContactClass::kCollision);
  // Impact: 0 -> 50 N in 10 samples (peak at 109), relaxes to 40 N (a 20 % drop), then the
  // clamping force builds up to 120 N inside the 200 ms window (100 samples at 500 Hz).
  for (std::size_t k = 1; k <= 10; ++k) r.contact_force[99 + k] = 5.0 * static_cast<double>(k);
  for (std::size_t k = 1; k <= 10; ++k) r.contact_force[109 + k] = 50.0 - 1.0 * static_cast<double>(k);
  for (std::size_t i = 120; i < 500; ++i) r.contact_force[i] = std::min(120.0, 40.0 + static_cast<double>(i - 120));
  const auto st = eventStats(r, 0);
  ASSERT_EQ(st.size(), 1u);
  EXPECT_NEAR(*st[0].peak_force_n, 120.0, 1e-12);
  EXPECT_NEAR(*st[0].impact_peak_force_n, 50.0, 1e-12);
  // 5 N at sample 100, 45 N at sample 108.
  EXPECT_NEAR(*st[0].impact_rise_10_90_s, 8.0 / kRate, 1e-9);
  // A dip shallower than the 10 % threshold is no peak: 50 -> 46 N, then up again; the window
  // maximum (onset 100 + 100 samples) counts.
  Recording g = blankRecording(600, "collision");
  markEvent(g, 100, 500, 1, ContactClass::kCollision);
  for (std::size_t k = 1; k <= 10; ++k) g.contact_force[99 + k] = 5.0 * static_cast<double>(k);
  for (std::size_t i = 110; i < 500; ++i) g.contact_force[i] = 46.0 + 0.5 * static_cast<double>(i - 110);
  const auto sg = eventStats(g, 0);
  ASSERT_EQ(sg.size(), 1u);
  EXPECT_NEAR(*sg[0].impact_peak_force_n, 46.0 + 0.5 * 89.0, 1e-12);
  EventStatsOptions bad;
  bad.impact_peak_drop = 1.0;
  EXPECT_THROW(eventStats(r, 0, bad), InvalidArgument);
}

TEST(RecordingStats, SteadyForceIsMedianOfTheMiddleHalf) {
  Recording r = blankRecording(200, "task_contact");
  markEvent(r, 20, 120, 1, ContactClass::kTaskContact);               // 100 samples: middle half 45..94
  for (std::size_t i = 20; i < 120; ++i) r.contact_force[i] = 100.0;  // the edges are far off
  for (std::size_t i = 45; i < 95; ++i) r.contact_force[i] = 10.0 + static_cast<double>(i - 45) * 0.1;
  const auto st = eventStats(r, 0);
  // 50 values 10.0 .. 14.9: median (12.4 + 12.5) / 2.
  EXPECT_NEAR(*st[0].steady_force_n, 12.45, 1e-9);
}

TEST(RecordingStats, ForceStatisticsAbsentWithoutContactForce) {
  Recording r = blankRecording(100, "control_contact");
  markEvent(r, 10, 50, 1, ContactClass::kControlContact);
  r.contact_force.clear();
  const auto st = eventStats(r, 0);
  ASSERT_EQ(st.size(), 1u);
  EXPECT_FALSE(st[0].peak_force_n.has_value());
  EXPECT_FALSE(st[0].rise_10_90_s.has_value());
  EXPECT_FALSE(st[0].rise_onset_to_peak_s.has_value());
  EXPECT_FALSE(st[0].steady_force_n.has_value());
  EXPECT_NEAR(st[0].duration_s, 40.0 / kRate, 1e-12);
}

TEST(RecordingStats, PercentilesMatchNumpyLinear) {
  const std::vector<double> v = {4.0, 1.0, 3.0, 2.0};
  EXPECT_NEAR(percentile(v, 0.1), 1.3, 1e-12);  // numpy.percentile([1,2,3,4], 10)
  EXPECT_NEAR(percentile(v, 0.5), 2.5, 1e-12);
  EXPECT_NEAR(percentile(v, 0.9), 3.7, 1e-12);
  EXPECT_EQ(percentile(v, 0.0), 1.0);
  EXPECT_EQ(percentile(v, 1.0), 4.0);
  const std::vector<double> one = {7.0};
  EXPECT_EQ(percentile(one, 0.9), 7.0);
  EXPECT_THROW(percentile(std::vector<double>{}, 0.5), InvalidArgument);
  EXPECT_THROW(percentile(v, 1.5), InvalidArgument);
  EXPECT_THROW(percentile(std::vector<double>{1.0, std::nan("")}, 0.5), InvalidArgument);
  const auto d = distributionOf(std::vector<double>{});
  EXPECT_EQ(d.count, 0u);
}

TEST(RecordingStats, AggregatesPerClassInClassOrder) {
  std::vector<EventStats> ev;
  for (int k = 0; k < 5; ++k) {
    EventStats e;
    e.cls = ContactClass::kCollision;
    e.duration_s = 0.1 * (k + 1);
    e.peak_force_n = 10.0 * (k + 1);
    ev.push_back(e);
  }
  EventStats t;
  t.cls = ContactClass::kTaskContact;
  t.duration_s = 2.0;
  t.steady_force_n = 15.0;
  ev.push_back(t);
  const auto agg = aggregateByClass(ev);
  ASSERT_EQ(agg.size(), 2u);
  EXPECT_EQ(agg[0].cls, ContactClass::kTaskContact);
  EXPECT_EQ(agg[0].events, 1u);
  EXPECT_EQ(agg[0].steady_force_n.count, 1u);
  EXPECT_EQ(agg[0].peak_force_n.count, 0u);
  EXPECT_EQ(agg[1].cls, ContactClass::kCollision);
  EXPECT_EQ(agg[1].events, 5u);
  EXPECT_NEAR(agg[1].peak_force_n.median, 30.0, 1e-12);
  EXPECT_NEAR(agg[1].peak_force_n.p10, 14.0, 1e-12);  // 10 + 0.4 * 10
  EXPECT_NEAR(agg[1].peak_force_n.p90, 46.0, 1e-12);
  EXPECT_NEAR(agg[1].duration_s.median, 0.3, 1e-12);
  EXPECT_EQ(agg[1].steady_force_n.count, 0u);
}

TEST(RecordingStats, RejectsMismatchedGroundTruth) {
  Recording r = blankRecording(50, "task_contact");
  r.events.resize(49);
  EXPECT_THROW(trueContactEvents(r), InvalidArgument);
  EXPECT_THROW(freeAirResiduals(r), InvalidArgument);
  EXPECT_THROW(eventStats(r, 0), InvalidArgument);
}

}  // namespace
}  // namespace cep::analysis
