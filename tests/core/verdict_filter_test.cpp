#include "cep/core/verdict_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "cep/core/error.hpp"

namespace cep {
namespace {

using P = std::array<double, kContactClassCount>;
const std::vector<int> kTbmClasses = {0, 1, 2, 3};
constexpr double kRate = 500.0;

ContactClass argmax(const P& p) {
  std::size_t best = 0;
  for (std::size_t c = 1; c < p.size(); ++c) best = p[c] > p[best] ? c : best;
  return static_cast<ContactClass>(best);
}

TEST(VerdictFilter, ZeroTimeConstantPassesTheWindowVerdictThrough) {
  VerdictFilter f({.time_constant_s = 0.0}, kRate, kTbmClasses);
  const P p{0.1, 0.2, 0.6, 0.1};
  EXPECT_EQ(f.update(ContactClass::kControlContact, p), ContactClass::kControlContact);
  EXPECT_EQ(f.update(ContactClass::kTaskContact, p), ContactClass::kTaskContact);  // whatever the window said
}

TEST(VerdictFilter, EvidenceIsTheLeakySumOfLogProbabilities) {
  // Independent recomputation on a flickering sequence: task-leaning windows with single
  // control-leaning ones in between. The filter keeps `task` where the window flickers.
  const double tau = 0.05, lambda = std::exp(-1.0 / (kRate * tau));
  VerdictFilter f({.time_constant_s = tau}, kRate, kTbmClasses);
  std::array<double, 4> e{};
  std::size_t flicker_windows = 0, kept_task = 0;
  for (int i = 0; i < 60; ++i) {
    const bool flicker = i % 5 == 3;
    const P p = flicker ? P{0.05, 0.35, 0.55, 0.05} : P{0.05, 0.7, 0.2, 0.05};
    for (std::size_t c = 0; c < 4; ++c) e[c] = lambda * e[c] + std::log(p[c]);
    const ContactClass v = f.update(argmax(p), p);
    for (std::size_t c = 0; c < 4; ++c) ASSERT_NEAR(f.evidence()[c], e[c], 1e-12) << "frame " << i;
    ASSERT_EQ(v, argmax(P{e[0], e[1], e[2], e[3]})) << "frame " << i;
    if (flicker) {
      ++flicker_windows;
      kept_task += v == ContactClass::kTaskContact ? 1 : 0;
    }
  }
  EXPECT_EQ(kept_task, flicker_windows);  // no flicker reaches the verdict
}

TEST(VerdictFilter, ASustainedChangeWinsWithinAFewTimeConstants) {
  // Half a second of task, then control: the verdict follows within ~tau·ln(odds) frames.
  const double tau = 0.1;
  VerdictFilter f({.time_constant_s = tau}, kRate, kTbmClasses);
  const P task{0.05, 0.8, 0.1, 0.05}, control{0.05, 0.1, 0.8, 0.05};
  for (int i = 0; i < 250; ++i) ASSERT_EQ(f.update(ContactClass::kTaskContact, task), ContactClass::kTaskContact);
  int switched_after = -1;
  for (int i = 0; i < 250 && switched_after < 0; ++i) {
    if (f.update(ContactClass::kControlContact, control) == ContactClass::kControlContact) switched_after = i + 1;
  }
  ASSERT_GT(switched_after, 0);
  // Steady state after the task part: E = ln p / (1 - λ) per class; the difference decays as λ^n
  // while the control part adds (ln 0.8 − ln 0.1)(1 − λ^n)/(1 − λ): they cross at λ^n = 1/2.
  const double lambda = std::exp(-1.0 / (kRate * tau));
  const int expected = static_cast<int>(std::ceil(std::log(0.5) / std::log(lambda)));
  EXPECT_NEAR(switched_after, expected, 1);
  EXPECT_LT(switched_after, static_cast<int>(kRate * tau));  // faster than one time constant
}

TEST(VerdictFilter, CollisionWindowIsAtOnceOnlyWhenImmediate) {
  const P task{0.05, 0.9, 0.03, 0.02}, coll{0.05, 0.2, 0.05, 0.7};
  VerdictFilter immediate({.time_constant_s = 1.0}, kRate, kTbmClasses);
  VerdictFilter weighed({.time_constant_s = 1.0, .collision_immediate = false}, kRate, kTbmClasses);
  for (int i = 0; i < 100; ++i) {
    immediate.update(ContactClass::kTaskContact, task);
    weighed.update(ContactClass::kTaskContact, task);
  }
  EXPECT_EQ(immediate.update(ContactClass::kCollision, coll), ContactClass::kCollision);
  EXPECT_EQ(weighed.update(ContactClass::kCollision, coll), ContactClass::kTaskContact);
}

TEST(VerdictFilter, ImpactWindowKeepsCollisionsAtOnceOnlyEarlyInTheEvent) {
  const P control{0.05, 0.05, 0.85, 0.05}, coll{0.05, 0.05, 0.2, 0.7};
  // 0.02 s at 500 Hz: the first 10 classified frames of an event.
  VerdictFilter f({.time_constant_s = 1.0, .impact_window_s = 0.02}, kRate, kTbmClasses);
  for (int i = 0; i < 9; ++i) f.update(ContactClass::kControlContact, control);
  EXPECT_EQ(f.update(ContactClass::kCollision, coll), ContactClass::kCollision);  // frame 10: still the impact
  f.endEvent();
  for (int i = 0; i < 10; ++i) f.update(ContactClass::kControlContact, control);
  // Frame 11 on: one collision window does not outweigh the event's control evidence...
  EXPECT_EQ(f.update(ContactClass::kCollision, coll), ContactClass::kControlContact);
  // ...a sustained run of them does.
  ContactClass v = ContactClass::kNone;
  int frames = 1;
  for (; frames < 2000 && v != ContactClass::kCollision; ++frames) v = f.update(ContactClass::kCollision, coll);
  EXPECT_EQ(v, ContactClass::kCollision);
  EXPECT_GT(frames, 2);
  // The default is the thesis' behaviour: a collision window stops at once, however late.
  VerdictFilter always({.time_constant_s = 1.0}, kRate, kTbmClasses);
  for (int i = 0; i < 1000; ++i) always.update(ContactClass::kControlContact, control);
  EXPECT_EQ(always.update(ContactClass::kCollision, coll), ContactClass::kCollision);
  // A window longer than any stream is no limit either (and does not overflow).
  VerdictFilter huge({.time_constant_s = 1.0, .impact_window_s = 1e300}, kRate, kTbmClasses);
  for (int i = 0; i < 1000; ++i) huge.update(ContactClass::kControlContact, control);
  EXPECT_EQ(huge.update(ContactClass::kCollision, coll), ContactClass::kCollision);
}

TEST(VerdictFilter, DecisionDelayHoldsBackTaskAndControlButNotCollision) {
  VerdictFilter f({.time_constant_s = 0.1, .decision_delay_s = 0.01}, kRate, kTbmClasses);  // 5 frames
  const P control{0.05, 0.1, 0.8, 0.05};
  for (int i = 0; i < 5; ++i) EXPECT_EQ(f.update(ContactClass::kControlContact, control), ContactClass::kNone) << i;
  EXPECT_EQ(f.update(ContactClass::kControlContact, control), ContactClass::kControlContact);
  f.endEvent();  // a new event starts the delay again
  EXPECT_EQ(f.update(ContactClass::kControlContact, control), ContactClass::kNone);
  EXPECT_EQ(f.update(ContactClass::kCollision, P{0.0, 0.0, 0.1, 0.9}), ContactClass::kCollision);
}

TEST(VerdictFilter, EndEventForgetsTheEvidence) {
  VerdictFilter f({.time_constant_s = 10.0}, kRate, kTbmClasses);
  for (int i = 0; i < 500; ++i) f.update(ContactClass::kTaskContact, P{0.05, 0.9, 0.03, 0.02});
  f.endEvent();
  for (double e : f.evidence()) EXPECT_EQ(e, 0.0);
  // The next event's first window decides alone.
  EXPECT_EQ(f.update(ContactClass::kControlContact, P{0.05, 0.3, 0.6, 0.05}), ContactClass::kControlContact);
}

TEST(VerdictFilter, OnlyTheModelsClassesCanWin) {
  // A DBM model knows {none, control, collision}: task (id 1) has probability 0 and never wins,
  // and its evidence stays 0 although 0 would beat every negative log-probability.
  const std::vector<int> dbm = {0, 2, 3};
  VerdictFilter f({.time_constant_s = 0.1}, kRate, dbm);
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(f.update(ContactClass::kControlContact, P{0.2, 0.0, 0.7, 0.1}), ContactClass::kControlContact);
  }
  EXPECT_EQ(f.evidence()[1], 0.0);
}

TEST(VerdictFilter, VoteModeTakesTheMostNamedClassOfTheEvent) {
  VerdictFilter f({.mode = VerdictFilterMode::kVote}, kRate, kTbmClasses);
  const P any{0.25, 0.25, 0.25, 0.25};  // probabilities do not matter to the vote
  EXPECT_EQ(f.update(ContactClass::kNone, any), ContactClass::kNone) << "no class named yet";
  EXPECT_EQ(f.update(ContactClass::kControlContact, any), ContactClass::kControlContact);
  EXPECT_EQ(f.update(ContactClass::kTaskContact, any), ContactClass::kTaskContact) << "1 : 1, the lower id";
  EXPECT_EQ(f.update(ContactClass::kNone, any), ContactClass::kTaskContact) << "none is not a vote";
  EXPECT_EQ(f.update(ContactClass::kControlContact, any), ContactClass::kControlContact) << "2 : 1";
  EXPECT_EQ(f.update(ContactClass::kTaskContact, any), ContactClass::kTaskContact) << "2 : 2";
  EXPECT_EQ(f.update(ContactClass::kControlContact, any), ContactClass::kControlContact) << "3 : 2";
  EXPECT_EQ(f.evidence()[1], 2.0);
  EXPECT_EQ(f.evidence()[2], 3.0);
  EXPECT_EQ(f.evidence()[0], 0.0);
  // A collision window stops at once and counts as a vote.
  EXPECT_EQ(f.update(ContactClass::kCollision, any), ContactClass::kCollision);
  EXPECT_EQ(f.evidence()[3], 1.0);
  EXPECT_EQ(f.update(ContactClass::kTaskContact, any), ContactClass::kTaskContact) << "task 3 : control 3, the lower id";
  f.endEvent();
  EXPECT_EQ(f.update(ContactClass::kNone, any), ContactClass::kNone);
  EXPECT_EQ(f.evidence(), (P{0, 0, 0, 0}));
  // With a decision delay, task and control are held back; the vote still counts them.
  VerdictFilter d({.mode = VerdictFilterMode::kVote, .decision_delay_s = 0.004}, kRate, kTbmClasses);  // 2 frames
  EXPECT_EQ(d.update(ContactClass::kControlContact, any), ContactClass::kNone);
  EXPECT_EQ(d.update(ContactClass::kControlContact, any), ContactClass::kNone);
  EXPECT_EQ(d.update(ContactClass::kTaskContact, any), ContactClass::kControlContact);
}

TEST(VerdictFilter, RejectsBadConfigsNamingTheField) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<std::pair<VerdictFilterConfig, std::string>> bad = {
      {{.time_constant_s = -0.1}, "time_constant_s"},
      {{.time_constant_s = nan}, "time_constant_s"},
      {{.time_constant_s = 0.1, .decision_delay_s = -1.0}, "decision_delay_s"},
      {{.time_constant_s = 0.0, .decision_delay_s = 0.1}, "decision_delay_s needs time_constant_s"},
      {{.time_constant_s = 0.1, .impact_window_s = 0.0}, "impact_window_s"},
      {{.time_constant_s = 0.1, .impact_window_s = nan}, "impact_window_s"},
      {{.time_constant_s = 0.0, .impact_window_s = 0.2}, "impact_window_s needs time_constant_s"},
      {{.time_constant_s = 0.1, .collision_immediate = false, .impact_window_s = 0.2},
       "impact_window_s needs collision_immediate"},
  };
  for (const auto& [config, field] : bad) {
    try {
      VerdictFilter f(config, kRate, kTbmClasses);
      ADD_FAILURE() << "accepted " << field;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(VerdictFilter({}, 0.0, kTbmClasses), InvalidArgument);
  EXPECT_THROW(VerdictFilter({}, kRate, std::vector<int>{}), InvalidArgument);
  EXPECT_THROW(VerdictFilter({}, kRate, std::vector<int>{0, 7}), InvalidArgument);
}

}  // namespace
}  // namespace cep
