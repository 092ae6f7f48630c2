#pragma once
/// @file
/// The model registry: one SQLite file (WAL, foreign keys, versioned schema) holding the
/// recordings a model is trained from, the reference run of every task, training jobs,
/// models with their artifacts and reports, and an audit log of activations and rollbacks.
///
/// Every multi-step change runs in one transaction (BEGIN IMMEDIATE … COMMIT), so a process
/// killed at any point leaves either the old or the new state, never half of it.
/// A Registry object is one connection; its member functions are serialised by an internal
/// mutex, so one object may be shared by threads. Separate objects (or processes) on the same
/// file may read while another writes (WAL).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/recording.hpp"
#include "cep/core/recording_kind.hpp"

namespace cep::registry {

/// A registry operation failed. The subclasses say why, so that callers (the gRPC edge maps
/// each to its status code) can react without parsing messages; RegistryError itself is thrown
/// only for problems none of them describes. Nothing was changed when any of them is thrown
/// from a mutating call.
class RegistryError : public Error {
 public:
  using Error::Error;
};

/// An unknown recording, job or model version.
class NotFoundError : public RegistryError {
 public:
  using RegistryError::RegistryError;
};

/// A state change that the current state does not allow: activating the active model or a held
/// one, a rollback with nothing to return to, starting, progressing or ending a job in the wrong
/// state.
class ConflictError : public RegistryError {
 public:
  using RegistryError::RegistryError;
};

/// Something with this key exists already with other content: a recording name used by other
/// bytes, a client request id used for another request.
class AlreadyExistsError : public ConflictError {
 public:
  using ConflictError::ConflictError;
};

/// SQLite could not do what was asked (the message names the operation and SQLite's text).
class StorageError : public RegistryError {
 public:
  enum class Cause : std::uint8_t {
    kBusy,     ///< another connection holds the lock past the busy timeout (SQLITE_BUSY, SQLITE_LOCKED): retry later
    kFull,     ///< the disk or the database is full (SQLITE_FULL)
    kFailure,  ///< any other failure (I/O error, cannot open, misuse)
  };
  StorageError(const std::string& what, Cause cause) : RegistryError(what), cause_(cause) {}
  Cause cause() const noexcept { return cause_; }

 private:
  Cause cause_;
};

/// Stored data is damaged: a blob whose sha256 does not match, a stored recording the reader
/// refuses, a row value the schema does not allow, or SQLite reporting a corrupt file
/// (SQLITE_CORRUPT, SQLITE_NOTADB).
class DataCorruptionError : public RegistryError {
 public:
  using RegistryError::RegistryError;
};

/// A mutating call's WriteOptions::still_wanted returned false just before COMMIT: the
/// transaction was rolled back and nothing was changed.
class AbandonedError : public RegistryError {
 public:
  using RegistryError::RegistryError;
};

/// How a mutating call is made; every field is optional.
struct WriteOptions {
  /// A client's id for the request, following the name rule (cep::requireValidName; a UUID
  /// fits), so that a retry after a lost answer does not do the work twice. Only
  /// importRecording() and createJob() take one (the others throw InvalidArgument for a
  /// non-empty id). It is stored in the same transaction as the change; a later call with the
  /// same id and the same request returns the first call's result and writes nothing; the same
  /// id with another request throws AlreadyExistsError. "" = none.
  std::string request_id{};
  /// Asked inside the write transaction just before COMMIT (after the fault hook): false rolls
  /// the change back and the call throws AbandonedError. The gRPC edge passes "the client's
  /// deadline has not passed and it has not cancelled", so a late request changes nothing.
  /// Runs with the object's mutex held: it must not use this Registry. Empty = always wanted.
  std::function<bool()> still_wanted{};
};

/// A recording as the registry knows it (content stored separately, see recordingContent()).
struct RecordingInfo {
  std::int64_t id = 0;
  std::string name;              ///< unique name, following the name rule (cep::requireValidName); the file stem for directory imports
  std::string robot;             ///< metadata `robot` ("" if absent)
  std::string task;              ///< metadata `task` ("" if absent)
  /// Metadata `kind` (SPEC §3); nullopt if absent or outside SPEC §3 (a row the import of an
  /// earlier build stored; loadRecording() reports such content as DataCorruptionError).
  std::optional<RecordingKind> kind;
  std::string reference;         ///< metadata `reference`: name of the task's reference run, free air or with the task's own contacts ("" if absent)
  Split split = Split::kUnassigned;  ///< the dataset half it was imported into
  int contacts = -1;             ///< metadata `contacts`, a non-negative integer (-1 if absent)
  double sample_rate_hz = 0.0;   ///< [Hz] Recording::sampleRateHz()
  std::string channels;          ///< signal columns the recording carries, comma-separated in canonical order (ChannelSet::columnNames())
  std::size_t samples = 0;       ///< number of frames
  bool has_ground_truth = false; ///< has a label or event column
  std::string sha256;            ///< of the stored CSV bytes (hex)
  std::size_t bytes = 0;         ///< size of the stored CSV bytes
  std::string imported_at;       ///< UTC, ISO 8601 with milliseconds ("2026-12-12T17:03:00.123Z")
};

/// Result of importRecording().
struct ImportResult {
  RecordingInfo recording;
  bool duplicate = false;        ///< the same bytes were already stored (or `replayed`); nothing was written
  bool replayed = false;         ///< a retry of an earlier request id: `recording` is that request's result
};

/// Life cycle of a job: queued -> running -> succeeded | failed | cancelled; a job that was
/// queued or running when its trainer shut down, or whose owning process died
/// (markInterruptedJobs()), becomes interrupted.
enum class JobState : std::uint8_t { kQueued, kRunning, kSucceeded, kFailed, kCancelled, kInterrupted };
/// "queued", "running", "succeeded", "failed", "cancelled", "interrupted".
std::string_view toString(JobState s) noexcept;
std::optional<JobState> parseJobState(std::string_view s) noexcept;
/// True for succeeded, failed, cancelled, interrupted.
bool isFinal(JobState s) noexcept;

struct JobInfo {
  std::int64_t id = 0;
  std::string kind;              ///< "train", "analysis", ...
  std::string spec_json;         ///< the job's full specification, as given
  JobState state = JobState::kQueued;
  double progress = 0.0;         ///< [0, 1]
  std::string stage;             ///< human-readable current step ("cross-validation 12/72")
  /// Reason for failed / cancelled / interrupted, else "": who cancelled ("cancelled by <actor>:
  /// <reason>"), what interrupted ("interrupted: the trainer shut down", "trainer restarted: ...").
  std::string error;
  std::string created_at, started_at, finished_at;  ///< UTC ISO 8601, "" if not yet
  std::optional<std::int64_t> model_version;        ///< the model the job published
  /// "<hostname>:<pid>:<start time>" of the process that owns the job (currentProcessOwner());
  /// "<hostname>:<pid>" from earlier versions; "" if unknown
  /// (legacy jobs, or created and started without an owner).
  std::string owner;
};

/// "<hostname>:<pid>:<start time>" of the calling process (gethostname(), getpid(), field 22 of
/// /proc/self/stat: clock ticks since boot; without it if /proc cannot be read): the owner a
/// process records on the jobs it creates or runs, so that markInterruptedJobs() in another
/// process can tell whether they are still alive, even after their pid was reused.
std::string currentProcessOwner();

/// staged (published, not serving) -> active (the one model servers serve) -> retired.
enum class ModelStatus : std::uint8_t { kStaged, kActive, kRetired };
/// "staged", "active", "retired".
std::string_view toString(ModelStatus s) noexcept;
std::optional<ModelStatus> parseModelStatus(std::string_view s) noexcept;

/// What publishModel() stores.
struct NewModel {
  std::string method;            ///< "tbm", "dbm", "hybrid"
  std::string params_json;       ///< training parameters (N, kappa, omega_max, C, gamma, stride, ...), JSON object
  std::string channels;          ///< channel columns the model needs, comma-separated
  std::vector<std::int64_t> training_recordings;  ///< recording ids (must exist); their sha256 are recorded with the model
  std::string metrics_json;      ///< CV results etc., JSON object
  std::string analysis_json;     ///< parameter sweep, feature rankings; JSON object ("{}" if none)
  std::string artifact;          ///< serialised ModelArtifact bytes (non-empty)
  std::string report_html;       ///< self-contained HTML report ("" if none)
  std::optional<std::int64_t> job_id;  ///< the job that trained it; it becomes succeeded in the same transaction
  /// Why the model must not serve without a person's decision ("" = none), e.g. the trainer's
  /// quality gate: "grouped-CV mean recall 0.00 % is below the floor of 50.00 %". A held model is
  /// published staged and never activated by the publish (`activate` is ignored);
  /// activateModel() refuses it unless forced.
  std::string hold_reason;
  /// Activation of the new model as part of its publication.
  struct Activation {
    std::string actor;           ///< audit row actor ("auto", "cli:user", ...)
    std::string reason;          ///< audit row reason
    std::optional<std::int64_t> expected_active;  ///< the active version it assumes (nullopt = none active)
  };
  std::optional<Activation> activate;  ///< activate in the same transaction if the active model is still `expected_active` (nullopt = none active); otherwise the new model stays staged
};

struct ModelInfo {
  std::int64_t version = 0;      ///< 1, 2, 3, ... monotonic, never reused
  std::string method;
  std::string params_json;
  std::string channels;
  std::vector<std::pair<std::int64_t, std::string>> training_recordings;  ///< (recording id, sha256)
  std::string metrics_json;
  std::string analysis_json;
  std::string artifact_sha256;   ///< of the artifact bytes (hex)
  std::size_t artifact_bytes = 0;
  std::string created_at;
  ModelStatus status = ModelStatus::kStaged;
  std::optional<std::int64_t> parent_version;  ///< the active model when this one was published
  std::optional<std::int64_t> job_id;
  std::string hold_reason;       ///< NewModel::hold_reason ("" = not held); kept after a forced activation
};

/// One row of the audit log.
struct AuditEntry {
  std::int64_t id = 0;
  std::string at;                ///< UTC ISO 8601
  std::string action;            ///< "activate", "rollback"
  std::optional<std::int64_t> from_version;  ///< active before (none if there was none)
  std::int64_t to_version = 0;   ///< active after
  std::string actor;             ///< who asked: "cli" (cep-trainer), or over gRPC the authenticated identity ("token:NAME", "cert:CN", "peer:ADDR")
  std::string reason;
};

struct RegistryOptions {
  int busy_timeout_ms = 10000;   ///< how long a writer waits for another writer's lock [ms]
  /// Test seam for fault injection: called inside multi-step transactions at named points
  /// ("publish:model_row", "publish:activate" (only when the publish activates the model),
  /// "publish:before_commit", "activate:before_commit", "rollback:before_commit",
  /// "import:before_commit", "create_job:before_commit", "finish_job:before_commit",
  /// "stop_job:before_commit", "task_reference:before_commit"; the "before_commit" points come
  /// before WriteOptions::still_wanted is asked). It runs on the calling thread with the
  /// object's mutex held and the write transaction open: an exception from it rolls the
  /// transaction back and propagates; it may use other Registry objects, not this one.
  /// Empty in production.
  std::function<void(std::string_view point)> fault_hook;
};

class Registry {
 public:
  /// Schema version this build creates and migrates to (PRAGMA user_version).
  /// v3 keeps every blob (recording CSV, model artifact and report, job log) in its own table,
  /// so listings never read them, and adds request ids and held models.
  static constexpr int kSchemaVersion = 3;

  /// Opens (creating the file and parent directories if needed) and migrates the schema to
  /// kSchemaVersion in one transaction (all pending steps, e.g. 1 -> 2 -> 3, or none of them;
  /// stored data is kept). ":memory:" gives a private in-memory registry (tests).
  /// Enables WAL (file databases, synchronous=FULL), foreign keys and the busy timeout. Opening a
  /// database already at kSchemaVersion takes no write lock, so it works while another connection
  /// writes. Throws RegistryError (DataCorruptionError for a file that is not an SQLite database,
  /// StorageError when it cannot be opened) naming the path when the file is not an SQLite
  /// database, its schema is newer than this build, or it (or its parent directory) cannot be
  /// created or opened.
  explicit Registry(const std::filesystem::path& path, RegistryOptions options = {});
  ~Registry();
  Registry(Registry&&) noexcept;
  Registry& operator=(Registry&&) noexcept;
  Registry(const Registry&) = delete;
  Registry& operator=(const Registry&) = delete;

  const std::filesystem::path& path() const noexcept;
  /// PRAGMA user_version of the open database.
  int schemaVersion() const;
  /// PRAGMA integrity_check and foreign_key_check; "" if both pass, else their report.
  std::string checkIntegrity() const;

  // --- Recordings ---------------------------------------------------------------------------
  /// Validates `csv` with the core reader (cep::parseRecordingCsv, source = name) and stores it
  /// with its metadata. The same bytes stored before (by sha256) give that recording back with
  /// duplicate = true and write nothing (whatever `name` and `split` say). The parse and the
  /// sha256 run before the object's mutex is taken, so a large import does not block other calls
  /// on the same object; the duplicate check is repeated inside the write transaction.
  /// With write.request_id, a retry of the same request (same bytes, name and split) returns the
  /// first call's recording with replayed = true.
  /// Throws InvalidArgument for a name that breaks the name rule (cep::requireValidName:
  /// 1-128 of A-Z a-z 0-9 _ - ., not starting with '.' or '-') or an invalid request id;
  /// RecordingError (the reader's file:line: reason) for a malformed recording — also (line 0)
  /// for a metadata `contacts` that is not a non-negative integer or a sample rate that cannot be
  /// determined (one frame, no `sample_rate_hz`); AlreadyExistsError for a name already used by
  /// different content or a request id used for another request; AbandonedError; nothing is
  /// stored then.
  ImportResult importRecording(std::string_view csv, const std::string& name, Split split = Split::kUnassigned,
                               const WriteOptions& write = {});
  std::vector<RecordingInfo> listRecordings() const;            ///< by id; reads no recording content
  std::optional<RecordingInfo> recording(std::int64_t id) const;
  std::optional<RecordingInfo> recordingByName(const std::string& name) const;
  /// The stored CSV bytes, sha256 verified: NotFoundError for an unknown id,
  /// DataCorruptionError on a mismatch.
  std::string recordingContent(std::int64_t id) const;
  /// recordingContent() parsed by the core reader; DataCorruptionError if the reader refuses
  /// the stored bytes.
  Recording loadRecording(std::int64_t id) const;

  // --- Task references (the reference run per task for DBM) ----------------------------------
  /// Sets (or replaces) the reference of `task`: a run of the task without human contact, i.e.
  /// a recording of kind RecordingKind::kFreeAir or RecordingKind::kTaskContact (thesis §2.2:
  /// the task's own contacts belong to the reference; SPEC §5). Throws InvalidArgument for a task
  /// name that breaks the name rule or a recording of another (or no) kind, NotFoundError for an
  /// unknown recording, AbandonedError.
  void setTaskReference(const std::string& task, std::int64_t recording_id, const WriteOptions& write = {});
  std::optional<std::int64_t> taskReference(const std::string& task) const;
  std::vector<std::pair<std::string, std::int64_t>> taskReferences() const;  ///< by task

  // --- Jobs ----------------------------------------------------------------------------------
  /// A new queued job owned by `owner` (normally currentProcessOwner(); "" = unknown, treated as
  /// dead by markInterruptedJobs()); returns its id. With write.request_id, a retry of the same
  /// request (same kind and spec_json) returns the first call's job and sets `*replayed` (if
  /// given) to true; AlreadyExistsError when the id was used for another request;
  /// InvalidArgument for an invalid request id; AbandonedError.
  std::int64_t createJob(const std::string& kind, const std::string& spec_json, const std::string& owner = "",
                         const WriteOptions& write = {}, bool* replayed = nullptr);
  /// queued -> running (sets started_at); a non-empty `owner` replaces the stored one (the
  /// process that runs the job takes it over), "" keeps it. NotFoundError for an unknown id,
  /// ConflictError for another state.
  void startJob(std::int64_t id, const std::string& owner = "");
  /// Progress of a running job: progress clamped to [0, 1]. NotFoundError if unknown,
  /// ConflictError if not running, InvalidArgument for a NaN progress.
  void updateJob(std::int64_t id, double progress, const std::string& stage);
  /// Appends one line (a '\n' is added) to the job's log, in any state. NotFoundError for an unknown id.
  void appendJobLog(std::int64_t id, const std::string& line);
  /// The job's log. NotFoundError for an unknown id.
  std::string jobLog(std::int64_t id) const;
  /// Records that a queued or running job was asked to stop (the process that runs it stops it):
  /// appends `line` to its log. NotFoundError for an unknown job, ConflictError for a final one,
  /// AbandonedError.
  void requestJobStop(std::int64_t id, const std::string& line, const WriteOptions& write = {});
  /// Ends a queued or running job as failed, cancelled or interrupted with `reason`
  /// (succeeded is set only by publishModel() or finishJobSucceeded()). NotFoundError for an
  /// unknown job, ConflictError for one already final; InvalidArgument for another
  /// `final_state`; AbandonedError.
  void finishJob(std::int64_t id, JobState final_state, const std::string& reason, const WriteOptions& write = {});
  /// Like finishJob(), but idempotent: returns false and changes nothing when the job is already
  /// final (e.g. it succeeded or was interrupted meanwhile), true when this call ended it.
  /// NotFoundError for an unknown job; InvalidArgument for a `final_state` other than failed,
  /// cancelled or interrupted.
  bool finishJobIfActive(std::int64_t id, JobState final_state, const std::string& reason);
  /// Ends a running job as succeeded without a model (analysis jobs), progress 1.
  /// NotFoundError for an unknown job, ConflictError for one that is not running.
  void finishJobSucceeded(std::int64_t id);
  std::optional<JobInfo> job(std::int64_t id) const;
  std::vector<JobInfo> listJobs() const;  ///< by id; reads no job log
  /// In one transaction, marks interrupted with `reason` every queued or running job whose owner
  /// is dead (a trainer calls this when it starts): the owner is "" (legacy / unknown), or it
  /// names this host (gethostname()) and a process id for which kill(pid, 0) fails with ESRCH,
  /// or whose process started at another time than the owner records (the pid was reused).
  /// Jobs of live processes (including the caller's own) and of other hosts, and jobs whose owner
  /// is not "<host>:<positive pid>[:<start time>]", are left alone. Returns how many were marked.
  /// Caveat: an owner without a start time (written by earlier versions) whose pid was reused is
  /// taken for live; a process in another pid namespace with the same hostname cannot be told
  /// apart. Such jobs can be ended explicitly with finishJob() / finishJobIfActive().
  int markInterruptedJobs(const std::string& reason);

  // --- Models --------------------------------------------------------------------------------
  /// In one transaction: the next version, status staged, parent = the active version, the
  /// training recordings with their sha256, artifact, report and hold reason; if `activate` is
  /// set, the model is not held and the active version equals activate->expected_active, the
  /// active model (if any) is retired, the new one becomes active and an audit row "activate"
  /// (from the parent, actor, reason) is written — otherwise the new model stays staged and no
  /// audit row is written; if job_id is set that job must be running and becomes succeeded
  /// with this model_version and progress 1 (so a job is never seen succeeded before its model's
  /// activation). Returns the version (model(version)->status tells whether it was activated).
  /// Throws InvalidArgument (empty artifact, unknown method, unknown or repeated recording,
  /// params/metrics/analysis not a JSON object), NotFoundError (unknown job), ConflictError
  /// (job not running) or StorageError; nothing is stored then.
  std::int64_t publishModel(const NewModel& model);
  std::optional<ModelInfo> model(std::int64_t version) const;
  std::vector<ModelInfo> listModels() const;      ///< by version; reads no artifact or report
  std::optional<ModelInfo> activeModel() const;
  /// The artifact bytes, sha256 verified: NotFoundError for an unknown version,
  /// DataCorruptionError on a mismatch.
  std::string modelArtifact(std::int64_t version) const;
  /// The HTML report ("" if none). NotFoundError for an unknown version.
  std::string modelReport(std::int64_t version) const;
  /// In one transaction: the active model (if any) becomes retired, `version` becomes active,
  /// an audit row "activate". NotFoundError for an unknown version; ConflictError for the
  /// active one, or for a held model (its hold reason is in the message) unless `force`, which
  /// activates it and records "forced past hold: <hold reason>" in the audit reason;
  /// AbandonedError.
  void activateModel(std::int64_t version, const std::string& actor, const std::string& reason, bool force = false,
                     const WriteOptions& write = {});
  /// In one transaction: re-activates the model that was active before the current one (from
  /// the audit log: the from_version of the last "activate" entry whose to_version is the
  /// current model, so repeated rollbacks walk back through the activation history),
  /// retires the current one, audit row "rollback". Returns the re-activated version (a held
  /// model too: it served before, by someone's decision). ConflictError when nothing is active
  /// or there is no earlier model to return to; AbandonedError.
  std::int64_t rollback(const std::string& actor, const std::string& reason, const WriteOptions& write = {});
  std::vector<AuditEntry> auditLog() const;       ///< by id

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cep::registry
