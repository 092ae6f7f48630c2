#pragma once
/// @file
/// Monitor.Watch: the watchers and the fan-out of session events to them. A watcher that reads
/// too slowly loses its oldest events (counted in the next event's lost_before); publishing
/// never waits for a watcher.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "cep/v1/monitor.pb.h"
#include "ref_counted.hpp"

namespace cep::server {

class WatchHub;

class WatchReactor final : public grpc::ServerWriteReactor<::cep::v1::WatchEvent>, public RefCounted {
 public:
  WatchReactor(WatchHub& hub, const ::cep::v1::WatchRequest& request, std::size_t max_queued);
  /// Queues an event if it is for this watcher; starts a write when none is in flight.
  void offer(const ::cep::v1::WatchEvent& event);
  /// Ends the stream (after the queued events) with `status`.
  void end(const grpc::Status& status);
  const std::string& robotFilter() const noexcept { return robot_; }
  double verdictRateHz() const noexcept { return verdict_rate_hz_; }

  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 protected:
  void destroy() noexcept override { delete this; }

 private:
  void startWrite();  // call without mu_, with writing_ set and waiting_ not empty

  WatchHub& hub_;
  const std::string robot_;
  const double verdict_rate_hz_;
  const std::size_t max_queued_;
  std::mutex mu_;
  ::cep::v1::WatchEvent in_flight_;         // the event being written (writing_)
  std::deque<::cep::v1::WatchEvent> waiting_;
  bool writing_ = false;
  bool ending_ = false;
  bool finished_ = false;
  grpc::Status end_status_;
  std::uint64_t lost_ = 0;
  // Thinned verdicts: the robot time [s] of the last verdict sent, per session.
  std::vector<std::pair<std::string, double>> last_verdict_t_;
};

class WatchHub {
 public:
  /// [Hz] the largest verdict rate any watcher asked for (0 = none): sessions read it per frame.
  double verdictRateHz() const noexcept { return verdict_rate_hz_.load(std::memory_order_relaxed); }
  std::size_t watchers() const;

  void add(WatchReactor* watcher);
  void remove(WatchReactor* watcher);
  /// Offers `event` to every watcher whose filter matches event.robot_id().
  void publish(const ::cep::v1::WatchEvent& event);
  /// Ends every watch with `status` (shutdown).
  void endAll(const grpc::Status& status);

 private:
  std::vector<WatchReactor*> snapshot();  // referenced; the caller unrefs
  void updateRate();                      // mu_ held

  mutable std::mutex mu_;
  std::vector<WatchReactor*> watchers_;
  std::atomic<double> verdict_rate_hz_{0.0};
};

}  // namespace cep::server
