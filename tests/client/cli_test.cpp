// End-to-end tests of build/bin/cep: run the real executable on real files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "cep/core/changepoints.hpp"
#include "cep/core/feature_extractor.hpp"
#include "cep/core/model_artifact.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/io/recording_file.hpp"
#include "cep/io/artifact_file.hpp"
#include "support/cli_run.hpp"
#include "support/test_model.hpp"

namespace cep {
namespace {

namespace fs = std::filesystem;

const fs::path kSamples = fs::path(CEP_SOURCE_DIR) / "data" / "samples";

using test::CliRun;
using test::slurp;
using test::splitCsv;

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = test::freshTestDir("cep_cli_test"); }
  void TearDown() override { fs::remove_all(dir_); }

  CliRun cep(const std::string& args) const { return test::runCli(fs::path(CEP_BIN_DIR) / "cep", args, dir_); }

  fs::path dir_;
};


TEST_F(CliTest, FeaturesWritesOneExactRowPerFullWindow) {
  const fs::path rec_path = kSamples / "control_contact.csv";
  const fs::path out = dir_ / "f.csv";
  const CliRun r = cep("features --recording " + rec_path.string() + " --out " + out.string() + " --window 40 --lag 5");
  ASSERT_EQ(r.exit_code, 0) << r.err;

  const Recording rec = cep::io::readRecordingFile(rec_path);
  FeatureConfig cfg;
  cfg.window = 40;
  cfg.lag = 5;
  cfg.sample_rate_hz = rec.sampleRateHz();
  const FeatureMatrix expected = extractFeatures(rec, cfg);

  std::ifstream in(out);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  const auto header = splitCsv(line);
  ASSERT_EQ(header.size(), 185u);
  EXPECT_EQ(header[0], "t");
  EXPECT_EQ(header[1], "mean_tau1");
  EXPECT_EQ(std::vector<std::string>(header.begin() + 1, header.end()), featureNames(rec.channels));
  std::size_t row = 0;
  while (std::getline(in, line)) {
    const auto cells = splitCsv(line);
    ASSERT_EQ(cells.size(), 185u) << "row " << row;
    EXPECT_EQ(std::stod(cells[0]), rec.frames[row + cfg.window - 1].t);  // first row is sample N-1
    for (std::size_t c = 0; c < 184; ++c) {
      EXPECT_EQ(std::stod(cells[c + 1]), expected(row, c)) << "row " << row << " " << header[c + 1];
    }
    ++row;
  }
  EXPECT_EQ(row, rec.frames.size() - cfg.window + 1);
}

TEST_F(CliTest, FeaturesRejectsAMalformedRecordingNamingFileAndLine) {
  const fs::path bad = dir_ / "bad.csv";
  std::ofstream(bad) << "t,tau1\n0,1\n0.002,x\n";
  const CliRun r = cep("features --recording " + bad.string() + " --out " + (dir_ / "f.csv").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("bad.csv:3"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("tau1"), std::string::npos) << r.err;
}

TEST_F(CliTest, ChangepointsPrintsTheOptimalIndices) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<double> d;
  for (int i = 0; i < 600; ++i) d.push_back((i >= 200 && i < 350 ? 6.0 : 1.0) * n(rng));
  const fs::path series = dir_ / "d.csv";
  {
    std::ofstream s(series);
    s << "distance\n";
    s.precision(17);
    for (double v : d) s << v << '\n';
  }
  const CliRun r = cep("changepoints --series " + series.string() + " --count 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::stringstream got(r.out);
  std::vector<std::size_t> cps;
  for (std::size_t v; got >> v;) cps.push_back(v);
  EXPECT_EQ(cps, findChangepoints(d, 2).changepoints);
  ASSERT_EQ(cps.size(), 2u);
  EXPECT_NEAR(static_cast<double>(cps[0]), 200.0, 5.0);
  EXPECT_NEAR(static_cast<double>(cps[1]), 350.0, 5.0);
}

TEST_F(CliTest, ChangepointsRejectsBadSeries) {
  const fs::path series = dir_ / "d.csv";
  std::ofstream(series) << "1\n2\nabc\n4\n";
  CliRun r = cep("changepoints --series " + series.string() + " --count 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("d.csv:3"), std::string::npos) << r.err;
  std::ofstream(series, std::ios::trunc) << "1.2.3\n2\n3\n";  // a malformed first value is not a header
  r = cep("changepoints --series " + series.string() + " --count 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("d.csv:1"), std::string::npos) << r.err;
  std::ofstream(series, std::ios::trunc) << "1\n2\n3\n";
  r = cep("changepoints --series " + series.string() + " --count 1");  // too short for min length 10
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_FALSE(r.err.empty());
}

TEST_F(CliTest, DetectFindsTheContactEventsWithAFittedTbm) {
  const CliRun r = cep("detect --recording " + (kSamples / "control_contact.csv").string() + " --free-air " +
                    (kSamples / "free_air_1.csv").string() + " --free-air " + (kSamples / "free_air_2.csv").string() +
                    " --flags-out " + (dir_ / "flags.csv").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::stringstream s(r.out);
  std::string line;
  std::getline(s, line);
  EXPECT_EQ(line, "event,begin,end,t_begin,t_end,duration_s");
  std::size_t events = 0;
  while (std::getline(s, line)) ++events;
  const Recording rec = cep::io::readRecordingFile(kSamples / "control_contact.csv");
  EXPECT_GE(events, std::stoul(*rec.meta("contacts")));
  EXPECT_TRUE(fs::exists(dir_ / "flags.csv"));
}

// --terms adds the DBM distance's term per dimension; on every row they sum to the distance.
TEST_F(CliTest, DetectTermsSumToTheDistanceOnEveryRow) {
  const Recording rec = cep::io::readRecordingFile(kSamples / "control_contact.csv");
  const fs::path flags = dir_ / "terms.csv";
  const CliRun r = cep("detect --recording " + (kSamples / "control_contact.csv").string() + " --reference " +
                       (kSamples / "free_air_1.csv").string() + " --method dbm --contacts " + *rec.meta("contacts") +
                       " --flags-out " + flags.string() + " --terms");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::stringstream s(slurp(flags));
  std::string line;
  std::getline(s, line);
  const auto header = splitCsv(line);
  ASSERT_EQ(header.size(), 3 + kDistanceDimCount) << line;
  EXPECT_EQ(header[2], "distance");
  EXPECT_EQ(header[3], "d_px");
  EXPECT_EQ(header.back(), "d_q7");
  std::size_t rows = 0;
  double largest = 0.0;
  while (std::getline(s, line)) {
    const auto cells = splitCsv(line);
    ASSERT_EQ(cells.size(), header.size()) << line;
    const double d = std::stod(cells[2]);
    double sum = 0.0;
    for (std::size_t k = 3; k < cells.size(); ++k) sum += std::stod(cells[k]);
    ASSERT_NEAR(sum, d, 1e-9 * std::max(1.0, d)) << "row " << rows;
    largest = std::max(largest, d);
    ++rows;
  }
  EXPECT_EQ(rows, rec.frames.size());
  EXPECT_GT(largest, 0.0);
  // TBM has no distance; without --flags-out the terms have nowhere to go.
  const CliRun tbm =
      cep("detect --recording " + (kSamples / "control_contact.csv").string() + " --free-air " +
          (kSamples / "free_air_1.csv").string() + " --method tbm --flags-out " + flags.string() + " --terms");
  EXPECT_EQ(tbm.exit_code, 2);
  EXPECT_NE(tbm.err.find("--terms needs the DBM"), std::string::npos) << tbm.err;
  const CliRun nowhere = cep("detect --recording " + (kSamples / "control_contact.csv").string() + " --reference " +
                             (kSamples / "free_air_1.csv").string() + " --method dbm --contacts 1 --terms");
  EXPECT_EQ(nowhere.exit_code, 2);
  EXPECT_NE(nowhere.err.find("--terms needs --flags-out"), std::string::npos) << nowhere.err;
}

TEST_F(CliTest, DetectWithoutADetectorSourceExplainsWhatIsMissing) {
  const CliRun r = cep("detect --recording " + (kSamples / "control_contact.csv").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--free-air"), std::string::npos) << r.err;
}

TEST_F(CliTest, DemoRunsEndToEndAndInspectReadsItsModel) {
  const fs::path out = dir_ / "demo";
  const CliRun r = cep("demo --samples " + kSamples.string() + " --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  EXPECT_NE(r.out.find("all: instance accuracy"), std::string::npos) << r.out;
  ASSERT_TRUE(fs::exists(out / "model.cepmodel"));
  const CliRun i = cep("inspect --model " + (out / "model.cepmodel").string());
  ASSERT_EQ(i.exit_code, 0) << i.err;
  EXPECT_NE(i.out.find("method           tbm"), std::string::npos) << i.out;
  EXPECT_NE(i.out.find("features         184"), std::string::npos) << i.out;
  EXPECT_NE(i.out.find("classifier input sensors"), std::string::npos) << i.out;

  // A flipped byte is caught by the checksum, with a clear message and no crash.
  std::string bytes = slurp(out / "model.cepmodel");
  bytes[bytes.size() / 2] ^= 0x04;
  std::ofstream(out / "bad.cepmodel", std::ios::binary) << bytes;
  const CliRun bad = cep("inspect --model " + (out / "bad.cepmodel").string());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("checksum mismatch"), std::string::npos) << bad.err;
}

TEST_F(CliTest, InspectShowsTheDbmThresholdAndRelativeTolerance) {
  ModelArtifact a = test::trainedTestArtifact(DetectionMethod::kDbm);
  a.dbm.emplace(a.dbm->channels(), a.dbm->scales(), a.dbm->threshold(), 0.1);
  cep::io::saveArtifactFile(a, dir_ / "dbm.cepmodel");
  const CliRun i = cep("inspect --model " + (dir_ / "dbm.cepmodel").string());
  ASSERT_EQ(i.exit_code, 0) << i.err;
  EXPECT_NE(i.out.find("method           dbm"), std::string::npos) << i.out;
  EXPECT_NE(i.out.find(", relative tolerance = 0.1\n"), std::string::npos) << i.out;
}

TEST_F(CliTest, SeparabilityReportsTheBestRuleAndTheHeldOutFigure) {
  const fs::path report = dir_ / "sep.md";
  const CliRun r = cep("separability --recordings " + kSamples.string() + " --out " + report.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("## task_contact (A) vs control_contact (B)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("leave-one-recording-out"), std::string::npos);
  EXPECT_EQ(slurp(report), r.out);  // the markdown file holds the same report
  const CliRun bad = cep("separability --recordings " + (dir_ / "absent").string());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("not a directory"), std::string::npos) << bad.err;
}

// With --motion-features the planned-motion features against each recording's reference run
// are searched too; a recording whose reference is missing is named.
TEST_F(CliTest, SeparabilitySearchesThePlannedMotionFeaturesAgainstTheReferences) {
  const CliRun r = cep("separability --recordings " + kSamples.string() +
                       " --classes control_contact,collision --top 200 --motion-features");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"`plan_speed`", "`plan_work`", "`plan_cos`", "`deviation_work`"})
    EXPECT_NE(r.out.find(name), std::string::npos) << name << "\n" << r.out;
  EXPECT_NE(r.out.find("each of the 188 window features"), std::string::npos) << r.out;
  const CliRun plain = cep("separability --recordings " + kSamples.string() + " --classes control_contact,collision");
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_EQ(plain.out.find("plan_work"), std::string::npos);
  const fs::path data = dir_ / "no_reference";
  fs::create_directories(data);
  for (const char* f : {"free_air_2.csv", "control_contact.csv"}) fs::copy_file(kSamples / f, data / f);
  const CliRun bad =
      cep("separability --recordings " + data.string() + " --classes control_contact,collision --motion-features");
  EXPECT_EQ(bad.exit_code, 2) << bad.out;
  EXPECT_NE(bad.err.find("control_contact.csv: its reference 'free_air_1.csv' is not a file of"), std::string::npos)
      << bad.err;
}

// A reference run with the task's own contacts (role: reference) is not an example of its kind.
TEST_F(CliTest, AnalysesLeaveTaskReferencesOut) {
  const fs::path data = dir_ / "with_reference";
  fs::create_directories(data);
  for (const auto& f : fs::directory_iterator(kSamples)) {
    if (f.path().extension() == ".csv") fs::copy_file(f.path(), data / f.path().filename());
  }
  std::string text = slurp(kSamples / "task_contact.csv");
  text.insert(text.find("# seed:"), "# role: reference\n");
  std::ofstream(data / "task_contact_ref.csv") << text;
  for (const char* command : {"stats", "separability"}) {
    const CliRun r = cep(std::string(command) + " --recordings " + data.string());
    ASSERT_EQ(r.exit_code, 0) << command << ": " << r.err;
    const std::string all = r.out + r.err;
    EXPECT_NE(all.find("task_contact_ref.csv: skipped (the reference run of its task)"), std::string::npos) << command << ": " << all;
    EXPECT_EQ(all.find("task_contact_ref.csv (task_contact)"), std::string::npos) << command;
  }
}

TEST_F(CliTest, StatsListsResidualsPerRecording) {
  const CliRun r = cep("stats --recordings " + kSamples.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("| free_air_1.csv | free_air | 7000 |"), std::string::npos) << r.out;
  const fs::path empty = dir_ / "empty";
  fs::create_directories(empty);
  EXPECT_EQ(cep("stats --recordings " + empty.string()).exit_code, 2);
}

TEST_F(CliTest, ReportsReadEveryCsvAndTakeSplitsFromTheManifestElseTheMetadata) {
  const fs::path data = dir_ / "mixed";
  fs::create_directories(data);
  for (const char* name : {"free_air_1.csv", "free_air_2.csv", "control_contact.csv"}) {
    fs::copy_file(kSamples / name, data / name);
  }
  // collision.csv, not in the manifest, says its split itself.
  std::string collision = slurp(kSamples / "collision.csv");
  ASSERT_EQ(collision.find("# split:"), std::string::npos);
  collision.insert(0, "# split: test\n");
  std::ofstream(data / "collision.csv") << collision;
  // The manifest names two files; the others are read too, their split from their metadata.
  std::ofstream(data / "manifest.json")
      << R"({"recordings": [{"file": "free_air_1.csv", "split": "train"}, {"file": "control_contact.csv", "split": "test"}]})";
  const CliRun r = cep("stats --recordings " + data.string() + " --split test");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("control_contact.csv (control_contact)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("free_air_1.csv: skipped (split train)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("collision.csv (collision)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("free_air_2.csv: skipped (split none)"), std::string::npos) << r.err;
  // --split is train or test.
  const CliRun bogus = cep("stats --recordings " + data.string() + " --split bogus");
  EXPECT_NE(bogus.exit_code, 0);
  EXPECT_NE(bogus.err.find("bogus"), std::string::npos) << bogus.err;
  std::ofstream(data / "manifest.json") << R"({"recordings": [{"file": "gone.csv"}]})";
  const CliRun gone = cep("stats --recordings " + data.string());
  EXPECT_EQ(gone.exit_code, 2);
  EXPECT_NE(gone.err.find("gone.csv does not exist"), std::string::npos) << gone.err;
}

TEST_F(CliTest, UnknownOptionIsAUsageError) {
  const CliRun r = cep("features --recording x.csv --bogus");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_FALSE(r.err.empty());
}

}  // namespace
}  // namespace cep
