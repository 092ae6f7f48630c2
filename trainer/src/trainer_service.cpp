#include "cep/trainer/trainer_service.hpp"

#include "cep/trainer/registry_job_control.hpp"

#include <grpcpp/grpcpp.h>
#include <pthread.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <deque>
#include <exception>
#include <iostream>
#include <mutex>
#include <optional>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include "cep/core/error.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/core/recording_kind.hpp"
#include "cep/registry/registry.hpp"
#include "cep/trainer/training_job.hpp"
#include "cep/v1/registry.grpc.pb.h"
#include "cep/v1/trainer.grpc.pb.h"

namespace cep::trainer {
namespace {

namespace pb = ::cep::v1;
using registry::JobInfo;
using registry::JobState;
using registry::ModelInfo;
using registry::ModelStatus;
using registry::RecordingInfo;
using registry::Registry;
using registry::RegistryError;
using Clock = std::chrono::steady_clock;

// --- Conversions between registry rows and messages (the only place that knows both) ------

/// "2026-12-12T17:03:00.123Z" -> ms since the Unix epoch; 0 for "" or an unreadable value.
std::int64_t unixMs(const std::string& iso) {
  if (iso.empty()) return 0;
  std::tm tm{};
  int ms = 0;
  const int n = std::sscanf(iso.c_str(), "%d-%d-%dT%d:%d:%d.%dZ", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour,
                            &tm.tm_min, &tm.tm_sec, &ms);
  if (n < 6) return 0;
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return static_cast<std::int64_t>(timegm(&tm)) * 1000 + (n == 7 ? ms : 0);
}

void fillChannels(const std::string& comma_separated, pb::ChannelSet* out) {
  std::string_view rest = comma_separated;
  while (!rest.empty()) {
    const auto comma = rest.find(',');
    const auto column = rest.substr(0, comma);
    if (!column.empty()) out->add_columns(std::string(column));
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
}

pb::DetectionMethod toProtoMethod(const std::string& method) {
  if (method == "tbm") return pb::DETECTION_METHOD_TBM;
  if (method == "dbm") return pb::DETECTION_METHOD_DBM;
  if (method == "hybrid") return pb::DETECTION_METHOD_HYBRID;
  return pb::DETECTION_METHOD_UNSPECIFIED;
}

pb::JobState toProto(JobState s) {
  switch (s) {
    case JobState::kQueued:
      return pb::JOB_STATE_QUEUED;
    case JobState::kRunning:
      return pb::JOB_STATE_RUNNING;
    case JobState::kSucceeded:
      return pb::JOB_STATE_SUCCEEDED;
    case JobState::kFailed:
      return pb::JOB_STATE_FAILED;
    case JobState::kCancelled:
      return pb::JOB_STATE_CANCELLED;
    case JobState::kInterrupted:
      return pb::JOB_STATE_INTERRUPTED;
  }
  return pb::JOB_STATE_UNSPECIFIED;
}

pb::ModelStatus toProto(ModelStatus s) {
  switch (s) {
    case ModelStatus::kStaged:
      return pb::MODEL_STATUS_STAGED;
    case ModelStatus::kActive:
      return pb::MODEL_STATUS_ACTIVE;
    case ModelStatus::kRetired:
      return pb::MODEL_STATUS_RETIRED;
  }
  return pb::MODEL_STATUS_UNSPECIFIED;
}

void toProto(const RecordingInfo& r, pb::RecordingInfo* out) {
  out->set_id(r.id);
  out->set_name(r.name);
  out->set_robot(r.robot);
  out->set_task(r.task);
  out->set_kind(r.kind ? std::string(toString(*r.kind)) : std::string());
  out->set_reference(r.reference);
  out->set_split(std::string(toString(r.split)));
  out->set_contacts(r.contacts);
  out->set_sample_rate_hz(r.sample_rate_hz);
  fillChannels(r.channels, out->mutable_channels());
  out->set_samples(r.samples);
  out->set_has_ground_truth(r.has_ground_truth);
  out->set_sha256(r.sha256);
  out->set_bytes(r.bytes);
  out->set_imported_at_unix_ms(unixMs(r.imported_at));
}

void toProto(const JobInfo& j, pb::Job* out) {
  out->set_id(j.id);
  out->set_kind(j.kind);
  out->set_spec_json(j.spec_json);
  out->set_state(toProto(j.state));
  out->set_progress(j.progress);
  out->set_stage(j.stage);
  out->set_error(j.error);
  out->set_created_at_unix_ms(unixMs(j.created_at));
  out->set_started_at_unix_ms(unixMs(j.started_at));
  out->set_finished_at_unix_ms(unixMs(j.finished_at));
  out->set_model_version(j.model_version.value_or(0));
}

void toProto(const ModelInfo& m, pb::Model* out) {
  out->set_version(m.version);
  out->set_method(toProtoMethod(m.method));
  out->set_params_json(m.params_json);
  fillChannels(m.channels, out->mutable_channels());
  for (const auto& [id, sha] : m.training_recordings) {
    auto* ref = out->add_training_recordings();
    ref->set_recording_id(id);
    ref->set_sha256(sha);
  }
  out->set_metrics_json(m.metrics_json);
  out->set_analysis_json(m.analysis_json);
  out->set_artifact_sha256(m.artifact_sha256);
  out->set_artifact_bytes(m.artifact_bytes);
  out->set_created_at_unix_ms(unixMs(m.created_at));
  out->set_status(toProto(m.status));
  out->set_parent_version(m.parent_version.value_or(0));
  out->set_job_id(m.job_id.value_or(0));
  out->set_hold_reason(m.hold_reason);
}

// --- Errors: cep exceptions become a gRPC status here, and only here ---------------------

grpc::Status status(grpc::StatusCode code, const std::string& message) {
  return {code, message.rfind("cep: ", 0) == 0 ? message : "cep: " + message};
}

/// The status of the exception being handled (call it from a catch block): each registry error
/// class has its code, so handlers call the registry without checking ids first.
grpc::Status currentErrorStatus(std::string_view rpc) noexcept {
  using grpc::StatusCode;
  try {
    throw;
  } catch (const registry::AbandonedError& e) {
    return status(StatusCode::DEADLINE_EXCEEDED, e.what());  // the client has given up; it sees its own status
  } catch (const registry::NotFoundError& e) {
    return status(StatusCode::NOT_FOUND, e.what());
  } catch (const registry::AlreadyExistsError& e) {
    return status(StatusCode::ALREADY_EXISTS, e.what());
  } catch (const registry::ConflictError& e) {
    return status(StatusCode::FAILED_PRECONDITION, e.what());
  } catch (const registry::DataCorruptionError& e) {
    spdlog::error("{}: {}", rpc, e.what());
    return status(StatusCode::DATA_LOSS, e.what());
  } catch (const registry::StorageError& e) {
    switch (e.cause()) {
      case registry::StorageError::Cause::kBusy:
        return status(StatusCode::UNAVAILABLE, e.what());  // another writer holds the lock: retry later
      case registry::StorageError::Cause::kFull:
        spdlog::error("{}: {}", rpc, e.what());
        return status(StatusCode::RESOURCE_EXHAUSTED, e.what());
      case registry::StorageError::Cause::kFailure:
        break;
    }
    spdlog::error("{}: {}", rpc, e.what());
    return status(StatusCode::INTERNAL, e.what());
  } catch (const RecordingError& e) {
    return status(StatusCode::INVALID_ARGUMENT, e.what());
  } catch (const InvalidArgument& e) {
    return status(StatusCode::INVALID_ARGUMENT, e.what());
  } catch (const std::exception& e) {
    spdlog::error("{}: {}", rpc, e.what());
    return status(StatusCode::INTERNAL, e.what());
  } catch (...) {
    spdlog::error("{}: unknown exception", rpc);
    return status(StatusCode::INTERNAL, std::string(rpc) + ": unknown error");
  }
}

/// Runs a handler body; exceptions become statuses (currentErrorStatus()).
template <class Body>
grpc::Status guarded(std::string_view rpc, Body&& body) noexcept {
  try {
    return body();
  } catch (...) {
    return currentErrorStatus(rpc);
  }
}

/// How a handler's registry change is made: it commits only while the client still waits for
/// it (neither cancelled nor past its deadline), so a late request changes nothing.
registry::WriteOptions callerWrite(const grpc::ServerContext& context, std::string request_id = {}) {
  registry::WriteOptions write;
  write.request_id = std::move(request_id);
  write.still_wanted = [&context] {
    return !context.IsCancelled() && std::chrono::system_clock::now() < context.deadline();
  };
  return write;
}

template <class T>
T found(std::optional<T> value, const std::string& what) {
  if (!value) throw registry::NotFoundError("no " + what);
  return std::move(*value);
}

/// [characters] longest actor or reason a client's text keeps in the audit log or a job's error.
constexpr std::size_t kMaxAuditText = 200;

/// A client's free text as the registry stores it: control bytes escaped, cut at kMaxAuditText.
std::string auditText(const std::string& text) { return quoteExcerpt(text, kMaxAuditText); }

std::string actorOf(const std::string& requested, const grpc::ServerContext& context) {
  return requested.empty() ? "grpc:" + context.peer() : auditText(requested);
}

grpc::Status shuttingDown() {
  return status(grpc::StatusCode::UNAVAILABLE, "the trainer is shutting down");
}

// --- State shared by the services and the worker -------------------------------------------

struct Shared {
  explicit Shared(TrainerServer::Options o) : options(std::move(o)) {}

  TrainerServer::Options options;
  std::unique_ptr<Registry> registry;         ///< handlers' connection
  std::unique_ptr<Registry> worker_registry;  ///< the job worker's own connection (WAL: readers are not blocked)

  std::mutex mu;
  std::condition_variable queue_cv;  ///< the worker waits for jobs
  std::condition_variable stop_cv;   ///< streams sleep between polls on it
  std::deque<std::int64_t> queue;
  std::optional<std::int64_t> current;  ///< the job the worker runs
  std::atomic<bool> cancel_current{false};
  StopRequest stop_request;  ///< how the current job ends once cancel_current stopped it (under mu)
  bool stopping = false;

  /// Sleeps one poll period; true when the server is shutting down.
  bool sleepPoll() {
    std::unique_lock lock(mu);
    return stop_cv.wait_for(lock, std::chrono::milliseconds(options.poll_ms), [&] { return stopping; });
  }

  /// Asks the current job to stop (CancelJob, shutdown) unless it already was; mu held.
  void stopCurrent(StopRequest request) {
    if (cancel_current) return;
    stop_request = std::move(request);
    cancel_current = true;
  }
};

// --- Job progress into the registry --------------------------------------------------------

/// The worker's JobControl: the registry row (RegistryJobControl) plus the server log;
/// cancelled() also reads the flag CancelJob and shutdown set, stopRequest() says which.
class LoggedJobControl final : public RegistryJobControl {
 public:
  LoggedJobControl(Registry& registry, std::int64_t job_id, Shared& shared)
      : RegistryJobControl(registry, job_id, shared.cancel_current), shared_(shared) {}

  StopRequest stopRequest() const override {
    const std::lock_guard lock(shared_.mu);
    return shared_.stop_request;
  }

 private:
  void onLog(const std::string& line, bool recorded) override {
    spdlog::info("job {}: {}", jobId(), line);
    if (!recorded) spdlog::warn("job {}: log line not recorded in the registry", jobId());
  }
  void onEndedElsewhere(const std::string& why) override {
    spdlog::info("job {}: ended elsewhere, stopping: {}", jobId(), why);
  }

  Shared& shared_;
};

/// Reads the data chunks of an upload after its header into `csv`; a non-OK status says why
/// the upload is refused.
grpc::Status readUpload(grpc::ServerReader<pb::UploadRecordingChunk>& reader, const pb::UploadHeader& header,
                        std::size_t limit, std::string& csv) {
  const auto tooLarge = [&](std::uint64_t bytes) {
    return status(grpc::StatusCode::RESOURCE_EXHAUSTED, "upload '" + header.name() + "': " + std::to_string(bytes) +
                                                            " bytes exceed the limit of " + std::to_string(limit) +
                                                            " bytes");
  };
  if (header.total_bytes() > limit) return tooLarge(header.total_bytes());
  // The declared size is only a hint: reserve at most 4 MiB up front, so a few headers
  // announcing huge uploads cannot claim memory before any data arrives.
  csv.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(header.total_bytes(), 4u << 20)));
  pb::UploadRecordingChunk chunk;
  while (reader.Read(&chunk)) {
    if (chunk.payload_case() == pb::UploadRecordingChunk::kHeader) {
      return status(grpc::StatusCode::INVALID_ARGUMENT, "upload '" + header.name() + "': a second header chunk");
    }
    if (csv.size() + chunk.data().size() > limit) return tooLarge(csv.size() + chunk.data().size());
    csv += chunk.data();
  }
  if (csv.empty()) {
    return status(grpc::StatusCode::INVALID_ARGUMENT, "upload '" + header.name() + "': no data after the header");
  }
  if (header.total_bytes() != 0 && csv.size() != header.total_bytes()) {
    return status(grpc::StatusCode::INVALID_ARGUMENT, "upload '" + header.name() + "': header announced " +
                                                          std::to_string(header.total_bytes()) + " bytes, got " +
                                                          std::to_string(csv.size()));
  }
  return grpc::Status::OK;
}

/// The split an upload header names; InvalidArgument for another value.
Split uploadSplit(const pb::UploadHeader& header) {
  const auto split = parseSplit(header.split());
  if (!split) {
    throw InvalidArgument("upload '" + header.name() + "': split '" + quoteExcerpt(header.split()) +
                          "' is not '', 'train' or 'test'");
  }
  return *split;
}

class TrainerService final : public pb::Trainer::Service {
 public:
  explicit TrainerService(Shared& shared) : s_(shared) {}

  grpc::Status UploadRecording(grpc::ServerContext* context, grpc::ServerReader<pb::UploadRecordingChunk>* reader,
                               pb::UploadRecordingResponse* response) override {
    return guarded("UploadRecording", [&] {
      pb::UploadRecordingChunk chunk;
      if (!reader->Read(&chunk)) return status(grpc::StatusCode::INVALID_ARGUMENT, "empty upload: no header chunk");
      if (chunk.payload_case() != pb::UploadRecordingChunk::kHeader) {
        return status(grpc::StatusCode::INVALID_ARGUMENT,
                      "upload: the first chunk must carry the header (name, split), not data");
      }
      const pb::UploadHeader header = chunk.header();
      // Before the data arrives, and so that the messages below quote a harmless name.
      requireValidName("recording name", header.name());
      const Split split = uploadSplit(header);
      if (!header.request_id().empty()) requireValidName("request id", header.request_id());
      std::string csv;
      if (grpc::Status read = readUpload(*reader, header, s_.options.max_upload_bytes, csv); !read.ok()) return read;
      if (context->IsCancelled()) return status(grpc::StatusCode::CANCELLED, "upload cancelled by the client");
      const registry::ImportResult result =
          s_.registry->importRecording(csv, header.name(), split, callerWrite(*context, header.request_id()));
      spdlog::info("UploadRecording: '{}' ({} bytes) -> recording {}{}", header.name(), csv.size(), result.recording.id,
                   result.replayed    ? " (a retry)"
                   : result.duplicate ? " (duplicate)"
                                      : "");
      toProto(result.recording, response->mutable_recording());
      response->set_duplicate(result.duplicate);
      response->set_replayed(result.replayed);
      return grpc::Status::OK;
    });
  }

  grpc::Status ListRecordings(grpc::ServerContext*, const pb::ListRecordingsRequest*,
                              pb::ListRecordingsResponse* response) override {
    return guarded("ListRecordings", [&] {
      for (const auto& r : s_.registry->listRecordings()) toProto(r, response->add_recordings());
      return grpc::Status::OK;
    });
  }

  grpc::Status StartTraining(grpc::ServerContext* context, const pb::StartTrainingRequest* request,
                             pb::StartTrainingResponse* response) override {
    return guarded("StartTraining", [&] {
      const TrainingSpec spec = parseTrainingSpec(request->spec_json().empty() ? "{}" : request->spec_json());
      spec.validate();
      checkSpecAgainstRegistry(spec, *s_.registry);  // unknown ids, too many folds: refused now, not when the job runs
      const std::string spec_json = toJson(spec);
      const std::lock_guard lock(s_.mu);  // a job queued after shutdown began would never run
      if (s_.stopping) return shuttingDown();
      bool replayed = false;
      const std::int64_t id = s_.registry->createJob("train", spec_json, registry::currentProcessOwner(),
                                                     callerWrite(*context, request->request_id()), &replayed);
      if (replayed) {
        spdlog::info("StartTraining: request id '{}' repeated: job {}", request->request_id(), id);
      } else {
        s_.queue.push_back(id);
        s_.queue_cv.notify_one();
        spdlog::info("StartTraining: job {} queued ({} ahead)", id, s_.queue.size() - 1 + (s_.current ? 1 : 0));
      }
      response->set_job_id(id);
      response->set_spec_json(spec_json);
      response->set_replayed(replayed);
      return grpc::Status::OK;
    });
  }

  grpc::Status WatchJob(grpc::ServerContext* context, const pb::WatchJobRequest* request,
                        grpc::ServerWriter<pb::JobProgress>* writer) override {
    return guarded("WatchJob", [&] {
      const std::int64_t id = request->job_id();
      std::optional<JobInfo> last;
      std::size_t log_sent = 0;  // bytes of the job log already sent
      for (;;) {
        if (context->IsCancelled()) return status(grpc::StatusCode::CANCELLED, "WatchJob cancelled by the client");
        const JobInfo job = found(s_.registry->job(id), "job " + std::to_string(id));
        pb::JobProgress message;
        addCompleteLines(s_.registry->jobLog(id), log_sent, message);
        const bool changed = !last || last->state != job.state || last->progress != job.progress ||
                             last->stage != job.stage || last->error != job.error ||
                             last->model_version != job.model_version || message.log_lines_size() > 0;
        const bool final = registry::isFinal(job.state);
        if (changed) {
          toProto(job, message.mutable_job());
          message.set_is_final(final);
          if (!writer->Write(message)) return status(grpc::StatusCode::CANCELLED, "WatchJob: the client went away");
          last = job;
        }
        if (final) return grpc::Status::OK;
        if (s_.sleepPoll()) return shuttingDown();
      }
    });
  }

  grpc::Status CancelJob(grpc::ServerContext* context, const pb::CancelJobRequest* request,
                         pb::CancelJobResponse* response) override {
    return guarded("CancelJob", [&] {
      const std::int64_t id = request->job_id();
      const std::string reason = "cancelled by " + actorOf(request->actor(), *context) +
                                 (request->reason().empty() ? "" : ": " + auditText(request->reason()));
      bool running_here = false;
      {
        const std::lock_guard lock(s_.mu);
        running_here = s_.current == id;
      }
      if (running_here) {
        // The worker stops it at its next checkpoint and ends it with this reason.
        s_.registry->requestJobStop(id, "cancel requested (" + reason + ")", callerWrite(*context));
        const std::lock_guard lock(s_.mu);
        if (s_.current == id) s_.stopCurrent({JobState::kCancelled, reason});
      } else {
        // Queued here (the worker skips a job that is final when it comes to it), or left
        // queued or running by another process on the same registry (its trainer sees the row
        // end at its next progress report).
        s_.registry->finishJob(id, JobState::kCancelled, reason, callerWrite(*context));
        const std::lock_guard lock(s_.mu);
        if (const auto it = std::find(s_.queue.begin(), s_.queue.end(), id); it != s_.queue.end()) s_.queue.erase(it);
      }
      spdlog::info("CancelJob: job {} {}", id, running_here ? "asked to stop" : "cancelled");
      if (const auto now = s_.registry->job(id)) toProto(*now, response->mutable_job());
      return grpc::Status::OK;
    });
  }

  grpc::Status ListJobs(grpc::ServerContext*, const pb::ListJobsRequest*, pb::ListJobsResponse* response) override {
    return guarded("ListJobs", [&] {
      for (const auto& j : s_.registry->listJobs()) toProto(j, response->add_jobs());
      return grpc::Status::OK;
    });
  }

 private:
  /// Adds the complete lines of `log` after byte `sent` to `message` and advances `sent`; a line
  /// being appended is sent with the next message.
  static void addCompleteLines(const std::string& log, std::size_t& sent, pb::JobProgress& message) {
    const auto end = log.rfind('\n');
    if (end == std::string::npos || end + 1 <= sent) return;
    std::string_view fresh(log.data() + sent, end + 1 - sent);
    while (!fresh.empty()) {
      const auto nl = fresh.find('\n');
      message.add_log_lines(std::string(fresh.substr(0, nl)));
      fresh.remove_prefix(nl + 1);
    }
    sent = end + 1;
  }

  Shared& s_;
};

class RegistryService final : public pb::Registry::Service {
 public:
  explicit RegistryService(Shared& shared) : s_(shared) {}

  grpc::Status ListModels(grpc::ServerContext*, const pb::ListModelsRequest*,
                          pb::ListModelsResponse* response) override {
    return guarded("ListModels", [&] {
      for (const auto& m : s_.registry->listModels()) toProto(m, response->add_models());
      return grpc::Status::OK;
    });
  }

  grpc::Status GetModel(grpc::ServerContext*, const pb::GetModelRequest* request,
                        pb::GetModelResponse* response) override {
    return guarded("GetModel", [&] {
      const ModelInfo model = found(s_.registry->model(request->version()), modelName(request->version()));
      toProto(model, response->mutable_model());
      if (request->include_artifact()) response->set_artifact(s_.registry->modelArtifact(model.version));
      if (request->include_report()) response->set_report_html(s_.registry->modelReport(model.version));
      return grpc::Status::OK;
    });
  }

  grpc::Status ActivateModel(grpc::ServerContext* context, const pb::ActivateModelRequest* request,
                             pb::ActivateModelResponse* response) override {
    return guarded("ActivateModel", [&] {
      const auto before = s_.registry->activeModel();
      const std::string actor = actorOf(request->actor(), *context);
      s_.registry->activateModel(request->version(), actor, auditText(request->reason()), request->force(),
                                 callerWrite(*context));
      spdlog::info("ActivateModel: version {} active (was {}), by {}{}", request->version(),
                   before ? std::to_string(before->version) : "none", actor, request->force() ? ", forced" : "");
      toProto(found(s_.registry->model(request->version()), modelName(request->version())), response->mutable_model());
      response->set_previous_version(before ? before->version : 0);
      return grpc::Status::OK;
    });
  }

  grpc::Status Rollback(grpc::ServerContext* context, const pb::RollbackRequest* request,
                        pb::RollbackResponse* response) override {
    return guarded("Rollback", [&] {
      const auto before = s_.registry->activeModel();
      const std::string actor = actorOf(request->actor(), *context);
      const std::int64_t version = s_.registry->rollback(actor, auditText(request->reason()), callerWrite(*context));
      spdlog::info("Rollback: version {} active again (was {}), by {}", version,
                   before ? std::to_string(before->version) : "none", actor);
      toProto(found(s_.registry->model(version), modelName(version)), response->mutable_model());
      response->set_previous_version(before ? before->version : 0);
      return grpc::Status::OK;
    });
  }

  grpc::Status WatchActiveModel(grpc::ServerContext* context, const pb::WatchActiveModelRequest* request,
                                grpc::ServerWriter<pb::ActiveModelUpdate>* writer) override {
    return guarded("WatchActiveModel", [&] {
      bool sent_once = false;
      std::int64_t sent_version = 0;  // 0 = none active
      for (;;) {
        if (context->IsCancelled()) {
          return status(grpc::StatusCode::CANCELLED, "WatchActiveModel cancelled by the client");
        }
        const std::optional<ModelInfo> active = s_.registry->activeModel();
        const std::int64_t version = active ? active->version : 0;
        if (!sent_once || version != sent_version) {
          pb::ActiveModelUpdate update;
          update.set_has_active(active.has_value());
          if (active) {
            toProto(*active, update.mutable_model());
            if (request->include_artifact()) update.set_artifact(s_.registry->modelArtifact(version));
          }
          if (!writer->Write(update))
            return status(grpc::StatusCode::CANCELLED, "WatchActiveModel: the client went away");
          sent_once = true;
          sent_version = version;
        }
        if (s_.sleepPoll()) return shuttingDown();
      }
    });
  }

 private:
  static std::string modelName(std::int64_t version) { return "model version " + std::to_string(version); }
  Shared& s_;
};

}  // namespace

// --- TrainerServer --------------------------------------------------------------------------

struct TrainerServer::Impl {
  explicit Impl(Options options) : shared(std::move(options)), trainer_service(shared), registry_service(shared) {}

  void workerLoop() {
    for (;;) {
      std::int64_t id = 0;
      {
        std::unique_lock lock(shared.mu);
        shared.queue_cv.wait(lock, [&] { return shared.stopping || !shared.queue.empty(); });
        if (shared.stopping) return;
        id = shared.queue.front();
        shared.queue.pop_front();
        shared.current = id;
        shared.cancel_current = false;
        shared.stop_request = {};
      }
      runJob(id);
      const std::lock_guard lock(shared.mu);
      shared.current.reset();
    }
  }

  void runJob(std::int64_t id) {
    Registry& reg = *shared.worker_registry;
    LoggedJobControl control(reg, id, shared);
    spdlog::info("job {}: started", id);
    const auto t0 = Clock::now();
    std::string failure;
    try {
      const std::optional<std::int64_t> version =
          runTrainingJob(reg, id, control, {.min_grouped_recall = shared.options.min_grouped_recall});
      const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
      if (version) {
        spdlog::info("job {}: published model version {} after {:.1f} s", id, *version, seconds);
      } else {
        spdlog::info("job {}: ended without a model after {:.1f} s", id, seconds);
      }
    } catch (const std::exception& e) {
      failure = e.what();
    } catch (...) {
      failure = "cep: training job: unknown error";
    }
    // runTrainingJob ends its job itself; make sure no job is left running if it did not.
    try {
      const auto job = reg.job(id);
      if (job && !registry::isFinal(job->state)) {
        std::string reason = failure.empty() ? "cep: the training job ended without a final state" : failure;
        spdlog::error("job {}: {}", id, reason);
        JobState state = JobState::kFailed;
        if (shared.cancel_current) {
          const StopRequest stop = control.stopRequest();
          state = stop.state;
          if (!stop.reason.empty()) reason = stop.reason;
        }
        reg.finishJobIfActive(id, state, reason);
      } else if (!failure.empty()) {
        spdlog::error("job {}: {}", id, failure);
      }
    } catch (const std::exception& e) {
      spdlog::error("job {}: could not record its end: {}", id, e.what());
    }
  }

  Shared shared;
  TrainerService trainer_service;
  RegistryService registry_service;
  std::unique_ptr<grpc::Server> server;
  std::thread worker;
  int port = 0;
  bool started = false;

  std::mutex done_mu;
  std::condition_variable done_cv;
  bool shutdown_begun = false;
  bool done = false;
};

TrainerServer::TrainerServer(Options options) {
  if (options.listen.empty()) throw InvalidArgument("trainer server: empty listen address");
  if (options.poll_ms < 1)
    throw InvalidArgument("trainer server: poll_ms must be >= 1, not " + std::to_string(options.poll_ms));
  if (options.max_upload_bytes == 0) throw InvalidArgument("trainer server: max_upload_bytes must be > 0");
  if (options.shutdown_grace_ms < 0) throw InvalidArgument("trainer server: shutdown_grace_ms must be >= 0");
  if (!(options.min_grouped_recall >= 0.0 && options.min_grouped_recall <= 1.0)) {
    throw InvalidArgument("trainer server: min_grouped_recall must be in [0, 1], got " +
                          std::to_string(options.min_grouped_recall));
  }
  impl_ = std::make_unique<Impl>(std::move(options));
}

TrainerServer::~TrainerServer() {
  try {
    shutdown();
  } catch (const std::exception& e) {
    spdlog::error("trainer server: shutdown: {}", e.what());
  }
}

void TrainerServer::start() {
  Impl& d = *impl_;
  if (d.started) throw Error("trainer server: start() called twice");
  d.started = true;
  Shared& s = d.shared;
  s.registry = std::make_unique<Registry>(s.options.registry, s.options.registry_options);
  s.worker_registry = std::make_unique<Registry>(s.options.registry, s.options.registry_options);
  if (const int n = s.registry->markInterruptedJobs("trainer restarted: the job's process ended before it finished");
      n > 0) {
    spdlog::warn("trainer server: {} job(s) of an earlier trainer marked interrupted", n);
  }

  grpc::ServerBuilder builder;
  // Without this, gRPC sets SO_REUSEPORT and a second trainer on the same port would silently
  // share the traffic instead of failing to start.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  builder.AddListeningPort(s.options.listen, grpc::InsecureServerCredentials(), &d.port);
  builder.RegisterService(&d.trainer_service);
  builder.RegisterService(&d.registry_service);
  d.server = builder.BuildAndStart();
  if (!d.server || d.port == 0) {
    d.server.reset();
    {
      const std::lock_guard lock(d.done_mu);
      d.done = true;
    }
    throw Error("trainer server: cannot listen on '" + s.options.listen +
                "' (address in use or not a valid host:port)");
  }
  d.worker = std::thread([&d] { d.workerLoop(); });
}

int TrainerServer::port() const noexcept {
  return impl_->port;
}

std::string TrainerServer::address() const {
  const std::string& listen = impl_->shared.options.listen;
  const auto colon = listen.rfind(':');
  return (colon == std::string::npos ? listen : listen.substr(0, colon)) + ":" + std::to_string(impl_->port);
}

void TrainerServer::shutdown() {
  Impl& d = *impl_;
  {
    const std::lock_guard lock(d.done_mu);
    if (d.shutdown_begun || !d.started || d.done) return;
    d.shutdown_begun = true;
  }
  Shared& s = d.shared;
  std::vector<std::int64_t> queued;
  std::optional<std::int64_t> running;
  {
    const std::lock_guard lock(s.mu);
    s.stopping = true;
    // The running job stops at its next checkpoint (a job already being cancelled stays so).
    s.stopCurrent({JobState::kInterrupted, "interrupted: the trainer shut down"});
    running = s.current;
    queued.assign(s.queue.begin(), s.queue.end());
    s.queue.clear();
  }
  if (running) {
    spdlog::info("trainer server: stopping the running job {}", *running);
    try {
      s.registry->appendJobLog(*running, "trainer shutting down: job interrupted");
    } catch (const std::exception& e) {
      spdlog::warn("job {}: {}", *running, e.what());
    }
  }
  s.stop_cv.notify_all();
  s.queue_cv.notify_all();
  // Streams see `stopping` within a poll period; calls still running after the grace period
  // are cancelled by gRPC.
  if (d.server) {
    d.server->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(s.options.shutdown_grace_ms));
  }
  if (d.worker.joinable()) d.worker.join();
  for (const std::int64_t id : queued) {
    try {
      s.registry->finishJobIfActive(id, JobState::kInterrupted,
                                    "interrupted: the trainer shut down before the job started");
    } catch (const std::exception& e) {
      spdlog::warn("job {}: {}", id, e.what());
    }
  }
  if (d.server) d.server->Wait();
  spdlog::info("trainer server: stopped");
  {
    const std::lock_guard lock(d.done_mu);
    d.done = true;
  }
  d.done_cv.notify_all();
}

void TrainerServer::wait() {
  Impl& d = *impl_;
  std::unique_lock lock(d.done_mu);
  if (!d.started) return;
  d.done_cv.wait(lock, [&] { return d.done; });
}

int runServe(const TrainerServer::Options& options) {
  // Signals are taken synchronously by this thread (sigwait); every thread gRPC and the worker
  // start inherits the blocked mask, so no handler runs inside them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigset_t previous;
  pthread_sigmask(SIG_BLOCK, &signals, &previous);
  int code = 0;
  try {
    TrainerServer server(options);
    server.start();
    spdlog::info("cep-trainer: serving cep.v1.Trainer and cep.v1.Registry on {} (registry {})", server.address(),
                 options.registry.string());
    std::cout << "cep-trainer: listening on " << server.address() << std::endl;
    int signal_number = 0;
    while (sigwait(&signals, &signal_number) != 0) {
    }
    spdlog::info("cep-trainer: {} received, shutting down", signal_number == SIGINT ? "SIGINT" : "SIGTERM");
    server.shutdown();
  } catch (const std::exception& e) {
    spdlog::error("cep-trainer serve: {}", e.what());
    code = 1;
  }
  pthread_sigmask(SIG_SETMASK, &previous, nullptr);
  return code;
}

}  // namespace cep::trainer
