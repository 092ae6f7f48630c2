#include "cep/trainer/training_spec.hpp"

#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/registry/registry.hpp"
#include "cep/trainer/training_job.hpp"
#include "trainer/trainer_test_data.hpp"

namespace cep::trainer {
namespace {

using test::RecordingControl;
using test::smallSpec;

std::string csvOf(const Recording& r) {
  std::ostringstream s;
  writeRecordingCsv(r, s);
  return s.str();
}

/// The message parseTrainingSpec(text) throws, or "no error".
std::string specMessage(const std::string& text) {
  try {
    parseTrainingSpec(text);
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return "no error";
}

/// A JSON array of `n` numbers -10, -9.99, ...
std::string axis(std::size_t n) {
  std::string a = "[";
  for (std::size_t i = 0; i < n; ++i) a += (i ? ", " : "") + std::to_string(-10.0 + 0.01 * static_cast<double>(i));
  return a + "]";
}

TEST(TrainingSpec, DefaultsRoundTripAndStrictErrors) {
  const TrainingSpec d = parseTrainingSpec("{}");
  EXPECT_EQ(d.method, DetectionMethod::kTbm);
  EXPECT_EQ(d.features.window, 85u);
  EXPECT_EQ(d.features.lag, 10u);
  EXPECT_EQ(d.folds, 10);
  EXPECT_EQ(d.log2_c.size(), 6u);
  EXPECT_EQ(d.log2_gamma.size(), 6u);
  EXPECT_TRUE(d.train_unlabelled_contact);  // SPEC §6: the recording's class
  EXPECT_EQ(d.contact_horizon_s, 0.0);      // SPEC §6: every window of the event
  EXPECT_FALSE(d.label_contact_tails);      // SPEC §6: a window's newest sample labels it
  EXPECT_FALSE(d.motion_features);          // SPEC §4: the window features only
  EXPECT_EQ(d.motion_weight, 10.0);
  EXPECT_EQ(d.dbm_threshold_factor, 1.0);                    // SPEC §5: the mean distance at the changepoints
  EXPECT_FALSE(d.dbm_repeatability_scales);                  // SPEC §5: the free-air spread
  EXPECT_EQ(d.dbm_relative_tolerance, 0.0);                  // SPEC §5: the distance as defined
  EXPECT_EQ(d.classifier_input, ClassifierInput::kSensors);  // SPEC §4: the windows as measured
  TrainingSpec s = smallSpec(DetectionMethod::kDbm);
  s.classifier_input = ClassifierInput::kDeviation;
  s.train_unlabelled_contact = false;
  s.contact_horizon_s = 0.5;
  s.label_contact_tails = true;
  s.motion_features = true;
  s.motion_weight = 4.0;
  s.dbm_threshold_factor = 0.5;
  s.dbm_repeatability_scales = true;
  s.dbm_relative_tolerance = 0.1;
  s.auto_activate_margin = 0.01;
  s.select_by = CvKind::kRandomWindows;
  s.recording_ids = {3, 4};
  const TrainingSpec back = parseTrainingSpec(toJson(s));
  EXPECT_EQ(toJson(back), toJson(s));
  EXPECT_EQ(back.method, DetectionMethod::kDbm);
  EXPECT_EQ(back.auto_activate_margin, 0.01);
  EXPECT_FALSE(back.train_unlabelled_contact);
  EXPECT_EQ(back.contact_horizon_s, 0.5);
  EXPECT_TRUE(back.label_contact_tails);
  EXPECT_TRUE(back.motion_features);
  EXPECT_EQ(back.motion_weight, 4.0);
  EXPECT_EQ(back.dbm_threshold_factor, 0.5);
  EXPECT_TRUE(back.dbm_repeatability_scales);
  EXPECT_EQ(back.dbm_relative_tolerance, 0.1);
  EXPECT_EQ(back.classifier_input, ClassifierInput::kDeviation);
  auto message = [](const std::string& text) {
    try {
      parseTrainingSpec(text);
    } catch (const InvalidArgument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(R"({"foldz": 3})").find("$.foldz: unknown field"), std::string::npos);
  EXPECT_NE(message(R"({"method": "svm"})").find("$.method: unknown method"), std::string::npos);
  EXPECT_NE(message(R"({"log2_c": [1, "x"]})").find("$.log2_c[1]: expected a number"), std::string::npos);
  EXPECT_NE(message(R"({"stride": -1})").find("$.stride"), std::string::npos);
  EXPECT_NE(message(R"({"folds": 1})").find("folds"), std::string::npos);
  EXPECT_NE(message(R"({"log2_gamma": []})").find("log2_gamma grid is empty"), std::string::npos);
  EXPECT_NE(message(R"({"window": 2})").find("window"), std::string::npos);
  EXPECT_NE(message(R"({"train_unlabelled_contact": 1})").find("$.train_unlabelled_contact: expected true or false"),
            std::string::npos);
  EXPECT_NE(message(R"({"label_contact_tails": "no"})").find("$.label_contact_tails: expected true or false"),
            std::string::npos);
  EXPECT_NE(message(R"({"contact_horizon_s": -0.1})").find("contact_horizon_s must be in [0, 600] s"),
            std::string::npos);
  EXPECT_NE(message(R"({"dbm_threshold_factor": 0})").find("dbm_threshold_factor must be in (0, 10]"),
            std::string::npos);
  EXPECT_NE(
      message(R"({"dbm_repeatability_scales": "yes"})").find("$.dbm_repeatability_scales: expected true or false"),
      std::string::npos);
  EXPECT_NE(message(R"({"method": "tbm", "dbm_repeatability_scales": true})").find("needs a reference run"),
            std::string::npos);
  EXPECT_NE(
      message(R"({"method": "dbm", "dbm_relative_tolerance": 2})").find("dbm_relative_tolerance must be in [0, 1]"),
      std::string::npos);
  EXPECT_NE(message(R"({"method": "tbm", "dbm_relative_tolerance": 0.1})").find("needs a reference run"),
            std::string::npos);
  EXPECT_NE(message(R"({"method": "dbm", "classifier_input": "raw"})")
                .find("$.classifier_input: expected \"sensors\", \"deviation\" or \"tau_deviation\""),
            std::string::npos);
  EXPECT_NE(
      message(R"({"classifier_input": "deviation"})").find("needs a reference run (method dbm or hybrid, not tbm)"),
      std::string::npos);
  EXPECT_NE(message(R"({"method": "tbm", "motion_features": true})").find("motion_features needs a reference run"),
            std::string::npos);
  EXPECT_NE(message(R"({"method": "dbm", "motion_features": 1})").find("$.motion_features: expected true or false"),
            std::string::npos);
  EXPECT_NE(message(R"({"method": "dbm", "motion_weight": 0.5})").find("motion_weight must be in [1, 100]"),
            std::string::npos);
  EXPECT_NE(message("[1]").find("expected a JSON object"), std::string::npos);
  EXPECT_NE(message("{").find("not valid JSON"), std::string::npos);
}

TEST(TrainingSpec, OutOfRangeNumbersAreQuotedAsGivenNotClamped) {
  // Each field with a value it refuses, and the text the message must quote.
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"folds": 100000})", "got 100000"},
      {R"({"folds": 101})", "got 101"},
      {R"({"folds": 1})", "got 1"},
      {R"({"folds": 10000000000000000000})", "got 10000000000000000000"},
      {R"({"folds": 2.5})", "got 2.5"},
      {R"({"threads": 1000000})", "got 1000000"},
      {R"({"threads": 257})", "got 257"},
      {R"({"window": 2})", "got 2"},
      {R"({"window": 5000})", "got 5000"},
      {R"({"kappa": 0})", "got 0"},
      {R"({"kappa": 85})", "got 85"},
      {R"({"omega_max_hz": -3})", "got -3"},
      {R"({"tbm_k": 0})", "got 0"},
      {R"({"tbm_k": -2.5})", "got -2.5"},
      {R"({"stride": 0})", "got 0"},
      {R"({"stride": -4})", "got -4"},
      {R"({"merge_gap": -1})", "got -1"},
      {R"({"min_segment": 0})", "got 0"},
      {R"({"seed": -7})", "got -7"},
      {R"({"dbm_none_factor": 1.5})", "got 1.5"},
      {R"({"dbm_threshold_factor": 11})", "got 11"},
      {R"({"method": "dbm", "dbm_relative_tolerance": 2})", "got 2"},
      {R"({"contact_horizon_s": 601})", "got 601"},
      {R"({"method": "dbm", "motion_weight": 0.5})", "got 0.5"},
      {R"({"log2_c": [1, 31]})", "log2_c[1] must be in [-30, 30], got 31"},
      {R"({"log2_gamma": [-31]})", "got -31"},
      {R"({"recording_ids": [3, -1]})", "$.recording_ids[1]: expected a non-negative integer, got -1"},
      {R"({"auto_activate_margin": "high"})", R"(got "high")"},
      {R"({"split": "validation"})", R"(got "validation")"},
  };
  for (const auto& [text, quoted] : cases) {
    const std::string message = specMessage(text);
    EXPECT_NE(message.find(quoted), std::string::npos) << text << " -> " << message;
  }
  // The value given, not a clamped one.
  EXPECT_EQ(specMessage(R"({"folds": 100000})").find("got 1000,"), std::string::npos);
  EXPECT_EQ(specMessage(R"({"folds": 100000})"), "cep: training spec: folds must be in [2, 100], got 100000");
}

TEST(TrainingSpec, TheGridIsCappedPerAxisAndInCells) {
  // 64 values on an axis and 400 cells are accepted; one more is refused, naming the limit.
  EXPECT_NO_THROW(parseTrainingSpec(R"({"log2_c": )" + axis(64) + R"(, "log2_gamma": [1, 2, 3, 4, 5, 6]})"));
  EXPECT_NO_THROW(parseTrainingSpec(R"({"log2_c": )" + axis(20) + R"(, "log2_gamma": )" + axis(20) + "}"));
  const std::string too_long = specMessage(R"({"log2_c": )" + axis(65) + "}");
  EXPECT_NE(too_long.find("log2_c must be a grid of at most 64 values, got 65 values"), std::string::npos) << too_long;
  const std::string too_many = specMessage(R"({"log2_c": )" + axis(20) + R"(, "log2_gamma": )" + axis(21) + "}");
  EXPECT_NE(too_many.find("at most 400 cells, got 20 x 21 = 420"), std::string::npos) << too_many;
  // The outside client's 2000 x 2000 grid.
  const std::string huge = specMessage(R"({"log2_c": )" + axis(2000) + R"(, "log2_gamma": )" + axis(2000) + "}");
  EXPECT_NE(huge.find("at most 64 values, got 2000 values"), std::string::npos) << huge;
  TrainingSpec s;
  s.log2_gamma = std::vector<double>(65, 1.0);
  EXPECT_THROW(s.validate(), InvalidArgument);  // the same limits for specs built in code (the CLI)
}

TEST(TrainingSpec, RepeatedKeysAreRefusedNamingTheKey) {
  EXPECT_EQ(specMessage(R"({"folds": 3, "folds": 50})"), "cep: training spec: $.folds: duplicate key");
  EXPECT_NE(specMessage(R"({"method": "tbm", "seed": 2, "method": "dbm"})").find("$.method: duplicate key"),
            std::string::npos);
  // Inside any object, with its path.
  EXPECT_NE(specMessage(R"({"log2_c": [1], "extra": [0, {"a": 1, "a": 2}]})").find("$.extra[1].a: duplicate key"),
            std::string::npos);
  // The same key in two different objects is no repeat.
  EXPECT_NE(specMessage(R"({"x": {"a": 1}, "y": {"a": 2}})").find("$.x: unknown field"), std::string::npos);
}

TEST(TrainingSpec, UntrustedBytesInErrorsAreEscapedAndShort) {
  const std::string key(300, 'k');
  const std::string message = specMessage("{\"" + key + "\\n\": 1}");
  EXPECT_NE(message.find("unknown field"), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  EXPECT_LT(message.size(), 200u) << message;
  EXPECT_EQ(specMessage("{\"method\": \"tb\\u0000m\"}").find('\0'), std::string::npos);
  EXPECT_NE(specMessage(R"({"tbm_k": 1e400})").find("not valid JSON"), std::string::npos);
}

// --- Checks against the registry -----------------------------------------------------------

class SpecAgainstRegistry : public ::testing::Test {
 protected:
  // Two tasks: per task a free-air reference and a task, a control and a collision recording.
  void SetUp() override {
    for (const auto& r : test::trainerCollection(2))
      ids[r.name] = reg.importRecording(csvOf(r.recording), r.name, Split::kTrain).recording.id;
  }
  std::string message(const TrainingSpec& s) const {
    try {
      checkSpecAgainstRegistry(s, reg);
    } catch (const InvalidArgument& e) {
      return e.what();
    }
    return "no error";
  }
  registry::Registry reg{":memory:"};
  std::map<std::string, std::int64_t> ids;
};

TEST_F(SpecAgainstRegistry, UnknownAndRepeatedRecordingIdsAreRefused) {
  TrainingSpec s = smallSpec(DetectionMethod::kTbm);
  s.recording_ids = {ids["task_0_ref"], 9999};
  EXPECT_EQ(message(s), "cep: training spec: recording_ids[1]: no recording 9999 in the registry");
  s.recording_ids = {ids["task_0_ref"], ids["task_0_control"], ids["task_0_collision"], ids["task_0_ref"]};
  EXPECT_NE(message(s).find("recording_ids[3]: recording " + std::to_string(ids["task_0_ref"]) + " is given twice"),
            std::string::npos)
      << message(s);
}

TEST_F(SpecAgainstRegistry, ASplitThatSelectsNothingIsRefused) {
  TrainingSpec s = smallSpec(DetectionMethod::kTbm);
  s.split = Split::kTest;
  EXPECT_NE(message(s).find("split \"test\" selects no recording (the registry holds 8)"), std::string::npos)
      << message(s);
  s.split = Split::kTrain;
  EXPECT_EQ(message(s), "no error");
}

TEST_F(SpecAgainstRegistry, ASelectionWithoutAFreeAirRunIsRefused) {
  TrainingSpec s = smallSpec(DetectionMethod::kTbm);
  s.recording_ids = {ids["task_0_control"], ids["task_0_collision"], ids["task_1_control"]};
  s.folds = 2;
  EXPECT_NE(message(s).find("no free_air run"), std::string::npos) << message(s);
}

TEST_F(SpecAgainstRegistry, FoldsBeyondTheRecordingsThatCanGiveWindowsAreRefused) {
  TrainingSpec tbm = smallSpec(DetectionMethod::kTbm);
  tbm.folds = 9;  // TBM: all 8 recordings can give windows (free-air runs their false detections)
  EXPECT_NE(message(tbm).find("folds must be at most the 8 recordings of split \"all\" that can give training windows"),
            std::string::npos)
      << message(tbm);
  EXPECT_NE(message(tbm).find("got 9"), std::string::npos);
  tbm.folds = 8;
  EXPECT_EQ(message(tbm), "no error");
  // DBM skips the free-air runs (no reference) and the task runs (a free-air reference): 4 left.
  TrainingSpec dbm = smallSpec(DetectionMethod::kDbm);
  dbm.folds = 5;
  EXPECT_NE(message(dbm).find("at most the 4 recordings"), std::string::npos) << message(dbm);
  dbm.folds = 4;
  EXPECT_EQ(message(dbm), "no error");
  // The bound is not too strict: a job with as many folds as groups trains.
  RecordingControl control;
  const std::int64_t job = reg.createJob("train", toJson(dbm));
  EXPECT_TRUE(runTrainingJob(reg, job, control).has_value()) << reg.job(job)->error;
}

TEST_F(SpecAgainstRegistry, SelectRecordingsFollowsTheSplitAndAddsDbmReferences) {
  registry::Registry r{":memory:"};
  for (const auto& rec : test::trainerCollection(1)) {
    r.importRecording(csvOf(rec.recording), rec.name, rec.name == "task_0_ref" ? Split::kTest : Split::kTrain);
  }
  TrainingSpec s = smallSpec(DetectionMethod::kTbm);
  s.split = Split::kTrain;
  EXPECT_EQ(selectRecordings(s, r).size(), 3u);  // TBM: the train split only
  s.method = DetectionMethod::kDbm;
  const auto infos = selectRecordings(s, r);
  ASSERT_EQ(infos.size(), 4u);  // DBM: plus the reference from the test split
  EXPECT_EQ(infos.back().name, "task_0_ref");
  // Explicit ids: DBM adds the references they name as well, so StartTraining and the job agree.
  s.recording_ids = {r.recordingByName("task_0_control")->id};
  const auto named = selectRecordings(s, r);
  ASSERT_EQ(named.size(), 2u);
  EXPECT_EQ(named[0].name, "task_0_control");
  EXPECT_EQ(named[1].name, "task_0_ref");
  s.method = DetectionMethod::kTbm;
  EXPECT_EQ(selectRecordings(s, r).size(), 1u);
}

}  // namespace
}  // namespace cep::trainer
