#pragma once
/// @file
/// The cep.v1.Monitor service on gRPC's callback API (docs/design.md, "Classifier server"):
/// one StreamReactor per robot stream owns that stream's Session and runs it in the reactor's
/// callbacks, under a lock of its own; nothing on the frame path is shared with another
/// stream. A client that stops reading stalls only its own stream.

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>

#include <grpcpp/grpcpp.h>

#include "cep/core/reaction_policy.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/server/model_store.hpp"
#include "cep/v1/monitor.grpc.pb.h"
#include "watch_hub.hpp"

namespace cep::server {

class StreamReactor;

/// Limits and defaults of the Monitor service (ClassifierServer::Options carries them).
struct MonitorOptions {
  std::size_t max_sessions = 64;           ///< live streams at once; more get RESOURCE_EXHAUSTED
  std::size_t max_batch_frames = 256;      ///< frames per FrameBatch
  std::size_t max_queued_responses = 64;   ///< responses a stream buffers for a client that does not read
  std::size_t max_watch_queue = 1024;      ///< events a watcher buffers before losing the oldest
  ReactionPolicyConfig policy;             ///< the server's reaction policy (open may override fields)
};

/// [µs] upper bounds of the compute-time histogram buckets (the last is +Inf).
inline constexpr std::array<double, 11> kComputeBucketsUs = {5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000};

/// Counters of the service that are not per session (rare events; shared atomics are fine).
struct MonitorCounters {
  std::atomic<std::uint64_t> opens_refused{0};
  std::atomic<std::uint64_t> protocol_errors{0};    ///< frames before open, a second open, an empty request, too many frames
  std::atomic<std::uint64_t> slow_readers{0};       ///< streams ended because the client stopped reading
  std::atomic<std::uint64_t> sessions_refused_full{0};
  std::atomic<std::uint64_t> model_load_failures{0};
  std::atomic<std::uint64_t> model_switches{0};
};

class MonitorService final : public ::cep::v1::Monitor::CallbackService {
 public:
  /// `auth` identifies the callers of Stream, Watch and ListSessions (Authenticator::identifyStream).
  MonitorService(MonitorOptions options, ModelStore& store, std::shared_ptr<const rpc::Authenticator> auth);
  ~MonitorService() override;

  grpc::ServerBidiReactor<::cep::v1::StreamRequest, ::cep::v1::StreamResponse>* Stream(
      grpc::CallbackServerContext* context) override;
  grpc::ServerWriteReactor<::cep::v1::WatchEvent>* Watch(grpc::CallbackServerContext* context,
                                                          const ::cep::v1::WatchRequest* request) override;
  grpc::ServerUnaryReactor* ListSessions(grpc::CallbackServerContext* context,
                                         const ::cep::v1::ListSessionsRequest* request,
                                         ::cep::v1::ListSessionsResponse* response) override;
  grpc::ServerUnaryReactor* Resume(grpc::CallbackServerContext* context, const ::cep::v1::ResumeRequest* request,
                                   ::cep::v1::ResumeResponse* response) override;

  /// Ends every stream and watch with UNAVAILABLE and `reason`; new calls are refused.
  void shutdown(const std::string& reason);
  /// Cancels the streams that have been ending longer than `limit` because their clients do
  /// not read (StreamReactor::cancelIfStalled); returns how many.
  std::size_t cancelStalledStreams(std::chrono::milliseconds limit);
  /// A server-wide event (a model that fails to load) for every watcher.
  void publishModelLoadFailed(std::int64_t version, const std::string& error);
  /// Appends the Monitor's metrics in the Prometheus text format.
  void renderMetrics(std::string& out) const;
  std::size_t liveSessions() const noexcept { return open_sessions_.load(std::memory_order_relaxed); }

  // For the reactors.
  const MonitorOptions& options() const noexcept { return options_; }
  ModelStore& store() noexcept { return store_; }
  const rpc::Authenticator& auth() const noexcept { return *auth_; }
  WatchHub& hub() noexcept { return hub_; }
  MonitorCounters& counters() noexcept { return counters_; }
  bool stopping() const noexcept { return stopping_.load(std::memory_order_acquire); }
  /// Claims a session slot; false when max_sessions are open.
  bool claimSession() noexcept;
  void releaseSession() noexcept { open_sessions_.fetch_sub(1, std::memory_order_relaxed); }
  std::string nextSessionId(const std::string& robot);
  void registerStream(StreamReactor* stream);
  /// Called from OnDone; folds the stream's counters into the closed totals.
  void unregisterStream(StreamReactor* stream);

 private:
  MonitorOptions options_;
  ModelStore& store_;
  std::shared_ptr<const rpc::Authenticator> auth_;
  WatchHub hub_;
  MonitorCounters counters_;
  std::atomic<bool> stopping_{false};
  std::atomic<std::size_t> open_sessions_{0};
  std::atomic<std::uint64_t> session_counter_{0};
  std::string stop_reason_;

  mutable std::mutex streams_mu_;
  std::map<StreamReactor*, int> streams_;  // live reactors (value unused)
  struct Totals;
  std::unique_ptr<Totals> closed_;  // counts of ended streams (streams_mu_)
};

}  // namespace cep::server
