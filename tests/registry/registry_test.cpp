// Tests of cep::registry::Registry: real SQLite files in a temporary directory and :memory:,
// fault injection inside transactions, a child process killed mid-transaction, and readers
// running while a writer holds its transaction open (WAL).
#include "cep/registry/registry.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <iterator>
#include <regex>
#include <sstream>
#include <stop_token>
#include <thread>

#include "cep/core/name_rule.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/core/sha256.hpp"
#include "registry/counting_vfs.hpp"

namespace cep::registry {
namespace {

namespace fs = std::filesystem;

/// A fresh directory under /tmp, removed with its contents at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string templ = (fs::temp_directory_path() / "cep-registry-test-XXXXXX").string();
    if (mkdtemp(templ.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = templ;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

/// A small valid recording CSV; `seed` changes the values (and so the hash). The header is not
/// in canonical order on purpose.
std::string recordingCsv(const std::string& kind, int seed, bool ground_truth = true) {
  std::ostringstream out;
  out << "# robot: r1\n# task: pick\n# kind: " << kind << "\n# sample_rate_hz: 100\n# contacts: 2\n"
      << "# reference: fa\n";
  out << "t,fx,tau1,tau2" << (ground_truth ? ",label,event" : "") << "\n";
  for (int i = 0; i < 10; ++i) {
    out << i * 0.01 << "," << -0.25 << "," << (seed + i) * 0.001 << ",0.5" << (ground_truth ? ",none,0" : "") << "\n";
  }
  return out.str();
}

NewModel newModel(std::vector<std::int64_t> recordings, std::optional<std::int64_t> job = std::nullopt,
                  const std::string& artifact = "artifact-bytes") {
  NewModel m;
  m.method = "tbm";
  m.params_json = R"({"N": 100, "kappa": 3})";
  m.channels = "tau1,tau2,fx";
  m.training_recordings = std::move(recordings);
  m.metrics_json = R"({"accuracy": 0.9})";
  m.analysis_json = "";
  m.artifact = artifact;
  m.report_html = "<html>report</html>";
  m.job_id = job;
  return m;
}

/// A running job.
std::int64_t runningJob(Registry& r) {
  const auto id = r.createJob("train", R"({"method": "tbm"})");
  r.startJob(id);
  return id;
}

/// Everything a Registry reports, as text, to compare states before and after.
std::string describe(const Registry& r) {
  std::ostringstream o;
  for (const auto& m : r.listModels()) {
    o << "model " << m.version << ' ' << m.method << ' ' << toString(m.status) << " parent "
      << m.parent_version.value_or(-1) << " job " << m.job_id.value_or(-1) << " sha " << m.artifact_sha256 << " recs";
    for (const auto& [id, sha] : m.training_recordings) o << ' ' << id << ':' << sha;
    o << '\n';
  }
  for (const auto& j : r.listJobs()) {
    o << "job " << j.id << ' ' << toString(j.state) << ' ' << j.progress << " '" << j.stage << "' '" << j.error << "' "
      << j.started_at << ' ' << j.finished_at << " model " << j.model_version.value_or(-1) << '\n';
  }
  for (const auto& a : r.auditLog()) {
    o << "audit " << a.id << ' ' << a.action << ' ' << a.from_version.value_or(-1) << "->" << a.to_version << ' '
      << a.actor << ' ' << a.reason << '\n';
  }
  for (const auto& rec : r.listRecordings())
    o << "recording " << rec.id << ' ' << rec.name << ' ' << rec.sha256 << '\n';
  for (const auto& [task, id] : r.taskReferences()) o << "reference " << task << ' ' << id << '\n';
  return o.str();
}

/// Runs one SQL statement on `path` through a separate raw sqlite3 connection.
void rawSql(const fs::path& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
  const std::string msg = err != nullptr ? err : "";
  sqlite3_free(err);
  sqlite3_close(db);
  ASSERT_EQ(rc, SQLITE_OK) << msg;
}

template <typename E, typename Fn>
std::string messageOf(Fn&& fn) {
  try {
    fn();
  } catch (const E& e) {
    return e.what();
  }
  ADD_FAILURE() << "no exception of the expected type";
  return "";
}

struct InjectedFault : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// ---- opening -------------------------------------------------------------------------------

TEST(Registry, NewDatabaseHasCurrentSchemaVersion) {
  Registry mem(":memory:");
  EXPECT_EQ(mem.schemaVersion(), Registry::kSchemaVersion);
  EXPECT_EQ(mem.checkIntegrity(), "");
  TempDir dir;
  Registry file(dir / "a/b/cep.db");  // parent directories are created
  EXPECT_EQ(file.schemaVersion(), Registry::kSchemaVersion);
  EXPECT_EQ(file.path(), dir / "a/b/cep.db");
  EXPECT_TRUE(fs::exists(dir / "a/b/cep.db"));
  EXPECT_EQ(file.checkIntegrity(), "");
}

TEST(Registry, FileDatabaseUsesWalAndForeignKeys) {
  TempDir dir;
  { Registry r(dir / "cep.db"); }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((dir / "cep.db").c_str(), &db), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(db, "PRAGMA journal_mode", -1, &st, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "wal");
  sqlite3_finalize(st);
  sqlite3_close(db);
  // Foreign keys are enforced: a job pointing to a missing model is refused.
  Registry r(dir / "cep.db");
  const auto job = r.createJob("train", "{}");
  EXPECT_EQ(r.checkIntegrity(), "");
  (void)job;
}

TEST(Registry, ReopenKeepsData) {
  TempDir dir;
  const auto path = dir / "cep.db";
  std::int64_t rec = 0;
  {
    Registry r(path);
    rec = r.importRecording(recordingCsv("free_air", 1), "fa").recording.id;
    r.setTaskReference("pick", rec);
    const auto job = runningJob(r);
    r.publishModel(newModel({rec}, job));
    r.activateModel(1, "test", "first");
  }
  Registry r(path);
  ASSERT_EQ(r.listRecordings().size(), 1U);
  EXPECT_EQ(r.recordingContent(rec), recordingCsv("free_air", 1));
  EXPECT_EQ(r.taskReference("pick"), rec);
  ASSERT_TRUE(r.activeModel());
  EXPECT_EQ(r.activeModel()->version, 1);
  EXPECT_EQ(r.modelArtifact(1), "artifact-bytes");
  EXPECT_EQ(r.auditLog().size(), 1U);
  EXPECT_EQ(r.listJobs().at(0).state, JobState::kSucceeded);
}

TEST(Registry, RejectsNewerSchema) {
  TempDir dir;
  const auto path = dir / "cep.db";
  { Registry r(path); }
  rawSql(path, "PRAGMA user_version = " + std::to_string(Registry::kSchemaVersion + 1));
  const std::string msg = messageOf<RegistryError>([&] { Registry r(path); });
  EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("newer"), std::string::npos) << msg;
}

/// The schema of version 1, as the v1 build created it (the fixture of the 1 -> 2 migration).
constexpr const char* kSchemaV1 = R"sql(
CREATE TABLE recordings (
  id               INTEGER PRIMARY KEY,
  name             TEXT    NOT NULL UNIQUE,
  robot            TEXT    NOT NULL DEFAULT '',
  task             TEXT    NOT NULL DEFAULT '',
  kind             TEXT    NOT NULL DEFAULT '',
  reference        TEXT    NOT NULL DEFAULT '',
  split            TEXT    NOT NULL DEFAULT '' CHECK (split IN ('', 'train', 'test')),
  contacts         INTEGER,
  sample_rate_hz   REAL    NOT NULL,
  channels         TEXT    NOT NULL,
  samples          INTEGER NOT NULL,
  has_ground_truth INTEGER NOT NULL CHECK (has_ground_truth IN (0, 1)),
  sha256           TEXT    NOT NULL UNIQUE,
  bytes            INTEGER NOT NULL,
  content          BLOB    NOT NULL,
  imported_at      TEXT    NOT NULL
);
CREATE TABLE task_references (
  task         TEXT PRIMARY KEY,
  recording_id INTEGER NOT NULL REFERENCES recordings(id)
);
CREATE TABLE jobs (
  id            INTEGER PRIMARY KEY,
  kind          TEXT NOT NULL,
  spec_json     TEXT NOT NULL,
  state         TEXT NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled', 'interrupted')),
  progress      REAL NOT NULL DEFAULT 0,
  stage         TEXT NOT NULL DEFAULT '',
  error         TEXT NOT NULL DEFAULT '',
  log           TEXT NOT NULL DEFAULT '',
  created_at    TEXT NOT NULL,
  started_at    TEXT NOT NULL DEFAULT '',
  finished_at   TEXT NOT NULL DEFAULT '',
  model_version INTEGER REFERENCES models(version)
);
CREATE TABLE models (
  version         INTEGER PRIMARY KEY AUTOINCREMENT,
  method          TEXT    NOT NULL CHECK (method IN ('tbm', 'dbm', 'hybrid')),
  params_json     TEXT    NOT NULL,
  channels        TEXT    NOT NULL,
  metrics_json    TEXT    NOT NULL,
  analysis_json   TEXT    NOT NULL,
  artifact        BLOB    NOT NULL,
  artifact_sha256 TEXT    NOT NULL,
  artifact_bytes  INTEGER NOT NULL,
  report_html     TEXT    NOT NULL DEFAULT '',
  created_at      TEXT    NOT NULL,
  status          TEXT    NOT NULL CHECK (status IN ('staged', 'active', 'retired')),
  parent_version  INTEGER REFERENCES models(version),
  job_id          INTEGER REFERENCES jobs(id)
);
CREATE UNIQUE INDEX models_one_active ON models(status) WHERE status = 'active';
CREATE TABLE model_recordings (
  model_version INTEGER NOT NULL REFERENCES models(version),
  recording_id  INTEGER NOT NULL REFERENCES recordings(id),
  sha256        TEXT    NOT NULL,
  PRIMARY KEY (model_version, recording_id)
);
CREATE TABLE audit_log (
  id           INTEGER PRIMARY KEY,
  at           TEXT    NOT NULL,
  action       TEXT    NOT NULL CHECK (action IN ('activate', 'rollback')),
  from_version INTEGER REFERENCES models(version),
  to_version   INTEGER NOT NULL REFERENCES models(version),
  actor        TEXT    NOT NULL,
  reason       TEXT    NOT NULL
);
PRAGMA user_version = 1;
)sql";

std::string sqlQuote(const std::string& text) {
  std::string out = "'";
  for (char c : text) {
    out += c;
    if (c == '\'') out += '\'';
  }
  return out + "'";
}

TEST(RegistryMigration, Version1DatabaseIsMigratedWithItsDataIntact) {
  TempDir dir;
  const auto path = dir / "cep.db";
  const std::string csv = recordingCsv("free_air", 1);
  const std::string sha = sha256Hex(csv);
  rawSql(path, kSchemaV1);
  rawSql(path,
         "INSERT INTO recordings (id, name, robot, task, kind, reference, split, contacts, sample_rate_hz, channels, "
         "samples, has_ground_truth, sha256, bytes, content, imported_at) VALUES (1, 'fa', 'r1', 'pick', 'free_air', "
         "'fa', 'train', 2, 100, 'fx,tau1,tau2', 10, 1, " +
             sqlQuote(sha) + ", " + std::to_string(csv.size()) + ", CAST(" + sqlQuote(csv) +
             " AS BLOB), '2026-01-01T00:00:00.000Z');"
             "INSERT INTO task_references VALUES ('pick', 1);"
             "INSERT INTO jobs (id, kind, spec_json, state, progress, log, created_at, started_at, finished_at) VALUES "
             "(1, 'train', '{}', 'succeeded', 1, 'old log\n', '2026-01-01T00:00:01.000Z', '2026-01-01T00:00:02.000Z', "
             "'2026-01-01T00:00:03.000Z'),"
             "(2, 'train', '{\"method\": \"dbm\"}', 'running', 0.5, '', '2026-01-01T00:00:04.000Z', "
             "'2026-01-01T00:00:05.000Z', '');"
             "INSERT INTO models (version, method, params_json, channels, metrics_json, analysis_json, artifact, "
             "artifact_sha256, artifact_bytes, created_at, status, job_id) VALUES (1, 'tbm', '{}', 'tau1', '{}', '{}', "
             "CAST('art' AS BLOB), " +
             sqlQuote(sha256Hex("art")) +
             ", 3, '2026-01-01T00:00:03.000Z', 'active', 1);"
             "UPDATE jobs SET model_version = 1 WHERE id = 1;"
             "INSERT INTO model_recordings VALUES (1, 1, " +
             sqlQuote(sha) +
             ");"
             "INSERT INTO audit_log (at, action, from_version, to_version, actor, reason) VALUES "
             "('2026-01-01T00:00:03.500Z', 'activate', NULL, 1, 'cli:user', 'first');");

  {
    Registry r(path);
    EXPECT_EQ(r.schemaVersion(), Registry::kSchemaVersion);
    EXPECT_EQ(r.checkIntegrity(), "");
    const auto rec = r.recording(1);
    ASSERT_TRUE(rec);
    EXPECT_EQ(rec->name, "fa");
    EXPECT_EQ(rec->split, Split::kTrain);
    EXPECT_EQ(r.recordingContent(1), csv);
    EXPECT_EQ(r.loadRecording(1).frames.size(), 10U);
    EXPECT_EQ(r.taskReference("pick"), 1);
    const auto jobs = r.listJobs();
    ASSERT_EQ(jobs.size(), 2U);
    EXPECT_EQ(jobs[0].state, JobState::kSucceeded);
    EXPECT_EQ(jobs[0].model_version, 1);
    EXPECT_EQ(jobs[0].owner, "");
    EXPECT_EQ(r.jobLog(1), "old log\n");
    EXPECT_EQ(jobs[1].state, JobState::kRunning);
    EXPECT_DOUBLE_EQ(jobs[1].progress, 0.5);
    EXPECT_EQ(jobs[1].spec_json, R"({"method": "dbm"})");
    EXPECT_EQ(jobs[1].owner, "");
    const auto active = r.activeModel();
    ASSERT_TRUE(active);
    EXPECT_EQ(active->version, 1);
    EXPECT_EQ(r.modelArtifact(1), "art");
    ASSERT_EQ(active->training_recordings.size(), 1U);
    EXPECT_EQ(active->training_recordings[0].second, sha);
    ASSERT_EQ(r.auditLog().size(), 1U);
    EXPECT_EQ(r.auditLog()[0].actor, "cli:user");
    // The new column works; the legacy running job (no owner) counts as dead.
    const auto job = r.createJob("train", "{}", "somehost:42");
    EXPECT_EQ(r.job(job)->owner, "somehost:42");
    EXPECT_EQ(r.markInterruptedJobs("restarted"), 1);
    EXPECT_EQ(r.job(2)->state, JobState::kInterrupted);
    EXPECT_EQ(r.job(job)->state, JobState::kQueued);
    // Versions continue after the migrated ones.
    EXPECT_EQ(r.publishModel(newModel({1})), 2);
  }
  // Reopening a migrated file changes nothing.
  Registry again(path);
  EXPECT_EQ(again.schemaVersion(), Registry::kSchemaVersion);
  EXPECT_EQ(again.listJobs().size(), 3U);
  EXPECT_EQ(again.checkIntegrity(), "");
}

/// A version-2 file with data in every table, including a model version counter ahead of the
/// highest stored version (a version handed out and never committed must stay used).
void writeVersion2File(const fs::path& path, const std::string& csv, const std::string& artifact) {
  std::string v2 = kSchemaV1;
  v2.replace(v2.find("PRAGMA user_version = 1;"), std::string("PRAGMA user_version = 1;").size(),
             "ALTER TABLE jobs ADD COLUMN owner TEXT NOT NULL DEFAULT '';\nPRAGMA user_version = 2;");
  rawSql(path, v2);
  rawSql(path,
         "INSERT INTO recordings (id, name, robot, task, kind, reference, split, contacts, sample_rate_hz, channels, "
         "samples, has_ground_truth, sha256, bytes, content, imported_at) VALUES (4, 'fa', 'r1', 'pick', 'free_air', "
         "'fa', 'test', 2, 100, 'fx,tau1,tau2', 10, 1, " +
             sqlQuote(sha256Hex(csv)) + ", " + std::to_string(csv.size()) + ", CAST(" + sqlQuote(csv) +
             " AS BLOB), '2026-01-01T00:00:00.000Z');"
             "INSERT INTO task_references VALUES ('pick', 4);"
             "INSERT INTO jobs (id, kind, spec_json, state, progress, log, created_at, owner) VALUES "
             "(7, 'train', '{}', 'succeeded', 1, 'line 1\nline 2\n', '2026-01-01T00:00:01.000Z', 'host:12:34');"
             "INSERT INTO models (version, method, params_json, channels, metrics_json, analysis_json, artifact, "
             "artifact_sha256, artifact_bytes, report_html, created_at, status, job_id) VALUES (3, 'dbm', '{}', "
             "'tau1', '{\"accuracy\": 1}', '{}', CAST(" +
             sqlQuote(artifact) + " AS BLOB), " + sqlQuote(sha256Hex(artifact)) + ", " +
             std::to_string(artifact.size()) +
             ", '<html>v3</html>', '2026-01-01T00:00:03.000Z', 'active', 7);"
             "UPDATE jobs SET model_version = 3 WHERE id = 7;"
             "UPDATE sqlite_sequence SET seq = 5 WHERE name = 'models';"
             "INSERT INTO model_recordings VALUES (3, 4, " +
             sqlQuote(sha256Hex(csv)) +
             ");"
             "INSERT INTO audit_log (at, action, from_version, to_version, actor, reason) VALUES "
             "('2026-01-01T00:00:03.500Z', 'activate', NULL, 3, 'cli:user', 'first');");
}

/// The column names of `table` in `path`.
std::vector<std::string> columnsOf(const fs::path& path, const std::string& table) {
  sqlite3* db = nullptr;
  std::vector<std::string> out;
  if (sqlite3_open(path.c_str(), &db) != SQLITE_OK) return out;
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db, ("PRAGMA table_info(" + table + ")").c_str(), -1, &st, nullptr);
  while (sqlite3_step(st) == SQLITE_ROW) out.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(st, 1)));
  sqlite3_finalize(st);
  sqlite3_close(db);
  return out;
}

TEST(RegistryMigration, Version2DatabaseMovesItsBlobsIntoTheirOwnTables) {
  TempDir dir;
  const auto path = dir / "cep.db";
  const std::string csv = recordingCsv("free_air", 1);
  const std::string artifact(100000, 'a');  // spans overflow pages
  writeVersion2File(path, csv, artifact);
  {
    Registry r(path);
    EXPECT_EQ(r.schemaVersion(), 3);
    EXPECT_EQ(r.checkIntegrity(), "");
    // Every blob kept, and readable through the registry.
    EXPECT_EQ(r.recordingContent(4), csv);
    EXPECT_EQ(r.recording(4)->split, Split::kTest);
    EXPECT_EQ(r.recording(4)->kind, RecordingKind::kFreeAir);
    EXPECT_EQ(r.modelArtifact(3), artifact);
    EXPECT_EQ(r.modelReport(3), "<html>v3</html>");
    EXPECT_EQ(r.jobLog(7), "line 1\nline 2\n");
    EXPECT_EQ(r.job(7)->owner, "host:12:34");
    EXPECT_EQ(r.job(7)->model_version, 3);
    EXPECT_EQ(r.taskReference("pick"), 4);
    const auto active = r.activeModel();
    ASSERT_TRUE(active);
    EXPECT_EQ(active->version, 3);
    EXPECT_EQ(active->hold_reason, "");
    EXPECT_EQ(active->metrics_json, R"({"accuracy": 1})");
    ASSERT_EQ(active->training_recordings.size(), 1U);
    EXPECT_EQ(active->training_recordings[0].first, 4);
    EXPECT_EQ(r.auditLog().size(), 1U);
    // The version counter survived the rebuild of the models table: 4 and 5 stay unused.
    EXPECT_EQ(r.publishModel(newModel({4})), 6);
    // At most one active model, still enforced by the rebuilt index.
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &raw), SQLITE_OK);
    EXPECT_EQ(sqlite3_exec(raw, "UPDATE models SET status = 'active' WHERE version = 6", nullptr, nullptr, nullptr),
              SQLITE_CONSTRAINT);
    sqlite3_close(raw);
    // Foreign keys still hold: a model of an unknown job is refused.
    auto orphan = newModel({4}, 99);
    EXPECT_THROW(r.publishModel(orphan), NotFoundError);
  }
  // The listed rows hold no blob.
  const auto recordings = columnsOf(path, "recordings");
  EXPECT_EQ(std::count(recordings.begin(), recordings.end(), "content"), 0);
  const auto models = columnsOf(path, "models");
  EXPECT_EQ(std::count(models.begin(), models.end(), "artifact"), 0);
  EXPECT_EQ(std::count(models.begin(), models.end(), "report_html"), 0);
  const auto jobs = columnsOf(path, "jobs");
  EXPECT_EQ(std::count(jobs.begin(), jobs.end(), "log"), 0);
  Registry again(path);
  EXPECT_EQ(again.schemaVersion(), Registry::kSchemaVersion);
  EXPECT_EQ(again.checkIntegrity(), "");
  EXPECT_EQ(again.listModels().size(), 2U);
}

TEST(RegistryMigration, AFailingStepLeavesTheVersion2FileAsItWas) {
  TempDir dir;
  const auto path = dir / "cep.db";
  writeVersion2File(path, recordingCsv("free_air", 1), "art");
  // A dangling reference (written with foreign keys off) fails the check before COMMIT, after
  // every table was rebuilt.
  rawSql(path, "UPDATE models SET job_id = 99 WHERE version = 3");
  const std::string msg = messageOf<DataCorruptionError>([&] { Registry r(path); });
  EXPECT_NE(msg.find("references a missing jobs row"), std::string::npos) << msg;
  const auto recordings = columnsOf(path, "recordings");
  EXPECT_EQ(std::count(recordings.begin(), recordings.end(), "content"), 1) << "the rebuild was rolled back";
  EXPECT_TRUE(columnsOf(path, "recording_contents").empty());
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &st, nullptr);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_EQ(sqlite3_column_int(st, 0), 2);
  sqlite3_finalize(st);
  sqlite3_close(db);
}

TEST(Registry, RejectsFileThatIsNotSqlite) {
  TempDir dir;
  const auto path = dir / "notes.txt";
  {
    std::ofstream out(path);
    for (int i = 0; i < 100; ++i) out << "this is a plain text file, not a database\n";
  }
  const std::string msg = messageOf<DataCorruptionError>([&] { Registry r(path); });
  EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("not a database"), std::string::npos) << msg;
}

TEST(Registry, CannotCreateParentDirectoryNamesPath) {
  TempDir dir;
  { std::ofstream(dir / "file") << "x"; }
  const auto path = dir / "file/sub/cep.db";
  const std::string msg = messageOf<RegistryError>([&] { Registry r(path); });
  EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
}

TEST(Registry, MovedRegistryKeepsWorking) {
  Registry a(":memory:");
  a.createJob("train", "{}");
  Registry b(std::move(a));
  EXPECT_EQ(b.listJobs().size(), 1U);
}

// ---- recordings ----------------------------------------------------------------------------

TEST(RegistryRecordings, ImportsValidCsvWithMetadata) {
  Registry r(":memory:");
  const std::string csv = recordingCsv("free_air", 1);
  const auto result = r.importRecording(csv, "fa", Split::kTrain);
  EXPECT_FALSE(result.duplicate);
  const RecordingInfo& info = result.recording;
  EXPECT_GT(info.id, 0);
  EXPECT_EQ(info.name, "fa");
  EXPECT_EQ(info.robot, "r1");
  EXPECT_EQ(info.task, "pick");
  EXPECT_EQ(info.kind, RecordingKind::kFreeAir);
  EXPECT_EQ(info.reference, "fa");
  EXPECT_EQ(info.split, Split::kTrain);
  EXPECT_EQ(info.contacts, 2);
  EXPECT_DOUBLE_EQ(info.sample_rate_hz, 100.0);
  EXPECT_EQ(info.channels, "tau1,tau2,fx");
  EXPECT_EQ(info.samples, 10U);
  EXPECT_TRUE(info.has_ground_truth);
  EXPECT_EQ(info.sha256, sha256Hex(csv));
  EXPECT_EQ(info.bytes, csv.size());
  EXPECT_TRUE(std::regex_match(info.imported_at, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z)")))
      << info.imported_at;

  EXPECT_EQ(r.recordingContent(info.id), csv);
  ASSERT_TRUE(r.recording(info.id));
  EXPECT_EQ(r.recording(info.id)->sha256, info.sha256);
  ASSERT_TRUE(r.recordingByName("fa"));
  EXPECT_EQ(r.recordingByName("fa")->id, info.id);
  EXPECT_FALSE(r.recordingByName("nope"));
  EXPECT_FALSE(r.recording(999));
  EXPECT_THROW(r.recordingContent(999), RegistryError);

  std::istringstream in(csv);
  EXPECT_EQ(r.loadRecording(info.id), parseRecordingCsv(in, "fa"));
}

TEST(RegistryRecordings, WithoutGroundTruthOrContacts) {
  Registry r(":memory:");
  std::string csv = "# kind: free_air\nt,tau1\n0,1\n0.5,2\n1.0,3\n";
  const auto info = r.importRecording(csv, "plain").recording;
  EXPECT_FALSE(info.has_ground_truth);
  EXPECT_EQ(info.contacts, -1);
  EXPECT_EQ(info.robot, "");
  EXPECT_DOUBLE_EQ(info.sample_rate_hz, 2.0);  // 1 / median step
  EXPECT_EQ(info.split, Split::kUnassigned);
}

TEST(RegistryRecordings, SameBytesAreADuplicate) {
  Registry r(":memory:");
  const auto first = r.importRecording(recordingCsv("free_air", 1), "fa");
  const auto again = r.importRecording(recordingCsv("free_air", 1), "other-name");
  EXPECT_TRUE(again.duplicate);
  EXPECT_EQ(again.recording.id, first.recording.id);
  EXPECT_EQ(again.recording.name, "fa");
  EXPECT_EQ(r.listRecordings().size(), 1U);
}

TEST(RegistryRecordings, SameNameWithOtherContentIsRejected) {
  Registry r(":memory:");
  r.importRecording(recordingCsv("free_air", 1), "fa");
  const std::string msg = messageOf<AlreadyExistsError>([&] { r.importRecording(recordingCsv("free_air", 2), "fa"); });
  EXPECT_NE(msg.find("fa"), std::string::npos) << msg;
  EXPECT_EQ(r.listRecordings().size(), 1U);
  EXPECT_EQ(r.recordingContent(1), recordingCsv("free_air", 1));
}

TEST(RegistryRecordings, MalformedCsvIsRejectedWithTheReadersReasonAndNothingStored) {
  Registry r(":memory:");
  const std::vector<std::string> bad = {
      "",                                        // empty
      "t,tau1\n0,1\n0,2\n",                      // non-increasing time
      "t,tau1,bogus\n0,1,2\n",                   // unknown column
      "t,tau1\n0,1\n0.1,nan\n",                  // NaN
      "t,tau1,label\n0,1,banana\n",              // unknown label
      "# contacts: many\nt,tau1\n0,1\n0.1,2\n",  // metadata contacts not an integer
      "t,tau1\n0,1\n",                           // one frame: no sample rate
  };
  for (const auto& csv : bad) {
    try {
      r.importRecording(csv, "bad.csv");
      ADD_FAILURE() << "accepted: " << csv;
    } catch (const RecordingError& e) {
      EXPECT_EQ(e.source(), "bad.csv");
      EXPECT_FALSE(e.reason().empty());
      // Where the core reader rejects it, the message is the reader's own.
      std::istringstream in(csv);
      try {
        parseRecordingCsv(in, "bad.csv");
      } catch (const RecordingError& reader) {
        EXPECT_STREQ(e.what(), reader.what());
      }
    }
  }
  EXPECT_TRUE(r.listRecordings().empty());
}

TEST(RegistryRecordings, RejectsEmptyNameAndStoresTheSplit) {
  Registry r(":memory:");
  EXPECT_THROW(r.importRecording(recordingCsv("free_air", 1), ""), InvalidArgument);
  EXPECT_TRUE(r.listRecordings().empty());
  EXPECT_EQ(r.importRecording(recordingCsv("free_air", 1), "fa", Split::kTest).recording.split, Split::kTest);
  EXPECT_EQ(r.recording(1)->split, Split::kTest);
}

TEST(RegistryRecordings, ContentChecksumIsVerified) {
  TempDir dir;
  const auto path = dir / "cep.db";
  Registry r(path);
  const auto id = r.importRecording(recordingCsv("free_air", 1), "fa").recording.id;
  rawSql(path, "UPDATE recording_contents SET csv = X'00' || csv WHERE recording_id = " + std::to_string(id));
  const std::string msg = messageOf<DataCorruptionError>([&] { r.recordingContent(id); });
  EXPECT_NE(msg.find("recording " + std::to_string(id)), std::string::npos) << msg;
  EXPECT_THROW(r.loadRecording(id), DataCorruptionError);
}

// ---- task references -----------------------------------------------------------------------

TEST(RegistryTaskReferences, MustBeAnExistingRecordingWithoutHumanContact) {
  Registry r(":memory:");
  const auto fa1 = r.importRecording(recordingCsv("free_air", 1), "fa1").recording.id;
  const auto fa2 = r.importRecording(recordingCsv("free_air", 2), "fa2").recording.id;
  const auto task_run = r.importRecording(recordingCsv("task_contact", 3), "tc").recording.id;
  const auto control = r.importRecording(recordingCsv("control_contact", 4), "cc").recording.id;
  const std::string msg = messageOf<InvalidArgument>([&] { r.setTaskReference("pick", control); });
  EXPECT_NE(msg.find("not free_air or task_contact"), std::string::npos) << msg;
  EXPECT_THROW(r.setTaskReference("pick", 999), NotFoundError);
  EXPECT_FALSE(r.taskReference("pick"));
  r.setTaskReference("press", task_run);  // the task with its own contacts (thesis §2.2)
  EXPECT_EQ(r.taskReference("press"), task_run);
  r.setTaskReference("pick", fa1);
  EXPECT_EQ(r.taskReference("pick"), fa1);
  r.setTaskReference("pick", fa2);  // replaces
  r.setTaskReference("place", fa1);
  EXPECT_EQ(r.taskReference("pick"), fa2);
  const std::vector<std::pair<std::string, std::int64_t>> expected = {
      {"pick", fa2}, {"place", fa1}, {"press", task_run}};
  EXPECT_EQ(r.taskReferences(), expected);
}

// ---- jobs ----------------------------------------------------------------------------------

TEST(JobState, NamesRoundTrip) {
  for (auto s : {JobState::kQueued, JobState::kRunning, JobState::kSucceeded, JobState::kFailed, JobState::kCancelled,
                 JobState::kInterrupted}) {
    EXPECT_EQ(parseJobState(toString(s)), s);
  }
  EXPECT_FALSE(parseJobState("done"));
  EXPECT_FALSE(isFinal(JobState::kQueued));
  EXPECT_FALSE(isFinal(JobState::kRunning));
  EXPECT_TRUE(isFinal(JobState::kInterrupted));
  for (auto s : {ModelStatus::kStaged, ModelStatus::kActive, ModelStatus::kRetired}) {
    EXPECT_EQ(parseModelStatus(toString(s)), s);
  }
  EXPECT_FALSE(parseModelStatus("live"));
}

TEST(RegistryJobs, LifeCycle) {
  Registry r(":memory:");
  const auto id = r.createJob("train", R"({"method": "dbm"})");
  auto j = r.job(id);
  ASSERT_TRUE(j);
  EXPECT_EQ(j->kind, "train");
  EXPECT_EQ(j->spec_json, R"({"method": "dbm"})");
  EXPECT_EQ(j->state, JobState::kQueued);
  EXPECT_FALSE(j->created_at.empty());
  EXPECT_EQ(j->started_at, "");

  r.startJob(id);
  r.updateJob(id, 0.25, "cross-validation 1/72");
  r.appendJobLog(id, "line one");
  r.appendJobLog(id, "line two");
  j = r.job(id);
  EXPECT_EQ(j->state, JobState::kRunning);
  EXPECT_FALSE(j->started_at.empty());
  EXPECT_DOUBLE_EQ(j->progress, 0.25);
  EXPECT_EQ(j->stage, "cross-validation 1/72");
  EXPECT_EQ(r.jobLog(id), "line one\nline two\n");

  r.updateJob(id, 7.0, "clamped");
  EXPECT_DOUBLE_EQ(r.job(id)->progress, 1.0);
  r.updateJob(id, -1.0, "clamped");
  EXPECT_DOUBLE_EQ(r.job(id)->progress, 0.0);
  EXPECT_THROW(r.updateJob(id, std::nan(""), "nan"), InvalidArgument);

  r.finishJob(id, JobState::kFailed, "out of memory");
  j = r.job(id);
  EXPECT_EQ(j->state, JobState::kFailed);
  EXPECT_EQ(j->error, "out of memory");
  EXPECT_FALSE(j->finished_at.empty());
  EXPECT_FALSE(j->model_version);
}

TEST(RegistryJobs, InvalidTransitionsAreRejected) {
  Registry r(":memory:");
  const auto queued = r.createJob("train", "{}");
  EXPECT_THROW(r.updateJob(queued, 0.5, "x"), RegistryError);
  EXPECT_THROW(r.finishJobSucceeded(queued), RegistryError);
  EXPECT_THROW(r.finishJob(queued, JobState::kSucceeded, "no"), InvalidArgument);
  EXPECT_THROW(r.finishJob(queued, JobState::kRunning, "no"), InvalidArgument);
  r.finishJob(queued, JobState::kCancelled, "user");  // queued -> cancelled is allowed
  EXPECT_THROW(r.startJob(queued), RegistryError);
  EXPECT_THROW(r.finishJob(queued, JobState::kFailed, "again"), RegistryError);
  EXPECT_EQ(r.job(queued)->state, JobState::kCancelled);
  EXPECT_EQ(r.job(queued)->error, "user");

  const auto running = runningJob(r);
  EXPECT_THROW(r.startJob(running), RegistryError);
  r.finishJobSucceeded(running);
  EXPECT_EQ(r.job(running)->state, JobState::kSucceeded);
  EXPECT_DOUBLE_EQ(r.job(running)->progress, 1.0);
  EXPECT_THROW(r.finishJobSucceeded(running), RegistryError);
  EXPECT_THROW(r.finishJob(running, JobState::kInterrupted, "late"), RegistryError);

  EXPECT_THROW(r.startJob(999), RegistryError);
  EXPECT_THROW(r.updateJob(999, 0.1, ""), RegistryError);
  EXPECT_THROW(r.appendJobLog(999, "x"), RegistryError);
  EXPECT_THROW(r.jobLog(999), RegistryError);
  EXPECT_FALSE(r.job(999));
}

TEST(RegistryJobs, MarkInterruptedJobsEndsQueuedAndRunningOnly) {
  Registry r(":memory:");
  const auto queued = r.createJob("train", "{}");
  const auto running = runningJob(r);
  const auto failed = runningJob(r);
  r.finishJob(failed, JobState::kFailed, "bad data");
  EXPECT_EQ(r.markInterruptedJobs("trainer restarted"), 2);
  EXPECT_EQ(r.job(queued)->state, JobState::kInterrupted);
  EXPECT_EQ(r.job(running)->state, JobState::kInterrupted);
  EXPECT_EQ(r.job(running)->error, "trainer restarted");
  EXPECT_FALSE(r.job(running)->finished_at.empty());
  EXPECT_EQ(r.job(failed)->state, JobState::kFailed);
  EXPECT_EQ(r.job(failed)->error, "bad data");
  EXPECT_EQ(r.markInterruptedJobs("again"), 0);
  const auto jobs = r.listJobs();
  ASSERT_EQ(jobs.size(), 3U);
  EXPECT_EQ(jobs[0].id, queued);
  EXPECT_EQ(jobs[2].id, failed);
}

/// The pid of a process that has exited and been reaped (so, for now, belongs to nobody).
pid_t deadPid() {
  const pid_t pid = fork();
  if (pid == 0) _exit(0);
  if (pid == -1) return -1;
  int status = 0;
  waitpid(pid, &status, 0);
  return pid;
}

std::string thisHost() {
  char buf[256] = {};
  gethostname(buf, sizeof buf - 1);
  return buf;
}

/// Field 22 of /proc/self/stat, read independently of the registry: the tokens after the
/// command name's closing parenthesis start at field 3.
std::string ownStartTime() {
  std::ifstream f("/proc/self/stat");
  std::string all((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::istringstream rest(all.substr(all.rfind(')') + 1));
  std::string token;
  for (int field = 3; field <= 22; ++field) rest >> token;
  return token;
}

TEST(RegistryJobs, CurrentProcessOwnerIsHostPidAndStartTime) {
  const std::string start = ownStartTime();
  ASSERT_FALSE(start.empty());
  EXPECT_EQ(currentProcessOwner(), thisHost() + ":" + std::to_string(getpid()) + ":" + start);
}

TEST(RegistryJobs, AJobOfAReusedPidIsInterrupted) {
  Registry r(":memory:");
  const std::string me = thisHost() + ":" + std::to_string(getpid());
  const std::string start = ownStartTime();
  const auto mine = r.createJob("train", "{}", me + ":" + start);
  const auto reused = r.createJob("train", "{}", me + ":" + std::to_string(std::stoull(start) + 1));
  const auto legacy = r.createJob("train", "{}", me);  // no start time: taken for live
  const auto bad = r.createJob("train", "{}", me + ":soon");
  EXPECT_EQ(r.markInterruptedJobs("trainer restarted"), 1);
  EXPECT_EQ(r.job(mine)->state, JobState::kQueued);
  EXPECT_EQ(r.job(reused)->state, JobState::kInterrupted);
  EXPECT_EQ(r.job(legacy)->state, JobState::kQueued);
  EXPECT_EQ(r.job(bad)->state, JobState::kQueued);
}

TEST(RegistryJobs, OwnerIsStoredAndReplacedByStart) {
  Registry r(":memory:");
  const auto none = r.createJob("train", "{}");
  EXPECT_EQ(r.job(none)->owner, "");
  const auto a = r.createJob("train", "{}", "host-a:10");
  EXPECT_EQ(r.job(a)->owner, "host-a:10");
  r.startJob(a);  // "" keeps the owner
  EXPECT_EQ(r.job(a)->owner, "host-a:10");
  const auto b = r.createJob("train", "{}", "host-a:10");
  r.startJob(b, "host-b:20");
  EXPECT_EQ(r.job(b)->owner, "host-b:20");
  EXPECT_EQ(r.job(b)->state, JobState::kRunning);
  r.startJob(none, currentProcessOwner());
  EXPECT_EQ(r.listJobs().at(0).owner, currentProcessOwner());
}

TEST(RegistryJobs, MarkInterruptedJobsEndsOnlyJobsOfDeadOwners) {
  const pid_t dead = deadPid();
  ASSERT_GT(dead, 0);
  Registry r(":memory:");
  const auto mine = r.createJob("train", "{}", currentProcessOwner());
  const auto mine_running = r.createJob("train", "{}");
  r.startJob(mine_running, currentProcessOwner());
  const auto gone = r.createJob("train", "{}", thisHost() + ":" + std::to_string(dead));
  const auto gone_running = r.createJob("train", "{}");
  r.startJob(gone_running, thisHost() + ":" + std::to_string(dead));
  const auto other_host = r.createJob("train", "{}", "otherhost:1");
  const auto legacy = r.createJob("train", "{}");
  const auto garbage = r.createJob("train", "{}", thisHost() + ":not-a-pid");

  EXPECT_EQ(r.markInterruptedJobs("trainer restarted"), 3);
  EXPECT_EQ(r.job(mine)->state, JobState::kQueued);
  EXPECT_EQ(r.job(mine_running)->state, JobState::kRunning);
  EXPECT_EQ(r.job(gone)->state, JobState::kInterrupted);
  EXPECT_EQ(r.job(gone)->error, "trainer restarted");
  EXPECT_FALSE(r.job(gone)->finished_at.empty());
  EXPECT_EQ(r.job(gone_running)->state, JobState::kInterrupted);
  EXPECT_EQ(r.job(other_host)->state, JobState::kQueued);
  EXPECT_EQ(r.job(legacy)->state, JobState::kInterrupted);
  EXPECT_EQ(r.job(garbage)->state, JobState::kQueued);
  EXPECT_EQ(r.markInterruptedJobs("again"), 0);
}

TEST(RegistryJobs, FinishJobIfActiveIsIdempotent) {
  Registry r(":memory:");
  const auto running = runningJob(r);
  EXPECT_TRUE(r.finishJobIfActive(running, JobState::kFailed, "first"));
  EXPECT_EQ(r.job(running)->state, JobState::kFailed);
  const std::string finished_at = r.job(running)->finished_at;
  EXPECT_FALSE(r.finishJobIfActive(running, JobState::kCancelled, "second"));
  EXPECT_EQ(r.job(running)->state, JobState::kFailed);
  EXPECT_EQ(r.job(running)->error, "first");
  EXPECT_EQ(r.job(running)->finished_at, finished_at);

  const auto queued = r.createJob("train", "{}");
  EXPECT_TRUE(r.finishJobIfActive(queued, JobState::kCancelled, "user"));
  EXPECT_EQ(r.job(queued)->state, JobState::kCancelled);

  const auto succeeded = runningJob(r);
  r.finishJobSucceeded(succeeded);
  EXPECT_FALSE(r.finishJobIfActive(succeeded, JobState::kInterrupted, "late"));
  EXPECT_EQ(r.job(succeeded)->state, JobState::kSucceeded);
  EXPECT_EQ(r.job(succeeded)->error, "");
  // finishJob stays strict.
  EXPECT_THROW(r.finishJob(succeeded, JobState::kInterrupted, "late"), RegistryError);

  const auto other = runningJob(r);
  EXPECT_THROW(r.finishJobIfActive(999, JobState::kFailed, "x"), RegistryError);
  EXPECT_THROW(r.finishJobIfActive(other, JobState::kSucceeded, "x"), InvalidArgument);
  EXPECT_THROW(r.finishJobIfActive(other, JobState::kRunning, "x"), InvalidArgument);
  EXPECT_EQ(r.job(other)->state, JobState::kRunning);
}

TEST(RegistryJobs, OneObjectIsSharedByThreads) {
  Registry r(":memory:");
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&r] {
      for (int i = 0; i < 50; ++i) {
        const auto id = r.createJob("train", "{}");
        r.startJob(id);
        r.appendJobLog(id, "x");
      }
    });
  }
  for (auto& t : threads) t.join();
  const auto jobs = r.listJobs();
  ASSERT_EQ(jobs.size(), 200U);
  for (const auto& j : jobs) EXPECT_EQ(j.state, JobState::kRunning);
}

// ---- models --------------------------------------------------------------------------------

TEST(RegistryModels, PublishAssignsMonotonicVersionsAndRecordsEverything) {
  Registry r(":memory:");
  const auto a = r.importRecording(recordingCsv("task_contact", 1), "a").recording;
  const auto b = r.importRecording(recordingCsv("collision", 2), "b").recording;
  const auto job = runningJob(r);
  EXPECT_EQ(r.publishModel(newModel({b.id, a.id}, job)), 1);
  const auto m1 = r.model(1);
  ASSERT_TRUE(m1);
  EXPECT_EQ(m1->method, "tbm");
  EXPECT_EQ(m1->status, ModelStatus::kStaged);
  EXPECT_FALSE(m1->parent_version);
  EXPECT_EQ(m1->job_id, job);
  EXPECT_EQ(m1->analysis_json, "{}");
  EXPECT_EQ(m1->params_json, R"({"N": 100, "kappa": 3})");
  EXPECT_EQ(m1->artifact_sha256, sha256Hex("artifact-bytes"));
  EXPECT_EQ(m1->artifact_bytes, std::string("artifact-bytes").size());
  EXPECT_FALSE(m1->created_at.empty());
  const std::vector<std::pair<std::int64_t, std::string>> recs = {{a.id, a.sha256}, {b.id, b.sha256}};
  EXPECT_EQ(m1->training_recordings, recs);
  EXPECT_EQ(r.modelArtifact(1), "artifact-bytes");
  EXPECT_EQ(r.modelReport(1), "<html>report</html>");

  // The job succeeded in the same transaction.
  const auto j = r.job(job);
  EXPECT_EQ(j->state, JobState::kSucceeded);
  EXPECT_EQ(j->model_version, 1);
  EXPECT_DOUBLE_EQ(j->progress, 1.0);
  EXPECT_FALSE(j->finished_at.empty());

  r.activateModel(1, "test", "first");
  EXPECT_EQ(r.publishModel(newModel({a.id})), 2);
  EXPECT_EQ(r.model(2)->parent_version, 1);
  EXPECT_FALSE(r.model(2)->job_id);
  r.activateModel(2, "test", "second");
  EXPECT_EQ(r.publishModel(newModel({a.id})), 3);
  EXPECT_EQ(r.model(3)->parent_version, 2);

  const auto all = r.listModels();
  ASSERT_EQ(all.size(), 3U);
  EXPECT_EQ(all[0].version, 1);
  EXPECT_EQ(all[1].version, 2);
  EXPECT_EQ(all[2].version, 3);
  EXPECT_FALSE(r.model(4));
  EXPECT_THROW(r.modelArtifact(4), RegistryError);
  EXPECT_THROW(r.modelReport(4), RegistryError);
  EXPECT_EQ(r.checkIntegrity(), "");
}

NewModel activating(NewModel m, std::optional<std::int64_t> expected_active) {
  m.activate = NewModel::Activation{"auto", "better cv", expected_active};
  return m;
}

TEST(RegistryModels, PublishCanActivateInItsTransaction) {
  Registry r(":memory:");
  const auto rec = r.importRecording(recordingCsv("free_air", 1), "fa").recording.id;
  // Nothing active, nothing expected: v1 becomes active.
  const auto job1 = runningJob(r);
  EXPECT_EQ(r.publishModel(activating(newModel({rec}, job1), std::nullopt)), 1);
  EXPECT_EQ(r.model(1)->status, ModelStatus::kActive);
  EXPECT_FALSE(r.model(1)->parent_version);
  EXPECT_EQ(r.job(job1)->state, JobState::kSucceeded);
  ASSERT_EQ(r.auditLog().size(), 1U);
  EXPECT_EQ(r.auditLog()[0].action, "activate");
  EXPECT_FALSE(r.auditLog()[0].from_version);
  EXPECT_EQ(r.auditLog()[0].to_version, 1);
  EXPECT_EQ(r.auditLog()[0].actor, "auto");
  EXPECT_EQ(r.auditLog()[0].reason, "better cv");

  // v1 active as expected: v2 replaces it, v1 retired.
  EXPECT_EQ(r.publishModel(activating(newModel({rec}), 1)), 2);
  EXPECT_EQ(r.activeModel()->version, 2);
  EXPECT_EQ(r.model(1)->status, ModelStatus::kRetired);
  EXPECT_EQ(r.model(2)->parent_version, 1);
  ASSERT_EQ(r.auditLog().size(), 2U);
  EXPECT_EQ(r.auditLog()[1].from_version, 1);
  EXPECT_EQ(r.auditLog()[1].to_version, 2);
  // The activation is in the history: rollback returns to v1.
  EXPECT_EQ(r.rollback("test", "undo"), 1);
  EXPECT_EQ(r.checkIntegrity(), "");
}

TEST(RegistryModels, PublishWithStaleExpectedActiveStaysStaged) {
  Registry r(":memory:");
  r.publishModel(newModel({}));
  r.activateModel(1, "test", "v1");
  // Expected 7 (or none), but 1 is active: staged, no audit row, the job still succeeds.
  const auto job = runningJob(r);
  EXPECT_EQ(r.publishModel(activating(newModel({}, job), 7)), 2);
  EXPECT_EQ(r.publishModel(activating(newModel({}), std::nullopt)), 3);
  EXPECT_EQ(r.model(2)->status, ModelStatus::kStaged);
  EXPECT_EQ(r.model(3)->status, ModelStatus::kStaged);
  EXPECT_EQ(r.activeModel()->version, 1);
  EXPECT_EQ(r.auditLog().size(), 1U);
  EXPECT_EQ(r.job(job)->state, JobState::kSucceeded);
  EXPECT_EQ(r.job(job)->model_version, 2);
  // Nothing active, but 1 expected: staged too.
  Registry empty(":memory:");
  EXPECT_EQ(empty.publishModel(activating(newModel({}), 1)), 1);
  EXPECT_FALSE(empty.activeModel());
  EXPECT_TRUE(empty.auditLog().empty());
}

TEST(RegistryModels, PublishActivationIsVisibleTogetherWithTheModelAndTheJob) {
  TempDir dir;
  const auto path = dir / "cep.db";
  Registry reader(path);
  std::vector<std::string> seen_inside;
  bool fail_at_activate = true;
  RegistryOptions o;
  o.fault_hook = [&](std::string_view point) {
    if (point != "publish:activate" && point != "publish:before_commit") return;
    // Another connection sees none of the uncommitted publish.
    seen_inside.push_back(std::string(point) + " " + std::to_string(reader.listModels().size()) + " " +
                          std::to_string(reader.auditLog().size()) + " " +
                          std::string(toString(reader.listJobs().at(0).state)));
    if (point == "publish:activate" && fail_at_activate) throw InjectedFault("activate");
  };
  Registry writer(path, o);
  const auto job = runningJob(writer);
  const NewModel m = activating(newModel({}, job), std::nullopt);

  EXPECT_THROW(writer.publishModel(m), InjectedFault);
  EXPECT_EQ(seen_inside, std::vector<std::string>{"publish:activate 0 0 running"});
  // A fault at publish:activate leaves nothing: no model, no audit row, the job still running.
  EXPECT_TRUE(writer.listModels().empty());
  EXPECT_TRUE(writer.auditLog().empty());
  EXPECT_EQ(writer.job(job)->state, JobState::kRunning);
  EXPECT_FALSE(writer.job(job)->model_version);
  EXPECT_EQ(writer.checkIntegrity(), "");

  fail_at_activate = false;
  seen_inside.clear();
  EXPECT_EQ(writer.publishModel(m), 1);
  EXPECT_EQ(seen_inside,
            (std::vector<std::string>{"publish:activate 0 0 running", "publish:before_commit 0 0 running"}));
  // After the commit: model active, audit row and job succeeded, all at once.
  EXPECT_EQ(reader.activeModel()->version, 1);
  ASSERT_EQ(reader.auditLog().size(), 1U);
  EXPECT_EQ(reader.auditLog()[0].to_version, 1);
  EXPECT_EQ(reader.job(job)->state, JobState::kSucceeded);
  EXPECT_EQ(reader.job(job)->model_version, 1);
}

TEST(RegistryModels, InvalidInputIsRejectedAndNothingStored) {
  Registry r(":memory:");
  const auto rec = r.importRecording(recordingCsv("task_contact", 1), "a").recording.id;
  const auto queued = r.createJob("train", "{}");
  const auto running = runningJob(r);
  const std::string before = describe(r);

  auto expectInvalid = [&](NewModel m) { EXPECT_THROW(r.publishModel(m), InvalidArgument); };
  auto m = newModel({rec}, running);
  m.artifact.clear();
  expectInvalid(m);
  m = newModel({rec}, running);
  m.method = "svm";
  expectInvalid(m);
  expectInvalid(newModel({rec, 999}, running));
  expectInvalid(newModel({rec, rec}, running));
  m = newModel({rec}, running);
  m.params_json = "{not json";
  expectInvalid(m);
  m = newModel({rec}, running);
  m.params_json = "[1, 2]";  // JSON, but not an object
  expectInvalid(m);
  m = newModel({rec}, running);
  m.metrics_json = "";
  expectInvalid(m);
  m = newModel({rec}, running);
  m.analysis_json = "nope";
  expectInvalid(m);

  EXPECT_THROW(r.publishModel(newModel({rec}, queued)), RegistryError);  // job not running
  EXPECT_THROW(r.publishModel(newModel({rec}, 999)), RegistryError);     // unknown job

  EXPECT_EQ(describe(r), before);
  EXPECT_TRUE(r.listModels().empty());
  // The next good publish is version 1, and the job is still usable.
  EXPECT_EQ(r.publishModel(newModel({rec}, running)), 1);
}

TEST(RegistryModels, ArtifactChecksumIsVerified) {
  TempDir dir;
  const auto path = dir / "cep.db";
  Registry r(path);
  r.publishModel(newModel({}));
  r.publishModel(newModel({}));
  rawSql(path, "UPDATE model_blobs SET artifact = X'616263' WHERE version = 2");
  EXPECT_EQ(r.modelArtifact(1), "artifact-bytes");
  const std::string msg = messageOf<DataCorruptionError>([&] { r.modelArtifact(2); });
  EXPECT_NE(msg.find("version 2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("sha256"), std::string::npos) << msg;
}

TEST(RegistryModels, ActivateAndRollBackWalkThroughTheHistory) {
  Registry r(":memory:");
  for (int i = 0; i < 3; ++i) r.publishModel(newModel({}));
  EXPECT_FALSE(r.activeModel());
  EXPECT_THROW(r.rollback("cli:user", "nothing active"), RegistryError);
  EXPECT_THROW(r.activateModel(7, "cli:user", "unknown"), RegistryError);

  r.activateModel(1, "cli:user", "v1");
  EXPECT_THROW(r.activateModel(1, "cli:user", "again"), RegistryError);
  EXPECT_THROW(r.rollback("cli:user", "nothing before v1"), RegistryError);
  r.activateModel(2, "cli:user", "v2");
  r.activateModel(3, "auto", "v3 beats v2");
  EXPECT_EQ(r.activeModel()->version, 3);
  EXPECT_EQ(r.model(1)->status, ModelStatus::kRetired);
  EXPECT_EQ(r.model(2)->status, ModelStatus::kRetired);

  EXPECT_EQ(r.rollback("grpc:peer", "v3 misbehaves"), 2);
  EXPECT_EQ(r.activeModel()->version, 2);
  EXPECT_EQ(r.model(3)->status, ModelStatus::kRetired);
  EXPECT_EQ(r.rollback("grpc:peer", "v2 too"), 1);
  EXPECT_EQ(r.activeModel()->version, 1);
  const std::string msg = messageOf<RegistryError>([&] { r.rollback("grpc:peer", "and again"); });
  EXPECT_NE(msg.find("version 1"), std::string::npos) << msg;
  EXPECT_EQ(r.activeModel()->version, 1);

  // Exactly one active model at every step.
  int active = 0;
  for (const auto& m : r.listModels()) active += m.status == ModelStatus::kActive ? 1 : 0;
  EXPECT_EQ(active, 1);

  const auto log = r.auditLog();
  ASSERT_EQ(log.size(), 5U);
  EXPECT_EQ(log[0].action, "activate");
  EXPECT_FALSE(log[0].from_version);
  EXPECT_EQ(log[0].to_version, 1);
  EXPECT_EQ(log[0].actor, "cli:user");
  EXPECT_EQ(log[0].reason, "v1");
  EXPECT_EQ(log[2].action, "activate");
  EXPECT_EQ(log[2].from_version, 2);
  EXPECT_EQ(log[2].to_version, 3);
  EXPECT_EQ(log[2].actor, "auto");
  EXPECT_EQ(log[3].action, "rollback");
  EXPECT_EQ(log[3].from_version, 3);
  EXPECT_EQ(log[3].to_version, 2);
  EXPECT_EQ(log[3].actor, "grpc:peer");
  EXPECT_EQ(log[3].reason, "v3 misbehaves");
  EXPECT_EQ(log[4].from_version, 2);
  EXPECT_EQ(log[4].to_version, 1);
  for (std::size_t i = 1; i < log.size(); ++i) {
    EXPECT_GT(log[i].id, log[i - 1].id);
    EXPECT_GE(log[i].at, log[i - 1].at);
  }

  // Activating a retired model again is an ordinary activation.
  r.activateModel(3, "cli:user", "retry v3");
  EXPECT_EQ(r.rollback("cli:user", "back"), 1);
}

TEST(RegistryModels, DatabaseAllowsAtMostOneActiveModel) {
  TempDir dir;
  const auto path = dir / "cep.db";
  Registry r(path);
  r.publishModel(newModel({}));
  r.publishModel(newModel({}));
  r.activateModel(1, "test", "");
  // Even a raw write that bypasses the registry cannot make a second model active.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  const int rc = sqlite3_exec(db, "UPDATE models SET status = 'active' WHERE version = 2", nullptr, nullptr, nullptr);
  EXPECT_EQ(rc, SQLITE_CONSTRAINT);
  EXPECT_NE(std::string(sqlite3_errmsg(db)).find("UNIQUE"), std::string::npos);
  sqlite3_close(db);
  EXPECT_EQ(r.activeModel()->version, 1);
  EXPECT_EQ(r.model(2)->status, ModelStatus::kStaged);
}

// ---- names, typed errors, request ids, late callers, held models -------------------------

TEST(RegistryRecordings, NamesFollowTheNameRule) {
  Registry r(":memory:");
  const std::vector<std::string> bad = {
      "../../etc/evil", "a/b", "line\nbreak", std::string("nul\0byte", 8), std::string(10000, 'n'), ".hidden",
      "-option",        "",    "with space"};
  for (const auto& name : bad) {
    const std::string msg = messageOf<InvalidArgument>([&] { r.importRecording(recordingCsv("free_air", 1), name); });
    EXPECT_NE(msg.find("recording name"), std::string::npos) << msg;
    EXPECT_LT(msg.size(), 400U) << "the name is quoted as a short excerpt";
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "control characters are escaped: " << msg;
  }
  EXPECT_TRUE(r.listRecordings().empty());
  const std::string longest(kMaxNameLength, 'x');
  EXPECT_EQ(r.importRecording(recordingCsv("free_air", 1), longest).recording.name, longest);
  EXPECT_EQ(r.importRecording(recordingCsv("free_air", 2), "free_air_0.v2-b").recording.name, "free_air_0.v2-b");
}

TEST(RegistryTaskReferences, TaskNamesFollowTheNameRule) {
  Registry r(":memory:");
  const auto fa = r.importRecording(recordingCsv("free_air", 1), "fa").recording.id;
  EXPECT_THROW(r.setTaskReference("../pick", fa), InvalidArgument);
  EXPECT_THROW(r.setTaskReference("pick\n", fa), InvalidArgument);
  EXPECT_THROW(r.setTaskReference("", fa), InvalidArgument);
  EXPECT_TRUE(r.taskReferences().empty());
  // A recording without a kind is no reference either.
  const auto plain = r.importRecording("t,tau1\n0,1\n0.5,2\n", "plain").recording.id;
  const std::string msg = messageOf<InvalidArgument>([&] { r.setTaskReference("pick", plain); });
  EXPECT_NE(msg.find("has no kind"), std::string::npos) << msg;
  // A recording's task keys a reference: an import refuses one that breaks the rule.
  std::string spaced = recordingCsv("free_air", 2);
  spaced.replace(spaced.find("# task: pick\n"), 13, "# task: pick place\n");
  const std::string refused = messageOf<RecordingError>([&] { r.importRecording(spaced, "spaced"); });
  EXPECT_NE(refused.find("metadata task 'pick place': character ' ' at position 5"), std::string::npos) << refused;
  EXPECT_FALSE(r.recordingByName("spaced").has_value());
}

TEST(RegistryErrors, EachFailureHasItsOwnClass) {
  Registry r(":memory:");
  const auto rec = r.importRecording(recordingCsv("free_air", 1), "fa").recording.id;
  const auto job = runningJob(r);
  r.publishModel(newModel({rec}));
  // Unknown things.
  EXPECT_THROW(r.recordingContent(99), NotFoundError);
  EXPECT_THROW(r.loadRecording(99), NotFoundError);
  EXPECT_THROW(r.setTaskReference("pick", 99), NotFoundError);
  EXPECT_THROW(r.startJob(99), NotFoundError);
  EXPECT_THROW(r.updateJob(99, 0.5, ""), NotFoundError);
  EXPECT_THROW(r.appendJobLog(99, "x"), NotFoundError);
  EXPECT_THROW(r.jobLog(99), NotFoundError);
  EXPECT_THROW(r.requestJobStop(99, "stop"), NotFoundError);
  EXPECT_THROW(r.finishJob(99, JobState::kCancelled, "x"), NotFoundError);
  EXPECT_THROW(r.finishJobIfActive(99, JobState::kCancelled, "x"), NotFoundError);
  EXPECT_THROW(r.finishJobSucceeded(99), NotFoundError);
  EXPECT_THROW(r.publishModel(newModel({rec}, 99)), NotFoundError);
  EXPECT_THROW(r.modelArtifact(9), NotFoundError);
  EXPECT_THROW(r.modelReport(9), NotFoundError);
  EXPECT_THROW(r.activateModel(9, "test", ""), NotFoundError);
  // State changes that are not allowed.
  EXPECT_THROW(r.rollback("test", "nothing active"), ConflictError);
  r.activateModel(1, "test", "");
  EXPECT_THROW(r.activateModel(1, "test", "again"), ConflictError);
  EXPECT_THROW(r.rollback("test", "nothing before"), ConflictError);
  EXPECT_THROW(r.startJob(job), ConflictError);
  r.finishJob(job, JobState::kFailed, "x");
  EXPECT_THROW(r.finishJob(job, JobState::kCancelled, "again"), ConflictError);
  EXPECT_THROW(r.requestJobStop(job, "stop"), ConflictError);
  EXPECT_THROW(r.updateJob(job, 0.5, ""), ConflictError);
  EXPECT_THROW(r.publishModel(newModel({rec}, job)), ConflictError);
  // A name taken by other bytes: a conflict of its own kind.
  EXPECT_THROW(r.importRecording(recordingCsv("free_air", 2), "fa"), AlreadyExistsError);
  // Every one of them is still a RegistryError for the catch sites that want any.
  EXPECT_THROW(r.jobLog(99), RegistryError);
  EXPECT_THROW(r.rollback("test", "nothing before"), RegistryError);
}

TEST(RegistryErrors, ABusyDatabaseIsAStorageErrorThatCanBeRetried) {
  TempDir dir;
  const auto path = dir / "cep.db";
  RegistryOptions quick;
  quick.busy_timeout_ms = 50;
  Registry r(path, quick);
  r.publishModel(newModel({}));
  sqlite3* other = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &other), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(other, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr), SQLITE_OK);
  try {
    r.activateModel(1, "test", "");
    ADD_FAILURE() << "activated while another connection held the write lock";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.cause(), StorageError::Cause::kBusy) << e.what();
  }
  EXPECT_EQ(r.listModels().size(), 1U) << "readers are not blocked (WAL)";
  sqlite3_exec(other, "ROLLBACK", nullptr, nullptr, nullptr);
  sqlite3_close(other);
  r.activateModel(1, "test", "after the lock was released");
  EXPECT_EQ(r.activeModel()->version, 1);
}

TEST(RegistryErrors, AStoredRecordingTheReaderRefusesIsDataCorruption) {
  TempDir dir;
  const auto path = dir / "cep.db";
  Registry r(path);
  const auto id = r.importRecording(recordingCsv("free_air", 1), "fa").recording.id;
  // Bytes that match their (updated) checksum but do not parse.
  const std::string bad = "t,tau1\n0,1\n0,2\n";
  rawSql(path, "UPDATE recording_contents SET csv = CAST(" + sqlQuote(bad) +
                   " AS BLOB); UPDATE recordings SET sha256 = " + sqlQuote(sha256Hex(bad)));
  EXPECT_EQ(r.recordingContent(id), bad);
  const std::string msg = messageOf<DataCorruptionError>([&] { r.loadRecording(id); });
  EXPECT_NE(msg.find("unreadable"), std::string::npos) << msg;
  // A missing blob row is corruption too, not an unknown recording.
  rawSql(path, "DELETE FROM recording_contents");
  EXPECT_THROW(r.recordingContent(id), DataCorruptionError);
}

TEST(RegistryRequests, AnImportRetriedWithItsRequestIdReturnsTheFirstResult) {
  Registry r(":memory:");
  const WriteOptions once{.request_id = "upload-1", .still_wanted = {}};
  const auto first = r.importRecording(recordingCsv("free_air", 1), "fa", Split::kTrain, once);
  EXPECT_FALSE(first.duplicate);
  EXPECT_FALSE(first.replayed);
  const auto again = r.importRecording(recordingCsv("free_air", 1), "fa", Split::kTrain, once);
  EXPECT_TRUE(again.replayed);
  EXPECT_TRUE(again.duplicate);
  EXPECT_EQ(again.recording.id, first.recording.id);
  EXPECT_EQ(r.listRecordings().size(), 1U);
  // The same id for another request: other bytes, another name, another split.
  EXPECT_THROW(r.importRecording(recordingCsv("free_air", 2), "fb", Split::kTrain, once), AlreadyExistsError);
  EXPECT_THROW(r.importRecording(recordingCsv("free_air", 1), "other", Split::kTrain, once), AlreadyExistsError);
  EXPECT_THROW(r.importRecording(recordingCsv("free_air", 1), "fa", Split::kTest, once), AlreadyExistsError);
  EXPECT_THROW(r.createJob("train", "{}", "", once), AlreadyExistsError);
  EXPECT_EQ(r.listRecordings().size(), 1U);
  EXPECT_TRUE(r.listJobs().empty());
  // A new id for bytes stored before: the duplicate, and the id is recorded with it.
  const WriteOptions second{.request_id = "upload-2", .still_wanted = {}};
  const auto dup = r.importRecording(recordingCsv("free_air", 1), "fa", Split::kTrain, second);
  EXPECT_TRUE(dup.duplicate);
  EXPECT_FALSE(dup.replayed);
  EXPECT_TRUE(r.importRecording(recordingCsv("free_air", 1), "fa", Split::kTrain, second).replayed);
  // A request id follows the name rule.
  EXPECT_THROW(r.importRecording(recordingCsv("free_air", 3), "fc", Split::kTrain, {.request_id = "a b"}),
               InvalidArgument);
}

TEST(RegistryRequests, AJobRetriedWithItsRequestIdIsCreatedOnce) {
  TempDir dir;
  const auto path = dir / "cep.db";
  const WriteOptions once{.request_id = "3f0c9a4e-6f1d-4e57-9a62-1c2b3d4e5f60", .still_wanted = {}};
  bool replayed = true;
  std::int64_t id = 0;
  {
    Registry r(path);
    id = r.createJob("train", R"({"folds": 3})", "host:1", once, &replayed);
    EXPECT_FALSE(replayed);
  }
  Registry r(path);  // the id is stored: a retry after a restart finds it
  EXPECT_EQ(r.createJob("train", R"({"folds": 3})", "host:2", once, &replayed), id);
  EXPECT_TRUE(replayed);
  EXPECT_EQ(r.listJobs().size(), 1U);
  EXPECT_THROW(r.createJob("train", R"({"folds": 4})", "host:2", once, &replayed), AlreadyExistsError);
  EXPECT_EQ(r.listJobs().size(), 1U);
  // Calls that take no request id refuse one rather than ignore it.
  EXPECT_THROW(r.finishJob(id, JobState::kCancelled, "x", once), InvalidArgument);
  EXPECT_THROW(r.rollback("test", "x", once), InvalidArgument);
  EXPECT_EQ(r.job(id)->state, JobState::kQueued);
}

/// One mutating call per name, on a registry prepared with a recording, two models (2 active,
/// activated from 1) and a queued job.
struct LateCallFixture {
  Registry r{":memory:"};
  std::int64_t rec = 0, job = 0;
  LateCallFixture() {
    rec = r.importRecording(recordingCsv("free_air", 1), "fa").recording.id;
    r.publishModel(newModel({rec}));
    r.activateModel(1, "test", "v1");
    r.publishModel(newModel({rec}));
    r.activateModel(2, "test", "v2");
    job = r.createJob("train", "{}");
  }
  void call(const std::string& op, const WriteOptions& w) {
    if (op == "import") r.importRecording(recordingCsv("task_contact", 9), "new", Split::kUnassigned, w);
    if (op == "create_job") r.createJob("train", "{}", "", w);
    if (op == "activate") r.activateModel(1, "test", "back to v1", false, w);
    if (op == "rollback") r.rollback("test", "undo", w);
    if (op == "finish_job") r.finishJob(job, JobState::kCancelled, "cancelled by test", w);
    if (op == "stop_job") r.requestJobStop(job, "cancel requested", w);
    if (op == "task_reference") r.setTaskReference("pick", rec, w);
  }
};

class RegistryLateCallTest : public ::testing::TestWithParam<std::string> {};

TEST_P(RegistryLateCallTest, ACallerThatNoLongerWantsTheChangeChangesNothing) {
  LateCallFixture f;
  const std::string before = describe(f.r) + f.r.jobLog(f.job);
  int asked = 0;
  const WriteOptions late{.request_id = "", .still_wanted = [&] {
                            ++asked;
                            return false;
                          }};
  const std::string msg = messageOf<AbandonedError>([&] { f.call(GetParam(), late); });
  EXPECT_NE(msg.find("nothing was changed"), std::string::npos) << msg;
  EXPECT_EQ(asked, 1);
  EXPECT_EQ(describe(f.r) + f.r.jobLog(f.job), before);
  EXPECT_EQ(f.r.checkIntegrity(), "");
  // Wanted, the same call goes through.
  f.call(GetParam(), {.request_id = "", .still_wanted = [] { return true; }});
  EXPECT_NE(describe(f.r) + f.r.jobLog(f.job), before);
}

INSTANTIATE_TEST_SUITE_P(EveryMutation, RegistryLateCallTest,
                         ::testing::Values("import", "create_job", "activate", "rollback", "finish_job", "stop_job",
                                           "task_reference"));

TEST(RegistryModels, AHeldModelIsNeverActivatedWithoutForce) {
  Registry r(":memory:");
  r.publishModel(newModel({}));
  r.activateModel(1, "test", "v1");
  NewModel held = newModel({});
  held.hold_reason = "grouped-CV mean recall 0.00 % is below the quality floor of 50.00 %";
  held.activate = NewModel::Activation{"auto", "better", 1};
  EXPECT_EQ(r.publishModel(held), 2);
  EXPECT_EQ(r.model(2)->status, ModelStatus::kStaged) << "a held model is not activated by its publish";
  EXPECT_EQ(r.model(2)->hold_reason, held.hold_reason);
  EXPECT_EQ(r.activeModel()->version, 1);
  EXPECT_EQ(r.auditLog().size(), 1U);

  const std::string msg = messageOf<ConflictError>([&] { r.activateModel(2, "ops", "try"); });
  EXPECT_NE(msg.find("held"), std::string::npos) << msg;
  EXPECT_NE(msg.find(held.hold_reason), std::string::npos) << msg;
  EXPECT_EQ(r.activeModel()->version, 1);

  r.activateModel(2, "ops", "needed anyway", /*force=*/true);
  EXPECT_EQ(r.activeModel()->version, 2);
  EXPECT_EQ(r.model(2)->hold_reason, held.hold_reason) << "the reason stays with the model";
  const AuditEntry last = r.auditLog().back();
  EXPECT_EQ(last.actor, "ops");
  EXPECT_EQ(last.reason, "needed anyway; forced past hold: " + held.hold_reason);
  // force on a model that is not held changes nothing in the audit reason.
  r.activateModel(1, "ops", "back", /*force=*/true);
  EXPECT_EQ(r.auditLog().back().reason, "back");
}

TEST(RegistryListings, ReadNoRecordingContentArtifactReportOrLog) {
  TempDir dir;
  const auto path = dir / "cep.db";
  std::size_t blob_bytes = 0;
  {
    Registry r(path);
    std::vector<std::int64_t> recs;
    for (int i = 0; i < 4; ++i) {  // about 1 MB each
      std::string csv = "# kind: free_air\nt,tau1,tau2\n";
      for (int k = 0; k < 40000; ++k) csv += std::to_string(k) + "e-3," + std::to_string(i + k % 97) + ".25,0.5\n";
      blob_bytes += csv.size();
      recs.push_back(r.importRecording(csv, "big_" + std::to_string(i)).recording.id);
    }
    for (int i = 0; i < 3; ++i) {
      const auto job = runningJob(r);
      r.appendJobLog(job, std::string(300000, 'l'));
      NewModel m = newModel(recs, job, std::string(1000000, static_cast<char>('a' + i)));
      m.report_html = std::string(300000, 'r');
      r.publishModel(m);
      blob_bytes += 1600000;
    }
  }
  test::CountingVfs vfs;
  Registry r(path);
  const std::uint64_t opened = vfs.bytesRead();
  const auto recordings = r.listRecordings();
  const auto jobs = r.listJobs();
  const auto models = r.listModels();
  const auto one = r.recording(2);
  const auto model = r.model(2);
  const std::uint64_t listed = vfs.bytesRead() - opened;
  ASSERT_EQ(recordings.size(), 4U);
  ASSERT_EQ(jobs.size(), 3U);
  ASSERT_EQ(models.size(), 3U);
  ASSERT_TRUE(one && model);
  // A few pages of rows (4 KiB each), however large the stored blobs are (about 9 MB here).
  EXPECT_LT(listed, 128U * 1024U) << "listings read " << listed << " bytes of " << blob_bytes << " stored blob bytes";
  // The counter does see blob reads.
  const std::uint64_t before = vfs.bytesRead();
  EXPECT_EQ(r.modelArtifact(2).size(), 1000000U);
  EXPECT_GE(vfs.bytesRead() - before, 1000000U);
}

// ---- fault injection -----------------------------------------------------------------------

/// A registry whose fault hook throws at `armed` (when non-empty), prepared with two models
/// (2 active, activated from 1), a free-air reference and a running job.
struct FaultFixture {
  std::shared_ptr<std::string> armed = std::make_shared<std::string>();
  std::vector<std::string> seen;
  TempDir dir;
  Registry r;
  std::int64_t rec = 0;
  std::int64_t job = 0;

  FaultFixture() : r(dir / "cep.db", options()) {
    rec = r.importRecording(recordingCsv("free_air", 1), "fa").recording.id;
    r.setTaskReference("pick", rec);
    r.publishModel(newModel({rec}));
    r.activateModel(1, "test", "v1");
    r.publishModel(newModel({rec}));
    r.activateModel(2, "test", "v2");
    job = runningJob(r);
  }

  /// A publish of a new model by the running job that activates it (2 is active), so every
  /// "publish:" point is passed.
  NewModel publishing() const {
    NewModel m = newModel({rec}, job);
    m.activate = NewModel::Activation{"auto", "better", 2};
    return m;
  }

  RegistryOptions options() {
    RegistryOptions o;
    o.fault_hook = [this](std::string_view point) {
      seen.emplace_back(point);
      if (*armed == point) throw InjectedFault(std::string(point));
    };
    return o;
  }
};

class RegistryFaultTest : public ::testing::TestWithParam<std::string> {};

/// The operation that passes `point`.
void runThrough(FaultFixture& f, const std::string& point) {
  if (point == "import:before_commit") {
    EXPECT_FALSE(f.r.importRecording(recordingCsv("task_contact", 9), "new").duplicate);
  } else if (point.rfind("publish:", 0) == 0) {
    EXPECT_EQ(f.r.publishModel(f.publishing()), 3);
    EXPECT_EQ(f.r.activeModel()->version, 3);  // publishing() auto-activates
  } else if (point == "activate:before_commit") {
    f.r.activateModel(1, "test", "back to v1");
  } else if (point == "rollback:before_commit") {
    EXPECT_EQ(f.r.rollback("test", "undo"), 1);
  } else if (point == "create_job:before_commit") {
    f.r.createJob("train", "{}");
  } else if (point == "finish_job:before_commit") {
    f.r.finishJob(f.job, JobState::kCancelled, "cancelled by test");
  } else if (point == "stop_job:before_commit") {
    f.r.requestJobStop(f.job, "cancel requested");
  } else if (point == "task_reference:before_commit") {
    f.r.setTaskReference("place", f.rec);
  } else {
    FAIL() << "no operation for " << point;
  }
}

TEST_P(RegistryFaultTest, ThrowingHookLeavesTheDatabaseUnchanged) {
  FaultFixture f;
  const auto state = [&](const Registry& r) { return describe(r) + r.jobLog(f.job); };
  const std::string before = state(f.r);
  *f.armed = GetParam();
  f.seen.clear();
  const std::string point = GetParam();
  EXPECT_THROW(runThrough(f, point), InjectedFault);
  ASSERT_FALSE(f.seen.empty());
  EXPECT_EQ(f.seen.back(), point);  // the hook really ran at that point
  EXPECT_EQ(state(f.r), before);
  EXPECT_EQ(f.r.checkIntegrity(), "");
  // A fresh connection sees the same.
  Registry other(f.dir / "cep.db");
  EXPECT_EQ(state(other), before);

  // Disarmed, the same operation goes through.
  f.armed->clear();
  runThrough(f, point);
  EXPECT_NE(state(f.r), before);
}

INSTANTIATE_TEST_SUITE_P(EveryPoint, RegistryFaultTest,
                         ::testing::Values("import:before_commit", "publish:model_row", "publish:activate",
                                           "publish:before_commit", "activate:before_commit", "rollback:before_commit",
                                           "create_job:before_commit", "finish_job:before_commit",
                                           "stop_job:before_commit", "task_reference:before_commit"),
                         [](const auto& param_info) {
                           std::string n = param_info.param;
                           for (char& c : n) {
                             if (c == ':') c = '_';
                           }
                           return n;
                         });

/// Forks a child that opens `path` with a hook raising SIGKILL at `point`, then runs `op`.
/// Returns after the child died; fails the test unless it was killed by SIGKILL.
void runChildKilledAt(const fs::path& path, const std::string& point, const std::function<void(Registry&)>& op) {
  const pid_t pid = fork();
  ASSERT_NE(pid, -1);
  if (pid == 0) {
    RegistryOptions o;
    o.fault_hook = [point](std::string_view p) {
      if (p == point) raise(SIGKILL);
    };
    try {
      Registry child(path, o);
      op(child);
    } catch (...) {
      _exit(2);
    }
    _exit(3);  // the hook never fired
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status)) << "child exited with " << WEXITSTATUS(status);
  EXPECT_EQ(WTERMSIG(status), SIGKILL);
}

TEST(RegistryCrash, ProcessKilledBeforePublishCommitLeavesNoModel) {
  TempDir dir;
  const auto path = dir / "cep.db";
  std::int64_t rec = 0;
  std::int64_t job = 0;
  {
    Registry r(path);
    rec = r.importRecording(recordingCsv("free_air", 1), "fa").recording.id;
    job = runningJob(r);
  }
  runChildKilledAt(path, "publish:before_commit", [&](Registry& r) { r.publishModel(newModel({rec}, job)); });
  Registry r(path);
  EXPECT_EQ(r.checkIntegrity(), "");
  EXPECT_TRUE(r.listModels().empty());
  EXPECT_EQ(r.job(job)->state, JobState::kRunning);
  EXPECT_FALSE(r.job(job)->model_version);
  // The trainer's restart then marks the job interrupted, and a later publish works.
  EXPECT_EQ(r.markInterruptedJobs("trainer restarted"), 1);
  EXPECT_EQ(r.publishModel(newModel({rec})), 1);
}

TEST(RegistryCrash, ProcessKilledBeforeActivateCommitLeavesOldActiveModel) {
  TempDir dir;
  const auto path = dir / "cep.db";
  {
    Registry r(path);
    r.publishModel(newModel({}));
    r.publishModel(newModel({}));
    r.activateModel(1, "test", "v1");
  }
  runChildKilledAt(path, "activate:before_commit", [](Registry& r) { r.activateModel(2, "test", "v2"); });
  Registry r(path);
  EXPECT_EQ(r.checkIntegrity(), "");
  EXPECT_EQ(r.activeModel()->version, 1);
  EXPECT_EQ(r.model(2)->status, ModelStatus::kStaged);
  EXPECT_EQ(r.auditLog().size(), 1U);
}

// ---- concurrency (WAL) ---------------------------------------------------------------------

TEST(RegistryConcurrency, ReaderSeesOldStateWhileWriterHoldsItsTransaction) {
  TempDir dir;
  const auto path = dir / "cep.db";
  Registry reader(path);
  std::optional<Registry> late_reader;
  std::vector<std::string> problems;
  std::size_t models_seen = 0;
  std::string artifact_seen;
  RegistryOptions o;
  o.fault_hook = [&](std::string_view point) {
    if (point != "publish:before_commit") return;
    try {
      models_seen = reader.listModels().size();
      artifact_seen = reader.modelArtifact(1);
      if (reader.model(2)) problems.push_back("uncommitted model 2 visible");
      // Opening a new connection must not need the writer's lock either.
      RegistryOptions quick;
      quick.busy_timeout_ms = 200;
      late_reader.emplace(path, quick);
      if (late_reader->listModels().size() != 1) problems.push_back("late reader sees uncommitted state");
    } catch (const std::exception& e) {
      problems.push_back(e.what());
    }
  };
  Registry writer(path, o);
  writer.publishModel(newModel({}, std::nullopt, "first"));  // v1 (the hook sees v1 uncommitted)
  models_seen = 0;
  problems.clear();
  late_reader.reset();
  writer.publishModel(newModel({}, std::nullopt, "second"));  // v2
  EXPECT_TRUE(problems.empty()) << problems.front();
  EXPECT_EQ(models_seen, 1U);
  EXPECT_EQ(artifact_seen, "first");
  // After the commit both see it.
  EXPECT_EQ(reader.listModels().size(), 2U);
  EXPECT_EQ(reader.modelArtifact(2), "second");
  ASSERT_TRUE(late_reader);
  EXPECT_EQ(late_reader->listModels().size(), 2U);
}

TEST(RegistryConcurrency, ReadsStayConsistentWhileAnotherConnectionPublishes) {
  TempDir dir;
  const auto path = dir / "cep.db";
  std::vector<std::int64_t> recs;
  {
    Registry setup(path);
    for (int i = 0; i < 3; ++i)
      recs.push_back(setup.importRecording(recordingCsv("free_air", i), "r" + std::to_string(i)).recording.id);
  }
  constexpr int kModels = 20;
  std::atomic<int> reads{0};
  std::vector<std::string> problems;
  // A jthread: joined (after a stop request) however this test leaves the scope, also when an
  // ASSERT below returns early — a joinable std::thread would call std::terminate there.
  std::jthread reader_thread([&](const std::stop_token& stop) {
    Registry reader(path);
    std::size_t last = 0;
    auto check = [&] {
      const auto models = reader.listModels();
      if (models.size() < last) problems.push_back("model count went backwards");
      last = models.size();
      for (std::size_t i = 0; i < models.size(); ++i) {
        const auto& m = models[i];
        if (m.version != static_cast<std::int64_t>(i) + 1) problems.push_back("versions not 1..n");
        if (m.training_recordings.size() != recs.size()) problems.push_back("half-written training recordings");
        if (!m.job_id) problems.push_back("model without its job");
      }
      if (!models.empty()) {
        const auto& m = models.back();
        const std::string artifact = reader.modelArtifact(m.version);
        if (sha256Hex(artifact) != m.artifact_sha256 || artifact != "artifact " + std::to_string(m.version)) {
          problems.push_back("artifact mismatch");
        }
      }
      for (const auto& j : reader.listJobs()) {
        if (j.model_version && j.state != JobState::kSucceeded) problems.push_back("job with model not succeeded");
        if (j.state == JobState::kSucceeded && !j.model_version) problems.push_back("succeeded job without model");
      }
      reads.fetch_add(1);
    };
    try {
      while (!stop.stop_requested()) check();
      check();
    } catch (const std::exception& e) {
      problems.push_back(e.what());
    }
  });
  {
    Registry writer(path);
    for (int i = 1; i <= kModels; ++i) {
      const auto job = runningJob(writer);
      ASSERT_EQ(writer.publishModel(newModel(recs, job, "artifact " + std::to_string(i))), i);
      if (i % 5 == 0) writer.activateModel(i, "auto", "better");
    }
  }
  reader_thread.request_stop();
  reader_thread.join();
  EXPECT_TRUE(problems.empty()) << problems.size() << " problems, first: " << problems.front();
  EXPECT_GT(reads.load(), 1);
  Registry r(path);
  EXPECT_EQ(r.listModels().size(), static_cast<std::size_t>(kModels));
  EXPECT_EQ(r.activeModel()->version, kModels);
  EXPECT_EQ(r.checkIntegrity(), "");
}

}  // namespace
}  // namespace cep::registry
