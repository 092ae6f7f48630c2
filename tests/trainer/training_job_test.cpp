#include "cep/trainer/training_job.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cep/core/contact_event_pipeline.hpp"
#include "cep/core/error.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/registry/registry.hpp"
#include "trainer/trainer_test_data.hpp"

namespace cep::trainer {
namespace {

using nlohmann::json;

using test::RecordingControl;
using test::smallSpec;

std::string csvOf(const Recording& r) {
  std::ostringstream s;
  writeRecordingCsv(r, s);
  return s.str();
}

TEST(Train, TbmModelLoadsIntoThePipelineAndReportsBothCvKinds) {
  auto recs = test::trainerCollection(3);
  std::vector<TrainingRecording> in;
  for (std::size_t i = 0; i < recs.size(); ++i) in.push_back({static_cast<std::int64_t>(i + 1), recs[i].name, &recs[i].recording});
  RecordingControl control;
  const TrainingOutcome out = train(smallSpec(DetectionMethod::kTbm), in, control);
  // Progress never goes back and ends at 1.
  ASSERT_FALSE(control.fractions.empty());
  for (std::size_t i = 1; i < control.fractions.size(); ++i) EXPECT_GE(control.fractions[i], control.fractions[i - 1]);
  EXPECT_DOUBLE_EQ(control.fractions.back(), 1.0);
  // The artifact is complete: it serialises, parses and runs in the per-frame pipeline.
  const ModelArtifact back = parseArtifact(serializeArtifact(out.artifact));
  EXPECT_EQ(back, out.artifact);
  auto model = std::make_shared<const PipelineModel>(back);
  ContactEventPipeline pipeline(model, recs[3].recording.channels);
  std::size_t collision_verdicts = 0;
  for (const auto& f : recs[3].recording.frames) collision_verdicts += pipeline.process(f).verdict == ContactClass::kCollision;
  EXPECT_GT(collision_verdicts, 0u) << "the collision recording gets collision verdicts";
  EXPECT_EQ(out.recording_ids.size(), recs.size());
  for (ContactClass c : {ContactClass::kTaskContact, ContactClass::kControlContact, ContactClass::kCollision}) {
    EXPECT_GT(out.windows_per_class[toId(c)], 0u) << toString(c);
  }
  // Both CV kinds, with confusion matrices over the classes seen.
  EXPECT_EQ(out.selected.kind, CvKind::kGroupedByRecording);
  EXPECT_EQ(out.other.kind, CvKind::kRandomWindows);
  EXPECT_EQ(out.selected.log2_c, out.other.log2_c);
  const json metrics = json::parse(out.metrics_json);
  ASSERT_TRUE(metrics["cv"].contains("grouped"));
  ASSERT_TRUE(metrics["cv"].contains("random"));
  std::size_t total = 0;
  for (const auto& row : metrics["cv"]["random"]["confusion"]) {
    for (const auto& v : row) total += v.get<std::size_t>();
  }
  EXPECT_EQ(total, out.windows);
  EXPECT_EQ(metrics["grid"][0]["mean_recall"].size(), 2u);
  const json params = json::parse(out.params_json);
  EXPECT_DOUBLE_EQ(params["c"].get<double>(), std::exp2(out.selected.log2_c));
  EXPECT_NE(out.report_html.find("<html"), std::string::npos);
  EXPECT_EQ(out.analysis_json, "{}");
}

TEST(Train, DbmModelHasADistanceDetectorAndNoTaskClass) {
  auto recs = test::trainerCollection(3);
  std::vector<TrainingRecording> in;
  for (auto& r : recs) in.push_back({0, r.name, &r.recording});
  RecordingControl control;
  const TrainingOutcome out = train(smallSpec(DetectionMethod::kDbm), in, control);
  ASSERT_TRUE(out.artifact.dbm.has_value());
  EXPECT_FALSE(out.artifact.tbm.has_value());
  EXPECT_EQ(out.windows_per_class[toId(ContactClass::kTaskContact)], 0u);
  EXPECT_GT(out.windows_per_class[toId(ContactClass::kControlContact)], 0u);
  EXPECT_GT(out.windows_per_class[toId(ContactClass::kCollision)], 0u);
  EXPECT_TRUE(out.recording_ids.empty());
  EXPECT_NO_THROW(out.artifact.validate());
  // Each recording the labelling leaves out is named in the job log with the reason.
  const auto logged = [&](const std::string& text) {
    return std::any_of(control.lines.begin(), control.lines.end(),
                       [&](const std::string& l) { return l.find(text) != std::string::npos; });
  };
  EXPECT_TRUE(logged("task_0_task: skipped: task-contact recordings are not DBM classes")) << control.lines.size();
}

TEST(Train, AnalysisSweepsEachFeatureParameterAndMarksTheValueInUse) {
  auto recs = test::trainerCollection(3);
  std::vector<TrainingRecording> in;
  for (auto& r : recs) in.push_back({0, r.name, &r.recording});
  TrainingSpec spec = smallSpec(DetectionMethod::kTbm);  // N = 40, kappa = 5 at 250 Hz
  spec.log2_c = {1};
  spec.log2_gamma = {-3};
  spec.analysis = true;
  RecordingControl control;
  const TrainingOutcome out = train(spec, in, control);
  const json analysis = json::parse(out.analysis_json);
  // N over 6 values, kappa over those below N (all 6), omega_max over those up to 125 Hz (3).
  std::map<std::string, std::vector<double>> values;
  for (const auto& p : analysis["sweep"]["points"]) values[p["parameter"]].push_back(p["value"]);
  EXPECT_EQ(values["N [samples]"], (std::vector<double>{25, 45, 65, 85, 105, 125}));
  EXPECT_EQ(values["kappa [samples]"], (std::vector<double>{2, 5, 10, 15, 20, 30}));
  EXPECT_EQ(values["omega_max [Hz]"], (std::vector<double>{30, 60, 110}));
  EXPECT_EQ(values.size(), 3u);
  EXPECT_FALSE(analysis["mrmr"].empty());
  EXPECT_FALSE(analysis["relieff"].empty());
  // Each sweep chart marks the value the model uses for its own parameter.
  for (const char* chosen : {"chosen: 40</text>", "chosen: 5</text>", "chosen: 110</text>"}) {
    EXPECT_NE(out.report_html.find(chosen), std::string::npos) << chosen;
  }
  EXPECT_GT(out.seconds_analysis, 0.0);
}

TEST(Train, HybridModelCarriesBothDetectors) {
  auto recs = test::trainerCollection(3);
  std::vector<TrainingRecording> in;
  for (auto& r : recs) in.push_back({0, r.name, &r.recording});
  RecordingControl control;
  const TrainingOutcome out = train(smallSpec(DetectionMethod::kHybrid), in, control);
  EXPECT_EQ(out.artifact.method, DetectionMethod::kHybrid);
  ASSERT_TRUE(out.artifact.tbm.has_value());
  ASSERT_TRUE(out.artifact.dbm.has_value());
  EXPECT_EQ(out.windows_per_class[toId(ContactClass::kTaskContact)], 0u);
  EXPECT_NO_THROW(PipelineModel{out.artifact});
}

TEST(Train, RejectsDataThatCannotMakeAModel) {
  auto recs = test::trainerCollection(1);
  RecordingControl control;
  // Only contact recordings: no free-air run for the detector.
  std::vector<TrainingRecording> no_free_air;
  for (auto& r : recs) {
    if (!r.recording.isFreeAir()) no_free_air.push_back({0, r.name, &r.recording});
  }
  EXPECT_THROW(train(smallSpec(DetectionMethod::kTbm), no_free_air, control), InvalidArgument);
  // Mixed sample rates.
  Recording other_rate = test::syntheticRecording(4.0, 500.0, 3);
  other_rate.setMeta("kind", std::string(toString(RecordingKind::kFreeAir)));
  std::vector<TrainingRecording> mixed{{0, recs[0].name, &recs[0].recording}, {0, "fast", &other_rate}};
  try {
    train(smallSpec(DetectionMethod::kTbm), mixed, control);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("sample rate"), std::string::npos) << e.what();
  }
  // DBM with a reference that is not there.
  std::vector<TrainingRecording> no_ref;
  for (auto& r : recs) {
    if (r.name != "task_0_ref") no_ref.push_back({0, r.name, &r.recording});
  }
  EXPECT_THROW(train(smallSpec(DetectionMethod::kDbm), no_ref, control), InvalidArgument);
}

TEST(Train, CancelledJobThrowsJobCancelled) {
  auto recs = test::trainerCollection(2);
  std::vector<TrainingRecording> in;
  for (auto& r : recs) in.push_back({0, r.name, &r.recording});
  RecordingControl control(3);
  EXPECT_THROW(train(smallSpec(DetectionMethod::kTbm), in, control), JobCancelled);
}

class RegistryJob : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const auto& r : test::trainerCollection(3)) reg.importRecording(csvOf(r.recording), r.name, Split::kTrain);
  }
  std::int64_t job(const TrainingSpec& s) { return reg.createJob("train", toJson(s)); }
  registry::Registry reg{":memory:"};
};

TEST_F(RegistryJob, PublishesAStagedModelAndSucceedsTheJob) {
  RecordingControl control;
  const std::int64_t id = job(smallSpec(DetectionMethod::kTbm));
  const auto version = runTrainingJob(reg, id, control);
  ASSERT_TRUE(version.has_value());
  const auto info = reg.job(id);
  EXPECT_EQ(info->state, registry::JobState::kSucceeded);
  EXPECT_EQ(info->model_version, version);
  const auto m = reg.model(*version);
  ASSERT_TRUE(m.has_value());
  EXPECT_EQ(m->status, registry::ModelStatus::kStaged);
  EXPECT_EQ(m->method, "tbm");
  EXPECT_EQ(m->training_recordings.size(), reg.listRecordings().size());
  EXPECT_NO_THROW(parseArtifact(reg.modelArtifact(*version)));
  EXPECT_NE(reg.modelReport(*version).find("<html"), std::string::npos);
  EXPECT_TRUE(json::parse(m->metrics_json)["cv"].contains("grouped"));
}

TEST_F(RegistryJob, AFailingJobRecordsItsReasonAndPublishesNothing) {
  RecordingControl control;
  TrainingSpec s = smallSpec(DetectionMethod::kTbm);
  s.split = Split::kTest;  // nothing in the test split
  const std::int64_t id = job(s);
  EXPECT_FALSE(runTrainingJob(reg, id, control).has_value());
  const auto info = reg.job(id);
  EXPECT_EQ(info->state, registry::JobState::kFailed);
  EXPECT_NE(info->error.find("split \"test\" selects no recording"), std::string::npos) << info->error;
  EXPECT_TRUE(reg.listModels().empty());
}

TEST_F(RegistryJob, ACancelledJobPublishesNothing) {
  RecordingControl control(4);
  const std::int64_t id = job(smallSpec(DetectionMethod::kTbm));
  EXPECT_FALSE(runTrainingJob(reg, id, control).has_value());
  EXPECT_EQ(reg.job(id)->state, registry::JobState::kCancelled);
  EXPECT_TRUE(reg.listModels().empty());
}

TEST_F(RegistryJob, AutoActivationNeedsToBeatTheActiveModelByTheMargin) {
  RecordingControl control;
  TrainingSpec s = smallSpec(DetectionMethod::kTbm);
  s.auto_activate_margin = 0.0;
  const auto v1 = runTrainingJob(reg, job(s), control);
  ASSERT_TRUE(v1);
  EXPECT_EQ(reg.activeModel()->version, *v1) << "the first model is activated";
  // The same training again cannot beat v1 by 5 points: stays staged.
  s.auto_activate_margin = 0.05;
  const auto v2 = runTrainingJob(reg, job(s), control);
  ASSERT_TRUE(v2);
  EXPECT_EQ(reg.activeModel()->version, *v1);
  EXPECT_EQ(reg.model(*v2)->status, registry::ModelStatus::kStaged);
  EXPECT_EQ(reg.model(*v2)->parent_version, v1);
  const auto audit = reg.auditLog();
  ASSERT_EQ(audit.size(), 1u);
  EXPECT_EQ(audit[0].actor, "trainer");
  EXPECT_EQ(audit[0].to_version, *v1);
}

}  // namespace
}  // namespace cep::trainer
