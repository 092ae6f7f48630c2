#include "cep/registry/registry.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <limits>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <string_view>
#include <system_error>
#include <vector>

#include <signal.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "cep/core/name_rule.hpp"
#include "cep/core/recording_csv.hpp"
#include "cep/core/sha256.hpp"
#include "sqlite.hpp"

namespace cep::registry {
namespace {

using sqlite::Database;
using sqlite::Statement;
using sqlite::Transaction;

// ---- schema -------------------------------------------------------------------------------

/// One step of the schema: applied to a database whose user_version is to_version - 1.
struct Migration {
  int to_version;
  const char* sql;
};

// Append v4, v5, ... here; Registry::kSchemaVersion must equal the last to_version.
// models.version is AUTOINCREMENT so a version number, once committed, is never handed out
// again even if its row were deleted.
constexpr Migration kMigrations[] = {
    {1, R"sql(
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
-- At most one model serves.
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
)sql"},
    // Job ownership: "<hostname>:<pid>[:<start time>]" of the process that runs a job ("" for
    // jobs created before v2), so markInterruptedJobs() only ends jobs whose process is gone.
    {2, R"sql(
ALTER TABLE jobs ADD COLUMN owner TEXT NOT NULL DEFAULT '';
)sql"},
    // Every blob in a table of its own: SQLite reads a row's columns in order, so a blob stored
    // before a listed column (recordings.content before imported_at, models.artifact before
    // status, jobs.log before created_at) was read, overflow pages and all, by every listing.
    // Tables are rebuilt (create, copy, drop, rename; foreign keys are off while migrating)
    // rather than ALTER TABLE DROP COLUMN, which needs SQLite 3.35. Also: client request ids
    // (idempotent retries) and the hold reason of a model kept from serving.
    {3, R"sql(
CREATE TABLE recording_contents (
  recording_id INTEGER PRIMARY KEY REFERENCES recordings(id),
  csv          BLOB    NOT NULL
);
INSERT INTO recording_contents (recording_id, csv) SELECT id, content FROM recordings;
CREATE TABLE recordings_v3 (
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
  imported_at      TEXT    NOT NULL
);
INSERT INTO recordings_v3 (id, name, robot, task, kind, reference, split, contacts, sample_rate_hz, channels, samples,
                           has_ground_truth, sha256, bytes, imported_at)
  SELECT id, name, robot, task, kind, reference, split, contacts, sample_rate_hz, channels, samples, has_ground_truth,
         sha256, bytes, imported_at FROM recordings;
DROP TABLE recordings;
ALTER TABLE recordings_v3 RENAME TO recordings;

CREATE TABLE job_logs (
  job_id INTEGER PRIMARY KEY REFERENCES jobs(id),
  log    TEXT    NOT NULL DEFAULT ''
);
INSERT INTO job_logs (job_id, log) SELECT id, log FROM jobs;
CREATE TABLE jobs_v3 (
  id            INTEGER PRIMARY KEY,
  kind          TEXT NOT NULL,
  spec_json     TEXT NOT NULL,
  state         TEXT NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled', 'interrupted')),
  progress      REAL NOT NULL DEFAULT 0,
  stage         TEXT NOT NULL DEFAULT '',
  error         TEXT NOT NULL DEFAULT '',
  created_at    TEXT NOT NULL,
  started_at    TEXT NOT NULL DEFAULT '',
  finished_at   TEXT NOT NULL DEFAULT '',
  model_version INTEGER REFERENCES models(version),
  owner         TEXT NOT NULL DEFAULT ''
);
INSERT INTO jobs_v3 (id, kind, spec_json, state, progress, stage, error, created_at, started_at, finished_at,
                     model_version, owner)
  SELECT id, kind, spec_json, state, progress, stage, error, created_at, started_at, finished_at, model_version, owner
  FROM jobs;
DROP TABLE jobs;
ALTER TABLE jobs_v3 RENAME TO jobs;

CREATE TABLE model_blobs (
  version     INTEGER PRIMARY KEY REFERENCES models(version),
  artifact    BLOB    NOT NULL,
  report_html TEXT    NOT NULL DEFAULT ''
);
INSERT INTO model_blobs (version, artifact, report_html) SELECT version, artifact, report_html FROM models;
CREATE TABLE models_v3 (
  version         INTEGER PRIMARY KEY AUTOINCREMENT,
  method          TEXT    NOT NULL CHECK (method IN ('tbm', 'dbm', 'hybrid')),
  params_json     TEXT    NOT NULL,
  channels        TEXT    NOT NULL,
  metrics_json    TEXT    NOT NULL,
  analysis_json   TEXT    NOT NULL,
  artifact_sha256 TEXT    NOT NULL,
  artifact_bytes  INTEGER NOT NULL,
  created_at      TEXT    NOT NULL,
  status          TEXT    NOT NULL CHECK (status IN ('staged', 'active', 'retired')),
  parent_version  INTEGER REFERENCES models(version),
  job_id          INTEGER REFERENCES jobs(id),
  hold_reason     TEXT    NOT NULL DEFAULT ''
);
INSERT INTO models_v3 (version, method, params_json, channels, metrics_json, analysis_json, artifact_sha256,
                       artifact_bytes, created_at, status, parent_version, job_id)
  SELECT version, method, params_json, channels, metrics_json, analysis_json, artifact_sha256, artifact_bytes,
         created_at, status, parent_version, job_id FROM models;
-- The highest version ever handed out survives the rebuild (DROP TABLE removes its counter).
DELETE FROM sqlite_sequence WHERE name = 'models_v3';
INSERT INTO sqlite_sequence (name, seq) SELECT 'models_v3', seq FROM sqlite_sequence WHERE name = 'models';
DROP TABLE models;
ALTER TABLE models_v3 RENAME TO models;
CREATE UNIQUE INDEX models_one_active ON models(status) WHERE status = 'active';

-- A client's request id and what it asked for (sha256 of the request), so that a retry gets the
-- first call's result: the recording or the job.
CREATE TABLE requests (
  request_id  TEXT    PRIMARY KEY,
  operation   TEXT    NOT NULL CHECK (operation IN ('import', 'create_job')),
  fingerprint TEXT    NOT NULL,
  result_id   INTEGER NOT NULL,
  created_at  TEXT    NOT NULL
);
)sql"},
};

static_assert(std::size(kMigrations) > 0);
static_assert(kMigrations[std::size(kMigrations) - 1].to_version == Registry::kSchemaVersion);

// ---- helpers ------------------------------------------------------------------------------

/// Now, UTC, ISO 8601 with milliseconds: "2026-12-12T17:03:00.123Z".
std::string nowUtc() {
  const auto now = std::chrono::system_clock::now();
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count();
  const std::time_t secs = static_cast<std::time_t>(ms / 1000 - (ms % 1000 < 0 ? 1 : 0));
  const long long frac = ((ms % 1000) + 1000) % 1000;
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[96];  // large enough for any int fields, so snprintf never truncates
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03lldZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, frac);
  return buf;
}

bool isJsonObject(const std::string& text) {
  if (!nlohmann::json::accept(text)) return false;
  return nlohmann::json::parse(text).is_object();
}

std::string joinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) {
    if (!out.empty()) out += ',';
    out += n;
  }
  return out;
}

constexpr const char* kRecordingColumns =
    "id, name, robot, task, kind, reference, split, contacts, sample_rate_hz, channels, samples, "
    "has_ground_truth, sha256, bytes, imported_at";

RecordingInfo readRecording(const Statement& st) {
  RecordingInfo r;
  r.id = st.columnInt64(0);
  r.name = st.columnText(1);
  r.robot = st.columnText(2);
  r.task = st.columnText(3);
  r.kind = parseRecordingKind(st.columnText(4));
  r.reference = st.columnText(5);
  const std::string split = st.columnText(6);
  const auto parsed_split = parseSplit(split);
  if (!parsed_split) {
    throw DataCorruptionError("registry: recording " + std::to_string(r.id) + " has an unknown split '" +
                              quoteExcerpt(split) + "'");
  }
  r.split = *parsed_split;
  r.contacts = st.isNull(7) ? -1 : st.columnInt(7);
  r.sample_rate_hz = st.columnDouble(8);
  r.channels = st.columnText(9);
  r.samples = static_cast<std::size_t>(st.columnInt64(10));
  r.has_ground_truth = st.columnInt(11) != 0;
  r.sha256 = st.columnText(12);
  r.bytes = static_cast<std::size_t>(st.columnInt64(13));
  r.imported_at = st.columnText(14);
  return r;
}

constexpr const char* kJobColumns =
    "id, kind, spec_json, state, progress, stage, error, created_at, started_at, finished_at, model_version, owner";

JobInfo readJob(const Statement& st) {
  JobInfo j;
  j.id = st.columnInt64(0);
  j.kind = st.columnText(1);
  j.spec_json = st.columnText(2);
  const std::string state = st.columnText(3);
  const auto parsed = parseJobState(state);
  if (!parsed) {
    throw DataCorruptionError("registry: job " + std::to_string(j.id) + " has an unknown state '" +
                              quoteExcerpt(state) + "'");
  }
  j.state = *parsed;
  j.progress = st.columnDouble(4);
  j.stage = st.columnText(5);
  j.error = st.columnText(6);
  j.created_at = st.columnText(7);
  j.started_at = st.columnText(8);
  j.finished_at = st.columnText(9);
  j.model_version = st.columnOptionalInt64(10);
  j.owner = st.columnText(11);
  return j;
}

std::string hostName() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  buf[sizeof buf - 1] = '\0';
  return buf;
}

/// Parses a decimal integer that is the whole of `text`.
template <typename T>
std::optional<T> wholeNumber(std::string_view text) {
  T v{};
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || ec != std::errc() || ptr != text.data() + text.size()) return std::nullopt;
  return v;
}

/// The start time of process `pid` (field 22 of /proc/<pid>/stat, clock ticks since boot), or
/// nullopt if it cannot be read. With the pid it names one process for the life of the machine.
std::optional<unsigned long long> processStartTime(long long pid) {
  std::FILE* f = std::fopen(("/proc/" + std::to_string(pid) + "/stat").c_str(), "r");
  if (f == nullptr) return std::nullopt;
  char buf[1024] = {};
  const std::size_t n = std::fread(buf, 1, sizeof buf - 1, f);
  std::fclose(f);
  const std::string_view stat(buf, n);
  // The command name (field 2) is in parentheses and may hold spaces and ')': skip to the last.
  const auto close = stat.rfind(')');
  if (close == std::string_view::npos) return std::nullopt;
  std::size_t pos = close + 1;
  for (int field = 3; field <= 22; ++field) {
    while (pos < stat.size() && stat[pos] == ' ') ++pos;
    const std::size_t end = std::min(stat.find(' ', pos), stat.size());
    if (field == 22) return wholeNumber<unsigned long long>(stat.substr(pos, end - pos));
    pos = end;
  }
  return std::nullopt;
}

/// True if `owner` ("<host>:<pid>:<start time>", or "<host>:<pid>" from earlier versions)
/// certainly names a process that no longer exists: "" (legacy), or this host and either
/// kill(pid, 0) fails with ESRCH or the pid now belongs to a process that started at another
/// time (the pid was reused). Anything else (live, other host, a pid we may not signal, a start
/// time we cannot read, an unparsable owner) counts as alive.
bool ownerIsDead(const std::string& owner, const std::string& this_host) {
  if (owner.empty()) return true;
  if (owner.size() <= this_host.size() || owner.compare(0, this_host.size(), this_host) != 0 ||
      owner[this_host.size()] != ':') {
    return false;
  }
  const std::string_view rest = std::string_view(owner).substr(this_host.size() + 1);
  const auto colon = rest.find(':');
  const auto pid = wholeNumber<long long>(rest.substr(0, colon));
  if (!pid || *pid <= 0 || *pid > static_cast<long long>(std::numeric_limits<pid_t>::max())) return false;
  std::optional<unsigned long long> start;
  if (colon != std::string_view::npos) {
    start = wholeNumber<unsigned long long>(rest.substr(colon + 1));
    if (!start) return false;
  }
  if (kill(static_cast<pid_t>(*pid), 0) == -1 && errno == ESRCH) return true;
  if (!start) return false;
  const auto now = processStartTime(*pid);
  return now && *now != *start;
}

void checkFinishState(std::int64_t id, JobState final_state, const char* function) {
  if (final_state != JobState::kFailed && final_state != JobState::kCancelled &&
      final_state != JobState::kInterrupted) {
    throw InvalidArgument("registry: job " + std::to_string(id) + ": " + function + " cannot set state " +
                          std::string(toString(final_state)));
  }
}

constexpr const char* kModelColumns =
    "version, method, params_json, channels, metrics_json, analysis_json, artifact_sha256, artifact_bytes, "
    "created_at, status, parent_version, job_id, hold_reason";

ModelInfo readModel(const Statement& st) {
  ModelInfo m;
  m.version = st.columnInt64(0);
  m.method = st.columnText(1);
  m.params_json = st.columnText(2);
  m.channels = st.columnText(3);
  m.metrics_json = st.columnText(4);
  m.analysis_json = st.columnText(5);
  m.artifact_sha256 = st.columnText(6);
  m.artifact_bytes = static_cast<std::size_t>(st.columnInt64(7));
  m.created_at = st.columnText(8);
  const std::string status = st.columnText(9);
  const auto parsed = parseModelStatus(status);
  if (!parsed) {
    throw DataCorruptionError("registry: model " + std::to_string(m.version) + " has an unknown status '" +
                              quoteExcerpt(status) + "'");
  }
  m.status = *parsed;
  m.parent_version = st.columnOptionalInt64(10);
  m.job_id = st.columnOptionalInt64(11);
  m.hold_reason = st.columnText(12);
  return m;
}

/// Metadata `contacts` as a non-negative integer, -1 when absent.
int parseContacts(const Recording& r, const std::string& name) {
  const auto value = r.meta("contacts");
  if (!value) return -1;
  const auto n = wholeNumber<int>(*value);
  if (!n || *n < 0) {
    throw RecordingError(name, 0, "metadata contacts '" + quoteExcerpt(*value) + "' is not a non-negative integer");
  }
  return *n;
}

/// What importRecording() stores about a recording besides its bytes (from the parsed file).
struct RecordingRow {
  std::string robot, task, kind, reference;
  int contacts = -1;
  double sample_rate_hz = 0.0;
  std::string channels;
  std::int64_t samples = 0;
  bool has_ground_truth = false;
};

RecordingRow rowOf(std::string_view csv, const std::string& name) {
  const Recording rec = parseRecordingCsv(csv, name);
  RecordingRow row;
  try {
    row.sample_rate_hz = rec.sampleRateHz();
  } catch (const InvalidArgument& e) {
    throw RecordingError(name, 0, reason(e));
  }
  row.contacts = parseContacts(rec, name);
  row.robot = rec.meta("robot").value_or("");
  row.task = rec.meta("task").value_or("");
  // The task keys its reference (setTaskReference): it follows the name rule, as names do.
  if (const std::string problem = row.task.empty() ? "" : nameProblem(row.task); !problem.empty()) {
    throw RecordingError(name, 0, "metadata task '" + quoteExcerpt(row.task) + "': " + problem);
  }
  row.kind = rec.meta("kind").value_or("");
  row.reference = rec.meta("reference").value_or("");
  row.channels = joinNames(rec.channels.columnNames());
  row.samples = static_cast<std::int64_t>(rec.frames.size());
  row.has_ground_truth = !rec.labels.empty() || !rec.events.empty();
  return row;
}

/// A client request id with what the request asked for; empty `id` = no request id.
struct Request {
  std::string id;
  const char* operation = "";  ///< "import", "create_job" (the requests.operation values)
  std::string fingerprint;     ///< sha256 of the request's content
  bool empty() const noexcept { return id.empty(); }
};

Request requestOf(const WriteOptions& write, const char* operation, const std::string& content) {
  if (write.request_id.empty()) return {};
  requireValidName("request id", write.request_id);
  return {write.request_id, operation, sha256Hex(std::string(operation) + "\n" + content)};
}

void requireNoRequestId(const WriteOptions& write, const char* operation) {
  if (!write.request_id.empty()) {
    throw InvalidArgument(std::string("registry: ") + operation + " takes no request id (got '" +
                          quoteExcerpt(write.request_id) + "')");
  }
}

/// Rethrows `e` as the same kind of error with `prefix` before its reason.
[[noreturn]] void rethrowWithPrefix(const RegistryError& e, const std::string& prefix) {
  const std::string what = prefix + reason(e);
  if (const auto* storage = dynamic_cast<const StorageError*>(&e)) throw StorageError(what, storage->cause());
  if (dynamic_cast<const DataCorruptionError*>(&e) != nullptr) throw DataCorruptionError(what);
  if (dynamic_cast<const NotFoundError*>(&e) != nullptr) throw NotFoundError(what);
  if (dynamic_cast<const AlreadyExistsError*>(&e) != nullptr) throw AlreadyExistsError(what);
  if (dynamic_cast<const ConflictError*>(&e) != nullptr) throw ConflictError(what);
  if (dynamic_cast<const AbandonedError*>(&e) != nullptr) throw AbandonedError(what);
  throw RegistryError(what);
}

}  // namespace

// ---- enums ---------------------------------------------------------------------------------

std::string_view toString(JobState s) noexcept {
  switch (s) {
    case JobState::kQueued:
      return "queued";
    case JobState::kRunning:
      return "running";
    case JobState::kSucceeded:
      return "succeeded";
    case JobState::kFailed:
      return "failed";
    case JobState::kCancelled:
      return "cancelled";
    case JobState::kInterrupted:
      return "interrupted";
  }
  return "unknown";
}

std::optional<JobState> parseJobState(std::string_view s) noexcept {
  for (auto st : {JobState::kQueued, JobState::kRunning, JobState::kSucceeded, JobState::kFailed, JobState::kCancelled,
                  JobState::kInterrupted}) {
    if (toString(st) == s) return st;
  }
  return std::nullopt;
}

bool isFinal(JobState s) noexcept {
  return s != JobState::kQueued && s != JobState::kRunning;
}

std::string currentProcessOwner() {
  const auto pid = static_cast<long long>(getpid());
  const auto start = processStartTime(pid);
  return hostName() + ":" + std::to_string(pid) + (start ? ":" + std::to_string(*start) : std::string());
}

std::string_view toString(ModelStatus s) noexcept {
  switch (s) {
    case ModelStatus::kStaged:
      return "staged";
    case ModelStatus::kActive:
      return "active";
    case ModelStatus::kRetired:
      return "retired";
  }
  return "unknown";
}

std::optional<ModelStatus> parseModelStatus(std::string_view s) noexcept {
  for (auto st : {ModelStatus::kStaged, ModelStatus::kActive, ModelStatus::kRetired}) {
    if (toString(st) == s) return st;
  }
  return std::nullopt;
}

// ---- Impl ----------------------------------------------------------------------------------

struct Registry::Impl {
  std::filesystem::path path;
  RegistryOptions options;
  Database db;
  mutable std::mutex mutex;

  Impl(const std::filesystem::path& p, RegistryOptions o) : path(p), options(std::move(o)), db(openDatabase(p)) {}

  static Database openDatabase(const std::filesystem::path& p) {
    if (p != ":memory:" && p.has_parent_path()) {
      std::error_code ec;
      std::filesystem::create_directories(p.parent_path(), ec);
      if (ec) {
        throw StorageError(
            "registry " + p.string() + ": cannot create directory " + p.parent_path().string() + ": " + ec.message(),
            StorageError::Cause::kFailure);
      }
    }
    return Database(p.string());
  }

  bool inMemory() const { return path == ":memory:"; }

  void hook(std::string_view point) const {
    if (options.fault_hook) options.fault_hook(point);
  }

  /// The end of every mutating transaction: the fault hook at `point`, then the caller's
  /// still_wanted, then COMMIT. Throwing from either leaves `tx` to roll back.
  void commit(Transaction& tx, const WriteOptions& write, std::string_view point) const {
    hook(point);
    if (write.still_wanted && !write.still_wanted()) {
      throw AbandonedError("registry: " + std::string(point.substr(0, point.find(':'))) +
                           ": the caller no longer wants the change (its deadline passed or it cancelled); "
                           "nothing was changed");
    }
    tx.commit();
  }

  /// Pragmas and migrations; any failure is reported naming the file.
  void open() {
    try {
      db.setBusyTimeout(options.busy_timeout_ms);
      // The first read of the file: fails with "file is not a database" for a non-SQLite file.
      const int version = static_cast<int>(db.queryInt("PRAGMA user_version"));
      if (version > kSchemaVersion) {
        throw RegistryError("schema version " + std::to_string(version) + " is newer than this build's " +
                            std::to_string(kSchemaVersion));
      }
      if (!inMemory()) {
        const std::string mode = db.queryText("PRAGMA journal_mode=WAL");
        if (mode != "wal") {
          throw StorageError("cannot enable WAL (journal_mode is '" + mode + "')", StorageError::Cause::kFailure);
        }
        // FULL: a committed model or audit entry survives a power loss, not only a process
        // crash (NORMAL may lose the last transactions); registry writes are rare, so the cost is small.
        db.exec("PRAGMA synchronous=FULL");
      }
      // Before foreign keys are switched on: rebuilding a referenced table needs them off
      // (the pragma cannot change inside a transaction); migrate() checks them before COMMIT.
      if (version < kSchemaVersion) migrate();
      db.exec("PRAGMA foreign_keys=ON");
      if (db.queryInt("PRAGMA foreign_keys") != 1) {
        throw StorageError("cannot enable foreign keys", StorageError::Cause::kFailure);
      }
    } catch (const RegistryError& e) {
      rethrowWithPrefix(e, "registry " + path.string() + ": ");
    }
  }

  void migrate() {
    Transaction tx(db);
    // Re-read under the write lock: another process may have migrated meanwhile.
    const int version = static_cast<int>(db.queryInt("PRAGMA user_version"));
    if (version > kSchemaVersion) {
      throw RegistryError("schema version " + std::to_string(version) + " is newer than this build's " +
                          std::to_string(kSchemaVersion));
    }
    for (const auto& m : kMigrations) {
      if (m.to_version <= version) continue;
      db.exec(m.sql);
      db.exec("PRAGMA user_version = " + std::to_string(m.to_version));
    }
    Statement check(db, "PRAGMA foreign_key_check");
    if (check.step()) {
      throw DataCorruptionError("migration to schema version " + std::to_string(kSchemaVersion) + ": table " +
                                check.columnText(0) + " row " + check.columnText(1) + " references a missing " +
                                check.columnText(2) + " row");
    }
    tx.commit();
  }

  std::optional<RecordingInfo> recordingWhere(const char* where, auto value) {
    Statement st(db, std::string("SELECT ") + kRecordingColumns + " FROM recordings WHERE " + where);
    st.bind(1, value);
    if (!st.step()) return std::nullopt;
    return readRecording(st);
  }

  std::optional<JobInfo> jobById(std::int64_t id) {
    Statement st(db, std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = ?");
    st.bind(1, id);
    if (!st.step()) return std::nullopt;
    return readJob(st);
  }

  JobInfo requireJob(std::int64_t id) {
    auto j = jobById(id);
    if (!j) throw NotFoundError("registry: unknown job " + std::to_string(id));
    return *j;
  }

  /// The result id stored for `request`, nullopt if the id is new. AlreadyExistsError when the
  /// id was used for another request.
  std::optional<std::int64_t> requestResult(const Request& request) {
    if (request.empty()) return std::nullopt;
    Statement st(db, "SELECT operation, fingerprint, result_id FROM requests WHERE request_id = ?");
    st.bind(1, request.id);
    if (!st.step()) return std::nullopt;
    const std::string operation = st.columnText(0);
    if (operation != request.operation || st.columnText(1) != request.fingerprint) {
      throw AlreadyExistsError("registry: request id '" + request.id + "' was used before for another request (" +
                               operation + " -> " + std::to_string(st.columnInt64(2)) +
                               "); a retry must repeat the request unchanged, a new request needs a new id");
    }
    return st.columnInt64(2);
  }

  void recordRequest(const Request& request, std::int64_t result_id) {
    if (request.empty()) return;
    Statement st(db,
                 "INSERT INTO requests (request_id, operation, fingerprint, result_id, created_at) "
                 "VALUES (?, ?, ?, ?, ?)");
    st.bind(1, request.id).bind(2, request.operation).bind(3, request.fingerprint).bind(4, result_id).bind(5, nowUtc());
    st.run();
  }

  /// Stores an import (the caller holds the mutex): a replayed request id, bytes stored before
  /// (recording the request id with them), or with `row` a new recording. Returns nullopt when
  /// the recording is new and `row` is null (the caller parses and calls again).
  std::optional<ImportResult> storeImport(const RecordingRow* row, std::string_view csv, const std::string& sha,
                                          const std::string& name, Split split, const Request& request,
                                          const WriteOptions& write) {
    Transaction tx(db);
    if (const auto replayed = requestResult(request)) {
      const auto info = recordingWhere("id = ?", *replayed);
      if (!info) {
        throw DataCorruptionError("registry: request id '" + request.id + "' names recording " +
                                  std::to_string(*replayed) + ", which does not exist");
      }
      return ImportResult{*info, true, true};
    }
    // Again under the write lock: another connection may have imported the same bytes meanwhile.
    if (auto existing = recordingWhere("sha256 = ?", sha)) {
      if (request.empty()) return ImportResult{*existing, true, false};
      recordRequest(request, existing->id);
      commit(tx, write, "import:before_commit");
      return ImportResult{*existing, true, false};
    }
    if (row == nullptr) return std::nullopt;
    if (recordingWhere("name = ?", name)) {
      throw AlreadyExistsError("registry: import " + name +
                               ": the name is already used by a recording with other content");
    }
    Statement st(db,
                 "INSERT INTO recordings (name, robot, task, kind, reference, split, contacts, sample_rate_hz, "
                 "channels, samples, has_ground_truth, sha256, bytes, imported_at) "
                 "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    st.bind(1, name).bind(2, row->robot).bind(3, row->task).bind(4, row->kind).bind(5, row->reference);
    st.bind(6, toString(split));
    if (row->contacts >= 0) {
      st.bind(7, row->contacts);
    } else {
      st.bindNull(7);
    }
    st.bind(8, row->sample_rate_hz)
        .bind(9, row->channels)
        .bind(10, row->samples)
        .bind(11, row->has_ground_truth ? 1 : 0)
        .bind(12, sha)
        .bind(13, static_cast<std::int64_t>(csv.size()))
        .bind(14, nowUtc());
    st.run();
    const std::int64_t id = db.lastInsertRowid();
    Statement content(db, "INSERT INTO recording_contents (recording_id, csv) VALUES (?, ?)");
    content.bind(1, id).bindBlob(2, csv).run();
    recordRequest(request, id);
    auto info = recordingWhere("id = ?", id);
    commit(tx, write, "import:before_commit");
    return ImportResult{*info, false, false};
  }

  /// Ends job `id` (queued or running) as `final_state`; false if it is already final.
  /// The caller holds the mutex; runs its own transaction.
  bool finishIfActive(std::int64_t id, JobState final_state, const std::string& reason, bool strict,
                      const WriteOptions& write) {
    Transaction tx(db);
    const JobInfo j = requireJob(id);
    if (isFinal(j.state)) {
      if (!strict) return false;
      throw ConflictError("registry: job " + std::to_string(id) + " cannot become " +
                          std::string(toString(final_state)) + ": it is already " + std::string(toString(j.state)));
    }
    Statement st(db, "UPDATE jobs SET state = ?, error = ?, finished_at = ? WHERE id = ?");
    st.bind(1, toString(final_state)).bind(2, reason).bind(3, nowUtc()).bind(4, id).run();
    commit(tx, write, "finish_job:before_commit");
    return true;
  }

  void appendLog(std::int64_t id, const std::string& line) {
    Statement st(db, "UPDATE job_logs SET log = log || ? WHERE job_id = ?");
    st.bind(1, line + "\n").bind(2, id).run();
    if (db.changes() != 0) return;
    if (!jobById(id)) throw NotFoundError("registry: unknown job " + std::to_string(id));
    Statement insert(db, "INSERT INTO job_logs (job_id, log) VALUES (?, ?)");
    insert.bind(1, id).bind(2, line + "\n").run();
  }

  void fillTrainingRecordings(ModelInfo& m) {
    Statement st(db, "SELECT recording_id, sha256 FROM model_recordings WHERE model_version = ? ORDER BY recording_id");
    st.bind(1, m.version);
    while (st.step()) m.training_recordings.emplace_back(st.columnInt64(0), st.columnText(1));
  }

  std::optional<ModelInfo> modelWhere(const std::string& where, std::optional<std::int64_t> value) {
    Statement st(db, std::string("SELECT ") + kModelColumns + " FROM models WHERE " + where);
    if (value) st.bind(1, *value);
    if (!st.step()) return std::nullopt;
    ModelInfo m = readModel(st);
    fillTrainingRecordings(m);
    return m;
  }

  std::optional<std::int64_t> activeVersion() {
    Statement st(db, "SELECT version FROM models WHERE status = 'active'");
    if (!st.step()) return std::nullopt;
    return st.columnInt64(0);
  }

  /// The hold reason of model `version` ("" = not held); NotFoundError for an unknown version.
  std::string holdReason(std::int64_t version, const char* operation) {
    Statement st(db, "SELECT hold_reason FROM models WHERE version = ?");
    st.bind(1, version);
    if (!st.step()) {
      throw NotFoundError(std::string("registry: ") + operation + ": unknown model version " + std::to_string(version));
    }
    return st.columnText(0);
  }

  /// Column 0 of model_blobs for `version`, verified against artifact_sha256 when `verify`.
  std::string modelBlob(std::int64_t version, const char* column, bool verify) {
    Statement st(db, std::string("SELECT b.") + column +
                         ", m.artifact_sha256, b.version IS NULL FROM models m "
                         "LEFT JOIN model_blobs b ON b.version = m.version WHERE m.version = ?");
    st.bind(1, version);
    if (!st.step()) throw NotFoundError("registry: unknown model version " + std::to_string(version));
    if (st.columnInt(2) != 0) {
      throw DataCorruptionError("registry: model version " + std::to_string(version) +
                                ": its artifact and report are missing (corrupt database)");
    }
    std::string bytes = verify ? st.columnBlob(0) : st.columnText(0);
    if (verify && sha256Hex(bytes) != st.columnText(1)) {
      throw DataCorruptionError("registry: model version " + std::to_string(version) +
                                ": stored artifact does not match its sha256 (corrupt database)");
    }
    return bytes;
  }

  /// Makes `to` the active model (retiring the current one) and writes the audit row.
  void switchActive(std::optional<std::int64_t> from, std::int64_t to, const char* action, const std::string& actor,
                    const std::string& reason) {
    if (from) {
      Statement retire(db, "UPDATE models SET status = 'retired' WHERE version = ?");
      retire.bind(1, *from).run();
    }
    Statement activate(db, "UPDATE models SET status = 'active' WHERE version = ?");
    activate.bind(1, to).run();
    Statement audit(
        db, "INSERT INTO audit_log (at, action, from_version, to_version, actor, reason) VALUES (?, ?, ?, ?, ?, ?)");
    audit.bind(1, nowUtc()).bind(2, action).bind(3, from).bind(4, to).bind(5, actor).bind(6, reason).run();
  }
};

// ---- Registry ------------------------------------------------------------------------------

Registry::Registry(const std::filesystem::path& path, RegistryOptions options)
    : impl_(std::make_unique<Impl>(path, std::move(options))) {
  impl_->open();
}

Registry::~Registry() = default;
Registry::Registry(Registry&&) noexcept = default;
Registry& Registry::operator=(Registry&&) noexcept = default;

const std::filesystem::path& Registry::path() const noexcept {
  return impl_->path;
}

int Registry::schemaVersion() const {
  std::lock_guard lock(impl_->mutex);
  return static_cast<int>(impl_->db.queryInt("PRAGMA user_version"));
}

std::string Registry::checkIntegrity() const {
  std::lock_guard lock(impl_->mutex);
  std::string report;
  {
    Statement st(impl_->db, "PRAGMA integrity_check");
    while (st.step()) {
      const std::string line = st.columnText(0);
      if (line != "ok") report += "integrity_check: " + line + "\n";
    }
  }
  {
    Statement st(impl_->db, "PRAGMA foreign_key_check");
    while (st.step()) {
      report += "foreign_key_check: table " + st.columnText(0) + " rowid " + st.columnText(1) + " references " +
                st.columnText(2) + " (constraint " + st.columnText(3) + ")\n";
    }
  }
  return report;
}

// ---- recordings ----------------------------------------------------------------------------

ImportResult Registry::importRecording(std::string_view csv, const std::string& name, Split split,
                                       const WriteOptions& write) {
  requireValidName("recording name", name);
  // The hash and the parse (the slow parts) run without the object's mutex, so a large import
  // does not block other calls on a shared Registry.
  const std::string sha = sha256Hex(csv);
  const Request request = requestOf(write, "import", sha + "\n" + name + "\n" + std::string(toString(split)));
  {
    // Quick look-up (re-importing a directory, a retry): skips the parse for bytes already stored.
    std::lock_guard lock(impl_->mutex);
    if (request.empty()) {
      if (auto existing = impl_->recordingWhere("sha256 = ?", sha)) return {*existing, true, false};
    } else if (auto done = impl_->storeImport(nullptr, csv, sha, name, split, request, write)) {
      return *done;
    }
  }
  const RecordingRow row = rowOf(csv, name);
  std::lock_guard lock(impl_->mutex);
  return *impl_->storeImport(&row, csv, sha, name, split, request, write);
}

std::vector<RecordingInfo> Registry::listRecordings() const {
  std::lock_guard lock(impl_->mutex);
  Statement st(impl_->db, std::string("SELECT ") + kRecordingColumns + " FROM recordings ORDER BY id");
  std::vector<RecordingInfo> out;
  while (st.step()) out.push_back(readRecording(st));
  return out;
}

std::optional<RecordingInfo> Registry::recording(std::int64_t id) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->recordingWhere("id = ?", id);
}

std::optional<RecordingInfo> Registry::recordingByName(const std::string& name) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->recordingWhere("name = ?", name);
}

std::string Registry::recordingContent(std::int64_t id) const {
  std::lock_guard lock(impl_->mutex);
  Statement st(impl_->db,
               "SELECT c.csv, r.sha256, c.recording_id IS NULL FROM recordings r "
               "LEFT JOIN recording_contents c ON c.recording_id = r.id WHERE r.id = ?");
  st.bind(1, id);
  if (!st.step()) throw NotFoundError("registry: unknown recording " + std::to_string(id));
  if (st.columnInt(2) != 0) {
    throw DataCorruptionError("registry: recording " + std::to_string(id) +
                              ": its content is missing (corrupt database)");
  }
  std::string content = st.columnBlob(0);
  if (sha256Hex(content) != st.columnText(1)) {
    throw DataCorruptionError("registry: recording " + std::to_string(id) +
                              ": stored content does not match its sha256 (corrupt database)");
  }
  return content;
}

Recording Registry::loadRecording(std::int64_t id) const {
  const std::string content = recordingContent(id);
  std::string name;
  {
    std::lock_guard lock(impl_->mutex);
    auto info = impl_->recordingWhere("id = ?", id);
    name = info ? info->name : "recording " + std::to_string(id);
  }
  try {
    return parseRecordingCsv(std::string_view(content), name);
  } catch (const RecordingError& e) {
    // The bytes match their checksum: the reader refuses what an import let through (a kind
    // or split outside SPEC §3). The blob is kept; export and fix it, then import it again.
    throw DataCorruptionError("registry: recording " + std::to_string(id) +
                              ": the stored content is unreadable: " + reason(e));
  }
}

// ---- task references -----------------------------------------------------------------------

void Registry::setTaskReference(const std::string& task, std::int64_t recording_id, const WriteOptions& write) {
  requireValidName("task name", task);
  requireNoRequestId(write, "setTaskReference");
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  auto rec = impl_->recordingWhere("id = ?", recording_id);
  if (!rec) {
    throw NotFoundError("registry: reference of task '" + task + "': unknown recording " +
                        std::to_string(recording_id));
  }
  // A run of the task without human contact: in free air, or with the task's own contacts
  // (thesis §2.2).
  if (rec->kind != RecordingKind::kFreeAir && rec->kind != RecordingKind::kTaskContact) {
    const std::string kind = rec->kind ? "kind '" + std::string(toString(*rec->kind)) + "'" : "no kind";
    throw InvalidArgument("registry: reference of task '" + task + "': recording " + rec->name + " has " + kind +
                          ", not free_air or task_contact (a reference has no human contact)");
  }
  Statement st(impl_->db,
               "INSERT INTO task_references (task, recording_id) VALUES (?, ?) "
               "ON CONFLICT(task) DO UPDATE SET recording_id = excluded.recording_id");
  st.bind(1, task).bind(2, recording_id).run();
  impl_->commit(tx, write, "task_reference:before_commit");
}

std::optional<std::int64_t> Registry::taskReference(const std::string& task) const {
  std::lock_guard lock(impl_->mutex);
  Statement st(impl_->db, "SELECT recording_id FROM task_references WHERE task = ?");
  st.bind(1, task);
  if (!st.step()) return std::nullopt;
  return st.columnInt64(0);
}

std::vector<std::pair<std::string, std::int64_t>> Registry::taskReferences() const {
  std::lock_guard lock(impl_->mutex);
  Statement st(impl_->db, "SELECT task, recording_id FROM task_references ORDER BY task");
  std::vector<std::pair<std::string, std::int64_t>> out;
  while (st.step()) out.emplace_back(st.columnText(0), st.columnInt64(1));
  return out;
}

// ---- jobs ----------------------------------------------------------------------------------

std::int64_t Registry::createJob(const std::string& kind, const std::string& spec_json, const std::string& owner,
                                 const WriteOptions& write, bool* replayed) {
  const Request request = requestOf(write, "create_job", kind + "\n" + spec_json);
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  if (const auto earlier = impl_->requestResult(request)) {
    if (replayed != nullptr) *replayed = true;
    return *earlier;
  }
  Statement st(impl_->db, "INSERT INTO jobs (kind, spec_json, state, created_at, owner) VALUES (?, ?, 'queued', ?, ?)");
  st.bind(1, kind).bind(2, spec_json).bind(3, nowUtc()).bind(4, owner).run();
  const std::int64_t id = impl_->db.lastInsertRowid();
  Statement log(impl_->db, "INSERT INTO job_logs (job_id, log) VALUES (?, '')");
  log.bind(1, id).run();
  impl_->recordRequest(request, id);
  impl_->commit(tx, write, "create_job:before_commit");
  if (replayed != nullptr) *replayed = false;
  return id;
}

void Registry::startJob(std::int64_t id, const std::string& owner) {
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  const JobInfo j = impl_->requireJob(id);
  if (j.state != JobState::kQueued) {
    throw ConflictError("registry: job " + std::to_string(id) + " cannot start: it is " +
                        std::string(toString(j.state)) + ", not queued");
  }
  Statement st(impl_->db,
               "UPDATE jobs SET state = 'running', started_at = ?, owner = COALESCE(NULLIF(?, ''), owner) "
               "WHERE id = ?");
  st.bind(1, nowUtc()).bind(2, owner).bind(3, id).run();
  tx.commit();
}

void Registry::updateJob(std::int64_t id, double progress, const std::string& stage) {
  if (std::isnan(progress)) throw InvalidArgument("registry: job " + std::to_string(id) + ": progress is NaN");
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  const JobInfo j = impl_->requireJob(id);
  if (j.state != JobState::kRunning) {
    throw ConflictError("registry: job " + std::to_string(id) + " cannot report progress: it is " +
                        std::string(toString(j.state)) + ", not running");
  }
  Statement st(impl_->db, "UPDATE jobs SET progress = ?, stage = ? WHERE id = ?");
  st.bind(1, std::clamp(progress, 0.0, 1.0)).bind(2, stage).bind(3, id).run();
  tx.commit();
}

void Registry::appendJobLog(std::int64_t id, const std::string& line) {
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  impl_->appendLog(id, line);
  tx.commit();
}

std::string Registry::jobLog(std::int64_t id) const {
  std::lock_guard lock(impl_->mutex);
  Statement st(impl_->db, "SELECT l.log FROM jobs j LEFT JOIN job_logs l ON l.job_id = j.id WHERE j.id = ?");
  st.bind(1, id);
  if (!st.step()) throw NotFoundError("registry: unknown job " + std::to_string(id));
  return st.columnText(0);
}

void Registry::requestJobStop(std::int64_t id, const std::string& line, const WriteOptions& write) {
  requireNoRequestId(write, "requestJobStop");
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  const JobInfo j = impl_->requireJob(id);
  if (isFinal(j.state)) {
    throw ConflictError("registry: job " + std::to_string(id) + " cannot be stopped: it is already " +
                        std::string(toString(j.state)));
  }
  impl_->appendLog(id, line);
  impl_->commit(tx, write, "stop_job:before_commit");
}

void Registry::finishJob(std::int64_t id, JobState final_state, const std::string& reason, const WriteOptions& write) {
  checkFinishState(id, final_state, "finishJob");
  requireNoRequestId(write, "finishJob");
  std::lock_guard lock(impl_->mutex);
  impl_->finishIfActive(id, final_state, reason, /*strict=*/true, write);
}

bool Registry::finishJobIfActive(std::int64_t id, JobState final_state, const std::string& reason) {
  checkFinishState(id, final_state, "finishJobIfActive");
  std::lock_guard lock(impl_->mutex);
  return impl_->finishIfActive(id, final_state, reason, /*strict=*/false, {});
}

void Registry::finishJobSucceeded(std::int64_t id) {
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  const JobInfo j = impl_->requireJob(id);
  if (j.state != JobState::kRunning) {
    throw ConflictError("registry: job " + std::to_string(id) + " cannot succeed: it is " +
                        std::string(toString(j.state)) + ", not running");
  }
  Statement st(impl_->db, "UPDATE jobs SET state = 'succeeded', progress = 1, finished_at = ? WHERE id = ?");
  st.bind(1, nowUtc()).bind(2, id).run();
  tx.commit();
}

std::optional<JobInfo> Registry::job(std::int64_t id) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->jobById(id);
}

std::vector<JobInfo> Registry::listJobs() const {
  std::lock_guard lock(impl_->mutex);
  Statement st(impl_->db, std::string("SELECT ") + kJobColumns + " FROM jobs ORDER BY id");
  std::vector<JobInfo> out;
  while (st.step()) out.push_back(readJob(st));
  return out;
}

int Registry::markInterruptedJobs(const std::string& reason) {
  const std::string this_host = hostName();
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  std::vector<std::int64_t> dead;
  {
    Statement st(impl_->db, "SELECT id, owner FROM jobs WHERE state IN ('queued', 'running') ORDER BY id");
    while (st.step()) {
      if (ownerIsDead(st.columnText(1), this_host)) dead.push_back(st.columnInt64(0));
    }
  }
  if (dead.empty()) return 0;
  const std::string now = nowUtc();
  Statement st(impl_->db, "UPDATE jobs SET state = 'interrupted', error = ?, finished_at = ? WHERE id = ?");
  for (auto id : dead) {
    st.bind(1, reason).bind(2, now).bind(3, id).run();
    st.reset();
  }
  tx.commit();
  return static_cast<int>(dead.size());
}

// ---- models --------------------------------------------------------------------------------

std::int64_t Registry::publishModel(const NewModel& model) {
  if (model.method != "tbm" && model.method != "dbm" && model.method != "hybrid") {
    throw InvalidArgument("registry: publish: unknown method '" + quoteExcerpt(model.method) + "' (tbm, dbm, hybrid)");
  }
  if (model.artifact.empty()) throw InvalidArgument("registry: publish: empty artifact");
  if (!isJsonObject(model.params_json)) throw InvalidArgument("registry: publish: params_json is not a JSON object");
  if (!isJsonObject(model.metrics_json)) throw InvalidArgument("registry: publish: metrics_json is not a JSON object");
  const std::string analysis = model.analysis_json.empty() ? "{}" : model.analysis_json;
  if (!isJsonObject(analysis)) throw InvalidArgument("registry: publish: analysis_json is not a JSON object");
  std::set<std::int64_t> seen;
  for (auto id : model.training_recordings) {
    if (!seen.insert(id).second) {
      throw InvalidArgument("registry: publish: recording " + std::to_string(id) + " is listed twice");
    }
  }

  std::lock_guard lock(impl_->mutex);
  auto& db = impl_->db;
  Transaction tx(db);
  std::vector<std::string> shas;
  for (auto id : model.training_recordings) {
    Statement st(db, "SELECT sha256 FROM recordings WHERE id = ?");
    st.bind(1, id);
    if (!st.step()) throw InvalidArgument("registry: publish: unknown recording " + std::to_string(id));
    shas.push_back(st.columnText(0));
  }
  if (model.job_id) {
    const JobInfo j = impl_->requireJob(*model.job_id);
    if (j.state != JobState::kRunning) {
      throw ConflictError("registry: publish: job " + std::to_string(j.id) + " is " + std::string(toString(j.state)) +
                          ", not running");
    }
  }
  const auto parent = impl_->activeVersion();
  const std::string now = nowUtc();
  Statement ins(db,
                "INSERT INTO models (method, params_json, channels, metrics_json, analysis_json, artifact_sha256, "
                "artifact_bytes, created_at, status, parent_version, job_id, hold_reason) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'staged', ?, ?, ?)");
  ins.bind(1, model.method)
      .bind(2, model.params_json)
      .bind(3, model.channels)
      .bind(4, model.metrics_json)
      .bind(5, analysis)
      .bind(6, sha256Hex(model.artifact))
      .bind(7, static_cast<std::int64_t>(model.artifact.size()))
      .bind(8, now)
      .bind(9, parent)
      .bind(10, model.job_id)
      .bind(11, model.hold_reason);
  ins.run();
  const std::int64_t version = db.lastInsertRowid();
  {
    Statement blobs(db, "INSERT INTO model_blobs (version, artifact, report_html) VALUES (?, ?, ?)");
    blobs.bind(1, version).bindBlob(2, model.artifact).bind(3, model.report_html).run();
  }
  impl_->hook("publish:model_row");
  {
    Statement st(db, "INSERT INTO model_recordings (model_version, recording_id, sha256) VALUES (?, ?, ?)");
    for (std::size_t i = 0; i < shas.size(); ++i) {
      st.bind(1, version).bind(2, model.training_recordings[i]).bind(3, shas[i]).run();
      st.reset();
    }
  }
  if (model.activate && model.hold_reason.empty() && model.activate->expected_active == parent) {
    // Activation before the job's final state, in the same transaction: nobody sees the job
    // succeeded with its model not yet active, nor the model active without its audit row.
    impl_->switchActive(parent, version, "activate", model.activate->actor, model.activate->reason);
    impl_->hook("publish:activate");
  }
  if (model.job_id) {
    Statement st(db,
                 "UPDATE jobs SET state = 'succeeded', progress = 1, finished_at = ?, model_version = ? WHERE id = ?");
    st.bind(1, now).bind(2, version).bind(3, *model.job_id).run();
  }
  impl_->commit(tx, {}, "publish:before_commit");
  return version;
}

std::optional<ModelInfo> Registry::model(std::int64_t version) const {
  std::lock_guard lock(impl_->mutex);
  Transaction snapshot(impl_->db, Transaction::Mode::kDeferred);
  return impl_->modelWhere("version = ?", version);
}

std::vector<ModelInfo> Registry::listModels() const {
  std::lock_guard lock(impl_->mutex);
  // One read snapshot for the models and their recordings (WAL: a concurrent publish is
  // either wholly visible or not at all).
  Transaction snapshot(impl_->db, Transaction::Mode::kDeferred);
  std::vector<ModelInfo> out;
  {
    Statement st(impl_->db, std::string("SELECT ") + kModelColumns + " FROM models ORDER BY version");
    while (st.step()) out.push_back(readModel(st));
  }
  for (auto& m : out) impl_->fillTrainingRecordings(m);
  return out;
}

std::optional<ModelInfo> Registry::activeModel() const {
  std::lock_guard lock(impl_->mutex);
  Transaction snapshot(impl_->db, Transaction::Mode::kDeferred);
  return impl_->modelWhere("status = 'active'", std::nullopt);
}

std::string Registry::modelArtifact(std::int64_t version) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->modelBlob(version, "artifact", /*verify=*/true);
}

std::string Registry::modelReport(std::int64_t version) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->modelBlob(version, "report_html", /*verify=*/false);
}

void Registry::activateModel(std::int64_t version, const std::string& actor, const std::string& reason, bool force,
                             const WriteOptions& write) {
  requireNoRequestId(write, "activateModel");
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  const std::string hold = impl_->holdReason(version, "activate");
  const auto current = impl_->activeVersion();
  if (current == version) {
    throw ConflictError("registry: activate: model version " + std::to_string(version) + " is already active");
  }
  std::string audit_reason = reason;
  if (!hold.empty()) {
    if (!force) {
      throw ConflictError("registry: activate: model version " + std::to_string(version) + " is held: " + hold +
                          " (activate it with force to override)");
    }
    audit_reason += (audit_reason.empty() ? "" : "; ") + std::string("forced past hold: ") + hold;
  }
  impl_->switchActive(current, version, "activate", actor, audit_reason);
  impl_->commit(tx, write, "activate:before_commit");
}

std::int64_t Registry::rollback(const std::string& actor, const std::string& reason, const WriteOptions& write) {
  requireNoRequestId(write, "rollback");
  std::lock_guard lock(impl_->mutex);
  Transaction tx(impl_->db);
  const auto current = impl_->activeVersion();
  if (!current) throw ConflictError("registry: rollback: no model is active");
  Statement st(impl_->db,
               "SELECT from_version FROM audit_log WHERE action = 'activate' AND to_version = ? "
               "ORDER BY id DESC LIMIT 1");
  st.bind(1, *current);
  std::optional<std::int64_t> previous;
  if (st.step()) previous = st.columnOptionalInt64(0);
  if (!previous) {
    throw ConflictError("registry: rollback: no model was active before version " + std::to_string(*current));
  }
  impl_->switchActive(current, *previous, "rollback", actor, reason);
  impl_->commit(tx, write, "rollback:before_commit");
  return *previous;
}

std::vector<AuditEntry> Registry::auditLog() const {
  std::lock_guard lock(impl_->mutex);
  Statement st(impl_->db, "SELECT id, at, action, from_version, to_version, actor, reason FROM audit_log ORDER BY id");
  std::vector<AuditEntry> out;
  while (st.step()) {
    AuditEntry e;
    e.id = st.columnInt64(0);
    e.at = st.columnText(1);
    e.action = st.columnText(2);
    e.from_version = st.columnOptionalInt64(3);
    e.to_version = st.columnInt64(4);
    e.actor = st.columnText(5);
    e.reason = st.columnText(6);
    out.push_back(std::move(e));
  }
  return out;
}

}  // namespace cep::registry
