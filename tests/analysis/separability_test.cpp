#include "cep/analysis/separability.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/analysis/recording_stats.hpp"
#include "support/test_data.hpp"

namespace cep::analysis {
namespace {

constexpr ContactClass kA = ContactClass::kTaskContact;
constexpr ContactClass kB = ContactClass::kControlContact;

EventSummary summary(ContactClass c, std::size_t recording, std::vector<double> values) {
  EventSummary e;
  e.cls = c;
  e.recording = recording;
  e.values = std::move(values);
  return e;
}

double plainMedian(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// Brute force: every cut at a value, a midpoint, or below everything; both directions.
double bruteForceBest(const std::vector<EventSummary>& ev, std::size_t feature) {
  std::vector<double> cuts = {-std::numeric_limits<double>::infinity()};
  std::vector<double> vals;
  for (const auto& e : ev) {
    if (!std::isnan(e.values[feature])) vals.push_back(e.values[feature]);
  }
  for (double a : vals) {
    cuts.push_back(a);
    for (double b : vals) cuts.push_back(0.5 * (a + b));
  }
  double best = 0.0;
  for (double c : cuts) {
    for (bool dir : {true, false}) {
      ThresholdRule r{feature, c, dir, 0.0};
      std::size_t na = 0, nb = 0, ca = 0, cb = 0;
      for (const auto& e : ev) {
        const double v = e.values[feature];
        const bool says_a = !std::isnan(v) && (dir ? v > c : v <= c);
        const bool says_b = !std::isnan(v) && !says_a;
        if (e.cls == kA) {
          ++na;
          ca += says_a;
        } else if (e.cls == kB) {
          ++nb;
          cb += says_b;
        }
      }
      best = std::max(best, 0.5 * (static_cast<double>(ca) / static_cast<double>(na) +
                                   static_cast<double>(cb) / static_cast<double>(nb)));
      (void)r;
    }
  }
  return best;
}

TEST(Separability, SummaryNamesAreFeaturesThenEventDescriptors) {
  const auto names = summaryNames(ChannelSet::all());
  ASSERT_EQ(names.size(), kFullFeatureCount + kEventDescriptorCount);
  EXPECT_EQ(names.front(), "mean_tau1");
  EXPECT_EQ(names[kFullFeatureCount], "event_peak_tau_norm");
  EXPECT_EQ(names.back(), "event_duration_s");
}

TEST(Separability, SummaryIsTheMedianOfFullStreamFeaturesInTheDecisionWindow) {
  test::SyntheticContact c1{1.0, 0.8, 10.0, 0.2, ContactClass::kControlContact};
  test::SyntheticContact c2{3.0, 0.1, 6.0, 0.03, ContactClass::kTaskContact};  // shorter than 300 ms
  const Recording r = test::syntheticRecording(4.0, 500.0, 11, {c1, c2});
  std::size_t skipped = 99;
  const auto sums = summariseEvents(r, 4, {}, &skipped);
  EXPECT_EQ(skipped, 0u);
  ASSERT_EQ(sums.size(), 2u);

  FeatureConfig cfg;
  std::size_t first = 0;
  const FeatureMatrix all = extractFeatures(r, cfg, &first);
  const auto events = trueContactEvents(r);
  const auto stats = eventStats(r, 4);
  for (std::size_t k = 0; k < 2; ++k) {
    const EventSummary& s = sums[k];
    EXPECT_EQ(s.recording, 4u);
    EXPECT_EQ(s.cls, k == 0 ? ContactClass::kControlContact : ContactClass::kTaskContact);
    const std::size_t onset = eventOnset(r, events[k]);
    const std::size_t hi = std::min(events[k].end, onset + 150);
    EXPECT_EQ(s.windows, hi - onset);
    if (k == 0) {
      EXPECT_EQ(s.windows, 150u);
    }
    ASSERT_EQ(s.values.size(), all.cols() + kEventDescriptorCount);
    for (std::size_t j = 0; j < all.cols(); ++j) {
      std::vector<double> col;
      for (std::size_t smp = onset; smp < hi; ++smp) col.push_back(all(smp - first, j));
      const double expect = plainMedian(col);
      EXPECT_NEAR(s.values[j], expect, 1e-12 * std::max(1.0, std::abs(expect))) << "event " << k << " feature " << j;
    }
    EXPECT_EQ(s.values[all.cols() + 0], stats[k].peak_tau_norm);
    EXPECT_EQ(s.values[all.cols() + 1], stats[k].peak_wrist_force);
    EXPECT_EQ(s.values[all.cols() + 2], *stats[k].rise_10_90_s);
    EXPECT_EQ(s.values[all.cols() + 3], stats[k].duration_s);
  }
}

// The planned-motion features are summarised as the window features are: the median over the
// decision window of extractMotionFeatures against the reference, between the window features
// and the event descriptors.
TEST(Separability, MotionFeaturesAreTheMedianOfTheirBatchRowsInTheDecisionWindow) {
  test::SyntheticContact c1{1.0, 0.8, 10.0, 0.2, ContactClass::kControlContact};
  const Recording r = test::syntheticRecording(3.0, 500.0, 11, {c1});
  const Recording ref = test::syntheticRecording(3.0, 500.0, 12);
  SeparabilityOptions o;
  o.motion_features = true;
  const auto plain = summariseEvents(r, 0);
  const auto sums = summariseEvents(r, 0, o, nullptr, &ref);
  ASSERT_EQ(sums.size(), 1u);
  ASSERT_EQ(sums[0].values.size(), kFullFeatureCount + kMotionFeatureCount + kEventDescriptorCount);
  const auto names = summaryNames(ChannelSet::all(), true);
  ASSERT_EQ(names.size(), sums[0].values.size());
  EXPECT_EQ(names[kFullFeatureCount], "plan_speed");
  EXPECT_EQ(names[kFullFeatureCount + kMotionFeatureCount], "event_peak_tau_norm");
  for (std::size_t j = 0; j < kFullFeatureCount; ++j) EXPECT_EQ(sums[0].values[j], plain[0].values[j]) << j;
  for (std::size_t k = 0; k < kEventDescriptorCount; ++k)
    EXPECT_EQ(sums[0].values[kFullFeatureCount + kMotionFeatureCount + k], plain[0].values[kFullFeatureCount + k]);
  FeatureConfig cfg;
  const FeatureMatrix m = extractMotionFeatures(r, ref, cfg, ChannelSet::all());
  const std::size_t onset = eventOnset(r, trueContactEvents(r)[0]);
  for (std::size_t k = 0; k < kMotionFeatureCount; ++k) {
    std::vector<double> col;
    for (std::size_t smp = onset; smp < onset + 150; ++smp) col.push_back(m(smp - (cfg.window - 1), k));
    const double expect = plainMedian(col);
    EXPECT_NEAR(sums[0].values[kFullFeatureCount + k], expect, 1e-12 * std::max(1.0, std::abs(expect))) << k;
  }
  EXPECT_THROW(summariseEvents(r, 0, o), InvalidArgument);  // no reference
  const Recording no_events = test::syntheticRecording(3.0, 500.0, 13);
  EXPECT_TRUE(summariseEvents(no_events, 0, o).empty());  // nothing to summarise, no reference needed
}

TEST(Separability, EventsWithoutAWindowOrClassAreSkipped) {
  // An event inside the first N - 1 samples has no full window; one without class is unscorable.
  test::SyntheticContact early{0.02, 0.1, 5.0, 0.02, ContactClass::kTaskContact};
  test::SyntheticContact late{1.0, 0.5, 5.0, 0.1, ContactClass::kCollision};
  Recording r = test::syntheticRecording(2.0, 500.0, 3, {early, late});
  std::size_t skipped = 0;
  auto sums = summariseEvents(r, 0, {}, &skipped);
  EXPECT_EQ(skipped, 1u);
  ASSERT_EQ(sums.size(), 1u);
  EXPECT_EQ(sums[0].cls, ContactClass::kCollision);

  for (auto& l : r.labels) l = std::nullopt;  // no labels and no kind: no class
  sums = summariseEvents(r, 0, {}, &skipped);
  EXPECT_TRUE(sums.empty());
  EXPECT_EQ(skipped, 2u);

  SeparabilityOptions bad;
  bad.decision_window_s = 0.0;
  EXPECT_THROW(summariseEvents(r, 0, bad), InvalidArgument);
}

TEST(Separability, MergeGapJoinsAnInterruptedEvent) {
  test::SyntheticContact c{1.0, 0.8, 10.0, 0.1, ContactClass::kTaskContact};
  Recording r = test::syntheticRecording(2.5, 500.0, 5, {c});
  r.events[700] = r.events[701] = 0;  // two samples of chatter in the middle of the contact
  EXPECT_EQ(summariseEvents(r, 0).size(), 2u);
  SeparabilityOptions o;
  o.merge_gap = 5;
  const auto merged = summariseEvents(r, 0, o);
  ASSERT_EQ(merged.size(), 1u);
  EXPECT_NEAR(merged[0].values.back(),
              static_cast<double>(trueContactEvents(r, 5)[0].end - trueContactEvents(r, 5)[0].begin) / 500.0, 1e-12);
  EXPECT_GT(merged[0].values.back(), 0.79);
}

TEST(Separability, PerfectlySeparatingFeatureScoresOneWithCutInTheGap) {
  std::vector<EventSummary> ev = {
      summary(kA, 0, {5.0, 1.0}), summary(kA, 0, {6.0, 0.0}), summary(kA, 1, {7.0, 1.0}),
      summary(kB, 1, {1.0, 0.0}), summary(kB, 2, {2.0, 1.0}),
  };
  const auto rules = bestSingleThresholdRules(ev, kA, kB, 10);
  ASSERT_EQ(rules.size(), 2u);
  EXPECT_EQ(rules[0].feature, 0u);
  EXPECT_DOUBLE_EQ(rules[0].balanced_accuracy, 1.0);
  EXPECT_TRUE(rules[0].greater_is_a);
  EXPECT_GT(rules[0].cut, 2.0);
  EXPECT_LT(rules[0].cut, 5.0);
  EXPECT_DOUBLE_EQ(rules[0].cut, 3.5);
  EXPECT_EQ(rules[1].feature, 1u);
  // The reversed classes flip the direction, not the score.
  const auto flipped = bestSingleThresholdRules(ev, kB, kA, 1);
  EXPECT_FALSE(flipped[0].greater_is_a);
  EXPECT_DOUBLE_EQ(flipped[0].balanced_accuracy, 1.0);
  // Restricting the candidates excludes the separating feature.
  const std::vector<std::size_t> only1 = {1};
  const auto r1 = bestSingleThresholdRules(ev, kA, kB, 10, only1);
  ASSERT_EQ(r1.size(), 1u);
  EXPECT_EQ(r1[0].feature, 1u);
  EXPECT_LT(r1[0].balanced_accuracy, 1.0);
}

TEST(Separability, SearchMatchesBruteForceOnRandomSets) {
  std::mt19937 rng(42);
  for (int trial = 0; trial < 300; ++trial) {
    const std::size_t n = 4 + rng() % 12;
    const std::size_t width = 1 + rng() % 4;
    std::vector<EventSummary> ev;
    for (std::size_t i = 0; i < n; ++i) {
      const ContactClass c = i == 0   ? kA
                             : i == 1 ? kB
                                      : (rng() % 3 == 0 ? ContactClass::kCollision : (rng() % 2 ? kA : kB));
      std::vector<double> v(width);
      for (auto& x : v) {
        x = static_cast<double>(rng() % 5) + (trial % 2 ? 0.0 : 0.25 * static_cast<double>(rng() % 4));
        if (rng() % 17 == 0 && i > 1) x = std::nan("");
      }
      ev.push_back(summary(c, i % 3, v));
    }
    const auto rules = bestSingleThresholdRules(ev, kA, kB, width);
    double overall = 0.0;
    for (std::size_t f = 0; f < width; ++f) overall = std::max(overall, bruteForceBest(ev, f));
    ASSERT_FALSE(rules.empty()) << trial;  // every column here has a finite value
    EXPECT_NEAR(rules[0].balanced_accuracy, overall, 1e-12) << "trial " << trial;
    for (std::size_t k = 0; k < rules.size(); ++k) {
      EXPECT_NEAR(rules[k].balanced_accuracy, bruteForceBest(ev, rules[k].feature), 1e-12) << trial;
      EXPECT_NEAR(balancedAccuracy(rules[k], ev, kA, kB), rules[k].balanced_accuracy, 1e-12) << trial;
      if (k > 0) {
        EXPECT_GE(rules[k - 1].balanced_accuracy, rules[k].balanced_accuracy);
      }
    }
  }
}

TEST(Separability, NanValueIsNeverCorrect) {
  std::vector<EventSummary> ev = {summary(kA, 0, {std::nan("")}), summary(kA, 0, {1.0}), summary(kB, 1, {0.0})};
  const auto rules = bestSingleThresholdRules(ev, kA, kB, 1);
  ASSERT_EQ(rules.size(), 1u);
  EXPECT_DOUBLE_EQ(rules[0].balanced_accuracy, 0.75);
  EXPECT_FALSE(rules[0].predictsA(std::nan("")));
  EXPECT_FALSE(rules[0].predictsB(std::nan("")));
}

TEST(Separability, DegenerateFeaturesGiveChanceOrNoRule) {
  const double nan = std::nan("");
  // Feature 0 constant, feature 1 all NaN, feature 2 NaN for both B events but one.
  std::vector<EventSummary> ev = {summary(kA, 0, {1.0, nan, 3.0}), summary(kA, 1, {1.0, nan, 4.0}),
                                  summary(kB, 2, {1.0, nan, nan}), summary(kB, 2, {1.0, nan, 5.0}),
                                  summary(kB, 2, {1.0, nan, nan})};
  const auto rules = bestSingleThresholdRules(ev, kA, kB, 10);
  ASSERT_EQ(rules.size(), 2u);  // none for the all-NaN feature
  // Feature 2: "A iff v <= 4.5" gets both A and the one finite B: (1 + 1/3) / 2; the NaN B are wrong.
  EXPECT_EQ(rules[0].feature, 2u);
  EXPECT_DOUBLE_EQ(rules[0].balanced_accuracy, 2.0 / 3.0);
  EXPECT_FALSE(rules[0].greater_is_a);
  EXPECT_NEAR(bruteForceBest(ev, 2), 2.0 / 3.0, 1e-12);
  // Feature 0: constant, every finite value on one side: chance.
  EXPECT_EQ(rules[1].feature, 0u);
  EXPECT_DOUBLE_EQ(rules[1].balanced_accuracy, 0.5);
  EXPECT_EQ(rules[1].cut, -std::numeric_limits<double>::infinity());
}

TEST(Separability, TopLimitsTheNumberOfRules) {
  std::vector<EventSummary> ev = {summary(kA, 0, {1, 2, 3, 4}), summary(kB, 1, {0, 1, 2, 3})};
  EXPECT_EQ(bestSingleThresholdRules(ev, kA, kB, 2).size(), 2u);
  EXPECT_EQ(bestSingleThresholdRules(ev, kA, kB, 10).size(), 4u);
  EXPECT_TRUE(bestSingleThresholdRules(ev, kA, kB, 0).empty());
}

TEST(Separability, LeaveOneRecordingOutScoresRulesFoundWithoutTheHeldOutRecording) {
  // Worked by hand: fold 0 learns A iff v > 0.7 (0.75 on its training part) and gets rec 0 right;
  // fold 1 learns A iff v > 0.1 and misses both B events of rec 1; fold 2 learns A iff v > 0.65
  // and misses the A event 0.15 of rec 2. Held out: A 3/4, B 2/4.
  std::vector<EventSummary> ev = {
      summary(kA, 0, {1.0}),
      summary(kA, 0, {1.2}),
      summary(kB, 0, {0.0}),
      summary(kA, 1, {1.1}),
      summary(kB, 1, {0.3}),
      summary(kB, 1, {0.2}),
      summary(kA, 2, {0.15}),
      summary(kB, 2, {0.05}),
      summary(ContactClass::kCollision, 3, {100.0}),  // neither class: ignored, no fold
  };
  const auto in_sample = bestSingleThresholdRules(ev, kA, kB, 1);
  EXPECT_DOUBLE_EQ(in_sample[0].balanced_accuracy, 0.875);
  const HeldOutAccuracy h = leaveOneRecordingOut(ev, kA, kB);
  EXPECT_EQ(h.folds, 3u);
  EXPECT_EQ(h.folds_without_rule, 0u);
  EXPECT_EQ(h.events_a, 4u);
  EXPECT_EQ(h.events_b, 4u);
  EXPECT_EQ(h.correct_a, 3u);
  EXPECT_EQ(h.correct_b, 2u);
  EXPECT_DOUBLE_EQ(h.balanced_accuracy, 0.625);
}

TEST(Separability, LeaveOneRecordingOutCountsUntrainableFoldsAsWrong) {
  // B exists only in recording 0: holding it out leaves no B to learn from.
  std::vector<EventSummary> ev = {summary(kA, 0, {1.0}), summary(kB, 0, {0.0}), summary(kA, 1, {2.0})};
  const HeldOutAccuracy h = leaveOneRecordingOut(ev, kA, kB);
  EXPECT_EQ(h.folds, 2u);
  EXPECT_EQ(h.folds_without_rule, 1u);
  EXPECT_EQ(h.correct_a, 1u);  // recording 1's A, with the rule learnt on recording 0
  EXPECT_EQ(h.correct_b, 0u);
  EXPECT_DOUBLE_EQ(h.balanced_accuracy, 0.25);
}

TEST(Separability, HeldOutRecordingsScoreTheRuleOfTheOtherRecordings) {
  // Train part (recordings 0, 1): the best rule is A iff v > 0.5 (perfect there: A 1.0, 0.9,
  // B 0.1, 0.2). Test part (2, 3): A 0.8 right, A 0.3 wrong, B 0.4 right, B 0.6 wrong.
  std::vector<EventSummary> ev = {
      summary(kA, 0, {1.0}), summary(kB, 0, {0.1}), summary(kA, 1, {0.9}), summary(kB, 1, {0.2}),
      summary(kA, 2, {0.8}), summary(kB, 2, {0.4}), summary(kA, 3, {0.3}), summary(kB, 3, {0.6}),
  };
  const std::vector<std::size_t> test = {2, 3};
  const HeldOutAccuracy h = heldOutRecordings(ev, test, kA, kB);
  EXPECT_EQ(h.folds, 1u);
  EXPECT_EQ(h.folds_without_rule, 0u);
  EXPECT_EQ(h.events_a, 2u);
  EXPECT_EQ(h.events_b, 2u);
  EXPECT_EQ(h.correct_a, 1u);
  EXPECT_EQ(h.correct_b, 1u);
  EXPECT_DOUBLE_EQ(h.balanced_accuracy, 0.5);
  // The split the other way round: the rule found on recordings 2, 3 alone, applied to 0, 1.
  const std::vector<std::size_t> other = {0, 1};
  const HeldOutAccuracy g = heldOutRecordings(ev, other, kA, kB);
  const auto rule = bestSingleThresholdRules(std::vector<EventSummary>(ev.begin() + 4, ev.end()), kA, kB, 1);
  std::size_t ok_a = 0, ok_b = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    const double v = ev[i].values[0];
    if (ev[i].cls == kA) ok_a += rule[0].predictsA(v) ? 1 : 0;
    else ok_b += rule[0].predictsB(v) ? 1 : 0;
  }
  EXPECT_EQ(g.correct_a, ok_a);
  EXPECT_EQ(g.correct_b, ok_b);
  // Test recordings without an event of B: rejected, naming the class.
  const std::vector<std::size_t> only_a = {9};
  EXPECT_THROW(heldOutRecordings(ev, only_a, kA, kB), InvalidArgument);
}

TEST(Separability, RejectsUnusableInputs) {
  std::vector<EventSummary> ev = {summary(kA, 0, {1.0}), summary(kB, 1, {0.0})};
  EXPECT_THROW(bestSingleThresholdRules(ev, kA, kA, 1), InvalidArgument);
  EXPECT_THROW(bestSingleThresholdRules(ev, kA, ContactClass::kCollision, 1), InvalidArgument);
  const std::vector<std::size_t> out_of_range = {3};
  EXPECT_THROW(bestSingleThresholdRules(ev, kA, kB, 1, out_of_range), InvalidArgument);
  ev.push_back(summary(kA, 2, {1.0, 2.0}));
  EXPECT_THROW(bestSingleThresholdRules(ev, kA, kB, 1), InvalidArgument);
  EXPECT_THROW(leaveOneRecordingOut(ev, kA, kB), InvalidArgument);
  EXPECT_THROW(balancedAccuracy(ThresholdRule{5, 0.0, true, 0.0}, std::vector<EventSummary>{ev[0], ev[1]}, kA, kB),
               InvalidArgument);
}

}  // namespace
}  // namespace cep::analysis
