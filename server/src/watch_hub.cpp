#include "watch_hub.hpp"

#include <algorithm>
#include <chrono>

namespace cep::server {

namespace pb = ::cep::v1;

/// [Hz] cap on the thinned verdicts one watcher gets per session.
constexpr double kMaxVerdictRateHz = 100.0;

WatchReactor::WatchReactor(WatchHub& hub, const pb::WatchRequest& request, std::size_t max_queued)
    : hub_(hub), robot_(request.robot_id()),
      verdict_rate_hz_(std::clamp(request.verdict_rate_hz(), 0.0, kMaxVerdictRateHz)), max_queued_(max_queued) {
  StartSendInitialMetadata();
}

void WatchReactor::offer(const pb::WatchEvent& event) {
  if (!robot_.empty() && event.robot_id() != robot_ && !event.robot_id().empty()) return;
  {
    const std::lock_guard lock(mu_);
    if (ending_ || finished_) return;
    if (event.has_verdict()) {
      if (verdict_rate_hz_ <= 0.0) return;
      auto it = std::find_if(last_verdict_t_.begin(), last_verdict_t_.end(),
                             [&](const auto& e) { return e.first == event.session_id(); });
      if (it == last_verdict_t_.end()) {
        last_verdict_t_.emplace_back(event.session_id(), -1e300);
        it = last_verdict_t_.end() - 1;
      }
      if (event.verdict().t() - it->second < 1.0 / verdict_rate_hz_ - 1e-9) return;
      it->second = event.verdict().t();
    }
    if (waiting_.size() >= max_queued_) {  // lose the oldest waiting event
      waiting_.pop_front();
      ++lost_;
    }
    waiting_.push_back(event);
    if (lost_ > 0) {
      waiting_.back().set_lost_before(lost_);
      lost_ = 0;
    }
    if (writing_) return;
    writing_ = true;
  }
  startWrite();
}

void WatchReactor::startWrite() {
  {
    const std::lock_guard lock(mu_);
    in_flight_ = std::move(waiting_.front());
    waiting_.pop_front();
  }
  // in_flight_ is not touched again until OnWriteDone.
  StartWrite(&in_flight_);
}

void WatchReactor::end(const grpc::Status& status) {
  bool finish_now = false;
  {
    const std::lock_guard lock(mu_);
    if (ending_ || finished_) return;
    ending_ = true;
    end_status_ = status;
    if (!writing_) finish_now = finished_ = true;
  }
  if (finish_now) Finish(status);
}

void WatchReactor::OnWriteDone(bool ok) {
  bool write = false;
  bool finish = false;
  {
    const std::lock_guard lock(mu_);
    if (!ok) {  // the client is gone
      writing_ = false;
      if (!finished_) {
        ending_ = finish = finished_ = true;
        end_status_ = grpc::Status(grpc::StatusCode::CANCELLED, "cep: Watch: the client went away");
      }
    } else if (!waiting_.empty()) {
      write = true;
    } else {
      writing_ = false;
      if (ending_ && !finished_) finish = finished_ = true;
    }
  }
  if (write) startWrite();
  if (finish) Finish(end_status_);
}

void WatchReactor::OnCancel() {
  end(grpc::Status(grpc::StatusCode::CANCELLED, "cep: Watch cancelled by the client"));
}

void WatchReactor::OnDone() {
  hub_.remove(this);
  unref();
}

std::size_t WatchHub::watchers() const {
  const std::lock_guard lock(mu_);
  return watchers_.size();
}

void WatchHub::add(WatchReactor* watcher) {
  const std::lock_guard lock(mu_);
  watchers_.push_back(watcher);
  updateRate();
}

void WatchHub::remove(WatchReactor* watcher) {
  const std::lock_guard lock(mu_);
  watchers_.erase(std::remove(watchers_.begin(), watchers_.end(), watcher), watchers_.end());
  updateRate();
}

void WatchHub::updateRate() {
  double rate = 0.0;
  for (const WatchReactor* w : watchers_) rate = std::max(rate, w->verdictRateHz());
  verdict_rate_hz_.store(rate, std::memory_order_relaxed);
}

std::vector<WatchReactor*> WatchHub::snapshot() {
  const std::lock_guard lock(mu_);
  for (WatchReactor* w : watchers_) w->ref();
  return watchers_;
}

void WatchHub::publish(const pb::WatchEvent& event) {
  {
    const std::lock_guard lock(mu_);
    if (watchers_.empty()) return;
  }
  for (WatchReactor* w : snapshot()) {
    w->offer(event);
    w->unref();
  }
}

void WatchHub::endAll(const grpc::Status& status) {
  for (WatchReactor* w : snapshot()) {
    w->end(status);
    w->unref();
  }
}

}  // namespace cep::server
