#include "cep/core/contact_event_pipeline.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "cep/core/contact_event.hpp"
#include "cep/core/error.hpp"
#include "cep/analysis/evaluation.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/svm_model.hpp"
#include "cep/core/threshold_detector.hpp"
#include "cep/core/training_set.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_model.hpp"

namespace cep {
namespace {

const ChannelSet kFullRobot = ChannelSet::all();

const test::SyntheticTask& task() {
  static const test::SyntheticTask t = test::syntheticTask(7);
  return t;
}

std::shared_ptr<const PipelineModel> tbmModel() {
  static const auto m = std::make_shared<const PipelineModel>(test::trainedTestArtifact(DetectionMethod::kTbm));
  return m;
}

std::shared_ptr<const PipelineModel> dbmModel() {
  static const auto m = std::make_shared<const PipelineModel>(test::trainedTestArtifact(DetectionMethod::kDbm));
  return m;
}

struct Replay {
  std::vector<PipelineStep> steps;
  std::vector<ContactClass> verdicts;
  std::vector<Reaction> reactions;
};

Replay replay(ContactEventPipeline& p, const Recording& r) {
  Replay out;
  for (const Frame& f : r.frames) {
    out.steps.push_back(p.process(f));
    out.verdicts.push_back(out.steps.back().verdict);
    out.reactions.push_back(out.steps.back().command.reaction);
  }
  return out;
}

// Independent model of the online hold: frame i is detected when one of frames
// i − (merge_gap − 1) .. i is flagged.
std::vector<bool> heldFlags(const std::vector<bool>& flags, std::size_t merge_gap) {
  const std::size_t hold = merge_gap > 1 ? merge_gap - 1 : 0;
  std::vector<bool> out(flags.size(), false);
  for (std::size_t i = 0; i < flags.size(); ++i) {
    for (std::size_t j = i >= hold ? i - hold : 0; j <= i; ++j) out[i] = out[i] || flags[j];
  }
  return out;
}

TEST(ContactEventPipeline, FreeAirGivesNoneAndNoStop) {
  ContactEventPipeline p(tbmModel(), kFullRobot);
  const Replay r = replay(p, task().free_air);
  for (const auto& s : r.steps) {
    EXPECT_FALSE(s.detected) << "t = " << s.t;
    EXPECT_EQ(s.verdict, ContactClass::kNone);
    EXPECT_EQ(s.command.reaction, Reaction::kContinue);
  }
}

TEST(ContactEventPipeline, CollisionIsDetectedAndStopsTheRobot) {
  ContactEventPipeline p(tbmModel(), kFullRobot);
  const Replay r = replay(p, task().collision);
  const analysis::Evaluation ev = analysis::evaluate(task().collision, r.verdicts, r.reactions);
  ASSERT_FALSE(ev.events.empty());
  EXPECT_TRUE(ev.events.front().stop_issued);
  EXPECT_EQ(ev.events.front().first_verdict, ContactClass::kCollision);
  EXPECT_EQ(ev.false_stops, 0u);
  EXPECT_EQ(p.policyState(), PolicyState::kStopped);  // held until a tap or an explicit resume
}

TEST(ContactEventPipeline, VerdictsEqualTheOfflineComputationWithLibsvm) {
  // Independent path: batch features, the normaliser, and libsvm's own svm_predict_probability.
  const ModelArtifact& a = tbmModel()->artifact();
  const Recording& rec = task().control;
  const FeatureMatrix x = extractFeatures(rec, a.features);
  const SvmModel libsvm = SvmModel::fromData(a.svm);
  ContactEventPipeline p(tbmModel(), kFullRobot);
  p.setVerdictFilter({.time_constant_s = 0.0});  // the verdict is the window's own, too
  std::size_t classified = 0;
  std::vector<double> prob(a.svm.label.size());
  const std::vector<bool> held = heldFlags(a.tbm->flags(rec), a.merge_gap);
  for (std::size_t i = 0; i < rec.frames.size(); ++i) {
    const PipelineStep& s = p.process(rec.frames[i]);
    EXPECT_EQ(s.detected, held[i]);
    if (!s.classified) continue;
    ++classified;
    std::vector<double> row(x.row(i - (a.features.window - 1)).begin(), x.row(i - (a.features.window - 1)).end());
    a.normalizer.apply(std::span<double>(row));
    const int label = libsvm.predictProbability(row, prob);
    EXPECT_EQ(toId(s.frame_verdict), label);
    EXPECT_EQ(s.verdict, s.frame_verdict);
    for (std::size_t k = 0; k < prob.size(); ++k) {
      EXPECT_NEAR(s.probability[static_cast<std::size_t>(a.svm.label[k])], prob[k], 1e-9);
    }
  }
  EXPECT_GT(classified, 100u);
}

// Independent model of the event filter: the leaky sum of log-probabilities over the classified
// frames of each detected run, recomputed from the steps' own probabilities.
std::vector<ContactClass> filteredVerdicts(const std::vector<PipelineStep>& steps, const std::vector<int>& labels,
                                           double decay, std::size_t delay_frames, bool collision_immediate) {
  std::vector<ContactClass> out;
  std::vector<double> e(kContactClassCount, 0.0);
  std::size_t n = 0;
  for (const PipelineStep& s : steps) {
    if (!s.classified) {
      std::fill(e.begin(), e.end(), 0.0);
      n = 0;
      out.push_back(s.verdict);  // not the filter's business (none, or HYBRID's task)
      continue;
    }
    ++n;
    for (int l : labels) {
      const auto c = static_cast<std::size_t>(l);
      e[c] = decay * e[c] + std::log(std::max(s.probability[c], 1e-9));
    }
    if (collision_immediate && s.frame_verdict == ContactClass::kCollision) {
      out.push_back(ContactClass::kCollision);
      continue;
    }
    std::size_t best = static_cast<std::size_t>(labels.front());
    for (int l : labels) {
      const auto c = static_cast<std::size_t>(l);
      if (e[c] > e[best] || (e[c] == e[best] && c < best)) best = c;
    }
    auto v = static_cast<ContactClass>(best);
    if (n <= delay_frames && v != ContactClass::kCollision) v = ContactClass::kNone;
    out.push_back(v);
  }
  return out;
}

// Wiring: the pipeline feeds its filter every classified frame and ends the event when the
// classifier stops (the filter's numerics on crafted sequences: verdict_filter_test.cpp).
TEST(ContactEventPipeline, EventFilterIsTheLeakySumOfLogProbabilities) {
  const ModelArtifact& a = tbmModel()->artifact();
  for (const Recording* rec : {&task().control, &task().task, &task().collision}) {
    for (const VerdictFilterConfig f : {VerdictFilterConfig{.time_constant_s = 0.1},
                                        VerdictFilterConfig{.time_constant_s = 0.5, .collision_immediate = false},
                                        VerdictFilterConfig{.time_constant_s = 0.05, .decision_delay_s = 0.04}}) {
      ContactEventPipeline p(tbmModel(), kFullRobot);
      p.setVerdictFilter(f);
      const Replay r = replay(p, *rec);
      const double decay = std::exp(-1.0 / (a.features.sample_rate_hz * f.time_constant_s));
      const auto delay = static_cast<std::size_t>(std::llround(f.decision_delay_s * a.features.sample_rate_hz));
      const auto expected = filteredVerdicts(r.steps, a.svm.label, decay, delay, f.collision_immediate);
      std::size_t classified = 0, differs = 0;
      for (std::size_t i = 0; i < r.steps.size(); ++i) {
        ASSERT_EQ(r.verdicts[i], expected[i]) << "frame " << i << ", tau " << f.time_constant_s;
        classified += r.steps[i].classified ? 1 : 0;
        differs += r.steps[i].verdict != r.steps[i].frame_verdict ? 1 : 0;
      }
      EXPECT_GT(classified, 50u);
      if (f.decision_delay_s > 0.0 && rec != &task().collision) {
        EXPECT_GT(differs, 0u);  // the delay at least holds back verdicts
      }
    }
  }
}

TEST(ContactEventPipeline, EventFilterNeverDelaysACollisionWindow) {
  ContactEventPipeline p(tbmModel(), kFullRobot);
  p.setVerdictFilter({.time_constant_s = 2.0, .decision_delay_s = 0.5});
  const Replay r = replay(p, task().collision);
  std::size_t collisions = 0;
  for (const auto& s : r.steps) {
    if (s.frame_verdict != ContactClass::kCollision) continue;
    ++collisions;
    EXPECT_EQ(s.verdict, ContactClass::kCollision) << "t = " << s.t;
  }
  EXPECT_GT(collisions, 0u);
  const analysis::Evaluation ev = analysis::evaluate(task().collision, r.verdicts, r.reactions);
  ASSERT_FALSE(ev.events.empty());
  EXPECT_TRUE(ev.events.front().stop_issued);
}

TEST(ContactEventPipeline, DefaultEventFilterAndBadConfigs) {
  ContactEventPipeline p(tbmModel(), kFullRobot);
  EXPECT_EQ(p.verdictFilter(), VerdictFilterConfig{});
  EXPECT_DOUBLE_EQ(VerdictFilterConfig{}.time_constant_s, 0.1);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const VerdictFilterConfig bad : {VerdictFilterConfig{.time_constant_s = -0.1}, VerdictFilterConfig{.time_constant_s = nan},
                                        VerdictFilterConfig{.time_constant_s = 0.1, .decision_delay_s = -1.0},
                                        VerdictFilterConfig{.time_constant_s = 0.0, .decision_delay_s = 0.1}}) {
    try {
      p.setVerdictFilter(bad);
      ADD_FAILURE() << "accepted a bad filter";
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find("verdict filter:"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(p.verdictFilter(), VerdictFilterConfig{});  // a rejected config changes nothing
}

TEST(ContactEventPipeline, ProcessAllocatesNothingPerFrame) {
  ContactEventPipeline p(tbmModel(), kFullRobot);
  const auto& frames = task().collision.frames;
  for (std::size_t i = 0; i < 100; ++i) p.process(frames[i]);
  std::size_t classified = 0;
  test::AllocationScope scope;
  for (std::size_t i = 100; i < frames.size(); ++i) classified += p.process(frames[i]).classified ? 1 : 0;
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_GT(classified, 50u);  // the SVM path ran inside the scope
}

TEST(ContactEventPipeline, RejectsBadFrameAndKeepsItsState) {
  ContactEventPipeline p(tbmModel(), kFullRobot);
  const auto& frames = task().free_air.frames;
  for (std::size_t i = 0; i < 10; ++i) p.process(frames[i]);
  Frame bad = frames[10];
  bad.tau_ext[2] = std::numeric_limits<double>::quiet_NaN();
  try {
    p.process(bad);
    FAIL() << "NaN accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("tau3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(p.process(frames[9]), InvalidArgument);  // time going backwards
  EXPECT_NO_THROW(p.process(frames[10]));
  EXPECT_DOUBLE_EQ(p.last().t, frames[10].t);
}

TEST(ContactEventPipeline, StreamLackingAModelChannelIsRejected) {
  ChannelSet no_wrist = ChannelSet::all();
  no_wrist.wrench.reset();
  try {
    ContactEventPipeline p(tbmModel(), no_wrist);
    FAIL() << "a stream without the wrist sensor was accepted by a model that needs it";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("fx,fy,fz,mx,my,mz"), std::string::npos) << e.what();
  }
}

TEST(ContactEventPipeline, NonFiniteValueInAChannelTheModelDoesNotUseIsIgnored) {
  // A 6-joint model must not trip over whatever the 7th joint's slots hold.
  ChannelSet six = ChannelSet::all();
  six.tau[6] = false;
  six.joint[6] = false;
  auto model = std::make_shared<const PipelineModel>(test::trainedTestArtifact(DetectionMethod::kTbm, 7, six));
  EXPECT_EQ(model->artifact().feature_names.size(), 184u - 12u - 1u - 1u);  // no tau7 block, snd_tau7, work_j7
  ContactEventPipeline p(model, kFullRobot);
  for (const Frame& frame : task().collision.frames) {
    Frame f = frame;
    f.tau_ext[6] = std::numeric_limits<double>::quiet_NaN();
    f.q[6] = std::numeric_limits<double>::infinity();
    const auto& s = p.process(f);
    for (double d : s.command.retract_direction) EXPECT_TRUE(std::isfinite(d));
  }
  Frame bad = task().free_air.frames[0];
  bad.t = 1e6;
  bad.tau_ext[5] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(p.process(bad), InvalidArgument);  // a used channel is still checked
}

TEST(ContactEventPipeline, HugeTimeStampsAreHandledWithoutOverflow) {
  auto ref = std::make_shared<const Recording>(task().free_air);
  ContactEventPipeline p(dbmModel(), kFullRobot, {}, ref);
  Frame f = ref->frames[0];
  f.t = 0.0;
  p.process(f);
  f.t = 1e300;  // far past the reference's end: its last frame is held
  const auto& s = p.process(f);
  EXPECT_TRUE(std::isfinite(s.distance));
}

TEST(ContactEventPipeline, DbmNeedsAMatchingReference) {
  EXPECT_THROW((ContactEventPipeline{dbmModel(), kFullRobot}), InvalidArgument);
  auto empty = std::make_shared<const Recording>();
  EXPECT_THROW((ContactEventPipeline{dbmModel(), kFullRobot, {}, empty}), InvalidArgument);
  Recording other_rate = task().free_air;
  other_rate.setMeta("sample_rate_hz", "1000");
  EXPECT_THROW((ContactEventPipeline{dbmModel(), kFullRobot, {}, std::make_shared<const Recording>(other_rate)}), InvalidArgument);
  EXPECT_THROW((ContactEventPipeline{nullptr, kFullRobot}), InvalidArgument);
}

TEST(ContactEventPipeline, DbmReplayOfTheReferenceHasZeroDistance) {
  auto ref = std::make_shared<const Recording>(task().free_air);
  ContactEventPipeline p(dbmModel(), kFullRobot, {}, ref);
  for (const Frame& f : ref->frames) {
    const auto& s = p.process(f);
    EXPECT_EQ(s.distance, 0.0);
    EXPECT_FALSE(s.detected);
  }
}

TEST(ContactEventPipeline, DbmFlagsContactsAgainstTheReference) {
  auto ref = std::make_shared<const Recording>(task().free_air);
  ContactEventPipeline p(dbmModel(), kFullRobot, {}, ref);
  const Replay r = replay(p, task().control);
  std::size_t flagged_in_contact = 0, flagged_outside = 0;
  for (std::size_t i = 0; i < r.steps.size(); ++i) {
    if (!r.steps[i].detected) continue;
    (task().control.events[i] != 0 ? flagged_in_contact : flagged_outside) += 1;
  }
  EXPECT_GT(flagged_in_contact, 100u);
  EXPECT_LT(flagged_outside, flagged_in_contact / 10);
}

TEST(ContactEventPipeline, DeviationInputClassifiesTheExecutionMinusTheReference) {
  for (const ClassifierInput input : {ClassifierInput::kDeviation, ClassifierInput::kTauDeviation}) {
    SCOPED_TRACE(std::string(toString(input)));
    ModelArtifact dev = test::trainedTestArtifact(DetectionMethod::kDbm);
    dev.classifier_input = input;
    ModelArtifact sensors = dev;
    sensors.classifier_input = ClassifierInput::kSensors;
    const auto ref = std::make_shared<const Recording>(task().free_air);
    ContactEventPipeline p_dev(std::make_shared<const PipelineModel>(dev), kFullRobot, {}, ref);
    const Replay a = replay(p_dev, task().control);
    // Independently: the sensors model fed the deviation frames, against a reference whose
    // deviated channels are zero (the distance is then the same, term by term).
    const DeviationOf of = deviationOf(input);
    const auto zero_ref = std::make_shared<const Recording>(deviationRecording(task().free_air, task().free_air, of));
    ContactEventPipeline p_pre(std::make_shared<const PipelineModel>(sensors), kFullRobot, {}, zero_ref);
    const Replay b = replay(p_pre, deviationRecording(task().control, task().free_air, of));
    ContactEventPipeline p_raw(std::make_shared<const PipelineModel>(sensors), kFullRobot, {}, ref);
    const Replay c = replay(p_raw, task().control);
    ASSERT_EQ(a.steps.size(), b.steps.size());
    std::size_t classified = 0, differs_from_raw = 0;
    for (std::size_t i = 0; i < a.steps.size(); ++i) {
      EXPECT_EQ(a.steps[i].distance, b.steps[i].distance) << i;
      EXPECT_EQ(a.steps[i].detected, b.steps[i].detected) << i;
      // Two compiled copies of one model agree to rounding (SPEC §6: within 1e-9), not
      // necessarily to the bit (the vectorised kernel's summation follows the memory layout).
      for (std::size_t k = 0; k < kContactClassCount; ++k)
        EXPECT_NEAR(a.steps[i].probability[k], b.steps[i].probability[k], 1e-9) << i;
      EXPECT_EQ(a.steps[i].verdict, b.steps[i].verdict) << i;
      classified += a.steps[i].classified ? 1 : 0;
      differs_from_raw += a.steps[i].probability != c.steps[i].probability ? 1 : 0;
    }
    EXPECT_GT(classified, 100U);
    EXPECT_GT(differs_from_raw, classified / 2);  // the input matters: not the sensors' windows
  }
}

TEST(ContactEventPipeline, MotionFeaturesFollowTheWindowFeaturesAsOffline) {
  // Independent path: batch window features, batch planned-motion features against the same
  // reference, the stored (weighed) normaliser and libsvm's own svm_predict_probability.
  const ModelArtifact a = test::motionTestArtifact();
  ASSERT_EQ(a.feature_names.size(), kFullFeatureCount + kMotionFeatureCount);
  const Recording& rec = task().collision;
  const FeatureMatrix x = appendColumns(extractFeatures(rec, a.features),
                                        extractMotionFeatures(rec, task().free_air, a.features, a.channels));
  const SvmModel libsvm = SvmModel::fromData(a.svm);
  const auto model = std::make_shared<const PipelineModel>(a);
  ContactEventPipeline p(model, kFullRobot, {}, std::make_shared<const Recording>(task().free_air));
  p.setVerdictFilter({.time_constant_s = 0.0});
  std::size_t classified = 0, weighed_differently = 0;
  std::vector<double> prob(a.svm.label.size());
  for (std::size_t i = 0; i < rec.frames.size(); ++i) {
    const PipelineStep& s = p.process(rec.frames[i]);
    if (!s.classified) continue;
    ++classified;
    const auto r = x.row(i - (a.features.window - 1));
    std::vector<double> row(r.begin(), r.end());
    a.normalizer.apply(std::span<double>(row));
    EXPECT_EQ(toId(s.frame_verdict), libsvm.predictProbability(row, prob)) << i;
    for (std::size_t k = 0; k < prob.size(); ++k)
      EXPECT_NEAR(s.probability[static_cast<std::size_t>(a.svm.label[k])], prob[k], 1e-9) << i;
    for (std::size_t k = kFullFeatureCount; k < row.size(); ++k) weighed_differently += std::abs(row[k]) > 1.0 ? 1 : 0;
  }
  EXPECT_GT(classified, 100u);
  EXPECT_GT(weighed_differently, 0u);  // the weight stretched them past [0, 1]
  // A reference without joint angles cannot give the planned motion (the DBM, which uses every
  // model channel, refuses it first), nor one with a non-finite angle (the stream's frames are
  // checked frame by frame, the reference's when the pipeline is made).
  Recording no_q = task().free_air;
  no_q.channels.joint.reset();
  try {
    ContactEventPipeline bad(model, kFullRobot, {}, std::make_shared<const Recording>(no_q));
    FAIL() << "a reference without q was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("lacks channels q1"), std::string::npos) << e.what();
  }
  Recording nan_q = task().free_air;
  nan_q.frames[40].q[4] = std::numeric_limits<double>::quiet_NaN();
  try {
    ContactEventPipeline bad(model, kFullRobot, {}, std::make_shared<const Recording>(nan_q));
    FAIL() << "a reference with a NaN angle was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("non-finite tau5 or q5 at sample 40"), std::string::npos) << e.what();
  }
  // The planned-motion window is part of the stream's state: reset() replays identically.
  ContactEventPipeline again(model, kFullRobot, {}, std::make_shared<const Recording>(task().free_air));
  again.setVerdictFilter({.time_constant_s = 0.0});
  const Replay first = replay(again, rec);
  again.reset();
  const Replay second = replay(again, rec);
  ASSERT_EQ(first.steps.size(), second.steps.size());
  for (std::size_t i = 0; i < first.steps.size(); ++i)
    EXPECT_EQ(first.steps[i].probability, second.steps[i].probability) << i;
}

TEST(ContactEventPipeline, HybridCallsTbmOnlyDeviationsTaskContact) {
  ModelArtifact a = test::trainedTestArtifact(DetectionMethod::kDbm);
  a.method = DetectionMethod::kHybrid;
  a.tbm = ThresholdDetector::fit(std::vector<Recording>{task().free_air}, 8.0);
  a.dbm.emplace(a.dbm->channels(), a.dbm->scales(), 1e300);  // DBM never fires
  auto model = std::make_shared<const PipelineModel>(a);
  ContactEventPipeline p(model, kFullRobot, {}, std::make_shared<const Recording>(task().free_air));
  std::size_t task_verdicts = 0;
  for (const Frame& f : task().task.frames) {
    const auto& s = p.process(f);
    EXPECT_FALSE(s.classified);
    if (s.detected) {
      EXPECT_EQ(s.verdict, ContactClass::kTaskContact);
      ++task_verdicts;
    }
  }
  EXPECT_GT(task_verdicts, 100u);
}

// HYBRID with the DBM flag on: the DBM classifier decides; where it says none and the threshold
// detector sees contact, the verdict is task contact (thesis, future work); where the threshold
// detector sees nothing, none stays none. Checked step by step against the same model run as DBM.
TEST(ContactEventPipeline, HybridCallsDbmRejectedTbmContactTaskContact) {
  // A DBM classifier that knows none (the test model's has no none windows): every window of the
  // free-air, control and collision runs, labelled by their ground truth.
  ModelArtifact base = test::trainedTestArtifact(DetectionMethod::kDbm);
  {
    TrainingSet set;
    std::size_t group = 0;
    for (const Recording* r : {&task().free_air, &task().control, &task().collision}) {
      const FeatureMatrix x = extractFeatures(*r, base.features);
      const ContactEvent all[] = {{base.features.window - 1, r->frames.size()}};
      appendEventWindows(set, *r, x, base.features.window - 1, all, recordingClass(*r), 8, group++);
    }
    ASSERT_GT(set.count(ContactClass::kNone), 0u);
    test::fitTestClassifier(base, set);
  }
  auto run = [&base](double tbm_k) {
    ModelArtifact a = base;
    a.dbm.emplace(a.dbm->channels(), a.dbm->scales(), 0.0);  // DBM always fires
    ModelArtifact h = a;
    h.method = DetectionMethod::kHybrid;
    h.tbm = ThresholdDetector::fit(std::vector<Recording>{task().free_air}, tbm_k);
    // The free-air run against the task's run as reference: a distance everywhere, and windows
    // the DBM classifier calls none as well as control.
    auto ref = std::make_shared<const Recording>(task().task);
    ContactEventPipeline dbm(std::make_shared<const PipelineModel>(a), kFullRobot, {}, ref);
    ContactEventPipeline hybrid(std::make_shared<const PipelineModel>(h), kFullRobot, {}, ref);
    VerdictFilterConfig each_window;  // each window's own verdict
    each_window.time_constant_s = 0.0;
    dbm.setVerdictFilter(each_window);
    hybrid.setVerdictFilter(each_window);
    std::size_t none_to_task = 0, classified = 0;
    for (const Frame& f : task().free_air.frames) {
      const ContactClass d = dbm.process(f).verdict;
      const PipelineStep& s = hybrid.process(f);
      if (!s.classified) continue;
      ++classified;
      const bool tbm_sees_contact = tbm_k < 1.0;  // k = 1e-9: every sample; k = 1e9: none
      const ContactClass expected = d == ContactClass::kNone && tbm_sees_contact ? ContactClass::kTaskContact : d;
      EXPECT_EQ(s.verdict, expected) << "t = " << f.t;
      none_to_task += expected != d ? 1 : 0;
    }
    EXPECT_GT(classified, 100u);
    return none_to_task;
  };
  EXPECT_GT(run(1e-9), 0u);
  EXPECT_EQ(run(1e9), 0u);
}

std::shared_ptr<const PipelineModel> tbmModelWithMergeGap(std::size_t merge_gap) {
  ModelArtifact a = tbmModel()->artifact();
  a.merge_gap = merge_gap;
  return std::make_shared<const PipelineModel>(a);
}

TEST(ContactEventPipeline, OnlineHoldBridgesEveryGapTheOfflineEventsBridge) {
  const Recording& rec = task().control;
  for (std::size_t gap : {std::size_t{0}, std::size_t{1}, std::size_t{2}, std::size_t{25}, std::size_t{80}}) {
    auto model = tbmModelWithMergeGap(gap);
    const ThresholdDetector& tbm = *model->artifact().tbm;
    const std::vector<bool> flags = tbm.flags(rec);
    const std::vector<bool> held = heldFlags(flags, gap);
    ContactEventPipeline p(model, kFullRobot);
    std::vector<bool> detected;
    for (const Frame& f : rec.frames) detected.push_back(p.process(f).detected);
    std::size_t extra = 0;
    for (std::size_t i = 0; i < flags.size(); ++i) {
      EXPECT_EQ(detected[i], held[i]) << "merge_gap " << gap << ", frame " << i;
      if (flags[i]) {
        EXPECT_TRUE(detected[i]);
      }
      extra += detected[i] && !flags[i] ? 1 : 0;
    }
    if (gap <= 1) {
      EXPECT_EQ(extra, 0u) << "merge_gap " << gap << " holds nothing";
    }
    // Every sample of an offline event (gaps < merge_gap bridged) is detected online.
    for (const ContactEvent& e : tbm.detect(rec, gap)) {
      for (std::size_t i = e.begin; i < e.end; ++i) EXPECT_TRUE(detected[i]) << "merge_gap " << gap << ", frame " << i;
    }
  }
}

TEST(ContactEventPipeline, OnlineHoldEndsMergeGapMinusOneFramesAfterTheLastFlag) {
  auto model = tbmModelWithMergeGap(10);
  const Recording& rec = task().collision;
  const std::vector<bool> flags = model->artifact().tbm->flags(rec);
  std::size_t last = flags.size();
  for (std::size_t i = 0; i + 20 < flags.size(); ++i) {
    bool quiet_after = true;
    for (std::size_t j = i + 1; j <= i + 20; ++j) quiet_after = quiet_after && !flags[j];
    if (flags[i] && quiet_after) {
      last = i;
      break;
    }
  }
  ASSERT_LT(last, flags.size()) << "no flag followed by 20 quiet frames";
  ContactEventPipeline p(model, kFullRobot);
  for (std::size_t i = 0; i <= last + 20; ++i) {
    const bool d = p.process(rec.frames[i]).detected;
    if (i > last && i <= last + 9) {
      EXPECT_TRUE(d) << "frame " << i - last << " after the last flag";
    }
    if (i > last + 9) {
      EXPECT_FALSE(d) << "frame " << i - last << " after the last flag";
    }
  }
  p.reset();  // the hold is part of the stream state
  EXPECT_FALSE(p.process(task().free_air.frames[0]).detected);
}

TEST(ContactEventPipeline, ResetForgetsTheStream) {
  ContactEventPipeline p(tbmModel(), kFullRobot);
  const auto& frames = task().collision.frames;
  for (const Frame& f : frames) p.process(f);
  ASSERT_EQ(p.policyState(), PolicyState::kStopped);
  p.reset();
  EXPECT_EQ(p.policyState(), PolicyState::kNominal);
  EXPECT_FALSE(p.process(frames[0]).window_ready);  // window refills; time may start over
}

}  // namespace
}  // namespace cep

namespace cep {
namespace {

TEST(ContactEventPipeline, ATimeOriginAlignsAPipelineThatJoinsARunningStream) {
  // A DBM pipeline started at frame k with the stream's origin sees the same reference frames
  // (so the same distances) as one that ran from frame 0; without the origin it is shifted.
  const Recording& run = task().collision;
  const auto reference = std::make_shared<const Recording>(task().free_air);
  ContactEventPipeline whole(dbmModel(), kFullRobot, {}, reference);
  ContactEventPipeline joined(dbmModel(), kFullRobot, {}, reference);
  ContactEventPipeline unaligned(dbmModel(), kFullRobot, {}, reference);
  joined.setTimeOrigin(run.frames.front().t);
  const std::size_t k = 700;
  std::size_t compared = 0, differing = 0;
  for (std::size_t i = 0; i < run.frames.size(); ++i) {
    const double d = whole.process(run.frames[i]).distance;
    if (i < k) continue;
    EXPECT_EQ(joined.process(run.frames[i]).distance, d) << "frame " << i;
    differing += unaligned.process(run.frames[i]).distance != d ? 1 : 0;
    ++compared;
  }
  EXPECT_GT(compared, 1000U);
  EXPECT_GT(differing, compared / 2) << "the check cannot tell an aligned pipeline from a shifted one";
}

}  // namespace
}  // namespace cep
