#include "cep/core/model_artifact.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cep/core/error.hpp"
#include "cep/core/fast_svm_predictor.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/sha256.hpp"
#include "support/test_model.hpp"

namespace cep {
namespace {

using nlohmann::json;

const ModelArtifact& tbmArtifact() {
  static const ModelArtifact a = test::trainedTestArtifact(DetectionMethod::kTbm);
  return a;
}

const ModelArtifact& dbmArtifact() {
  static const ModelArtifact a = test::trainedTestArtifact(DetectionMethod::kDbm);
  return a;
}

std::string payloadOf(const std::string& bytes) { return bytes.substr(bytes.find('\n') + 1); }

std::string withPayload(const std::string& payload, int format = ModelArtifact::kFormatVersion) {
  return "CEP-MODEL-ARTIFACT " + std::to_string(format) + " " + std::to_string(payload.size()) + " " +
         sha256Hex(payload) + "\n" + payload;
}

std::string editedJson(const std::function<void(json&)>& edit) {
  json j = json::parse(payloadOf(serializeArtifact(tbmArtifact())));
  edit(j);
  return withPayload(j.dump());
}

void expectModelError(const std::string& bytes, const std::string& phrase) {
  try {
    parseArtifact(bytes, "test.cepmodel");
    FAIL() << "expected ModelError containing '" << phrase << "'";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find(phrase), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("test.cepmodel"), std::string::npos) << e.what();
  }
}

TEST(ModelArtifact, RoundTripReproducesEveryField) {
  for (const ModelArtifact* a : {&tbmArtifact(), &dbmArtifact()}) {
    const std::string bytes = serializeArtifact(*a);
    const ModelArtifact back = parseArtifact(bytes);
    EXPECT_TRUE(back == *a);
    EXPECT_EQ(serializeArtifact(back), bytes);  // deterministic, bit-for-bit doubles
  }
}

TEST(ModelArtifact, RoundTripPredictsIdentically) {
  const ModelArtifact back = parseArtifact(serializeArtifact(tbmArtifact()));
  const FastSvmPredictor p1(tbmArtifact().svm);
  const FastSvmPredictor p2(back.svm);
  auto w1 = p1.makeWorkspace();
  auto w2 = p2.makeWorkspace();
  const auto classes = static_cast<std::size_t>(p1.classCount());
  std::vector<double> x(p1.featureCount()), pr1(classes), pr2(classes);
  for (int trial = 0; trial < 50; ++trial) {
    for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::sin(0.37 * static_cast<double>(trial * 191 + i));
    EXPECT_EQ(p1.predictProbability(x, w1, pr1), p2.predictProbability(x, w2, pr2));
    // Same model data; only the kernel's summation order may differ with memory alignment.
    for (std::size_t k = 0; k < classes; ++k) EXPECT_NEAR(pr1[k], pr2[k], 1e-12);
  }
}

TEST(ModelArtifact, HeaderStatesFormatLengthAndChecksum) {
  const std::string bytes = serializeArtifact(tbmArtifact());
  const std::string payload = payloadOf(bytes);
  EXPECT_EQ(bytes.substr(0, bytes.find('\n')),
            "CEP-MODEL-ARTIFACT 1 " + std::to_string(payload.size()) + " " + sha256Hex(payload));
  EXPECT_EQ(artifactChecksum(bytes), sha256Hex(bytes));
}

TEST(ModelArtifact, RejectsWhatIsNotAnArtifact) {
  expectModelError("", "not a CEP model artifact");
  expectModelError("hello\nworld", "not a CEP model artifact");
  expectModelError("CEP-MODEL-ARTIFACT 1 x\n{}", "malformed header");
}

TEST(ModelArtifact, RejectsUnsupportedFormatVersion) {
  const std::string payload = payloadOf(serializeArtifact(tbmArtifact()));
  expectModelError(withPayload(payload, 2), "format version 2 is not supported");
  expectModelError(withPayload(payload, 0), "format version 0");
}

TEST(ModelArtifact, RejectsTruncatedAndTrailingData) {
  const std::string bytes = serializeArtifact(tbmArtifact());
  expectModelError(bytes.substr(0, bytes.size() - 10), "truncated");
  expectModelError(bytes + "x", "trailing data");
}

TEST(ModelArtifact, RejectsCorruptPayload) {
  std::string bytes = serializeArtifact(tbmArtifact());
  bytes[bytes.size() / 2] ^= 0x01;
  expectModelError(bytes, "checksum mismatch");
}

TEST(ModelArtifact, AnySingleByteCorruptionIsRejectedWithoutCrash) {
  const std::string bytes = serializeArtifact(tbmArtifact());
  for (std::size_t pos = 0; pos < bytes.size(); pos += bytes.size() / 257 + 1) {
    std::string bad = bytes;
    bad[pos] = static_cast<char>(bad[pos] ^ 0x20);
    EXPECT_THROW(parseArtifact(bad), ModelError) << "byte " << pos;
  }
}

TEST(ModelArtifact, RejectsMalformedJsonWithValidChecksum) {
  expectModelError(withPayload("{\"method\": "), "not valid JSON");
}

TEST(ModelArtifact, NamesTheMissingOrIllTypedField) {
  expectModelError(editedJson([](json& j) { j.erase("svm"); }), "missing field /svm");
  expectModelError(editedJson([](json& j) { j["features"].erase("lag"); }), "missing field /features/lag");
  expectModelError(editedJson([](json& j) { j["features"]["window"] = "85"; }), "/features/window");
  expectModelError(editedJson([](json& j) { j["method"] = "magic"; }), "/method 'magic'");
  expectModelError(editedJson([](json& j) { j["svm"]["support_vectors"][3][5] = "x"; }), "/svm/support_vectors/3/5");
  expectModelError(editedJson([](json& j) { j["tbm"]["mean"].erase(0); }), "/tbm/mean");
  expectModelError(editedJson([](json& j) { j["channels"].push_back("tau9"); }), "unknown channel 'tau9'");
}

TEST(ModelArtifact, RejectsInconsistentContent) {
  expectModelError(editedJson([](json& j) { j["feature_names"][0] = "mean_x"; }), "feature names do not match");
  expectModelError(editedJson([](json& j) { j["normalizer"]["min"].erase(0); }), "/normalizer");
  expectModelError(editedJson([](json& j) { j["svm"]["rho"].erase(0); }), "rho");
  expectModelError(editedJson([](json& j) { j["svm"]["n_sv"][0] = 0; }), "n_sv");
  expectModelError(editedJson([](json& j) { j["svm"]["label"][0] = 9; }), "not a contact class id");
  expectModelError(editedJson([](json& j) { j.erase("tbm"); }), "needs a threshold detector");
  expectModelError(editedJson([](json& j) { j["svm"]["prob_a"] = json::array(); }), "not a probability model");
  expectModelError(editedJson([](json& j) { j["features"]["window"] = 2; }), "/features");
  // A huge declared size is refused before anything is allocated for it.
  expectModelError(editedJson([](json& j) { j["svm"]["n_features"] = 1ull << 60; }), "/svm/n_features");
}

TEST(ModelArtifact, DbmModelMustNotPredictTaskContact) {
  ModelArtifact a = dbmArtifact();
  a.svm.label[0] = toId(ContactClass::kTaskContact);
  EXPECT_THROW(a.validate(), ModelError);
  EXPECT_THROW(serializeArtifact(a), ModelError);
}

TEST(ModelArtifact, ClassifierInputRoundTripsAndDefaultsToSensors) {
  ModelArtifact a = dbmArtifact();
  a.classifier_input = ClassifierInput::kDeviation;
  const std::string bytes = serializeArtifact(a);
  EXPECT_EQ(json::parse(payloadOf(bytes))["classifier_input"], "deviation");
  const ModelArtifact back = parseArtifact(bytes);
  EXPECT_EQ(back.classifier_input, ClassifierInput::kDeviation);
  EXPECT_FALSE(back == dbmArtifact());  // the input is part of the model
  // Artifacts written before the field existed read as the sensors.
  json j = json::parse(payloadOf(serializeArtifact(dbmArtifact())));
  EXPECT_EQ(j["classifier_input"], "sensors");
  j.erase("classifier_input");
  EXPECT_EQ(parseArtifact(withPayload(j.dump())).classifier_input, ClassifierInput::kSensors);
  expectModelError(editedJson([](json& x) { x["classifier_input"] = "residual"; }),
                   "/classifier_input 'residual' is not one of sensors, deviation, tau_deviation");
  expectModelError(editedJson([](json& x) { x["classifier_input"] = 1; }), "/classifier_input is not a string");
}

// The DBM relative tolerance is part of the model; an artifact without it reads as 0 (SPEC), and
// a SPEC-distance model's artifact does not mention it.
TEST(ModelArtifact, DbmRelativeToleranceRoundTripsAndDefaultsToZero) {
  ModelArtifact a = dbmArtifact();
  a.dbm.emplace(a.dbm->channels(), a.dbm->scales(), a.dbm->threshold(), 0.1);
  const std::string bytes = serializeArtifact(a);
  EXPECT_EQ(json::parse(payloadOf(bytes))["dbm"]["relative_tolerance"], 0.1);
  const ModelArtifact back = parseArtifact(bytes);
  EXPECT_EQ(back.dbm->relativeTolerance(), 0.1);
  EXPECT_TRUE(back == a);
  EXPECT_FALSE(back == dbmArtifact());
  json j = json::parse(payloadOf(serializeArtifact(dbmArtifact())));
  EXPECT_FALSE(j["dbm"].contains("relative_tolerance"));
  EXPECT_EQ(parseArtifact(withPayload(j.dump())).dbm->relativeTolerance(), 0.0);
  j["dbm"]["relative_tolerance"] = -1.0;
  try {
    parseArtifact(withPayload(j.dump()));
    FAIL() << "a negative relative tolerance was read";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("relative tolerance"), std::string::npos) << e.what();
  }
  j["dbm"]["relative_tolerance"] = "0.1";
  EXPECT_THROW(parseArtifact(withPayload(j.dump())), ModelError);
}

TEST(ModelArtifact, DeviationInputNeedsAReferenceRun) {
  ModelArtifact a = tbmArtifact();
  a.classifier_input = ClassifierInput::kDeviation;
  try {
    a.validate();
    FAIL() << "a TBM model with deviation input validated";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("needs a reference run"), std::string::npos) << e.what();
  }
  expectModelError(editedJson([](json& x) { x["classifier_input"] = "deviation"; }), "needs a reference run");
  expectModelError(editedJson([](json& x) { x["classifier_input"] = "tau_deviation"; }),
                   "classifier input 'tau_deviation' needs a reference run");
}

// The planned-motion features are part of the model; an artifact without the field reads as
// without them, and a model without them does not mention it.
TEST(ModelArtifact, MotionFeaturesRoundTripAndNeedAReferenceRun) {
  const ModelArtifact a = test::motionTestArtifact();
  const std::string bytes = serializeArtifact(a);
  const json j = json::parse(payloadOf(bytes));
  EXPECT_EQ(j["motion_features"], true);
  EXPECT_EQ(j["feature_names"].back(), "deviation_work");
  const ModelArtifact back = parseArtifact(bytes);
  EXPECT_TRUE(back.motion_features);
  EXPECT_TRUE(back == a);
  EXPECT_FALSE(json::parse(payloadOf(serializeArtifact(dbmArtifact()))).contains("motion_features"));
  // Names without the motion block, or the flag without the names, do not validate.
  ModelArtifact no_flag = a;
  no_flag.motion_features = false;
  EXPECT_THROW(no_flag.validate(), ModelError);
  ModelArtifact tbm = tbmArtifact();
  tbm.motion_features = true;
  tbm.feature_names = classifierFeatureNames(tbm.channels, true);
  try {
    tbm.validate();
    FAIL() << "a TBM model with planned-motion features validated";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("planned-motion features need a reference run"), std::string::npos)
        << e.what();
  }
  json bad = j;
  bad["motion_features"] = "yes";
  expectModelError(withPayload(bad.dump()), "/motion_features must be true or false");
}

TEST(ClassifierInput, NamesRoundTrip) {
  for (auto c : {ClassifierInput::kSensors, ClassifierInput::kDeviation, ClassifierInput::kTauDeviation})
    EXPECT_EQ(parseClassifierInput(toString(c)), c);
  EXPECT_EQ(deviationOf(ClassifierInput::kDeviation), DeviationOf::kTorqueAndWrench);
  EXPECT_EQ(deviationOf(ClassifierInput::kTauDeviation), DeviationOf::kTorque);
  EXPECT_FALSE(parseClassifierInput("Deviation").has_value());
  EXPECT_FALSE(parseClassifierInput("").has_value());
}

TEST(DetectionMethod, NamesRoundTrip) {
  for (auto m : {DetectionMethod::kTbm, DetectionMethod::kDbm, DetectionMethod::kHybrid}) {
    EXPECT_EQ(parseDetectionMethod(toString(m)), m);
  }
  EXPECT_FALSE(parseDetectionMethod("TBM").has_value());
}

}  // namespace
}  // namespace cep
