#pragma once
/// @file
/// The trainer service (`cep-trainer serve`): a gRPC server that hosts the trainer's services
/// alone (TrainerServices, cep/trainer/trainer_services.hpp: `cep.v1.Trainer` and
/// `cep.v1.Registry`) on one listening address, backed by the SQLite registry, with optional
/// bearer tokens and TLS (docs/security.md). Training jobs run one at a time on a worker thread.
///
/// Server streams (WatchJob, WatchActiveModel) poll the registry file, so they also report
/// changes made by other processes (e.g. `cep-trainer activate` from the CLI).

#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>

#include "cep/registry/registry.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/rpc/tls.hpp"
#include "cep/trainer/training_job.hpp"

namespace cep::trainer {

class TrainerServer {
 public:
  struct Options {
    std::string listen = "127.0.0.1:50061";                 ///< host:port; port 0 = any free port (see port())
    std::filesystem::path registry = "var/cep.db";          ///< registry file (created if missing)
    std::size_t max_upload_bytes = std::size_t{256} << 20;  ///< [bytes] largest accepted recording upload
    int poll_ms = 200;                                      ///< [ms] how often server streams poll the registry
    int shutdown_grace_ms = 2000;                           ///< [ms] how long shutdown() lets running calls finish
    /// [0, 1] quality gate of the models the jobs publish (RunOptions::min_grouped_recall).
    double min_grouped_recall = kDefaultMinGroupedRecall;
    /// Options of the server's registry connections (busy timeout; the fault hook is a test seam).
    registry::RegistryOptions registry_options{};
    /// TLS files (none = plaintext); a client CA makes it mTLS, and its certificates identities.
    rpc::TlsOptions tls{};
    /// Tokens (none = admin calls open: keep the listen address on loopback).
    rpc::AuthOptions auth{};
  };

  /// Checks the options (InvalidArgument for an empty listen address, poll_ms < 1,
  /// max_upload_bytes 0, shutdown_grace_ms < 0, min_grouped_recall outside [0, 1]).
  explicit TrainerServer(Options options);
  /// Shuts down (as shutdown()) if still running.
  ~TrainerServer();
  TrainerServer(const TrainerServer&) = delete;
  TrainerServer& operator=(const TrainerServer&) = delete;

  /// Reads the token file, opens the registry, marks the jobs a previous trainer left queued or
  /// running as interrupted, starts the gRPC server and the job worker. Throws RegistryError
  /// when the registry cannot be opened, Error when the token file or a TLS file is unusable,
  /// the address cannot be bound or start() was called before.
  void start();
  /// The port actually bound (the chosen one for port 0); 0 before start().
  int port() const noexcept;
  /// The address clients connect to: the listen host with the bound port ("127.0.0.1:50061").
  std::string address() const;
  /// Graceful and bounded: new calls are refused, open streams end (UNAVAILABLE), running
  /// calls get Options::shutdown_grace_ms, the running job stops at its next checkpoint and
  /// ends interrupted ("interrupted: the trainer shut down"; cancelled if a CancelJob came
  /// first), queued jobs end interrupted, the worker is joined. Idempotent; safe to call from another thread than
  /// start().
  void shutdown();
  /// Blocks until shutdown() has completed (returns at once if the server never started).
  void wait();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// `cep-trainer serve`: starts a TrainerServer, warns (spdlog) when the address is not a
/// loopback one and TLS or tokens are missing (rpc::warnIfExposed), logs the address and prints
/// "cep-trainer: listening on HOST:PORT" to stdout (flushed; scripts and tests read the port
/// from it), then serves until SIGINT or SIGTERM and shuts down gracefully. Blocks SIGINT and
/// SIGTERM in the calling thread (call it before starting other threads). Returns the process
/// exit code: 0 after a signal, 1 when the server could not start (the reason is logged).
int runServe(const TrainerServer::Options& options);

}  // namespace cep::trainer
