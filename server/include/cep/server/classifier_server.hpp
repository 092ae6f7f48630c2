#pragma once
/// @file
/// The classifier server (`cep-server`, docs/server.md): the cep.v1.Monitor service (robot
/// streams, Watch, ListSessions) over the active model of the SQLite registry, the trainer's
/// cep.v1.Registry service (and cep.v1.Trainer on request), gRPC health checking (per service)
/// and server reflection on one address, and an HTTP port with the Prometheus `/metrics`.

#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>

#include "cep/core/reaction_policy.hpp"
#include "cep/registry/registry.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/rpc/tls.hpp"
#include "cep/trainer/training_job.hpp"

namespace cep::server {

class ClassifierServer {
 public:
  struct Options {
    std::string listen = "127.0.0.1:50051";          ///< gRPC host:port; port 0 = any free port
    std::string http = "127.0.0.1:8080";             ///< HTTP host:port of /metrics; port 0 = any; "" = no HTTP
    std::filesystem::path registry = "var/cep.db";   ///< registry file (created if missing)
    int poll_ms = 200;                               ///< [ms] how often the registry's active model is checked
    std::size_t max_sessions = 64;                   ///< live robot streams at once
    std::size_t max_batch_frames = 256;              ///< frames per FrameBatch
    std::size_t max_queued_responses = 64;           ///< responses buffered for a client that does not read
    std::size_t max_watch_queue = 1024;              ///< events buffered per watcher before it loses the oldest
    std::size_t max_message_bytes = std::size_t{4} << 20;  ///< [bytes] largest request message
    int shutdown_grace_ms = 3000;                    ///< [ms] calls still running after this are cancelled
    /// [ms] a stream ended for not reading its verdicts is cancelled when its client still has
    /// not read after this long (it then gets CANCELLED instead of RESOURCE_EXHAUSTED).
    int stalled_stream_ms = 5000;
    ReactionPolicyConfig policy;                     ///< the reaction policy of every session (open may override fields)
    registry::RegistryOptions registry_options{};
    /// Also serve cep.v1.Trainer: uploads and training jobs run in this process.
    bool trainer = false;
    double min_grouped_recall = trainer::kDefaultMinGroupedRecall;  ///< [0, 1] quality gate of the models its jobs publish
    std::size_t max_upload_bytes = std::size_t{256} << 20;  ///< [bytes] largest recording upload (Trainer)
    rpc::TlsOptions tls{};    ///< TLS (and mTLS with a client CA) for the gRPC port; empty = plaintext
    /// Tokens: admin calls (activate, rollback, training, uploads) need one when a token file
    /// is given; streams too with require_token_for_streams. client_certificates follows tls.
    rpc::AuthOptions auth{};
  };

  /// Checks the options (InvalidArgument naming the field).
  explicit ClassifierServer(Options options);
  ~ClassifierServer();
  ClassifierServer(const ClassifierServer&) = delete;
  ClassifierServer& operator=(const ClassifierServer&) = delete;

  /// Opens the registry, loads the active model (none: Monitor's health is NOT_SERVING and
  /// `open` fails with FAILED_PRECONDITION until one is activated), starts gRPC and HTTP.
  /// Throws RegistryError when the registry cannot be opened, Error when an address cannot
  /// be bound.
  void start();
  /// The gRPC address clients connect to ("127.0.0.1:50051"); valid after start().
  std::string address() const;
  /// The HTTP address ("127.0.0.1:8080"), "" without HTTP; valid after start().
  std::string httpAddress() const;
  /// Drains: health NOT_SERVING, open streams end with UNAVAILABLE and a reason, calls
  /// still running after shutdown_grace_ms are cancelled. Idempotent; any thread.
  void shutdown();
  /// Blocks until shutdown() has completed.
  void wait();
  /// The metrics in the Prometheus text format (what GET /metrics serves).
  std::string metricsText() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// `cep-server`: starts a ClassifierServer, prints "cep-server: listening on HOST:PORT" and
/// "cep-server: metrics on http://HOST:PORT/metrics" (flushed; scripts and tests read them),
/// serves until SIGINT or SIGTERM, then drains. Blocks both signals in the calling thread
/// (call it before starting other threads). Returns 0 after a signal, 1 when the server could
/// not start (the reason is logged).
int runServer(const ClassifierServer::Options& options);

}  // namespace cep::server
