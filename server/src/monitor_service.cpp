#include "monitor_service.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <vector>

#include "cep/core/name_rule.hpp"
#include "cep/rpc/status.hpp"
#include "proto_convert.hpp"
#include "stream_reactor.hpp"

namespace cep::server {

namespace pb = ::cep::v1;

struct MonitorService::Totals {
  StreamTotals streams;
  std::uint64_t sessions = 0;
};

MonitorService::MonitorService(MonitorOptions options, ModelStore& store, std::shared_ptr<const rpc::Authenticator> auth)
    : options_(std::move(options)), store_(store), auth_(std::move(auth)), closed_(std::make_unique<Totals>()) {
  options_.policy.validate();
}

MonitorService::~MonitorService() = default;

grpc::ServerBidiReactor<pb::StreamRequest, pb::StreamResponse>* MonitorService::Stream(
    grpc::CallbackServerContext* context) {
  return new StreamReactor(*this, context);
}

grpc::ServerWriteReactor<pb::WatchEvent>* MonitorService::Watch(grpc::CallbackServerContext* context,
                                                                const pb::WatchRequest* request) {
  auto* watcher = new WatchReactor(hub_, *request, options_.max_watch_queue);
  std::string refused;
  try {
    auth_->identifyStream(*context);
  } catch (const rpc::UnauthenticatedError& e) {
    refused = e.what();
  }
  if (!refused.empty()) {
    watcher->end(grpc::Status(grpc::StatusCode::UNAUTHENTICATED, refused));
  } else if (stopping()) {
    watcher->end(grpc::Status(grpc::StatusCode::UNAVAILABLE, "cep: the server is shutting down"));
  } else {
    hub_.add(watcher);
  }
  return watcher;
}

grpc::ServerUnaryReactor* MonitorService::ListSessions(grpc::CallbackServerContext* context,
                                                       const pb::ListSessionsRequest*,
                                                       pb::ListSessionsResponse* response) {
  auto* reactor = context->DefaultReactor();
  try {
    auth_->identifyStream(*context);
  } catch (const rpc::UnauthenticatedError& e) {
    reactor->Finish(grpc::Status(grpc::StatusCode::UNAUTHENTICATED, e.what()));
    return reactor;
  }
  std::vector<StreamReactor*> streams;
  {
    const std::lock_guard lock(streams_mu_);
    for (auto& [s, unused] : streams_) {
      if (s->session()) {
        s->ref();
        streams.push_back(s);
      }
    }
  }
  std::sort(streams.begin(), streams.end(),
            [](const StreamReactor* a, const StreamReactor* b) { return a->session()->spec().session_id < b->session()->spec().session_id; });
  for (StreamReactor* s : streams) {
    s->describe(response->add_sessions());
    s->unref();
  }
  reactor->Finish(grpc::Status::OK);
  return reactor;
}

grpc::ServerUnaryReactor* MonitorService::Resume(grpc::CallbackServerContext* context, const pb::ResumeRequest* request,
                                                 pb::ResumeResponse* response) {
  auto* reactor = context->DefaultReactor();
  std::string by;
  try {
    by = auth_->identify(*context);
  } catch (const rpc::UnauthenticatedError& e) {
    reactor->Finish(grpc::Status(grpc::StatusCode::UNAUTHENTICATED, e.what()));
    return reactor;
  }
  if (const std::string problem = nameProblem(request->robot_id()); !problem.empty()) {
    reactor->Finish(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                 "cep: resume: robot id '" + quoteExcerpt(request->robot_id()) + "': " + problem));
    return reactor;
  }
  std::vector<StreamReactor*> streams;
  {
    const std::lock_guard lock(streams_mu_);
    for (auto& [s, unused] : streams_) {
      if (s->session() && s->session()->spec().robot_id == request->robot_id()) {
        s->ref();
        streams.push_back(s);
      }
    }
  }
  std::optional<std::pair<std::string, PolicyState>> resumed;
  for (StreamReactor* s : streams) {
    if (!resumed) resumed = s->operatorResume(request->reason(), by);
    s->unref();
  }
  if (!resumed) {
    reactor->Finish(grpc::Status(grpc::StatusCode::NOT_FOUND,
                                 "cep: resume: robot '" + request->robot_id() + "' has no live session"));
    return reactor;
  }
  response->set_session_id(resumed->first);
  response->set_before(toProto(resumed->second));
  reactor->Finish(grpc::Status::OK);
  return reactor;
}

bool MonitorService::claimSession() noexcept {
  std::size_t open = open_sessions_.load(std::memory_order_relaxed);
  while (open < options_.max_sessions) {
    if (open_sessions_.compare_exchange_weak(open, open + 1, std::memory_order_relaxed)) return true;
  }
  return false;
}

std::string MonitorService::nextSessionId(const std::string& robot) {
  return robot + "-" + std::to_string(session_counter_.fetch_add(1, std::memory_order_relaxed) + 1);
}

void MonitorService::registerStream(StreamReactor* stream) {
  const std::lock_guard lock(streams_mu_);
  streams_.emplace(stream, 0);
}

void MonitorService::unregisterStream(StreamReactor* stream) {
  const StreamTotals totals = stream->totals();
  const std::lock_guard lock(streams_mu_);
  streams_.erase(stream);
  closed_->streams.add(totals);
  if (stream->session()) ++closed_->sessions;
}

void MonitorService::shutdown(const std::string& reason) {
  stopping_.store(true, std::memory_order_release);
  const grpc::Status status(grpc::StatusCode::UNAVAILABLE, "cep: " + reason);
  std::vector<StreamReactor*> streams;
  {
    const std::lock_guard lock(streams_mu_);
    for (auto& [s, unused] : streams_) {
      s->ref();
      streams.push_back(s);
    }
  }
  for (StreamReactor* s : streams) {
    s->end(status);
    s->unref();
  }
  hub_.endAll(status);
}

std::size_t MonitorService::cancelStalledStreams(std::chrono::milliseconds limit) {
  std::vector<StreamReactor*> streams;
  {
    const std::lock_guard lock(streams_mu_);
    for (auto& [s, unused] : streams_) {
      s->ref();
      streams.push_back(s);
    }
  }
  const auto now = std::chrono::steady_clock::now();
  std::size_t cancelled = 0;
  for (StreamReactor* s : streams) {
    if (s->cancelIfStalled(now, limit)) {
      ++cancelled;
      spdlog::warn("a stream whose client stopped reading was cancelled after {} ms", limit.count());
    }
    s->unref();
  }
  return cancelled;
}

void MonitorService::publishModelLoadFailed(std::int64_t version, const std::string& error) {
  pb::WatchEvent event;
  event.set_unix_ms(
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
  event.mutable_model_load_failed()->set_version(version);
  event.mutable_model_load_failed()->set_error(error);
  hub_.publish(event);
}

namespace {

void metric(std::string& out, const char* name, const char* type, const char* help) {
  out += "# HELP ";
  out += name;
  out += ' ';
  out += help;
  out += "\n# TYPE ";
  out += name;
  out += ' ';
  out += type;
  out += '\n';
}

void sample(std::string& out, const std::string& name_and_labels, double value) {
  char buf[64];
  std::snprintf(buf, sizeof buf, " %.17g\n", value);
  out += name_and_labels;
  out += buf;
}

}  // namespace

void MonitorService::renderMetrics(std::string& out) const {
  StreamTotals t;
  std::uint64_t sessions_total = 0;
  std::size_t live = 0;
  {
    const std::lock_guard lock(streams_mu_);
    t = closed_->streams;
    sessions_total = closed_->sessions;
    for (const auto& [s, unused] : streams_) {
      t.add(s->totals());
      if (s->session()) {
        ++live;
        ++sessions_total;
      }
    }
  }
  metric(out, "cep_frames_total", "counter", "Frames received on Monitor streams.");
  sample(out, "cep_frames_total", static_cast<double>(t.frames));
  metric(out, "cep_frames_rejected_total", "counter", "Frames answered with an error (bad values, time or sequence).");
  sample(out, "cep_frames_rejected_total", static_cast<double>(t.rejected));
  metric(out, "cep_frames_dropped_total", "counter", "Sequence numbers skipped by the robots (frames lost before the server).");
  sample(out, "cep_frames_dropped_total", static_cast<double>(t.dropped));
  metric(out, "cep_verdicts_total", "counter", "Verdicts of accepted frames, by contact class.");
  static constexpr const char* kClasses[] = {"none", "task_contact", "control_contact", "collision"};
  for (std::size_t i = 0; i < t.verdicts.size(); ++i) {
    sample(out, std::string("cep_verdicts_total{class=\"") + kClasses[i] + "\"}", static_cast<double>(t.verdicts[i]));
  }
  metric(out, "cep_reactions_total", "counter", "Reactions of accepted frames, by kind.");
  static constexpr const char* kReactions[] = {"continue", "compliant", "stop", "retract"};
  for (std::size_t i = 0; i < t.reactions.size(); ++i) {
    sample(out, std::string("cep_reactions_total{kind=\"") + kReactions[i] + "\"}", static_cast<double>(t.reactions[i]));
  }
  metric(out, "cep_frame_compute_seconds", "histogram", "Server compute time per frame (session and pipeline).");
  std::uint64_t cumulative = 0;
  for (std::size_t i = 0; i < kComputeBucketsUs.size(); ++i) {
    cumulative += t.compute_buckets[i];
    char le[32];
    std::snprintf(le, sizeof le, "%g", kComputeBucketsUs[i] * 1e-6);
    sample(out, std::string("cep_frame_compute_seconds_bucket{le=\"") + le + "\"}", static_cast<double>(cumulative));
  }
  cumulative += t.compute_buckets.back();
  sample(out, "cep_frame_compute_seconds_bucket{le=\"+Inf\"}", static_cast<double>(cumulative));
  sample(out, "cep_frame_compute_seconds_sum", t.compute_sum_s);
  sample(out, "cep_frame_compute_seconds_count", static_cast<double>(t.compute_count));
  metric(out, "cep_sessions", "gauge", "Live Monitor sessions.");
  sample(out, "cep_sessions", static_cast<double>(live));
  metric(out, "cep_sessions_opened_total", "counter", "Monitor sessions opened since the server started.");
  sample(out, "cep_sessions_opened_total", static_cast<double>(sessions_total));
  metric(out, "cep_watchers", "gauge", "Live Monitor.Watch streams.");
  sample(out, "cep_watchers", static_cast<double>(hub_.watchers()));
  metric(out, "cep_errors_total", "counter", "Errors by kind.");
  const auto err = [&](const char* kind, const std::atomic<std::uint64_t>& v) {
    sample(out, std::string("cep_errors_total{kind=\"") + kind + "\"}", static_cast<double>(v.load()));
  };
  err("open_refused", counters_.opens_refused);
  err("protocol", counters_.protocol_errors);
  err("slow_reader", counters_.slow_readers);
  err("session_limit", counters_.sessions_refused_full);
  err("model_load", counters_.model_load_failures);
  err("rejected_frame", std::atomic<std::uint64_t>(t.rejected));
  metric(out, "cep_model_switches_total", "counter", "Hot swaps completed by sessions.");
  sample(out, "cep_model_switches_total", static_cast<double>(counters_.model_switches.load()));
}

}  // namespace cep::server
