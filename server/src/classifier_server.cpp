#include "cep/server/classifier_server.hpp"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <httplib.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <thread>

#include "cep/core/error.hpp"
#include "cep/rpc/stop_signals.hpp"
#include "cep/rpc/status.hpp"
#include "cep/server/model_store.hpp"
#include "cep/trainer/trainer_services.hpp"
#include "monitor_service.hpp"

namespace cep::server {

namespace {

constexpr const char* kMonitorService = "cep.v1.Monitor";

/// "host:port" -> (host, port); InvalidArgument when there is no port.
std::pair<std::string, int> splitHostPort(const std::string& address, const char* what) {
  const auto colon = address.rfind(':');
  if (colon == std::string::npos || colon + 1 == address.size()) {
    throw InvalidArgument(std::string("server: ") + what + " address '" + address + "' is not HOST:PORT");
  }
  try {
    std::size_t used = 0;
    const int port = std::stoi(address.substr(colon + 1), &used);
    if (used != address.size() - colon - 1 || port < 0 || port > 65535) throw std::out_of_range("port");
    return {address.substr(0, colon), port};
  } catch (const std::exception&) {
    throw InvalidArgument(std::string("server: ") + what + " address '" + address + "' has no valid port");
  }
}

}  // namespace

/// The options with mTLS client certificates accepted as identities when TLS verifies them.
rpc::AuthOptions authOptions(const ClassifierServer::Options& o) {
  rpc::AuthOptions auth = o.auth;
  auth.client_certificates = o.tls.mutual();
  return auth;
}

struct ClassifierServer::Impl {
  explicit Impl(Options o)
      : options(std::move(o)), auth(std::make_shared<const rpc::Authenticator>(authOptions(options))),
        store({options.registry, options.poll_ms, options.registry_options}, [this](const ModelStoreEvent& e) { onStoreEvent(e); }),
        monitor({options.max_sessions, options.max_batch_frames, options.max_queued_responses, options.max_watch_queue,
                 options.policy},
                store, auth) {}

  void onStoreEvent(const ModelStoreEvent& e) {
    switch (e.kind) {
      case ModelStoreEvent::Kind::kActivated:
        spdlog::info("model version {} active and loaded (was {})", e.version,
                     e.previous_version ? std::to_string(e.previous_version) : "none");
        active_version.store(e.version);
        setServing(true);
        break;
      case ModelStoreEvent::Kind::kNoActive:
        spdlog::warn("the registry has no active model: Monitor is NOT_SERVING until one is activated "
                     "(cep-trainer activate VERSION)");
        active_version.store(0);
        setServing(false);
        break;
      case ModelStoreEvent::Kind::kLoadFailed:
        spdlog::error("model version {} is active in the registry but cannot be served; version {} keeps serving: {}",
                      e.version, e.previous_version ? std::to_string(e.previous_version) : "none", e.error);
        monitor.counters().model_load_failures.fetch_add(1);
        monitor.publishModelLoadFailed(e.version, e.error);
        break;
    }
  }

  void setServing(bool serving) {
    const std::lock_guard lock(health_mu);
    monitor_serving = serving;
    if (server && !stopping) server->GetHealthCheckService()->SetServingStatus(kMonitorService, serving);
  }

  std::string metrics() const {
    std::string out;
    out.reserve(4096);
    monitor.renderMetrics(out);
    out += "# HELP cep_active_model_version The model version the server serves (0 = none).\n"
           "# TYPE cep_active_model_version gauge\n";
    out += "cep_active_model_version " + std::to_string(active_version.load()) + "\n";
    out += "# HELP cep_monitor_serving 1 when Monitor serves (an active model is loaded), else 0.\n"
           "# TYPE cep_monitor_serving gauge\n";
    {
      const std::lock_guard lock(health_mu);
      out += std::string("cep_monitor_serving ") + (monitor_serving && !stopping ? "1" : "0") + "\n";
    }
    return out;
  }

  Options options;
  std::shared_ptr<const rpc::Authenticator> auth;
  ModelStore store;
  MonitorService monitor;
  std::unique_ptr<trainer::TrainerServices> trainer_services;
  std::unique_ptr<grpc::Server> server;
  int port = 0;
  std::atomic<std::int64_t> active_version{0};

  mutable std::mutex health_mu;
  bool monitor_serving = false;
  bool stopping = false;

  /// Every 100 ms: cancels streams whose clients stopped reading (Options::stalled_stream_ms).
  void housekeep() {
    std::unique_lock lock(done_mu);
    while (!done_cv.wait_for(lock, std::chrono::milliseconds(100), [&] { return shutdown_begun; })) {
      lock.unlock();
      monitor.cancelStalledStreams(std::chrono::milliseconds(options.stalled_stream_ms));
      lock.lock();
    }
  }

  httplib::Server http;
  std::thread http_thread;
  std::thread housekeeper;
  int http_port = 0;

  std::mutex done_mu;
  std::condition_variable done_cv;
  bool started = false, shutdown_begun = false, done = false;
};

ClassifierServer::ClassifierServer(Options options) {
  if (options.listen.empty()) throw InvalidArgument("server: empty listen address");
  if (options.max_sessions == 0) throw InvalidArgument("server: max_sessions must be > 0");
  if (options.max_batch_frames == 0) throw InvalidArgument("server: max_batch_frames must be > 0");
  if (options.max_queued_responses < 2) throw InvalidArgument("server: max_queued_responses must be >= 2");
  if (options.max_watch_queue == 0) throw InvalidArgument("server: max_watch_queue must be > 0");
  if (options.max_message_bytes < 1024) throw InvalidArgument("server: max_message_bytes must be >= 1024");
  if (options.shutdown_grace_ms < 0) throw InvalidArgument("server: shutdown_grace_ms must be >= 0");
  if (options.stalled_stream_ms < 1) throw InvalidArgument("server: stalled_stream_ms must be >= 1");
  splitHostPort(options.listen, "listen");
  if (!options.http.empty()) splitHostPort(options.http, "http");
  options.policy.validate();
  impl_ = std::make_unique<Impl>(std::move(options));
}

ClassifierServer::~ClassifierServer() {
  try {
    shutdown();
  } catch (const std::exception& e) {
    spdlog::error("server: shutdown: {}", e.what());
  }
}

void ClassifierServer::start() {
  Impl& d = *impl_;
  if (d.started) throw Error("server: start() called twice");
  d.started = true;
  const auto fail = [&](const std::string& why) {
    {
      const std::lock_guard lock(d.done_mu);
      d.done = true;
    }
    throw Error(why);
  };
  d.store.start();
  trainer::TrainerServices::Options services;
  services.registry = d.options.registry;
  services.enable_trainer = d.options.trainer;
  services.max_upload_bytes = d.options.max_upload_bytes;
  services.poll_ms = d.options.poll_ms;
  services.min_grouped_recall = d.options.min_grouped_recall;
  services.registry_options = d.options.registry_options;
  services.authenticator = d.auth;
  d.trainer_services = std::make_unique<trainer::TrainerServices>(services);
  rpc::warnIfExposed(d.options.listen, d.options.tls, *d.auth);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  builder.SetMaxReceiveMessageSize(static_cast<int>(d.options.max_message_bytes));
  builder.AddListeningPort(d.options.listen, rpc::serverCredentials(d.options.tls), &d.port);
  builder.RegisterService(&d.monitor);
  d.trainer_services->registerWith(builder);
  d.server = builder.BuildAndStart();
  if (!d.server || d.port == 0) {
    d.server.reset();
    d.trainer_services.reset();
    d.store.stop();
    fail("server: cannot listen on '" + d.options.listen + "' (address in use or not a valid host:port)");
  }
  d.trainer_services->start();
  {
    const std::lock_guard lock(d.health_mu);
    d.server->GetHealthCheckService()->SetServingStatus(kMonitorService, d.monitor_serving);
  }

  if (!d.options.http.empty()) {
    const auto [host, port] = splitHostPort(d.options.http, "http");
    d.http.Get("/metrics", [&d](const httplib::Request&, httplib::Response& res) {
      res.set_content(d.metrics(), "text/plain; version=0.0.4; charset=utf-8");
    });
    d.http.Get("/healthz", [&d](const httplib::Request&, httplib::Response& res) {
      const std::lock_guard lock(d.health_mu);
      res.status = d.monitor_serving && !d.stopping ? 200 : 503;
      res.set_content(res.status == 200 ? "SERVING\n" : "NOT_SERVING\n", "text/plain");
    });
    d.http_port = port == 0 ? d.http.bind_to_any_port(host) : (d.http.bind_to_port(host, port) ? port : -1);
    if (d.http_port <= 0) {
      d.trainer_services->beginShutdown();
      d.server->Shutdown();
      d.trainer_services->finishShutdown();
      d.server->Wait();
      d.store.stop();
      fail("server: cannot listen for HTTP on '" + d.options.http + "' (address in use or not a valid host:port)");
    }
    d.http_thread = std::thread([&d] { d.http.listen_after_bind(); });
  }
  d.housekeeper = std::thread([&d] { d.housekeep(); });
}

std::string ClassifierServer::address() const {
  const std::string& listen = impl_->options.listen;
  return listen.substr(0, listen.rfind(':')) + ":" + std::to_string(impl_->port);
}

std::string ClassifierServer::httpAddress() const {
  const std::string& http = impl_->options.http;
  if (http.empty()) return "";
  return http.substr(0, http.rfind(':')) + ":" + std::to_string(impl_->http_port);
}

std::string ClassifierServer::metricsText() const { return impl_->metrics(); }

void ClassifierServer::shutdown() {
  Impl& d = *impl_;
  {
    const std::lock_guard lock(d.done_mu);
    if (d.shutdown_begun || !d.started || d.done) return;
    d.shutdown_begun = true;
  }
  d.done_cv.notify_all();
  if (d.housekeeper.joinable()) d.housekeeper.join();
  spdlog::info("server: draining");
  {
    const std::lock_guard lock(d.health_mu);
    d.stopping = true;
    d.server->GetHealthCheckService()->SetServingStatus(false);
  }
  d.trainer_services->beginShutdown();
  d.monitor.shutdown("the server is shutting down");
  d.server->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(d.options.shutdown_grace_ms));
  d.trainer_services->finishShutdown();
  d.server->Wait();
  if (d.http_thread.joinable()) {
    d.http.stop();
    d.http_thread.join();
  }
  d.store.stop();
  spdlog::info("server: stopped");
  {
    const std::lock_guard lock(d.done_mu);
    d.done = true;
  }
  d.done_cv.notify_all();
}

void ClassifierServer::wait() {
  Impl& d = *impl_;
  std::unique_lock lock(d.done_mu);
  if (!d.started) return;
  d.done_cv.wait(lock, [&] { return d.done; });
}

int runServer(const ClassifierServer::Options& options) {
  const rpc::StopSignals stop;  // before the server: its threads inherit the blocked mask
  int code = 0;
  try {
    ClassifierServer server(options);
    server.start();
    spdlog::info("cep-server: serving cep.v1.Monitor and cep.v1.Registry{} on {} (registry {})",
                 options.trainer ? " and cep.v1.Trainer" : "", server.address(), options.registry.string());
    std::cout << "cep-server: listening on " << server.address() << std::endl;
    if (!server.httpAddress().empty()) {
      std::cout << "cep-server: metrics on http://" << server.httpAddress() << "/metrics" << std::endl;
    }
    spdlog::info("cep-server: {} received, shutting down", stop.wait());
    server.shutdown();
  } catch (const std::exception& e) {
    spdlog::error("cep-server: {}", e.what());
    code = 1;
  }
  return code;
}

}  // namespace cep::server
