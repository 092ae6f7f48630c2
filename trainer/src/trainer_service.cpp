#include "cep/trainer/trainer_service.hpp"

#include <grpcpp/grpcpp.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <condition_variable>
#include <exception>
#include <iostream>
#include <mutex>
#include <optional>
#include <utility>

#include "cep/core/error.hpp"
#include "cep/rpc/stop_signals.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/rpc/tls.hpp"
#include "cep/trainer/trainer_services.hpp"

namespace cep::trainer {

struct TrainerServer::Impl {
  explicit Impl(Options o) : options(std::move(o)) {}

  Options options;
  std::shared_ptr<const rpc::Authenticator> authenticator;
  std::unique_ptr<TrainerServices> services;
  std::unique_ptr<grpc::Server> server;  // declared after `services`: destroyed before them
  int port = 0;
  bool started = false;

  std::mutex done_mu;
  std::condition_variable done_cv;
  bool shutdown_begun = false;
  bool done = false;

  void markDone() {
    {
      const std::lock_guard lock(done_mu);
      done = true;
    }
    done_cv.notify_all();
  }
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
  try {
    const Options& o = d.options;
    rpc::AuthOptions auth = o.auth;
    auth.client_certificates = o.tls.mutual();
    d.authenticator = std::make_shared<const rpc::Authenticator>(auth);
    const auto credentials = rpc::serverCredentials(o.tls);
    d.services = std::make_unique<TrainerServices>(TrainerServices::Options{.registry = o.registry,
                                                                            .enable_trainer = true,
                                                                            .max_upload_bytes = o.max_upload_bytes,
                                                                            .poll_ms = o.poll_ms,
                                                                            .min_grouped_recall = o.min_grouped_recall,
                                                                            .registry_options = o.registry_options,
                                                                            .authenticator = d.authenticator});
    grpc::ServerBuilder builder;
    // Without this, gRPC sets SO_REUSEPORT and a second trainer on the same port would silently
    // share the traffic instead of failing to start.
    builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
    builder.AddListeningPort(o.listen, credentials, &d.port);
    d.services->registerWith(builder);
    d.server = builder.BuildAndStart();
    if (!d.server || d.port == 0) {
      throw Error("trainer server: cannot listen on '" + o.listen + "' (address in use or not a valid host:port)");
    }
    d.services->start();
  } catch (...) {
    d.server.reset();
    d.services.reset();
    d.markDone();
    throw;
  }
}

int TrainerServer::port() const noexcept {
  return impl_->port;
}

std::string TrainerServer::address() const {
  const std::string& listen = impl_->options.listen;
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
  d.services->beginShutdown();
  // Streams end within a poll period; calls still running after the grace period are
  // cancelled by gRPC.
  d.server->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(d.options.shutdown_grace_ms));
  d.services->finishShutdown();
  d.server->Wait();
  spdlog::info("trainer server: stopped");
  d.markDone();
}

void TrainerServer::wait() {
  Impl& d = *impl_;
  std::unique_lock lock(d.done_mu);
  if (!d.started) return;
  d.done_cv.wait(lock, [&] { return d.done; });
}

int runServe(const TrainerServer::Options& options) {
  const rpc::StopSignals stop;  // before the server: its threads inherit the blocked mask
  int code = 0;
  try {
    TrainerServer server(options);
    server.start();
    if (const auto warning = rpc::exposureWarning(options.listen, options.tls, options.auth.token_file.has_value())) {
      spdlog::warn("cep-trainer: {}", *warning);
    }
    const char* transport = options.tls.mutual() ? "mTLS" : options.tls.enabled() ? "TLS" : "plaintext";
    spdlog::info("cep-trainer: serving cep.v1.Trainer and cep.v1.Registry on {} (registry {}; {}; {})",
                 server.address(), options.registry.string(), transport,
                 options.auth.token_file ? "tokens of " + options.auth.token_file->string()
                                         : std::string("no tokens: admin calls open"));
    std::cout << "cep-trainer: listening on " << server.address() << std::endl;
    spdlog::info("cep-trainer: {} received, shutting down", stop.wait());
    server.shutdown();
  } catch (const std::exception& e) {
    spdlog::error("cep-trainer serve: {}", e.what());
    code = 1;
  }
  return code;
}

}  // namespace cep::trainer
