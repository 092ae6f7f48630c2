#include "cep/trainer/trainer_services.hpp"

#include "cep/trainer/registry_job_control.hpp"

#include <grpcpp/grpcpp.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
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
#include "cep/rpc/auth.hpp"
#include "cep/rpc/status.hpp"
#include "cep/trainer/training_job.hpp"
#include "cep/v1/registry.grpc.pb.h"
#include "cep/v1/trainer.grpc.pb.h"
#include "service_messages.hpp"

namespace cep::trainer {
namespace {

namespace pb = ::cep::v1;
using registry::JobInfo;
using registry::JobState;
using registry::ModelInfo;
using registry::Registry;
using rpc::guarded;
using rpc::status;
using Clock = std::chrono::steady_clock;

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
std::string auditText(const std::string& text) {
  return quoteExcerpt(text, kMaxAuditText);
}

/// The reason an admin call records: the request's reason, and the actor the request claims
/// (never the audit actor: that is the authenticated identity) as a comment after it.
std::string auditReason(const std::string& reason, const std::string& requested_actor) {
  std::string text = auditText(reason);
  if (requested_actor.empty()) return text;
  return text + (text.empty() ? "" : " ") + "(request actor: " + auditText(requested_actor) + ")";
}

/// A cancelled job's error: "cancelled by <caller>[: <reason>][ (request actor: <actor>)]".
std::string cancelReason(const std::string& caller, const pb::CancelJobRequest& request) {
  const std::string why = auditReason(request.reason(), request.actor());
  if (why.empty()) return "cancelled by " + caller;
  return "cancelled by " + caller + (request.reason().empty() ? " " : ": ") + why;
}

grpc::Status shuttingDown() {
  return status(grpc::StatusCode::UNAVAILABLE, "the trainer is shutting down");
}

// --- State shared by the services and the worker -------------------------------------------

struct Shared {
  explicit Shared(TrainerServices::Options o) : options(std::move(o)) {}

  TrainerServices::Options options;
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

  /// The caller of an admin call (UnauthenticatedError without a valid credential).
  std::string caller(const grpc::ServerContext& context) const { return options.authenticator->identify(context); }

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
      const std::string caller = s_.caller(*context);  // before any byte is read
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
      spdlog::info("UploadRecording: '{}' ({} bytes) -> recording {}{}, by {}", header.name(), csv.size(),
                   result.recording.id,
                   result.replayed    ? " (a retry)"
                   : result.duplicate ? " (duplicate)"
                                      : "",
                   caller);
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
      const std::string caller = s_.caller(*context);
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
        // The job's owner is the process that runs it (markInterruptedJobs); who asked for it is
        // the first line of its log, written before the worker can see the job.
        try {
          s_.registry->appendJobLog(id, "queued by " + caller);
        } catch (const std::exception& e) {
          spdlog::warn("job {}: could not log who queued it: {}", id, e.what());
        }
        s_.queue.push_back(id);
        s_.queue_cv.notify_one();
        spdlog::info("StartTraining: job {} queued by {} ({} ahead)", id, caller,
                     s_.queue.size() - 1 + (s_.current ? 1 : 0));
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
      const std::string caller = s_.caller(*context);
      const std::int64_t id = request->job_id();
      const std::string reason = cancelReason(caller, *request);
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
      spdlog::info("CancelJob: job {} {} by {}", id, running_here ? "asked to stop" : "cancelled", caller);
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
      const std::string actor = s_.caller(*context);
      const auto before = s_.registry->activeModel();
      s_.registry->activateModel(request->version(), actor, auditReason(request->reason(), request->actor()),
                                 request->force(), callerWrite(*context));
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
      const std::string actor = s_.caller(*context);
      const auto before = s_.registry->activeModel();
      const std::int64_t version =
          s_.registry->rollback(actor, auditReason(request->reason(), request->actor()), callerWrite(*context));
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

// --- The job worker -------------------------------------------------------------------------

/// Runs one job on the worker's connection; whatever happens, the job does not stay running.
void runJob(Shared& shared, std::int64_t id) {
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

/// The worker thread: the queued jobs one at a time, until the shutdown begins.
void workerLoop(Shared& shared) {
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
    runJob(shared, id);
    const std::lock_guard lock(shared.mu);
    shared.current.reset();
  }
}

}  // namespace

// --- TrainerServices --------------------------------------------------------------------------

struct TrainerServices::Impl {
  explicit Impl(Options options) : shared(std::move(options)), trainer_service(shared), registry_service(shared) {}

  Shared shared;
  TrainerService trainer_service;
  RegistryService registry_service;
  std::thread worker;
  bool registered = false;
  bool started = false;

  std::mutex shutdown_mu;  ///< serialises beginShutdown() and finishShutdown()
  bool shutdown_begun = false;
  bool shutdown_done = false;
  std::vector<std::int64_t> queued;  ///< the jobs still queued when the shutdown began
};

TrainerServices::TrainerServices(Options options) {
  if (options.poll_ms < 1)
    throw InvalidArgument("trainer services: poll_ms must be >= 1, not " + std::to_string(options.poll_ms));
  if (options.max_upload_bytes == 0) throw InvalidArgument("trainer services: max_upload_bytes must be > 0");
  if (!(options.min_grouped_recall >= 0.0 && options.min_grouped_recall <= 1.0)) {
    throw InvalidArgument("trainer services: min_grouped_recall must be in [0, 1], got " +
                          std::to_string(options.min_grouped_recall));
  }
  if (!options.authenticator) options.authenticator = std::make_shared<const rpc::Authenticator>();
  impl_ = std::make_unique<Impl>(std::move(options));
  Shared& s = impl_->shared;
  s.registry = std::make_unique<Registry>(s.options.registry, s.options.registry_options);
  if (!s.options.enable_trainer) return;
  s.worker_registry = std::make_unique<Registry>(s.options.registry, s.options.registry_options);
  // Only a host that runs jobs may judge others' jobs dead: a registry-only host next to a
  // running `cep-trainer serve` must leave its jobs alone (the check is by owner process anyway).
  if (const int n = s.registry->markInterruptedJobs("trainer restarted: the job's process ended before it finished");
      n > 0) {
    spdlog::warn("trainer services: {} job(s) of an earlier trainer marked interrupted", n);
  }
}

TrainerServices::~TrainerServices() {
  try {
    finishShutdown();
  } catch (const std::exception& e) {
    spdlog::error("trainer services: shutdown: {}", e.what());
  }
}

void TrainerServices::registerWith(grpc::ServerBuilder& builder) {
  Impl& d = *impl_;
  if (d.registered) throw Error("trainer services: registerWith() called twice");
  d.registered = true;
  builder.RegisterService(&d.registry_service);
  if (d.shared.options.enable_trainer) builder.RegisterService(&d.trainer_service);
}

void TrainerServices::start() {
  Impl& d = *impl_;
  const std::lock_guard lock(d.shutdown_mu);
  if (d.started) throw Error("trainer services: start() called twice");
  d.started = true;
  if (d.shutdown_begun || !d.shared.options.enable_trainer) return;
  d.worker = std::thread([&s = d.shared] { workerLoop(s); });
}

void TrainerServices::beginShutdown() {
  Impl& d = *impl_;
  const std::lock_guard shutdown_lock(d.shutdown_mu);
  if (d.shutdown_begun) return;
  d.shutdown_begun = true;
  Shared& s = d.shared;
  std::optional<std::int64_t> running;
  {
    const std::lock_guard lock(s.mu);
    s.stopping = true;
    // The running job stops at its next checkpoint (a job already being cancelled stays so).
    s.stopCurrent({JobState::kInterrupted, "interrupted: the trainer shut down"});
    running = s.current;
    d.queued.assign(s.queue.begin(), s.queue.end());
    s.queue.clear();
  }
  if (running) {
    spdlog::info("trainer services: stopping the running job {}", *running);
    try {
      s.registry->appendJobLog(*running, "trainer shutting down: job interrupted");
    } catch (const std::exception& e) {
      spdlog::warn("job {}: {}", *running, e.what());
    }
  }
  // Streams see `stopping` within a poll period.
  s.stop_cv.notify_all();
  s.queue_cv.notify_all();
}

void TrainerServices::finishShutdown() {
  beginShutdown();
  Impl& d = *impl_;
  const std::lock_guard shutdown_lock(d.shutdown_mu);
  if (d.shutdown_done) return;
  d.shutdown_done = true;
  if (d.worker.joinable()) d.worker.join();
  for (const std::int64_t id : d.queued) {
    try {
      d.shared.registry->finishJobIfActive(id, JobState::kInterrupted,
                                           "interrupted: the trainer shut down before the job started");
    } catch (const std::exception& e) {
      spdlog::warn("job {}: {}", id, e.what());
    }
  }
}

const TrainerServices::Options& TrainerServices::options() const noexcept {
  return impl_->shared.options;
}

}  // namespace cep::trainer
