// End-to-end tests of build/bin/cep-trainer: run the real executable on recordings written to a
// temporary directory and a real SQLite registry file, then check its output and the registry.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cep/core/model_artifact.hpp"
#include "cep/core/motion_features.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/registry/registry.hpp"
#include "cep/io/recording_file.hpp"
#include "cep/io/artifact_file.hpp"
#include "support/cli_run.hpp"
#include "trainer/trainer_test_data.hpp"

namespace cep {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

/// A tiny grid on the small synthetic collection: a training run takes a few seconds.
const std::string kFast =
    " --folds 3 --log2-c 1,5 --log2-gamma -7,-3 --stride 6 --window 40 --kappa 5 --split all --threads 2 ";

using test::CliRun;
using test::slurp;
using test::splitCsv;

void spit(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f << text;
  ASSERT_TRUE(f.good()) << p;
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> v;
  std::istringstream s(text);
  std::string line;
  while (std::getline(s, line)) v.push_back(line);
  return v;
}


class TrainerCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::freshTestDir("cep_trainer_cli_test");
    db_ = dir_ / "registry.db";
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// Runs cep-trainer with `args` (stdout and stderr to files, so stderr is not a terminal).
  CliRun trainer(const std::string& args) const {
    return test::runCli(fs::path(CEP_BIN_DIR) / "cep-trainer", args, dir_);
  }
  /// Same with `--registry db_` first.
  CliRun reg(const std::string& args) const { return trainer("--registry " + db_.string() + " " + args); }

  /// Writes the synthetic collection (those recordings `keep` accepts) as DIR/<name>.csv.
  fs::path writeCollection(const std::string& sub,
                           const std::function<bool(const std::string&)>& keep = [](const std::string&) { return true; }) {
    const fs::path d = dir_ / sub;
    fs::create_directories(d);
    for (const auto& nr : test::trainerCollection()) {
      if (keep(nr.name)) cep::io::writeRecordingFile(nr.recording, d / (nr.name + ".csv"));
    }
    return d;
  }

  static std::string where(const CliRun& r) { return "stdout:\n" + r.out + "\nstderr:\n" + r.err; }

  fs::path dir_;
  fs::path db_;
};

// --- import ------------------------------------------------------------------------------------

TEST_F(TrainerCliTest, ImportStoresRecordingsWithManifestSplitsAndTaskReferences) {
  const fs::path recs = writeCollection("recs");
  // task_0 goes to train, task_1 to test (cep-sim dataset manifest).
  json manifest = {{"recordings", json::array()}};
  for (const auto& nr : test::trainerCollection()) {
    manifest["recordings"].push_back(
        {{"file", nr.name + ".csv"}, {"split", nr.name.rfind("task_0", 0) == 0 ? "train" : "test"}});
  }
  spit(recs / "manifest.json", manifest.dump(2));

  const CliRun r = reg("import --recordings " + recs.string());
  ASSERT_EQ(r.exit_code, 0) << where(r);
  EXPECT_NE(r.out.find("imported 8 recordings into " + db_.string()), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(0 already there, 0 rejected)"), std::string::npos) << r.out;

  {
    registry::Registry db(db_);
    const auto all = db.listRecordings();
    ASSERT_EQ(all.size(), 8u);
    for (const auto& info : all) {
      EXPECT_EQ(toString(info.split), info.name.rfind("task_0", 0) == 0 ? "train" : "test") << info.name;
      const bool free_air = info.name.find("_ref") != std::string::npos;
      EXPECT_EQ(info.kind ? toString(*info.kind) : "", free_air ? "free_air" : info.name.substr(7) == "task" ? "task_contact"
                                                : info.name.substr(7) == "control" ? "control_contact"
                                                                                    : "collision")
          << info.name;
      EXPECT_EQ(info.has_ground_truth, !free_air) << info.name;
    }
    // The contact recordings name their free-air run as reference: it becomes the task's reference.
    for (const std::string task : {"task_0", "task_1"}) {
      const auto ref = db.recordingByName(task + "_ref");
      ASSERT_TRUE(ref);
      ASSERT_TRUE(db.taskReference(task)) << task;
      EXPECT_EQ(*db.taskReference(task), ref->id) << task;
    }
  }
  // `recordings` shows the splits as well.
  const CliRun list = reg("recordings");
  ASSERT_EQ(list.exit_code, 0) << where(list);
  EXPECT_EQ(lines(list.out).size(), 1u + 8u) << list.out;
  for (const auto& line : lines(list.out)) {
    if (line.find("task_0_control") != std::string::npos) {
      EXPECT_NE(line.find(" train "), std::string::npos) << line;
    }
    if (line.find("task_1_control") != std::string::npos) {
      EXPECT_NE(line.find(" test "), std::string::npos) << line;
    }
  }

  // Importing the same files again stores nothing new.
  const CliRun again = reg("import --recordings " + recs.string());
  ASSERT_EQ(again.exit_code, 0) << where(again);
  EXPECT_NE(again.out.find("imported 0 recordings"), std::string::npos) << again.out;
  EXPECT_NE(again.out.find("(8 already there, 0 rejected)"), std::string::npos) << again.out;
  registry::Registry db(db_);
  EXPECT_EQ(db.listRecordings().size(), 8u);
}

TEST_F(TrainerCliTest, ImportRejectsAMalformedCsvWithFileAndLineAndStoresNothingOfIt) {
  const fs::path recs = writeCollection("recs", [](const std::string& n) { return n.rfind("task_0", 0) == 0; });
  const fs::path bad = recs / "bad.csv";
  spit(bad, "# kind: free_air\nt,tau1\n0,1.5\n0.004,abc\n0.008,1.25\n");  // line 4: non-numeric cell

  const CliRun r = reg("import --recordings " + recs.string());
  EXPECT_EQ(r.exit_code, 1) << where(r);
  std::string rejected_line;
  for (const auto& line : lines(r.out)) {
    if (line.rfind("rejected ", 0) == 0) rejected_line = line;
  }
  ASSERT_FALSE(rejected_line.empty()) << where(r);
  EXPECT_EQ(rejected_line.rfind("rejected " + bad.string() + ": ", 0), 0u) << rejected_line;
  EXPECT_NE(rejected_line.find("bad:4:"), std::string::npos) << "reason names file:line: " << rejected_line;
  EXPECT_NE(r.out.find("imported 4 recordings"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("1 rejected"), std::string::npos) << r.out;

  registry::Registry db(db_);
  EXPECT_EQ(db.listRecordings().size(), 4u);
  EXPECT_FALSE(db.recordingByName("bad"));
  // The good ones were imported, with their task reference.
  ASSERT_TRUE(db.taskReference("task_0"));
  EXPECT_EQ(*db.taskReference("task_0"), db.recordingByName("task_0_ref")->id);
}

// --- train, progress, activation -----------------------------------------------------------------

TEST_F(TrainerCliTest, TrainActivatePrintsBothCvTablesActivatesAndReportsProgress) {
  const fs::path recs = writeCollection("recs");
  const CliRun r = reg("train --recordings " + recs.string() + " --method tbm" + kFast + "--activate");
  ASSERT_EQ(r.exit_code, 0) << where(r);
  EXPECT_NE(r.out.find("random windows (thesis-style)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("grouped by recording"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("3-fold CV"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("truth \\ predicted"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("model version 1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("is active"), std::string::npos) << r.out;

  {
    registry::Registry db(db_);
    const auto active = db.activeModel();
    ASSERT_TRUE(active);
    EXPECT_EQ(active->version, 1);
    EXPECT_EQ(active->method, "tbm");
    const auto audit = db.auditLog();
    ASSERT_EQ(audit.size(), 1u);
    EXPECT_EQ(audit[0].action, "activate");
    EXPECT_EQ(audit[0].actor, "cli");
    EXPECT_EQ(audit[0].to_version, 1);
    EXPECT_FALSE(audit[0].from_version);
    const auto jobs = db.listJobs();
    ASSERT_EQ(jobs.size(), 1u);
    EXPECT_EQ(jobs[0].state, registry::JobState::kSucceeded);
    EXPECT_EQ(jobs[0].model_version, std::optional<std::int64_t>(1));
  }

  // stderr is not a terminal: plain "progress  NN.N % stage" lines, never going back, ending at 100.
  EXPECT_EQ(r.err.find('\r'), std::string::npos) << "no redrawn bar when stderr is not a TTY";
  std::vector<double> percents;
  for (const auto& line : lines(r.err)) {
    if (line.rfind("progress", 0) != 0) continue;
    std::istringstream s(line.substr(8));
    double p = -1;
    std::string unit;
    s >> p >> unit;
    ASSERT_FALSE(s.fail()) << line;
    EXPECT_EQ(unit, "%") << line;
    percents.push_back(p);
  }
  ASSERT_GE(percents.size(), 3u) << r.err;
  EXPECT_TRUE(std::is_sorted(percents.begin(), percents.end())) << r.err;
  EXPECT_GE(percents.front(), 0.0);
  EXPECT_DOUBLE_EQ(percents.back(), 100.0) << r.err;
}

TEST_F(TrainerCliTest, ModelsActivateRollbackAndAudit) {
  const fs::path recs = writeCollection("recs");
  const CliRun t1 = reg("train --recordings " + recs.string() + " --method tbm" + kFast + "--activate --quiet");
  ASSERT_EQ(t1.exit_code, 0) << where(t1);
  EXPECT_TRUE(t1.err.find("progress") == std::string::npos) << "--quiet: " << t1.err;
  const CliRun t2 = reg("train --method dbm" + kFast);
  ASSERT_EQ(t2.exit_code, 0) << where(t2);
  EXPECT_NE(t2.out.find("model version 2 is staged"), std::string::npos) << t2.out;

  const CliRun models = reg("models");
  ASSERT_EQ(models.exit_code, 0) << where(models);
  const auto rows = lines(models.out);
  ASSERT_EQ(rows.size(), 3u) << models.out;  // header + 2 models
  EXPECT_EQ(rows[1].rfind("1", 0), 0u) << rows[1];
  EXPECT_NE(rows[1].find("tbm"), std::string::npos) << rows[1];
  EXPECT_NE(rows[1].find("active"), std::string::npos) << rows[1];
  EXPECT_EQ(rows[2].rfind("2", 0), 0u) << rows[2];
  EXPECT_NE(rows[2].find("dbm"), std::string::npos) << rows[2];
  EXPECT_NE(rows[2].find("staged"), std::string::npos) << rows[2];

  const CliRun a = reg("activate 2 --reason \"dbm is better\"");
  ASSERT_EQ(a.exit_code, 0) << where(a);
  EXPECT_NE(a.out.find("model 2 is active"), std::string::npos) << a.out;
  {
    registry::Registry db(db_);
    EXPECT_EQ(db.activeModel()->version, 2);
    EXPECT_EQ(db.model(1)->status, registry::ModelStatus::kRetired);
  }

  const CliRun rb = reg("rollback");
  ASSERT_EQ(rb.exit_code, 0) << where(rb);
  EXPECT_NE(rb.out.find("rolled back: model 1 is active"), std::string::npos) << rb.out;
  {
    registry::Registry db(db_);
    EXPECT_EQ(db.activeModel()->version, 1);
    EXPECT_EQ(db.model(2)->status, registry::ModelStatus::kRetired);
  }

  const CliRun audit = reg("audit");
  ASSERT_EQ(audit.exit_code, 0) << where(audit);
  const auto entries = lines(audit.out);
  ASSERT_EQ(entries.size(), 3u) << audit.out;
  EXPECT_NE(entries[0].find("activate  - -> 1  by cli"), std::string::npos) << entries[0];
  EXPECT_NE(entries[1].find("activate  1 -> 2  by cli: dbm is better"), std::string::npos) << entries[1];
  EXPECT_NE(entries[2].find("rollback  2 -> 1  by cli"), std::string::npos) << entries[2];

  // Model 1 was the first active model: there is nothing before it to roll back to.
  const CliRun rb2 = reg("rollback");
  EXPECT_EQ(rb2.exit_code, 2) << where(rb2);
  EXPECT_NE(rb2.err.find("no model was active before version 1"), std::string::npos) << rb2.err;
  registry::Registry db(db_);
  EXPECT_EQ(db.activeModel()->version, 1);
  EXPECT_EQ(db.auditLog().size(), 3u);
}

// --- show, export ---------------------------------------------------------------------------------

TEST_F(TrainerCliTest, ShowAndExportWriteTheStoredArtifactAndReport) {
  const fs::path recs = writeCollection("recs");
  const CliRun t = reg("train --recordings " + recs.string() + " --method tbm" + kFast + "--quiet");
  ASSERT_EQ(t.exit_code, 0) << where(t);

  registry::ModelInfo info;
  {
    registry::Registry db(db_);
    ASSERT_TRUE(db.model(1));
    info = *db.model(1);
  }
  const CliRun show = reg("show 1");
  ASSERT_EQ(show.exit_code, 0) << where(show);
  EXPECT_NE(show.out.find("model version 1 (tbm, staged)"), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("grouped by recording"), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("artifact sha256 " + info.artifact_sha256), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("trained on 8 recordings"), std::string::npos) << show.out;

  const fs::path artifact = dir_ / "m.cepmodel";
  const fs::path report = dir_ / "r.html";
  const CliRun e = reg("export 1 --out " + artifact.string() + " --report " + report.string());
  ASSERT_EQ(e.exit_code, 0) << where(e);
  ASSERT_TRUE(fs::exists(artifact));
  const ModelArtifact loaded = cep::io::loadArtifactFile(artifact);
  EXPECT_EQ(loaded.method, DetectionMethod::kTbm);
  EXPECT_EQ(loaded.features.window, 40u);
  EXPECT_EQ(loaded.features.lag, 5u);
  const std::string bytes = slurp(artifact);
  EXPECT_EQ(bytes.size(), info.artifact_bytes);
  EXPECT_EQ(artifactChecksum(bytes), info.artifact_sha256) << "the exported file is the registry's artifact";
  const std::string html = slurp(report);
  EXPECT_NE(html.find("<html"), std::string::npos);
}

// --- segments review --------------------------------------------------------------------------------

json windowsOf(const fs::path& db_path, std::int64_t version) {
  registry::Registry db(db_path);
  const auto m = db.model(version);
  if (!m) return json();
  return json::parse(m->metrics_json);
}

TEST_F(TrainerCliTest, ReviewedSegmentsRelabelTheTrainingWindows) {
  const fs::path recs = writeCollection("recs");
  const fs::path seg = dir_ / "seg.csv";
  const CliRun s = trainer("segments --recordings " + recs.string() + " --out " + seg.string());
  ASSERT_EQ(s.exit_code, 0) << where(s);
  EXPECT_NE(s.out.find("--segments " + seg.string()), std::string::npos) << s.out;

  auto rows = lines(slurp(seg));
  ASSERT_GE(rows.size(), 2u);
  EXPECT_EQ(rows[0], "recording,event,begin_sample,end_sample,begin_s,end_s,label");
  std::size_t control_rows = 0;
  std::string edited = rows[0] + "\n";
  for (std::size_t i = 1; i < rows.size(); ++i) {
    auto cells = splitCsv(rows[i]);
    ASSERT_EQ(cells.size(), 7u) << rows[i];
    EXPECT_LT(std::stoul(cells[2]), std::stoul(cells[3])) << rows[i];
    if (cells[0] == "task_0_control") {
      EXPECT_EQ(cells[6], "control_contact") << rows[i];
      cells[6] = "collision";  // the reviewer says: these were collisions
      ++control_rows;
    }
    std::string line;
    for (const auto& c : cells) line += (line.empty() ? "" : ",") + c;
    edited += line + "\n";
  }
  ASSERT_GT(control_rows, 0u) << "TBM detects the control contacts of task_0_control";
  spit(seg, edited);

  // Without the review (registry A) and with it (registry B), same data, same spec.
  const fs::path db_a = dir_ / "a.db", db_b = dir_ / "b.db";
  const CliRun plain = trainer("--registry " + db_a.string() + " train --recordings " + recs.string() +
                               " --method tbm" + kFast + "--quiet");
  ASSERT_EQ(plain.exit_code, 0) << where(plain);
  const CliRun reviewed = trainer("--registry " + db_b.string() + " train --recordings " + recs.string() +
                                  " --method tbm" + kFast + "--quiet --segments " + seg.string());
  ASSERT_EQ(reviewed.exit_code, 0) << where(reviewed);

  const json ma = windowsOf(db_a, 1), mb = windowsOf(db_b, 1);
  ASSERT_TRUE(ma.is_object() && mb.is_object());
  const json& wa = ma["windows"];
  const json& wb = mb["windows"];
  ASSERT_TRUE(wa.contains("collision") && wa.contains("control_contact")) << wa.dump();
  ASSERT_TRUE(wb.contains("collision")) << wb.dump();
  EXPECT_GT(wb["collision"].get<std::size_t>(), wa["collision"].get<std::size_t>()) << wa.dump() << " vs " << wb.dump();
  EXPECT_LT(wb.value("control_contact", std::size_t{0}), wa["control_contact"].get<std::size_t>())
      << wa.dump() << " vs " << wb.dump();
  // Only task_0_control's windows changed class: what control lost, collision gained.
  EXPECT_EQ(wb["collision"].get<std::size_t>() - wa["collision"].get<std::size_t>(),
            wa["control_contact"].get<std::size_t>() - wb.value("control_contact", std::size_t{0}))
      << wa.dump() << " vs " << wb.dump();
  EXPECT_EQ(wb.value("task_contact", std::size_t{0}), wa.value("task_contact", std::size_t{0}));
  bool noted = false;
  for (const auto& r : mb["recordings"]) {
    if (r["name"] == "task_0_control") noted = r["note"].get<std::string>().rfind("labelled from", 0) == 0;
  }
  EXPECT_TRUE(noted) << mb["recordings"].dump();
  registry::Registry db(db_b);
  EXPECT_TRUE(json::parse(db.model(1)->params_json).value("reviewed_segments", false));
}

// --- bad input --------------------------------------------------------------------------------------

TEST_F(TrainerCliTest, EvaluateDumpsVerdictsProbabilitiesAndTheEventFilterSetting) {
  const fs::path recs = writeCollection("recs");
  ASSERT_EQ(reg("train --recordings " + recs.string() + " --method tbm" + kFast + "--quiet").exit_code, 0);
  const fs::path raw = dir_ / "raw", filtered = dir_ / "filtered";
  const CliRun a = reg("evaluate 1 --split all --filter-time-constant 0 --dump " + raw.string());
  ASSERT_EQ(a.exit_code, 0) << where(a);
  EXPECT_NE(a.out.find("strict event accuracy"), std::string::npos) << a.out;
  const CliRun b = reg("evaluate 1 --split all --dump " + filtered.string());
  ASSERT_EQ(b.exit_code, 0) << where(b);
  std::size_t classified = 0;
  for (const auto& entry : fs::directory_iterator(raw)) {
    const auto rows = lines(slurp(entry.path()));
    ASSERT_FALSE(rows.empty());
    ASSERT_EQ(rows[0], "t,detected,verdict,frame_verdict,p_none,p_task_contact,p_control_contact,p_collision,reaction,label,event");
    for (std::size_t i = 1; i < rows.size(); ++i) {
      const auto c = splitCsv(rows[i]);
      ASSERT_EQ(c.size(), 11u) << rows[i];
      EXPECT_EQ(c[2], c[3]) << "--filter-time-constant 0: the verdict is the window's own: " << rows[i];
      const double sum = std::stod(c[4]) + std::stod(c[5]) + std::stod(c[6]) + std::stod(c[7]);
      if (sum == 0.0) continue;  // not classified
      ++classified;
      EXPECT_NEAR(sum, 1.0, 1e-9) << rows[i];
      EXPECT_EQ(c[1], "1") << "only detected frames are classified: " << rows[i];
    }
    // The default filter changes verdicts only where the classifier ran.
    const auto frows = lines(slurp(filtered / entry.path().filename()));
    ASSERT_EQ(frows.size(), rows.size());
    for (std::size_t i = 1; i < rows.size(); ++i) {
      const auto c = splitCsv(rows[i]), f = splitCsv(frows[i]);
      EXPECT_EQ(c[3], f[3]) << "same window verdicts";
      if (c[3] == "none" && std::stod(c[4]) == 0.0) {
        EXPECT_EQ(f[2], "none") << frows[i];
      }
    }
  }
  EXPECT_GT(classified, 100u);
  // The verdicts at onset + 300 ms are counted per class beside the first verdicts.
  EXPECT_NE(b.out.find("verdict at onset + 300 ms right:"), std::string::npos) << b.out;
  const fs::path figures = dir_ / "figures.json";
  ASSERT_EQ(reg("evaluate 1 --split all --json " + figures.string()).exit_code, 0);
  const json fj = json::parse(slurp(figures));
  std::size_t decided = 0;
  for (const auto& [name, e] : fj["events"].items()) {
    ASSERT_TRUE(e.contains("decision_verdict_correct")) << fj.dump();
    EXPECT_LE(e["decision_verdict_correct"].get<std::size_t>(), e["total"].get<std::size_t>()) << name;
    decided += e["decision_verdict_correct"].get<std::size_t>();
  }
  EXPECT_GT(decided, 0u) << fj.dump();
  // Task vs human contact counts a control event called collision as right too: never below the
  // four-class reading of the same verdicts, and equal to it when no control event was called
  // collision.
  if (fj.contains("decision_verdict_correct_task_control_balanced")) {
    ASSERT_TRUE(fj.contains("decision_task_vs_human_balanced")) << fj.dump();
    const double four = fj["decision_verdict_correct_task_control_balanced"].get<double>();
    const double two = fj["decision_task_vs_human_balanced"].get<double>();
    EXPECT_GE(two, four - 1e-12);
    EXPECT_LE(two, 1.0);
    EXPECT_NE(b.out.find("task vs human contact at onset + 300 ms:"), std::string::npos) << b.out;
  }
  // Control vs collision as the stop decision: a collision called collision is right in both
  // readings, a control event called control is right here too (and one called task or none).
  {
    ASSERT_TRUE(fj["events"].contains("control_contact") && fj["events"].contains("collision")) << fj.dump();
    ASSERT_TRUE(fj.contains("decision_control_vs_collision_balanced")) << fj.dump();
    const auto& ctl = fj["events"]["control_contact"];
    const auto& col = fj["events"]["collision"];
    const double four = (ctl["decision_verdict_correct"].get<double>() / ctl["total"].get<double>() +
                         col["decision_verdict_correct"].get<double>() / col["total"].get<double>()) /
                        2.0;
    const double stop = fj["decision_control_vs_collision_balanced"].get<double>();
    EXPECT_GE(stop, four - 1e-12);
    EXPECT_LE(stop, 1.0);
    EXPECT_NE(b.out.find("control vs collision at onset + 300 ms:"), std::string::npos) << b.out;
  }
  // The vote mode of the event filter runs; an unknown mode is refused by the parser.
  const CliRun vote = reg("evaluate 1 --split all --filter-mode vote");
  ASSERT_EQ(vote.exit_code, 0) << where(vote);
  EXPECT_NE(vote.out.find("verdict at onset + 300 ms right:"), std::string::npos);
  EXPECT_NE(reg("evaluate 1 --split all --filter-mode majority").exit_code, 0);
  const CliRun bad = reg("evaluate 1 --split all --filter-time-constant -1");
  EXPECT_NE(bad.exit_code, 0);
  const CliRun delay = reg("evaluate 1 --split all --filter-time-constant 0 --decision-delay 0.1");
  EXPECT_EQ(delay.exit_code, 2) << where(delay);
  EXPECT_NE(delay.err.find("decision_delay_s needs time_constant_s"), std::string::npos) << delay.err;
}

TEST_F(TrainerCliTest, EvaluateSelectsRecordingsBySplitNameAndTaskAndExplainsAnEmptySelection) {
  const fs::path recs = writeCollection("recs");
  ASSERT_EQ(reg("train --recordings " + recs.string() + " --method tbm" + kFast + "--quiet").exit_code, 0);
  // A directory as `cep-sim run` leaves it: no manifest, no split metadata. The default split
  // (test) selects nothing; the error says why and how to replay everything.
  const CliRun none = reg("evaluate 1 --recordings " + recs.string());
  EXPECT_EQ(none.exit_code, 2) << where(none);
  for (const char* hint : {"split test", "8 of split none", "no manifest.json", "cep-sim run", "--split all"}) {
    EXPECT_NE(none.err.find(hint), std::string::npos) << hint << "\n" << where(none);
  }
  const CliRun all = reg("evaluate 1 --recordings " + recs.string() + " --split all");
  ASSERT_EQ(all.exit_code, 0) << where(all);
  EXPECT_NE(all.out.find("on 6 recordings of split all"), std::string::npos) << all.out;  // the free-air runs have no ground truth
  // A recording's own `split` metadata counts when no manifest names it.
  {
    Recording r = io::readRecordingFile(recs / "task_1_control.csv");
    r.setMeta("split", "test");
    io::writeRecordingFile(r, recs / "task_1_control.csv");
  }
  const CliRun by_meta = reg("evaluate 1 --recordings " + recs.string());
  ASSERT_EQ(by_meta.exit_code, 0) << where(by_meta);
  EXPECT_NE(by_meta.out.find("on 1 recordings of split test"), std::string::npos) << by_meta.out;
  // --split is one of test, train, all.
  const CliRun bogus = reg("evaluate 1 --split bogus");
  EXPECT_NE(bogus.exit_code, 0);
  EXPECT_NE(bogus.err.find("bogus"), std::string::npos) << where(bogus);
  // Registry recordings by name (any split) and by task.
  const CliRun named = reg("evaluate 1 --recording task_0_control --recording task_1_collision");
  ASSERT_EQ(named.exit_code, 0) << where(named);
  EXPECT_NE(named.out.find("on 2 recordings named by --recording"), std::string::npos) << named.out;
  EXPECT_NE(named.out.find("task_0_control"), std::string::npos);
  EXPECT_EQ(named.out.find("task_0_collision"), std::string::npos) << named.out;
  const CliRun missing = reg("evaluate 1 --recording no_such_run");
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("--recording no_such_run: no such recording"), std::string::npos) << where(missing);
  const CliRun task = reg("evaluate 1 --split all --task task_1");
  ASSERT_EQ(task.exit_code, 0) << where(task);
  EXPECT_NE(task.out.find("of task task_1"), std::string::npos) << task.out;
  EXPECT_EQ(task.out.find("task_0_"), std::string::npos) << task.out;
  const CliRun no_task = reg("evaluate 1 --split all --task painting");
  EXPECT_EQ(no_task.exit_code, 2);
  EXPECT_NE(no_task.err.find("tasks: task_0 task_1"), std::string::npos) << where(no_task);
  // The event filter's time constant is --filter-time-constant; no option named plain --filter
  // reads like a filter of recordings.
  EXPECT_NE(reg("evaluate 1 --split all --filter 0").exit_code, 0);
  // The decision horizon is a parameter: the printed horizon and the JSON follow it.
  const fs::path figures = dir_ / "h.json";
  const CliRun h = reg("evaluate 1 --split all --decision-horizon 0.15 --json " + figures.string());
  ASSERT_EQ(h.exit_code, 0) << where(h);
  EXPECT_NE(h.out.find("verdict at onset + 150 ms right:"), std::string::npos) << h.out;
  EXPECT_EQ(json::parse(slurp(figures))["decision_horizon_s"].get<double>(), 0.15);
}

TEST_F(TrainerCliTest, TheQualityGateHoldsAWeakModelUntilActivatedByForce) {
  const fs::path recs = writeCollection("recs");
  // A floor no model reaches: the model is published, held, and --activate does not activate it.
  const CliRun t = reg("train --recordings " + recs.string() + " --method tbm" + kFast +
                       "--quiet --min-grouped-recall 1 --activate");
  EXPECT_EQ(t.exit_code, 1) << where(t);
  EXPECT_NE(t.out.find("model version 1 is held by the quality gate (grouped-CV mean recall"), std::string::npos)
      << t.out;
  EXPECT_NE(t.out.find("not activated; activate it anyway with: cep-trainer activate 1 --force"), std::string::npos)
      << t.out;
  const CliRun models = reg("models");
  EXPECT_NE(models.out.find("below the quality floor of 100.00 %"), std::string::npos) << models.out;
  EXPECT_NE(reg("show 1").out.find("held by the quality gate: grouped-CV mean recall"), std::string::npos);
  const CliRun refused = reg("activate 1");
  EXPECT_EQ(refused.exit_code, 2) << where(refused);
  EXPECT_NE(refused.err.find("quality floor"), std::string::npos) << where(refused);
  {
    registry::Registry db(db_);
    EXPECT_FALSE(db.activeModel().has_value());
  }
  const CliRun forced = reg("activate 1 --force --reason \"reviewed by hand\"");
  ASSERT_EQ(forced.exit_code, 0) << where(forced);
  registry::Registry db(db_);
  ASSERT_TRUE(db.activeModel().has_value());
  EXPECT_EQ(db.activeModel()->version, 1);
  EXPECT_NE(db.auditLog().back().reason.find("reviewed by hand"), std::string::npos) << db.auditLog().back().reason;
  EXPECT_NE(reg("train --method tbm --min-grouped-recall 1.5" + kFast).exit_code, 0);  // outside [0, 1]
}

TEST_F(TrainerCliTest, TrainChecksTheSpecAgainstTheRegistryBeforeCreatingAJob) {
  const fs::path recs = writeCollection("recs");
  ASSERT_EQ(reg("import --recordings " + recs.string()).exit_code, 0);
  const CliRun r = reg("train --method tbm --split test --folds 3 --quiet");
  EXPECT_EQ(r.exit_code, 2) << where(r);
  EXPECT_NE(r.err.find("split \"test\" selects no recording"), std::string::npos) << where(r);
  const CliRun folds = reg("train --method tbm --split all --folds 50 --quiet");
  EXPECT_EQ(folds.exit_code, 2) << where(folds);
  EXPECT_NE(folds.err.find("folds must be at most"), std::string::npos) << where(folds);
  registry::Registry db(db_);
  EXPECT_TRUE(db.listJobs().empty()) << "a refused spec leaves no job behind";
}

TEST_F(TrainerCliTest, ImportTakesARecordingsOwnSplitWhenNoManifestNamesIt) {
  const fs::path recs = writeCollection("recs");
  {
    Recording r = io::readRecordingFile(recs / "task_1_control.csv");
    r.setMeta("split", "test");
    io::writeRecordingFile(r, recs / "task_1_control.csv");
  }
  ASSERT_EQ(reg("import --recordings " + recs.string()).exit_code, 0);
  registry::Registry db(db_);
  EXPECT_EQ(db.recordingByName("task_1_control")->split, Split::kTest);
  EXPECT_EQ(db.recordingByName("task_0_control")->split, Split::kUnassigned);
}

TEST_F(TrainerCliTest, DeviationInputToleranceAndMotionFeaturesAreStoredInTheArtifactAndRefusedForTbm) {
  const fs::path recs = writeCollection("recs");
  const CliRun t =
      reg("train --recordings " + recs.string() +
          " --method hybrid --classifier-input deviation --dbm-relative-tolerance 0.1 --motion-features true" + kFast +
          "--quiet");
  ASSERT_EQ(t.exit_code, 0) << where(t);
  const fs::path artifact = dir_ / "m.cepmodel";
  ASSERT_EQ(reg("export 1 --out " + artifact.string()).exit_code, 0);
  const ModelArtifact loaded = cep::io::loadArtifactFile(artifact);
  EXPECT_EQ(loaded.method, DetectionMethod::kHybrid);
  EXPECT_EQ(loaded.classifier_input, ClassifierInput::kDeviation);
  ASSERT_TRUE(loaded.dbm.has_value());
  EXPECT_EQ(loaded.dbm->relativeTolerance(), 0.1);
  EXPECT_TRUE(loaded.motion_features);
  EXPECT_EQ(loaded.feature_names, classifierFeatureNames(loaded.channels, true));
  // The held-out replay runs the deviation model (against each recording's reference), with
  // the default event filter and with collisions at once only in the first 0.2 s of an event.
  for (const std::string extra : {"", " --impact-window 0.2"}) {
    const CliRun ev = reg("evaluate 1 --split all" + extra);
    EXPECT_EQ(ev.exit_code, 0) << where(ev);
    EXPECT_NE(ev.out.find("verdict at onset + 300 ms"), std::string::npos) << where(ev);
  }
  EXPECT_NE(reg("evaluate 1 --split all --impact-window 0").exit_code, 0);
  const CliRun no_filter = reg("evaluate 1 --split all --filter-time-constant 0 --impact-window 0.2");
  EXPECT_EQ(no_filter.exit_code, 2) << where(no_filter);
  EXPECT_NE(no_filter.err.find("impact_window_s needs time_constant_s"), std::string::npos) << no_filter.err;
  const CliRun tbm_motion = reg("train --method tbm --motion-features true" + kFast + "--quiet");
  EXPECT_NE(tbm_motion.exit_code, 0) << where(tbm_motion);
  EXPECT_NE((tbm_motion.out + tbm_motion.err).find("motion_features needs a reference run"), std::string::npos)
      << where(tbm_motion);
  const CliRun tbm = reg("train --method tbm --classifier-input deviation" + kFast + "--quiet");
  EXPECT_NE(tbm.exit_code, 0) << where(tbm);
  EXPECT_NE((tbm.out + tbm.err).find("needs a reference run"), std::string::npos) << where(tbm);
  const CliRun tbm_tol = reg("train --method tbm --dbm-relative-tolerance 0.1" + kFast + "--quiet");
  EXPECT_NE(tbm_tol.exit_code, 0) << where(tbm_tol);
  EXPECT_NE((tbm_tol.out + tbm_tol.err).find("needs a reference run"), std::string::npos) << where(tbm_tol);
  const CliRun bad = reg("train --method dbm --classifier-input raw" + kFast + "--quiet");
  EXPECT_NE(bad.exit_code, 0) << where(bad);
  EXPECT_NE((bad.out + bad.err).find("--classifier-input"), std::string::npos) << where(bad);
}

TEST_F(TrainerCliTest, UnknownMethodIsRejected) {
  const CliRun r = reg("train --method svm" + kFast);
  EXPECT_NE(r.exit_code, 0) << where(r);
  EXPECT_NE((r.out + r.err).find("svm"), std::string::npos) << where(r);
  EXPECT_NE((r.out + r.err).find("--method"), std::string::npos) << where(r);
}

TEST_F(TrainerCliTest, SpecFileWithAnUnknownFieldIsRejectedNamingIt) {
  const fs::path spec = dir_ / "spec.json";
  spit(spec, R"({"method": "tbm", "folds": 3, "fodls": 4})");
  const CliRun r = reg("train --spec " + spec.string());
  EXPECT_EQ(r.exit_code, 2) << where(r);
  EXPECT_NE(r.err.find("$.fodls"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("unknown field"), std::string::npos) << r.err;
  registry::Registry db(db_);
  EXPECT_TRUE(db.listJobs().empty()) << "no job for a spec that does not parse";
}

TEST_F(TrainerCliTest, ReadOnlyCommandsDoNotCreateARegistryAtAMistypedPath) {
  const fs::path typo = dir_ / "typo" / "new.db";
  const CliRun r = trainer("--registry " + typo.string() + " models");
  EXPECT_EQ(r.exit_code, 2) << where(r);
  EXPECT_NE(r.err.find("does not exist"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(typo));
}

TEST_F(TrainerCliTest, UnknownModelVersionsAreReported) {
  { registry::Registry created(db_); }  // an empty registry
  const CliRun show = reg("show 99");
  EXPECT_EQ(show.exit_code, 2) << where(show);
  EXPECT_NE(show.err.find("no model version 99"), std::string::npos) << show.err;
  const CliRun act = reg("activate 99");
  EXPECT_EQ(act.exit_code, 2) << where(act);
  EXPECT_NE(act.err.find("99"), std::string::npos) << act.err;
  const CliRun exp = reg("export 99 --out " + (dir_ / "x.cepmodel").string());
  EXPECT_EQ(exp.exit_code, 2) << where(exp);
  EXPECT_FALSE(fs::exists(dir_ / "x.cepmodel"));
  registry::Registry db(db_);
  EXPECT_TRUE(db.auditLog().empty());
}

TEST_F(TrainerCliTest, RegistryThatIsATextFileIsReportedAndLeftAlone) {
  const fs::path text = dir_ / "notes.txt";
  const std::string content = "this is not an SQLite database, just some notes\n";
  spit(text, content);
  const CliRun r = trainer("--registry " + text.string() + " models");
  EXPECT_EQ(r.exit_code, 2) << where(r);
  EXPECT_NE(r.err.find(text.string()), std::string::npos) << r.err;
  EXPECT_EQ(slurp(text), content);
}

TEST_F(TrainerCliTest, TrainingWithoutFreeAirIsRefusedBeforeAJobIsCreated) {
  const fs::path recs = writeCollection("contacts", [](const std::string& n) { return n.find("_ref") == std::string::npos; });
  const CliRun r = reg("train --recordings " + recs.string() + " --method tbm" + kFast);
  EXPECT_EQ(r.exit_code, 2) << where(r);
  EXPECT_NE(r.err.find("no free_air run, which the contact event detector is fitted on"), std::string::npos) << where(r);
  const CliRun jobs = reg("jobs");
  ASSERT_EQ(jobs.exit_code, 0) << where(jobs);
  EXPECT_TRUE(lines(jobs.out).empty()) << jobs.out;
  registry::Registry db(db_);
  EXPECT_TRUE(db.listModels().empty());
  EXPECT_TRUE(db.listJobs().empty());
  EXPECT_EQ(db.listRecordings().size(), 6u);  // the import before the check stays
}

// --- spec file + overrides --------------------------------------------------------------------------

TEST_F(TrainerCliTest, CommandLineOptionsOverrideTheSpecFile) {
  const fs::path recs = writeCollection("recs");
  const fs::path spec = dir_ / "spec.json";
  spit(spec, R"({"method": "tbm", "window": 40, "kappa": 5, "stride": 6, "folds": 4, "log2_c": [1, 5],
                 "log2_gamma": [-7, -3], "seed": 77, "threads": 2, "split": "train"})");
  const CliRun r = reg("train --recordings " + recs.string() + " --spec " + spec.string() +
                       " --folds 3 --split all --dbm-threshold-factor 0.5 --dbm-none-factor 1"
                       " --dbm-repeatability-scales false --label-contact-tails true --motion-weight 3 --quiet");
  ASSERT_EQ(r.exit_code, 0) << where(r);
  EXPECT_NE(r.out.find("3-fold CV"), std::string::npos) << r.out;

  registry::Registry db(db_);
  const auto jobs = db.listJobs();
  ASSERT_EQ(jobs.size(), 1u);
  const json s = json::parse(jobs[0].spec_json);
  EXPECT_EQ(s["folds"], 3) << "command line wins";
  EXPECT_EQ(s["seed"], 77) << "the file's other fields are kept";
  EXPECT_EQ(s["window"], 40);
  EXPECT_EQ(s["stride"], 6);
  EXPECT_EQ(s["split"], "all") << "--split all (every recording) overrides the file's train";
  EXPECT_EQ(s["method"], "tbm");
  EXPECT_EQ(s["dbm_threshold_factor"], 0.5);
  EXPECT_EQ(s["dbm_none_factor"], 1.0);
  EXPECT_EQ(s["dbm_repeatability_scales"], false);
  EXPECT_EQ(s["label_contact_tails"], true);
  EXPECT_EQ(s["motion_weight"], 3.0);
  EXPECT_EQ(s["classifier_input"], "sensors");
  ASSERT_TRUE(db.model(1));
  EXPECT_EQ(json::parse(db.model(1)->metrics_json)["cv"]["grouped"]["folds"], 3);
}

}  // namespace
}  // namespace cep
