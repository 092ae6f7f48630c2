#include "cep/analysis/evaluation.hpp"

#include <gtest/gtest.h>

#include "cep/core/error.hpp"

namespace cep::analysis {
namespace {

// 100 samples at 100 Hz: a control event at 10..30, a collision event at 60..80 whose
// first 10 samples are labelled (the impact), contact force ramps 0.5 N per sample.
Recording groundTruth() {
  Recording r;
  r.channels = ChannelSet::all();
  r.setMeta("kind", "mixed");
  r.frames.resize(100);
  r.labels.assign(100, ContactClass::kNone);
  r.events.assign(100, 0);
  r.contact_force.assign(100, 0.0);
  for (std::size_t i = 0; i < 100; ++i) r.frames[i].t = 0.01 * static_cast<double>(i);
  for (std::size_t i = 10; i < 30; ++i) {
    r.labels[i] = ContactClass::kControlContact;
    r.events[i] = 1;
    r.contact_force[i] = 0.5 * static_cast<double>(i - 10);
  }
  for (std::size_t i = 60; i < 80; ++i) {
    r.labels[i] = i < 70 ? std::optional(ContactClass::kCollision) : std::nullopt;
    r.events[i] = 2;
    r.contact_force[i] = 0.5 * static_cast<double>(i - 60);
  }
  return r;
}

TEST(Evaluation, PerfectVerdictsScoreEverything) {
  const Recording r = groundTruth();
  std::vector<ContactClass> v(100, ContactClass::kNone);
  std::vector<Reaction> re(100, Reaction::kContinue);
  for (std::size_t i = 10; i < 30; ++i) v[i] = ContactClass::kControlContact;
  for (std::size_t i = 60; i < 80; ++i) v[i] = ContactClass::kCollision;
  for (std::size_t i = 64; i < 100; ++i) re[i] = Reaction::kStop;
  const Evaluation ev = evaluate(r, v, re);
  EXPECT_EQ(ev.labelled_samples, 90u);  // 10 unlabelled collision samples
  EXPECT_DOUBLE_EQ(ev.instanceAccuracy(), 1.0);
  ASSERT_EQ(ev.events.size(), 2u);
  EXPECT_TRUE(ev.events[0].correct);
  EXPECT_TRUE(ev.events[1].correct);
  EXPECT_EQ(ev.events[1].truth, ContactClass::kCollision);
  // Onset = first sample with force > 1 N: sample 13 (1.5 N) for the control event.
  ASSERT_TRUE(ev.events[0].latency_s.has_value());
  EXPECT_NEAR(*ev.events[0].latency_s, 0.0, 1e-12);  // correct verdict already at onset
  ASSERT_TRUE(ev.events[1].latency_s.has_value());
  EXPECT_NEAR(*ev.events[1].latency_s, 0.64 - 0.63, 1e-12);  // stop at 64, onset at 63
  EXPECT_EQ(ev.false_stops, 0u);
  EXPECT_EQ(ev.missed_collisions, 0u);
  EXPECT_EQ(ev.confusion[2][2], 20u);
}

TEST(Evaluation, StrictEventAccuracy) {
  const Recording r = groundTruth();
  std::vector<ContactClass> v(100, ContactClass::kNone);
  std::vector<Reaction> re(100, Reaction::kContinue);
  // Control event: first verdict wrong (collision) then right -> wrong event.
  v[12] = ContactClass::kCollision;
  for (std::size_t i = 13; i < 30; ++i) v[i] = ContactClass::kControlContact;
  // Collision classified right but no stop -> wrong event, missed collision.
  for (std::size_t i = 60; i < 70; ++i) v[i] = ContactClass::kCollision;
  const Evaluation ev = evaluate(r, v, re);
  EXPECT_FALSE(ev.events[0].correct);
  EXPECT_FALSE(ev.events[1].correct);
  EXPECT_EQ(ev.missed_collisions, 1u);
  EXPECT_DOUBLE_EQ(ev.eventAccuracy(), 0.0);
  EXPECT_EQ(ev.eventAccuracy(ContactClass::kControlContact), 0.0);
  EXPECT_FALSE(ev.eventAccuracy(ContactClass::kTaskContact).has_value());
}

TEST(Evaluation, ControlEventNeedsNinetyPercentOfItsLabelledSamples) {
  const Recording r = groundTruth();
  std::vector<ContactClass> v(100, ContactClass::kNone);
  std::vector<Reaction> re(100, Reaction::kContinue);
  for (std::size_t i = 10; i < 28; ++i) v[i] = ContactClass::kControlContact;  // 18/20 = 90 %
  EXPECT_TRUE(evaluate(r, v, re).events[0].correct);
  v[27] = ContactClass::kNone;  // 17/20 = 85 %
  EXPECT_FALSE(evaluate(r, v, re).events[0].correct);
}

TEST(Evaluation, StopOutsideACollisionIsAFalseStop) {
  const Recording r = groundTruth();
  std::vector<ContactClass> v(100, ContactClass::kNone);
  std::vector<Reaction> re(100, Reaction::kContinue);
  re[40] = re[41] = Reaction::kStop;   // one false stop (one onset)
  re[50] = Reaction::kRetract;         // another
  EXPECT_EQ(evaluate(r, v, re).false_stops, 2u);
}

TEST(Evaluation, EventsWithoutLabelsAreScoredAgainstTheRecordingKind) {
  Recording r = groundTruth();
  r.labels.clear();
  r.setMeta("kind", "control_contact");
  std::vector<ContactClass> v(100, ContactClass::kNone);
  std::vector<Reaction> re(100, Reaction::kContinue);
  for (std::size_t i = 10; i < 30; ++i) v[i] = ContactClass::kControlContact;
  const Evaluation ev = evaluate(r, v, re);
  ASSERT_EQ(ev.events.size(), 2u);
  EXPECT_TRUE(ev.events[0].correct);
  EXPECT_DOUBLE_EQ(ev.events[0].labelled_accuracy, 1.0);
  EXPECT_FALSE(ev.events[1].correct);  // second event (also control by kind) was missed
  EXPECT_EQ(ev.labelled_samples, 0u);  // no instance labels at all
}

TEST(Evaluation, DecisionVerdictIsTheLatestVerdictUpToOnsetPlusTheDecisionTime) {
  const Recording r = groundTruth();  // control event: samples 10..29, onset (> 1 N) at sample 13, t = 0.13 s
  std::vector<ContactClass> v(100, ContactClass::kNone);
  std::vector<Reaction> re(100, Reaction::kContinue);
  v[12] = ContactClass::kCollision;
  for (std::size_t i = 13; i < 16; ++i) v[i] = ContactClass::kTaskContact;
  // 16, 17: none (a gap in detection keeps the verdict before it)
  v[18] = ContactClass::kControlContact;
  for (std::size_t i = 19; i < 30; ++i) v[i] = ContactClass::kTaskContact;
  EvaluationOptions o;
  o.decision_horizon_s = 0.045;  // up to t = 0.175 s: sample 17, the latest verdict is sample 15's
  Evaluation ev = evaluate(r, v, re, o);
  EXPECT_EQ(ev.events[0].first_verdict, ContactClass::kCollision);
  EXPECT_EQ(ev.events[0].decision_verdict, ContactClass::kTaskContact);
  o.decision_horizon_s = 0.055;  // up to t = 0.185 s: sample 18
  ev = evaluate(r, v, re, o);
  EXPECT_EQ(ev.events[0].decision_verdict, ContactClass::kControlContact);
  o.decision_horizon_s = 0.0;  // at onset: sample 13
  EXPECT_EQ(evaluate(r, v, re, o).events[0].decision_verdict, ContactClass::kTaskContact);
  // The default (0.3 s) reaches past the event's end: its last verdict.
  EXPECT_EQ(evaluate(r, v, re).events[0].decision_verdict, ContactClass::kTaskContact);
  // No verdict inside the collision event: no decision.
  EXPECT_FALSE(evaluate(r, v, re).events[1].decision_verdict.has_value());
  o.decision_horizon_s = -0.1;
  EXPECT_THROW(evaluate(r, v, re, o), InvalidArgument);
}

TEST(Evaluation, RejectsGroundTruthOfTheWrongLength) {
  std::vector<ContactClass> v(100, ContactClass::kNone);
  std::vector<Reaction> re(100, Reaction::kContinue);
  Recording r = groundTruth();
  r.events.resize(150, 1);
  EXPECT_THROW(evaluate(r, v, re), InvalidArgument);
  r = groundTruth();
  r.labels.resize(50);
  EXPECT_THROW(evaluate(r, v, re), InvalidArgument);
  r = groundTruth();
  r.contact_force.resize(99);
  EXPECT_THROW(evaluate(r, v, re), InvalidArgument);
}

TEST(Evaluation, RejectsMismatchedSizesAndMissingGroundTruth) {
  const Recording r = groundTruth();
  std::vector<ContactClass> v(99, ContactClass::kNone);
  std::vector<Reaction> re(100, Reaction::kContinue);
  EXPECT_THROW(evaluate(r, v, re), InvalidArgument);
  Recording bare = r;
  bare.labels.clear();
  bare.events.clear();
  v.resize(100);
  EXPECT_THROW(evaluate(bare, v, re), InvalidArgument);
}

// Event outcomes written by hand, so summarise() is checked against counts done on paper.
EventOutcome outcome(ContactClass truth, std::optional<ContactClass> first, std::optional<ContactClass> decision,
                     bool correct, std::optional<double> latency_s) {
  EventOutcome e;
  e.truth = truth;
  e.first_verdict = first;
  e.decision_verdict = decision;
  e.correct = correct;
  e.latency_s = latency_s;
  return e;
}

TEST(EvaluationSummary, CountsEachClassAndTheTwoWayQuestionsAsOnPaper) {
  using C = ContactClass;
  Evaluation ev;
  ev.events = {
      outcome(C::kTaskContact, C::kTaskContact, C::kTaskContact, true, 0.02),
      outcome(C::kTaskContact, C::kControlContact, C::kTaskContact, false, 0.10),
      outcome(C::kTaskContact, C::kTaskContact, C::kCollision, false, std::nullopt),
      outcome(C::kControlContact, C::kControlContact, C::kControlContact, true, 0.05),
      outcome(C::kControlContact, C::kTaskContact, C::kCollision, false, 0.30),
      outcome(C::kCollision, C::kCollision, C::kCollision, true, 0.004),
      outcome(C::kCollision, C::kControlContact, C::kControlContact, false, std::nullopt),
  };
  const EvaluationSummary s = summarise(ev, 0.25);
  EXPECT_EQ(s.decision_horizon_s, 0.25);
  ASSERT_EQ(s.classes.size(), 3u);  // no `none` events
  const ClassEvents* task = s.of(C::kTaskContact);
  ASSERT_NE(task, nullptr);
  EXPECT_EQ(task->strict, (Tally{1, 3}));
  EXPECT_EQ(task->first_verdict, (Tally{2, 3}));
  EXPECT_EQ(task->decision_verdict, (Tally{2, 3}));
  EXPECT_DOUBLE_EQ(*task->median_latency_s, (0.02 + 0.10) / 2.0);  // even count: mean of the middle two
  const ClassEvents* control = s.of(C::kControlContact);
  EXPECT_EQ(control->strict, (Tally{1, 2}));
  EXPECT_EQ(control->decision_verdict, (Tally{1, 2}));
  EXPECT_EQ(s.of(C::kCollision)->median_latency_s, 0.004);
  EXPECT_EQ(s.of(C::kNone), nullptr);
  EXPECT_EQ(s.task_and_control, (Tally{2, 5}));
  EXPECT_DOUBLE_EQ(*s.first_verdict_task_control_balanced, (2.0 / 3.0 + 1.0 / 2.0) / 2.0);
  EXPECT_DOUBLE_EQ(*s.decision_task_control_balanced, (2.0 / 3.0 + 1.0 / 2.0) / 2.0);
  // Task vs human: the control event called collision is a human contact, so right.
  ASSERT_TRUE(s.task_vs_human);
  EXPECT_EQ(s.task_vs_human->a_right, (Tally{2, 3}));
  EXPECT_EQ(s.task_vs_human->b_right, (Tally{2, 2}));
  EXPECT_DOUBLE_EQ(s.task_vs_human->balanced(), (2.0 / 3.0 + 1.0) / 2.0);
  // Control vs collision as the stop decision: the control event called collision is wrong,
  // the collision called control is missed.
  ASSERT_TRUE(s.control_vs_collision);
  EXPECT_EQ(s.control_vs_collision->a_right, (Tally{1, 2}));
  EXPECT_EQ(s.control_vs_collision->b_right, (Tally{1, 2}));
}

TEST(EvaluationSummary, TwoWayQuestionsNeedBothClasses) {
  Evaluation ev;
  ev.events = {outcome(ContactClass::kCollision, ContactClass::kCollision, ContactClass::kCollision, true, 0.0)};
  const EvaluationSummary s = summarise(ev);
  EXPECT_EQ(s.decision_horizon_s, kDefaultDecisionHorizonS);
  EXPECT_FALSE(s.task_vs_human);
  EXPECT_FALSE(s.control_vs_collision);
  EXPECT_FALSE(s.decision_task_control_balanced);
  EXPECT_EQ(s.task_and_control, (Tally{0, 0}));
  EXPECT_EQ(s.task_and_control.fraction(), 0.0);
  EXPECT_TRUE(summarise(Evaluation{}).classes.empty());
}

}  // namespace
}  // namespace cep::analysis
