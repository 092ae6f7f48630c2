#include "cep/trainer/replay.hpp"

#include <gtest/gtest.h>

#include "cep/core/error.hpp"
#include "cep/trainer/training_job.hpp"
#include "trainer/trainer_test_data.hpp"

namespace cep::trainer {
namespace {

struct Trained {
  std::vector<test::NamedRecording> recs = test::trainerCollection(3);
  std::vector<LabellingInput> inputs;
  std::shared_ptr<const PipelineModel> model;

  explicit Trained(DetectionMethod method) {
    std::vector<TrainingRecording> in;
    for (auto& r : recs) in.push_back({0, r.name, &r.recording});
    TrainingSpec s = test::smallSpec(method);
    s.log2_c = {3};
    s.log2_gamma = {-5};
    test::RecordingControl control;
    model = std::make_shared<const PipelineModel>(train(s, in, control).artifact);
    inputs = test::labellingInputs(recs);
  }
};

TEST(Replay, MatchesAFrameByFrameRunOfThePipeline) {
  Trained t(DetectionMethod::kTbm);
  const auto results = replayRecordings(t.model, t.inputs);
  // The free-air runs have no ground-truth columns and are skipped: 3 tasks x 3 contact recordings.
  ASSERT_EQ(results.size(), 9u);
  // Independent replay of one recording with the same open-loop resume rule.
  const LabellingInput& in = t.inputs[3];
  ASSERT_EQ(results[2].name, in.name);
  ContactEventPipeline p(t.model, in.recording->channels);
  std::vector<ContactClass> verdicts;
  std::vector<Reaction> reactions;
  const auto& ev = in.recording->events;
  for (std::size_t i = 0; i < in.recording->frames.size(); ++i) {
    const auto& s = p.process(in.recording->frames[i]);
    verdicts.push_back(s.verdict);
    reactions.push_back(s.command.reaction);
    if (i + 1 < ev.size() && ev[i] != 0 && ev[i + 1] == 0) p.resumeReactions();
  }
  const analysis::Evaluation expected = analysis::evaluate(*in.recording, verdicts, reactions);
  EXPECT_EQ(results[2].evaluation.confusion, expected.confusion);
  EXPECT_EQ(results[2].evaluation.false_stops, expected.false_stops);
  ASSERT_EQ(results[2].evaluation.events.size(), expected.events.size());
  for (std::size_t e = 0; e < expected.events.size(); ++e) {
    EXPECT_EQ(results[2].evaluation.events[e].correct, expected.events[e].correct);
  }
  // The synthetic collisions are easy: every one gets a stop.
  analysis::Evaluation all;
  for (const auto& r : results) all.merge(r.evaluation);
  EXPECT_EQ(all.missed_collisions, 0u);
  EXPECT_GT(all.instanceAccuracy(), 0.5);
}

TEST(Replay, KeepsPerFrameOutputAndHonoursTheHoldOverride) {
  Trained t(DetectionMethod::kTbm);
  ASSERT_EQ(t.model->artifact().merge_gap, 10u);
  const LabellingInput& in = t.inputs[3];
  const std::vector<LabellingInput> one{in};
  for (std::size_t hold : {std::size_t{0}, std::size_t{9}}) {
    ReplayOptions o;
    if (hold == 0) o.hold_frames = 0;  // hold 9 = the default (merge_gap - 1)
    const auto results = replayRecordings(t.model, one, o);
    ASSERT_EQ(results.size(), 1u);
    const ReplayResult& r = results[0];
    const std::size_t n = in.recording->frames.size();
    ASSERT_EQ(r.detected.size(), n);
    ASSERT_EQ(r.verdicts.size(), n);
    ASSERT_EQ(r.reactions.size(), n);
    // Independent: the detector's raw flags, held for `hold` frames.
    const std::vector<bool> flags = t.model->artifact().tbm->flags(*in.recording);
    std::size_t held_only = 0;
    for (std::size_t i = 0; i < n; ++i) {
      bool expected = false;
      for (std::size_t j = i >= hold ? i - hold : 0; j <= i; ++j) expected = expected || flags[j];
      EXPECT_EQ(r.detected[i], expected) << "hold " << hold << ", frame " << i;
      if (!r.detected[i]) {
        EXPECT_EQ(r.verdicts[i], ContactClass::kNone);
      }
      held_only += r.detected[i] && !flags[i] ? 1 : 0;
    }
    if (hold == 0) {
      EXPECT_EQ(held_only, 0u);
    } else {
      EXPECT_GT(held_only, 0u);
    }
    EXPECT_EQ(analysis::evaluate(*in.recording, r.verdicts, r.reactions).confusion, r.evaluation.confusion);
  }
}

TEST(Replay, DbmNeedsEachRecordingsReference) {
  Trained t(DetectionMethod::kDbm);
  EXPECT_NO_THROW(replayRecordings(t.model, t.inputs));
  t.inputs[2].reference = nullptr;
  try {
    replayRecordings(t.model, t.inputs);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find(t.inputs[2].name), std::string::npos) << e.what();
  }
}

TEST(Replay, SkipsRecordingsWithoutGroundTruth) {
  Trained t(DetectionMethod::kTbm);
  Recording bare = t.recs[1].recording;
  bare.labels.clear();
  bare.events.clear();
  bare.contact_force.clear();
  const std::vector<LabellingInput> in{{"bare", &bare, nullptr}, t.inputs[1]};
  const auto results = replayRecordings(t.model, in);
  ASSERT_EQ(results.size(), 1u);
  EXPECT_EQ(results[0].name, t.inputs[1].name);
}

}  // namespace
}  // namespace cep::trainer
