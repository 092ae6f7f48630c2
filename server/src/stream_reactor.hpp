#pragma once
/// @file
/// One Monitor.Stream call: a robot's session on gRPC's callback API.
///
/// Operations (StartRead, StartWrite, Finish) are started by one thread at a time, the
/// "driver", and never under the reactor's lock: gRPC may run a reaction inline on the thread
/// that starts an operation, and that reaction then only records its effect for the driver to
/// act on. At most one write is in flight; responses wait in a fixed ring of reused messages
/// (no allocation per frame once warm). A client that stops reading fills the ring and its
/// stream ends with RESOURCE_EXHAUSTED.

#include <array>
#include <atomic>
#include <chrono>
#include <optional>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "cep/server/session.hpp"
#include "cep/v1/monitor.grpc.pb.h"
#include "ref_counted.hpp"

namespace cep::server {

class MonitorService;

/// Counts a stream adds to the service's metrics.
struct StreamTotals {
  std::uint64_t frames = 0, rejected = 0, dropped = 0;
  std::array<std::uint64_t, kContactClassCount> verdicts{};
  std::array<std::uint64_t, 4> reactions{};
  std::array<std::uint64_t, 12> compute_buckets{};  ///< non-cumulative, per kComputeBucketsUs (+Inf last)
  std::uint64_t compute_count = 0;
  double compute_sum_s = 0.0;
  void add(const StreamTotals& o);
};

class StreamReactor final : public grpc::ServerBidiReactor<::cep::v1::StreamRequest, ::cep::v1::StreamResponse>,
                            public SessionObserver,
                            public RefCounted {
 public:
  StreamReactor(MonitorService& service, grpc::CallbackServerContext* context);
  ~StreamReactor() override;

  /// Ends the stream with `status` after the responses already queued (any thread).
  void end(const grpc::Status& status);
  /// The session once opened (null before); its spec is immutable, its stats atomic.
  const Session* session() const noexcept { return live_session_.load(std::memory_order_acquire); }
  /// An operator's resume from outside the stream (Monitor.Resume): re-arms the session's
  /// policy and queues a `resumed` response. The session id and the state released, or
  /// nullopt when the stream has no session, is ending, or its client does not read. Any thread.
  std::optional<std::pair<std::string, PolicyState>> operatorResume(const std::string& reason, const std::string& by);
  /// Fills `out` for ListSessions / Watch. Call only when session() is not null.
  void describe(::cep::v1::SessionInfo* out) const;
  /// This stream's counts so far.
  StreamTotals totals() const;
  /// Cancels the call when it has been ending for longer than `limit` because its client does
  /// not read (the write in flight never completes); true when it did. Any thread.
  bool cancelIfStalled(std::chrono::steady_clock::time_point now, std::chrono::milliseconds limit);

  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 protected:
  void destroy() noexcept override { delete this; }

  // SessionObserver: to the watchers.
  void contactStarted(const ContactEventInfo& event) override;
  void contactEnded(const ContactEventInfo& event) override;
  void reactionChanged(const SessionVerdict& verdict, Reaction from) override;
  void modelSwitched(const ModelSwitch& change) override;
  void switchRefused(std::int64_t version, const std::string& why) override;

 private:
  grpc::Status handle(const ::cep::v1::StreamRequest& request);
  grpc::Status open(const ::cep::v1::OpenStream& open);
  grpc::Status frames(const ::cep::v1::FrameBatch& batch);
  grpc::Status resume(const ::cep::v1::Resume& resume);
  grpc::Status close();
  /// The next free response of the ring, cleared; null when the ring is full.
  ::cep::v1::StreamResponse* append();
  /// Ends the stream: queued responses still go out unless `drop_queued`.
  void finishLocked(grpc::Status status, bool drop_queued = false);
  /// Starts what the state asks for (read, write, finish) until nothing is left; returns at
  /// once when another thread drives. Call without mu_.
  void drive();
  ::cep::v1::WatchEvent watchEvent() const;
  void publish(::cep::v1::WatchEvent& event);

  MonitorService& service_;
  grpc::CallbackServerContext* context_;
  const std::string peer_;
  std::string identity_;  // Authenticator::identifyStream() of the caller
  const std::int64_t opened_unix_ms_;

  // gRPC hands a new reactor to the thread of its first reaction inside its own library, out
  // of ThreadSanitizer's sight; this release (end of the constructor) and the acquire at the
  // start of every reaction make the hand-over visible to it. It costs one load per reaction.
  std::atomic<bool> constructed_{false};
  void seeConstruction() const noexcept { (void)constructed_.load(std::memory_order_acquire); }

  mutable std::mutex mu_;
  bool driving_ = false;
  bool want_read_ = true;    // a StartRead is due
  bool writing_ = false;     // a write is in flight (ring_[head_])
  bool finishing_ = false;   // the stream is to end with final_status_ once no write is in flight
  bool finished_ = false;    // Finish was called
  std::optional<std::chrono::steady_clock::time_point> ending_since_;  // set when finishing_ with a write in flight
  bool stall_cancelled_ = false;
  grpc::Status final_status_;
  std::string end_reason_;   // for session_closed
  ::cep::v1::StreamRequest request_;
  std::vector<::cep::v1::StreamResponse> ring_;
  std::size_t head_ = 0, count_ = 0;

  bool slot_claimed_ = false;
  std::unique_ptr<Session> session_;
  std::atomic<const Session*> live_session_{nullptr};
  SessionVerdict verdict_;
  double next_watch_t_ = 0.0;  // [s] robot time of the next thinned verdict for Watch

  std::array<std::atomic<std::uint64_t>, 12> compute_buckets_{};
  std::atomic<std::uint64_t> compute_count_{0};
  std::atomic<std::uint64_t> compute_sum_ns_{0};
};

}  // namespace cep::server
