#include "stream_reactor.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <utility>

#include "cep/core/error.hpp"
#include "cep/core/name_rule.hpp"
#include "cep/registry/registry.hpp"
#include "cep/rpc/status.hpp"
#include "monitor_service.hpp"
#include "proto_convert.hpp"

namespace cep::server {

namespace pb = ::cep::v1;
using grpc::Status;
using grpc::StatusCode;

namespace {

Status error(StatusCode code, const std::string& message) {
  return {code, message.rfind("cep: ", 0) == 0 ? message : "cep: " + message};
}

std::int64_t nowUnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::size_t bucketOf(double us) {
  std::size_t i = 0;
  while (i < kComputeBucketsUs.size() && us > kComputeBucketsUs[i]) ++i;
  return i;
}

}  // namespace

void StreamTotals::add(const StreamTotals& o) {
  frames += o.frames;
  rejected += o.rejected;
  dropped += o.dropped;
  for (std::size_t i = 0; i < verdicts.size(); ++i) verdicts[i] += o.verdicts[i];
  for (std::size_t i = 0; i < reactions.size(); ++i) reactions[i] += o.reactions[i];
  for (std::size_t i = 0; i < compute_buckets.size(); ++i) compute_buckets[i] += o.compute_buckets[i];
  compute_count += o.compute_count;
  compute_sum_s += o.compute_sum_s;
}

StreamReactor::StreamReactor(MonitorService& service, grpc::CallbackServerContext* context)
    : service_(service), context_(context), peer_(context->peer()), opened_unix_ms_(nowUnixMs()),
      ring_(service.options().max_queued_responses) {
  service_.registerStream(this);
  std::string refused;
  try {
    identity_ = service_.auth().identifyStream(*context);
  } catch (const rpc::UnauthenticatedError& e) {
    refused = e.what();
  }
  {
    const std::lock_guard lock(mu_);
    if (!refused.empty()) {
      service_.counters().opens_refused.fetch_add(1, std::memory_order_relaxed);
      finishLocked(error(StatusCode::UNAUTHENTICATED, refused));
    } else if (service_.stopping()) {
      finishLocked(error(StatusCode::UNAVAILABLE, "the server is shutting down"));
    }
  }
  constructed_.store(true, std::memory_order_release);
  drive();
}

StreamReactor::~StreamReactor() = default;

// --- Operations ----------------------------------------------------------------------------

void StreamReactor::drive() {
  {
    const std::lock_guard lock(mu_);
    if (driving_) return;
    driving_ = true;
  }
  for (;;) {
    enum class Op { kNone, kRead, kWrite, kFinish } op = Op::kNone;
    const pb::StreamResponse* message = nullptr;
    Status status;
    {
      const std::lock_guard lock(mu_);
      if (finished_) {
        op = Op::kNone;
      } else if (!writing_ && count_ > 0) {
        writing_ = true;
        message = &ring_[head_];
        op = Op::kWrite;
      } else if (finishing_ && !writing_) {
        finished_ = true;
        status = final_status_;
        op = Op::kFinish;
      } else if (want_read_ && !finishing_) {
        want_read_ = false;
        op = Op::kRead;
      }
      if (op == Op::kNone) {
        driving_ = false;
        return;
      }
    }
    switch (op) {
      case Op::kRead: StartRead(&request_); break;
      case Op::kWrite: StartWrite(message); break;
      case Op::kFinish: Finish(status); break;
      case Op::kNone: break;
    }
  }
}

void StreamReactor::finishLocked(Status status, bool drop_queued) {
  if (finishing_) return;
  finishing_ = true;
  final_status_ = std::move(status);
  if (end_reason_.empty()) {
    end_reason_ = final_status_.ok() ? "closed by the client" : final_status_.error_message();
  }
  if (drop_queued) count_ = writing_ ? 1 : 0;
  if (writing_) ending_since_ = std::chrono::steady_clock::now();
}

bool StreamReactor::cancelIfStalled(std::chrono::steady_clock::time_point now, std::chrono::milliseconds limit) {
  {
    const std::lock_guard lock(mu_);
    if (finished_ || stall_cancelled_ || !writing_ || !ending_since_ || now - *ending_since_ < limit) return false;
    stall_cancelled_ = true;
    end_reason_ = final_status_.error_message() + "; cancelled after " + std::to_string(limit.count()) +
                  " ms without the client reading";
  }
  context_->TryCancel();  // the write in flight fails, then the stream finishes
  return true;
}

pb::StreamResponse* StreamReactor::append() {
  if (count_ == ring_.size()) return nullptr;
  pb::StreamResponse* r = &ring_[(head_ + count_) % ring_.size()];
  ++count_;
  r->clear_kind();
  return r;
}

void StreamReactor::end(const Status& status) {
  {
    const std::lock_guard lock(mu_);
    finishLocked(status);
  }
  drive();
}

void StreamReactor::OnReadDone(bool ok) {
  seeConstruction();
  {
    const std::lock_guard lock(mu_);
    if (!ok) {
      // The client half-closed (or went away): answer what is queued, then end.
      finishLocked(Status::OK);
    } else if (!finishing_) {
      Status status;
      try {
        status = handle(request_);
      } catch (const std::exception& e) {
        spdlog::error("stream {}: {}", peer_, e.what());
        status = error(StatusCode::INTERNAL, e.what());
      }
      if (!status.ok()) {
        finishLocked(status, status.error_code() == StatusCode::RESOURCE_EXHAUSTED);
      } else {
        want_read_ = true;
      }
    }
  }
  drive();
}

void StreamReactor::OnWriteDone(bool ok) {
  seeConstruction();
  {
    const std::lock_guard lock(mu_);
    writing_ = false;
    head_ = (head_ + 1) % ring_.size();
    --count_;
    if (!ok) {
      count_ = 0;
      finishLocked(error(StatusCode::CANCELLED, "the client went away"));
    }
  }
  drive();
}

void StreamReactor::OnCancel() {
  seeConstruction();
  {
    const std::lock_guard lock(mu_);
    end_reason_ = end_reason_.empty() ? "cancelled by the client" : end_reason_;
    finishLocked(error(StatusCode::CANCELLED, "cancelled by the client"), true);
  }
  drive();
}

void StreamReactor::OnDone() {
  seeConstruction();
  {
    // gRPC runs OnDone after every other reaction has returned, but orders them only inside
    // its own library; mu_ makes this thread see what those reactions wrote under it (and lets
    // ThreadSanitizer, which cannot see into Debian's gRPC, check the hand-over).
    const std::lock_guard lock(mu_);
    if (session_) {
      if (auto open_event = session_->openEvent()) contactEnded(*open_event);
      pb::WatchEvent event = watchEvent();
      describe(event.mutable_session_closed());
      event.set_reason(end_reason_);
      publish(event);
      const SessionStats& s = session_->stats();
      spdlog::info("session {} ({}) closed: {}; {} frames, {} rejected, {} dropped", session_->spec().session_id,
                   session_->spec().robot_id, end_reason_, s.frames.load(), s.rejected.load(), s.dropped.load());
    }
  }
  service_.unregisterStream(this);
  if (slot_claimed_) service_.releaseSession();
  unref();
}

// --- Requests (mu_ held) -------------------------------------------------------------------

Status StreamReactor::handle(const pb::StreamRequest& request) {
  switch (request.kind_case()) {
    case pb::StreamRequest::kOpen: return open(request.open());
    case pb::StreamRequest::kFrames: return frames(request.frames());
    case pb::StreamRequest::kResume: return resume(request.resume());
    case pb::StreamRequest::kClose: return close();
    case pb::StreamRequest::KIND_NOT_SET: break;
  }
  service_.counters().protocol_errors.fetch_add(1, std::memory_order_relaxed);
  return error(StatusCode::INVALID_ARGUMENT, "a StreamRequest with none of open, frames, resume, close set");
}

Status StreamReactor::open(const pb::OpenStream& o) {
  MonitorCounters& counters = service_.counters();
  if (session_) {
    counters.protocol_errors.fetch_add(1, std::memory_order_relaxed);
    return error(StatusCode::FAILED_PRECONDITION, "a second open on stream " + session_->spec().session_id);
  }
  const auto refuse = [&](StatusCode code, const std::string& message) {
    counters.opens_refused.fetch_add(1, std::memory_order_relaxed);
    spdlog::warn("open refused for robot '{}' from {}: {}", quoteExcerpt(o.robot_id()), peer_, message);
    return error(code, "open: " + message);
  };
  if (const std::string problem = nameProblem(o.robot_id()); !problem.empty()) {
    return refuse(StatusCode::INVALID_ARGUMENT, "robot id '" + quoteExcerpt(o.robot_id()) + "': " + problem);
  }
  if (!o.task().empty()) {
    if (const std::string problem = nameProblem(o.task()); !problem.empty()) {
      return refuse(StatusCode::INVALID_ARGUMENT, "task '" + quoteExcerpt(o.task()) + "': " + problem);
    }
  }
  if (!(o.sample_rate_hz() > 0.0) || !std::isfinite(o.sample_rate_hz())) {
    return refuse(StatusCode::INVALID_ARGUMENT,
                  "sample_rate_hz must be a positive number, got " + std::to_string(o.sample_rate_hz()));
  }
  if (o.model_version() < 0) {
    return refuse(StatusCode::INVALID_ARGUMENT, "model_version must be >= 0, got " + std::to_string(o.model_version()));
  }
  SessionSpec spec;
  try {
    const std::vector<std::string> columns(o.channels().columns().begin(), o.channels().columns().end());
    spec.layout = FrameLayout::parse(columns);
    spec.policy = applyOverrides(o.policy(), service_.options().policy);
  } catch (const InvalidArgument& e) {
    return refuse(StatusCode::INVALID_ARGUMENT, reason(e));
  }
  std::shared_ptr<const ServedModel> model;
  std::shared_ptr<const TaskReference> reference;
  try {
    model = o.model_version() > 0 ? service_.store().version(o.model_version()) : service_.store().active();
    if (!model) {
      return refuse(StatusCode::FAILED_PRECONDITION,
                    "the registry has no active model: train one (cep-trainer train) and activate it "
                    "(cep-trainer activate VERSION), or pin a version with model_version");
    }
    if (!o.task().empty()) reference = service_.store().reference(o.task());
  } catch (const registry::NotFoundError& e) {
    return refuse(StatusCode::NOT_FOUND, reason(e));
  } catch (const std::exception& e) {
    return refuse(StatusCode::FAILED_PRECONDITION, reason(e));
  }
  if (!service_.claimSession()) {
    counters.sessions_refused_full.fetch_add(1, std::memory_order_relaxed);
    return refuse(StatusCode::RESOURCE_EXHAUSTED, "the server's limit of " +
                                                      std::to_string(service_.options().max_sessions) +
                                                      " sessions is reached");
  }
  slot_claimed_ = true;
  spec.session_id = service_.nextSessionId(o.robot_id());
  spec.robot_id = o.robot_id();
  spec.task = o.task();
  spec.sample_rate_hz = o.sample_rate_hz();
  spec.pinned = o.model_version() > 0;
  spec.start_stopped = o.start_stopped();
  if (model->model->artifact().dbm && !reference) {
    return refuse(StatusCode::NOT_FOUND,
                  "model version " + std::to_string(model->version) + " (" +
                      std::string(toString(model->model->artifact().method)) + ") needs the task's reference run: " +
                      (spec.task.empty() ? std::string("name the task in open.task")
                                         : "task '" + spec.task + "' has none (import one with cep-trainer import)"));
  }
  try {
    session_ = std::make_unique<Session>(std::move(spec), model, &service_.store(), reference, this);
  } catch (const InvalidArgument& e) {
    return refuse(StatusCode::INVALID_ARGUMENT, reason(e));
  }
  live_session_.store(session_.get(), std::memory_order_release);

  pb::StreamResponse* r = append();
  pb::StreamOpened* opened = r->mutable_opened();
  const Session& s = *session_;
  const ModelArtifact& a = s.model().model->artifact();
  opened->set_session_id(s.spec().session_id);
  opened->set_model_version(s.model().version);
  opened->set_method(toProto(a.method));
  for (const auto& c : a.channels.columnNames()) opened->mutable_model_channels()->add_columns(c);
  opened->set_window_length(static_cast<std::uint32_t>(a.features.window));
  opened->set_sample_rate_hz(a.features.sample_rate_hz);
  opened->set_pinned(s.spec().pinned);
  if (a.dbm && s.reference()) {
    opened->set_reference_recording_id(s.reference()->recording_id);
    opened->set_reference_name(s.reference()->name);
  }
  toProto(s.spec().policy, opened->mutable_policy());
  opened->set_max_batch_frames(static_cast<std::uint32_t>(service_.options().max_batch_frames));
  opened->set_policy_state(toProto(s.policyState()));
  if (s.spec().start_stopped) {
    spdlog::info("session {} starts stopped: {}", s.spec().session_id, quoteExcerpt(o.start_stopped_reason(), 200));
  }
  spdlog::info("session {} opened: robot {}, task '{}', model version {}{} ({}), {} columns at {} Hz, by {}",
               s.spec().session_id, s.spec().robot_id, s.spec().task, s.model().version,
               s.spec().pinned ? " (pinned)" : "", toString(a.method), s.spec().layout.size(), s.spec().sample_rate_hz,
               identity_);
  pb::WatchEvent event = watchEvent();
  describe(event.mutable_session_opened());
  publish(event);
  return Status::OK;
}

Status StreamReactor::frames(const pb::FrameBatch& batch) {
  if (!session_) {
    service_.counters().protocol_errors.fetch_add(1, std::memory_order_relaxed);
    return error(StatusCode::FAILED_PRECONDITION, "frames before open: the first request of a stream must be open");
  }
  const std::size_t limit = service_.options().max_batch_frames;
  if (static_cast<std::size_t>(batch.frames_size()) > limit) {
    service_.counters().protocol_errors.fetch_add(1, std::memory_order_relaxed);
    return error(StatusCode::INVALID_ARGUMENT, "a batch of " + std::to_string(batch.frames_size()) +
                                                   " frames; at most " + std::to_string(limit) + " per FrameBatch");
  }
  pb::StreamResponse* r = append();
  if (!r) {
    service_.counters().slow_readers.fetch_add(1, std::memory_order_relaxed);
    spdlog::warn("session {}: the client does not read its verdicts; ending the stream", session_->spec().session_id);
    return error(StatusCode::RESOURCE_EXHAUSTED,
                 "the client does not read its verdicts: " + std::to_string(ring_.size()) + " responses waiting");
  }
  pb::VerdictBatch* out = r->mutable_verdicts();
  std::optional<ModelSwitch> switched;
  const double watch_rate = service_.hub().verdictRateHz();
  for (const pb::Frame& f : batch.frames()) {
    const auto t0 = std::chrono::steady_clock::now();
    session_->process({f.seq(), f.t(), std::span<const double>(f.values().data(), f.values().size())}, verdict_);
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    pb::Verdict* v = out->add_verdicts();
    toProto(verdict_, static_cast<std::uint32_t>(std::min(us, 4.0e9)), v);
    compute_buckets_[bucketOf(us)].fetch_add(1, std::memory_order_relaxed);
    compute_count_.fetch_add(1, std::memory_order_relaxed);
    compute_sum_ns_.fetch_add(static_cast<std::uint64_t>(us * 1000.0), std::memory_order_relaxed);
    if (auto s = session_->takeSwitch()) switched = s;
    if (watch_rate > 0.0 && verdict_.error.empty() && verdict_.t >= next_watch_t_) {
      next_watch_t_ = verdict_.t + 1.0 / watch_rate - 1e-9;
      pb::WatchEvent event = watchEvent();
      *event.mutable_verdict() = *v;
      publish(event);
    }
  }
  if (switched) {
    // model_switched goes before the verdicts: the verdicts move to the next slot.
    pb::StreamResponse* later = append();
    if (!later) {
      service_.counters().slow_readers.fetch_add(1, std::memory_order_relaxed);
      return error(StatusCode::RESOURCE_EXHAUSTED,
                   "the client does not read its verdicts: " + std::to_string(ring_.size()) + " responses waiting");
    }
    later->Swap(r);
    toProto(*switched, r->mutable_model_switched());
  }
  return Status::OK;
}

Status StreamReactor::resume(const pb::Resume& request) {
  if (!session_) {
    service_.counters().protocol_errors.fetch_add(1, std::memory_order_relaxed);
    return error(StatusCode::FAILED_PRECONDITION, "resume before open");
  }
  pb::StreamResponse* r = append();
  if (!r) return error(StatusCode::RESOURCE_EXHAUSTED, "the client does not read its responses");
  const PolicyState before = session_->resume();
  r->mutable_resumed()->set_before(toProto(before));
  spdlog::info("session {}: resumed from {} ({})", session_->spec().session_id, toString(before),
               quoteExcerpt(request.reason(), 200));
  return Status::OK;
}

std::optional<std::pair<std::string, PolicyState>> StreamReactor::operatorResume(const std::string& reason,
                                                                                const std::string& by) {
  std::optional<std::pair<std::string, PolicyState>> out;
  {
    const std::lock_guard lock(mu_);
    if (!session_ || finishing_) return std::nullopt;
    pb::StreamResponse* r = append();
    if (!r) return std::nullopt;  // the client does not read: it would not learn of the resume
    const PolicyState before = session_->resume();
    r->mutable_resumed()->set_before(toProto(before));
    spdlog::info("session {}: resumed from {} by {} ({})", session_->spec().session_id, toString(before), by,
                 quoteExcerpt(reason, 200));
    out.emplace(session_->spec().session_id, before);
  }
  drive();
  return out;
}

Status StreamReactor::close() {
  pb::StreamResponse* r = append();
  if (!r) return error(StatusCode::RESOURCE_EXHAUSTED, "the client does not read its responses");
  pb::StreamClosed* closed = r->mutable_closed();
  if (session_) {
    const SessionStats& s = session_->stats();
    closed->set_frames(s.frames.load(std::memory_order_relaxed));
    closed->set_rejected(s.rejected.load(std::memory_order_relaxed));
    closed->set_dropped(s.dropped.load(std::memory_order_relaxed));
  }
  end_reason_ = "closed by the client";
  finishLocked(Status::OK);
  return Status::OK;
}

// --- Watch events --------------------------------------------------------------------------

pb::WatchEvent StreamReactor::watchEvent() const {
  pb::WatchEvent event;
  event.set_unix_ms(nowUnixMs());
  if (session_) {
    event.set_robot_id(session_->spec().robot_id);
    event.set_session_id(session_->spec().session_id);
  }
  return event;
}

void StreamReactor::publish(pb::WatchEvent& event) { service_.hub().publish(event); }

void StreamReactor::contactStarted(const ContactEventInfo& e) {
  pb::WatchEvent event = watchEvent();
  toProto(e, event.mutable_contact_started());
  event.mutable_contact_started()->set_end_seq(0);
  event.mutable_contact_started()->set_end_t(0.0);
  publish(event);
}

void StreamReactor::contactEnded(const ContactEventInfo& e) {
  pb::WatchEvent event = watchEvent();
  toProto(e, event.mutable_contact_ended());
  publish(event);
}

void StreamReactor::reactionChanged(const SessionVerdict& v, Reaction from) {
  pb::WatchEvent event = watchEvent();
  pb::ReactionChanged* c = event.mutable_reaction_changed();
  c->set_seq(v.seq);
  c->set_t(v.t);
  c->set_from(toProto(from));
  c->set_to(toProto(v.step.command.reaction));
  c->set_policy_state(toProto(v.policy_state));
  c->set_label(toProto(v.step.verdict));
  publish(event);
}

void StreamReactor::modelSwitched(const ModelSwitch& change) {
  service_.counters().model_switches.fetch_add(1, std::memory_order_relaxed);
  spdlog::info("session {}: model version {} -> {} at frame {} (shadow from frame {})", session_->spec().session_id,
               change.from_version, change.to_version, change.at_seq, change.shadow_started_seq);
  pb::WatchEvent event = watchEvent();
  toProto(change, event.mutable_model_switched());
  publish(event);
}

void StreamReactor::switchRefused(std::int64_t version, const std::string& why) {
  spdlog::warn("session {}: keeps model version {}; version {} cannot run on it: {}", session_->spec().session_id,
               session_->model().version, version, why);
  pb::WatchEvent event = watchEvent();
  event.mutable_model_load_failed()->set_version(version);
  event.mutable_model_load_failed()->set_error(why);
  publish(event);
}

// --- Introspection (any thread) --------------------------------------------------------------

void StreamReactor::describe(pb::SessionInfo* out) const {
  const Session* s = session();
  const SessionSpec& spec = s->spec();
  const SessionStats& st = s->stats();
  out->set_session_id(spec.session_id);
  out->set_robot_id(spec.robot_id);
  out->set_task(spec.task);
  out->set_model_version(st.model_version.load(std::memory_order_relaxed));
  out->set_pinned(spec.pinned);
  out->set_sample_rate_hz(spec.sample_rate_hz);
  out->set_frames(st.frames.load(std::memory_order_relaxed));
  out->set_rejected(st.rejected.load(std::memory_order_relaxed));
  out->set_dropped(st.dropped.load(std::memory_order_relaxed));
  out->set_frame_rate_hz(st.frame_rate_hz.load(std::memory_order_relaxed));
  out->set_policy_state(toProto(static_cast<PolicyState>(st.policy_state.load(std::memory_order_relaxed))));
  out->set_label(toProto(static_cast<ContactClass>(st.label.load(std::memory_order_relaxed))));
  out->set_reaction(toProto(static_cast<Reaction>(st.reaction.load(std::memory_order_relaxed))));
  out->set_opened_unix_ms(opened_unix_ms_);
  out->set_peer(peer_);
  out->set_identity(identity_);
}

StreamTotals StreamReactor::totals() const {
  StreamTotals t;
  if (const Session* s = session()) {
    const SessionStats& st = s->stats();
    t.frames = st.frames.load(std::memory_order_relaxed);
    t.rejected = st.rejected.load(std::memory_order_relaxed);
    t.dropped = st.dropped.load(std::memory_order_relaxed);
    for (std::size_t i = 0; i < t.verdicts.size(); ++i) t.verdicts[i] = st.verdicts[i].load(std::memory_order_relaxed);
    for (std::size_t i = 0; i < t.reactions.size(); ++i) t.reactions[i] = st.reactions[i].load(std::memory_order_relaxed);
  }
  for (std::size_t i = 0; i < t.compute_buckets.size(); ++i) {
    t.compute_buckets[i] = compute_buckets_[i].load(std::memory_order_relaxed);
  }
  t.compute_count = compute_count_.load(std::memory_order_relaxed);
  t.compute_sum_s = static_cast<double>(compute_sum_ns_.load(std::memory_order_relaxed)) * 1e-9;
  return t;
}

}  // namespace cep::server
