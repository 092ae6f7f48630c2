#pragma once
/// @file
/// The model registry: one SQLite file (WAL, foreign keys, versioned schema) holding the
/// recordings a model is trained from, the free-air reference of every task, training jobs,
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

namespace cep::registry {

/// A registry operation failed: an SQLite error (the message names the operation and SQLite's
/// text), an unknown id or version, an invalid state change, or a stored blob whose checksum
/// does not match. Nothing was changed when this is thrown from a mutating call.
class RegistryError : public Error {
 public:
  using Error::Error;
};

/// A recording as the registry knows it (content stored separately, see recordingContent()).
struct RecordingInfo {
  std::int64_t id = 0;
  std::string name;              ///< unique name (file stem for directory imports)
  std::string robot;             ///< metadata `robot` ("" if absent)
  std::string task;              ///< metadata `task` ("" if absent)
  std::string kind;              ///< metadata `kind`: free_air, task_contact, control_contact, collision, mixed ("" if absent)
  std::string reference;         ///< metadata `reference`: name of the task's free-air run ("" if absent)
  std::string split;             ///< "train", "test" or "" (not assigned)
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
  bool duplicate = false;        ///< the same bytes were already stored; nothing was written
};

/// Life cycle of a job: queued -> running -> succeeded | failed | cancelled; a job that was
/// queued or running when its owning process died becomes interrupted (markInterruptedJobs()).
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
  std::string error;             ///< reason for failed / cancelled / interrupted, else ""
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
};

/// One row of the audit log.
struct AuditEntry {
  std::int64_t id = 0;
  std::string at;                ///< UTC ISO 8601
  std::string action;            ///< "activate", "rollback"
  std::optional<std::int64_t> from_version;  ///< active before (none if there was none)
  std::int64_t to_version = 0;   ///< active after
  std::string actor;             ///< who asked ("cli:user", "grpc:peer", "auto")
  std::string reason;
};

struct RegistryOptions {
  int busy_timeout_ms = 10000;   ///< how long a writer waits for another writer's lock [ms]
  /// Test seam for fault injection: called inside multi-step transactions at named points
  /// ("publish:model_row", "publish:activate" (only when the publish activates the model),
  /// "publish:before_commit", "activate:before_commit", "rollback:before_commit",
  /// "import:before_commit"). It runs on the calling thread with the
  /// object's mutex held and the write transaction open: an exception from it rolls the
  /// transaction back and propagates; it may use other Registry objects, not this one.
  /// Empty in production.
  std::function<void(std::string_view point)> fault_hook;
};

class Registry {
 public:
  /// Schema version this build creates and migrates to (PRAGMA user_version).
  static constexpr int kSchemaVersion = 2;

  /// Opens (creating the file and parent directories if needed) and migrates the schema to
  /// kSchemaVersion in one transaction (all pending steps, e.g. 1 -> 2, or none of them; stored
  /// data is kept). ":memory:" gives a private in-memory registry (tests).
  /// Enables WAL (file databases, synchronous=FULL), foreign keys and the busy timeout. Opening a
  /// database already at kSchemaVersion takes no write lock, so it works while another connection
  /// writes. Throws RegistryError naming the path when the file is not an SQLite database, its
  /// schema is newer than this build, or it (or its parent directory) cannot be created or opened.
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
  /// Throws RecordingError (the reader's file:line: reason) for a malformed recording — also
  /// (line 0) for a metadata `contacts` that is not a non-negative integer or a sample rate that
  /// cannot be determined (one frame, no `sample_rate_hz`) —, InvalidArgument for an empty
  /// name, a split other than "", "train", "test", or a name already used by different content;
  /// nothing is stored then.
  ImportResult importRecording(std::string_view csv, const std::string& name, const std::string& split = "");
  std::vector<RecordingInfo> listRecordings() const;            ///< by id
  std::optional<RecordingInfo> recording(std::int64_t id) const;
  std::optional<RecordingInfo> recordingByName(const std::string& name) const;
  /// The stored CSV bytes; their sha256 is verified (RegistryError on mismatch or unknown id).
  std::string recordingContent(std::int64_t id) const;
  /// recordingContent() parsed by the core reader.
  Recording loadRecording(std::int64_t id) const;

  // --- Task references (the free-air run per task for DBM) -----------------------------------
  /// Sets (or replaces) the reference of `task`. Throws InvalidArgument if the recording does not
  /// exist or its kind is not free_air.
  void setTaskReference(const std::string& task, std::int64_t recording_id);
  std::optional<std::int64_t> taskReference(const std::string& task) const;
  std::vector<std::pair<std::string, std::int64_t>> taskReferences() const;  ///< by task

  // --- Jobs ----------------------------------------------------------------------------------
  /// A new queued job owned by `owner` (normally currentProcessOwner(); "" = unknown, treated as
  /// dead by markInterruptedJobs()); returns its id.
  std::int64_t createJob(const std::string& kind, const std::string& spec_json, const std::string& owner = "");
  /// queued -> running (sets started_at); a non-empty `owner` replaces the stored one (the
  /// process that runs the job takes it over), "" keeps it. RegistryError for another state or
  /// an unknown id.
  void startJob(std::int64_t id, const std::string& owner = "");
  /// Progress of a running job: progress clamped to [0, 1]. RegistryError if not running or
  /// unknown, InvalidArgument for a NaN progress.
  void updateJob(std::int64_t id, double progress, const std::string& stage);
  /// Appends one line (a '\n' is added) to the job's log, in any state. RegistryError for an unknown id.
  void appendJobLog(std::int64_t id, const std::string& line);
  std::string jobLog(std::int64_t id) const;
  /// Ends a queued or running job as failed, cancelled or interrupted with `reason`
  /// (succeeded is set only by publishModel() or finishJobSucceeded()). RegistryError for a job
  /// that is unknown or already final; InvalidArgument for another `final_state`.
  void finishJob(std::int64_t id, JobState final_state, const std::string& reason);
  /// Like finishJob(), but idempotent: returns false and changes nothing when the job is already
  /// final (e.g. it succeeded or was interrupted meanwhile), true when this call ended it.
  /// RegistryError for an unknown job; InvalidArgument for a `final_state` other than failed,
  /// cancelled or interrupted.
  bool finishJobIfActive(std::int64_t id, JobState final_state, const std::string& reason);
  /// Ends a running job as succeeded without a model (analysis jobs), progress 1.
  /// RegistryError for an unknown job or one that is not running.
  void finishJobSucceeded(std::int64_t id);
  std::optional<JobInfo> job(std::int64_t id) const;
  std::vector<JobInfo> listJobs() const;  ///< by id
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
  /// training recordings with their sha256, artifact and report; if `activate` is set and the
  /// active version equals activate->expected_active, the active model (if any) is retired, the
  /// new one becomes active and an audit row "activate" (from the parent, actor, reason) is
  /// written — otherwise the new model stays staged and no audit row is written; if job_id is
  /// set that job must be running and becomes succeeded with this model_version and progress 1
  /// (so a job is never seen succeeded before its model's activation). Returns the version
  /// (model(version)->status tells whether it was activated). Throws InvalidArgument (empty
  /// artifact, unknown method, unknown or repeated recording, params/metrics/analysis not a JSON
  /// object) or RegistryError (job unknown or not running, SQLite error); nothing is stored then.
  std::int64_t publishModel(const NewModel& model);
  std::optional<ModelInfo> model(std::int64_t version) const;
  std::vector<ModelInfo> listModels() const;      ///< by version
  std::optional<ModelInfo> activeModel() const;
  /// The artifact bytes, sha256 verified (RegistryError on mismatch or unknown version).
  std::string modelArtifact(std::int64_t version) const;
  /// The HTML report ("" if none). RegistryError for an unknown version.
  std::string modelReport(std::int64_t version) const;
  /// In one transaction: the active model (if any) becomes retired, `version` becomes active,
  /// an audit row "activate". RegistryError for an unknown version or one already active.
  void activateModel(std::int64_t version, const std::string& actor, const std::string& reason);
  /// In one transaction: re-activates the model that was active before the current one (from
  /// the audit log: the from_version of the last "activate" entry whose to_version is the
  /// current model, so repeated rollbacks walk back through the activation history),
  /// retires the current one, audit row "rollback". Returns the re-activated version.
  /// RegistryError when nothing is active or there is no earlier model to return to.
  std::int64_t rollback(const std::string& actor, const std::string& reason);
  std::vector<AuditEntry> auditLog() const;       ///< by id

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cep::registry
