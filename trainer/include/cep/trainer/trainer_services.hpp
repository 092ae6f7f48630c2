#pragma once
/// @file
/// The trainer's gRPC services as a unit that any server can host: `cep.v1.Registry` (models,
/// activation, rollback, the active-model stream; always) and `cep.v1.Trainer` (recording
/// upload, training jobs and their progress; optional), backed by one SQLite registry file.
/// `cep-trainer serve` (TrainerServer) hosts them alone; `cep-server` next to its Monitor.
///
/// A host owns the grpc::ServerBuilder and the grpc::Server and calls, in this order:
///
///     TrainerServices services(options);        // opens the registry
///     services.registerWith(builder);           // before BuildAndStart
///     server = builder.BuildAndStart();
///     services.start();                          // the job worker
///     ...
///     services.beginShutdown();                  // streams end, StartTraining refused, the job stops
///     server->Shutdown(deadline);                // running calls finish or are cancelled
///     services.finishShutdown();                 // worker joined, queued jobs interrupted
///     server->Wait(); server.reset();            // then the TrainerServices may go
///
/// Calls that arrive before start() are served (the registry is open); a job they queue runs
/// once start() starts the worker. The TrainerServices must outlive the grpc::Server.
///
/// Admin calls (ActivateModel, Rollback, StartTraining, CancelJob, UploadRecording) ask the
/// Authenticator who calls (cep/rpc/auth.hpp): with a token file they are refused with
/// UNAUTHENTICATED without a valid token and change nothing; the audit actor is that identity,
/// and a request's own `actor` text is kept only as a comment in the reason. Read-only calls
/// stay open. Server streams (WatchJob, WatchActiveModel) poll the registry file, so they also
/// report changes made by other processes.

#include <cstddef>
#include <filesystem>
#include <memory>

#include "cep/registry/registry.hpp"
#include "cep/trainer/training_job.hpp"

namespace grpc {
class ServerBuilder;
}  // namespace grpc

namespace cep::rpc {
class Authenticator;
}  // namespace cep::rpc

namespace cep::trainer {

class TrainerServices {
 public:
  struct Options {
    std::filesystem::path registry = "var/cep.db";          ///< registry file (created if missing)
    bool enable_trainer = true;                             ///< also serve cep.v1.Trainer (and run its job worker)
    std::size_t max_upload_bytes = std::size_t{256} << 20;  ///< [bytes] largest accepted recording upload
    int poll_ms = 200;                                      ///< [ms] how often server streams poll the registry
    /// [0, 1] quality gate of the models the jobs publish (RunOptions::min_grouped_recall).
    double min_grouped_recall = kDefaultMinGroupedRecall;
    /// Options of the registry connections (busy timeout; the fault hook is a test seam).
    registry::RegistryOptions registry_options{};
    /// Who calls (shared with the host's other services); nullptr = no tokens: every caller is
    /// "peer:<address>" (or "cert:CN" over mTLS) and admin calls are open.
    std::shared_ptr<const rpc::Authenticator> authenticator{};
  };

  /// Checks the options (InvalidArgument for poll_ms < 1, max_upload_bytes 0,
  /// min_grouped_recall outside [0, 1]), opens the registry and, with the Trainer service, marks
  /// the jobs a dead trainer left queued or running as interrupted. Throws RegistryError when
  /// the registry cannot be opened.
  explicit TrainerServices(Options options);
  /// Shuts down (beginShutdown(), finishShutdown()) if that has not happened.
  ~TrainerServices();
  TrainerServices(const TrainerServices&) = delete;
  TrainerServices& operator=(const TrainerServices&) = delete;

  /// Registers the services with a builder before its BuildAndStart(). Once only (Error).
  void registerWith(grpc::ServerBuilder& builder);
  /// Starts the job worker (nothing without the Trainer service). Once only (Error).
  void start();
  /// Begins a graceful shutdown and returns at once: StartTraining is refused (UNAVAILABLE),
  /// open streams end with UNAVAILABLE within a poll period, the running job stops at its next
  /// checkpoint and ends interrupted ("interrupted: the trainer shut down"; cancelled if a
  /// CancelJob came first). Idempotent; any thread.
  void beginShutdown();
  /// Completes the shutdown (call it after the server's Shutdown(deadline)): joins the worker,
  /// ends the jobs still queued as interrupted ("interrupted: the trainer shut down before the
  /// job started"). Calls beginShutdown() if needed. Idempotent.
  void finishShutdown();
  /// The options (after defaults).
  const Options& options() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cep::trainer
