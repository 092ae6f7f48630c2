#include "cep/robotd/monitor_link.hpp"

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include "cep/core/frame_layout.hpp"
#include "cep/rpc/auth.hpp"
#include "cep/rpc/status.hpp"
#include "cep/v1/monitor.grpc.pb.h"

namespace cep::robotd {
namespace {

namespace pb = cep::v1;

std::string describe(const std::string& server, const grpc::Status& s) {
  return "server " + server + ": " + std::string(rpc::statusCodeName(s.error_code())) +
         (s.error_message().empty() ? "" : ": " + s.error_message());
}

Reaction reactionOf(pb::ReactionKind k) noexcept {
  switch (k) {
    case pb::REACTION_KIND_COMPLIANT: return Reaction::kCompliant;
    case pb::REACTION_KIND_STOP: return Reaction::kStop;
    case pb::REACTION_KIND_RETRACT: return Reaction::kRetract;
    default: return Reaction::kContinue;
  }
}

PolicyState stateOf(pb::PolicyState s) noexcept {
  switch (s) {
    case pb::POLICY_STATE_COMPLIANT: return PolicyState::kCompliant;
    case pb::POLICY_STATE_RETRACTING: return PolicyState::kRetracting;
    case pb::POLICY_STATE_STOPPED: return PolicyState::kStopped;
    default: return PolicyState::kNominal;
  }
}

std::string methodOf(pb::DetectionMethod m) {
  switch (m) {
    case pb::DETECTION_METHOD_TBM: return "tbm";
    case pb::DETECTION_METHOD_DBM: return "dbm";
    case pb::DETECTION_METHOD_HYBRID: return "hybrid";
    default: return "unknown";
  }
}

void convert(const pb::Verdict& v, LinkVerdict& out) {
  out.seq = v.seq();
  out.t = v.t();
  out.label = contactClassFromId(static_cast<int>(v.label())).value_or(ContactClass::kNone);
  out.detected = v.detected();
  const pb::Reaction& r = v.reaction();
  out.command.reaction = reactionOf(r.kind());
  out.command.stiffness_scale = r.stiffness_scale() > 0.0 ? r.stiffness_scale() : 1.0;
  out.command.retract_direction = {};
  if (out.command.reaction == Reaction::kRetract && r.retract_direction_size() == kJointCount) {
    for (std::size_t j = 0; j < kJointCount; ++j) out.command.retract_direction[j] = r.retract_direction(static_cast<int>(j));
    out.command.retract_speed_rad_s = r.retract_speed_rad_s();
  } else {
    out.command.retract_speed_rad_s = 0.0;
    // A retract without a usable direction is applied as a stop (the fail-safe reading).
    if (out.command.reaction == Reaction::kRetract) out.command.reaction = Reaction::kStop;
  }
  out.command.resumed = r.resumed();
  out.policy_state = stateOf(v.policy_state());
  out.model_version = v.model_version();
  out.compute_us = v.compute_us();
  out.error = v.error();
}

}  // namespace

struct MonitorLink::Impl {
  LinkOptions options;
  StreamSpec spec;
  LinkCallbacks callbacks;
  FrameLayout layout;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<pb::Monitor::Stub> stub;
  grpc::ClientContext context;
  std::unique_ptr<grpc::ClientReaderWriter<pb::StreamRequest, pb::StreamResponse>> stream;
  std::thread reader;

  std::mutex write_mu;  // Write, WritesDone and Finish never overlap
  pb::StreamRequest request;
  std::vector<double> row;
  bool writes_done = false;

  std::mutex mu;
  std::condition_variable cv;
  bool got_opened = false;
  bool finished = false;
  std::string end_text;
  Opened opened;
  std::atomic<bool> broken{false};

  void readLoop() {
    pb::StreamResponse response;
    LinkVerdict verdict;
    while (stream->Read(&response)) {
      switch (response.kind_case()) {
        case pb::StreamResponse::kOpened: {
          const pb::StreamOpened& o = response.opened();
          const std::lock_guard lock(mu);
          opened.session_id = o.session_id();
          opened.model_version = o.model_version();
          opened.method = methodOf(o.method());
          opened.window_length = o.window_length();
          opened.max_batch_frames = o.max_batch_frames();
          opened.reference_name = o.reference_name();
          opened.policy_state = stateOf(o.policy_state());
          got_opened = true;
          cv.notify_all();
          break;
        }
        case pb::StreamResponse::kVerdicts: {
          const auto arrived = std::chrono::steady_clock::now();
          for (const pb::Verdict& v : response.verdicts().verdicts()) {
            convert(v, verdict);
            if (callbacks.verdict) callbacks.verdict(verdict, arrived);
          }
          break;
        }
        case pb::StreamResponse::kResumed:
          if (callbacks.resumed) callbacks.resumed(stateOf(response.resumed().before()));
          break;
        case pb::StreamResponse::kModelSwitched:
          if (callbacks.model_switched) {
            callbacks.model_switched(response.model_switched().from_version(), response.model_switched().to_version());
          }
          break;
        default: break;
      }
    }
    broken.store(true);
    grpc::Status status;
    {
      const std::lock_guard lock(write_mu);
      status = stream->Finish();
    }
    bool report = false;
    {
      const std::lock_guard lock(mu);
      finished = true;
      end_text = status.ok() ? "closed" : describe(options.server, status);
      report = got_opened;
      cv.notify_all();
    }
    if (report && callbacks.ended) callbacks.ended(status.ok(), status.ok() ? "closed" : describe(options.server, status));
  }
};

MonitorLink::MonitorLink(const LinkOptions& options, const StreamSpec& spec, LinkCallbacks callbacks)
    : impl_(std::make_unique<Impl>()) {
  if (spec.sample_rate_hz <= 0.0) throw InvalidArgument("stream: the sample rate must be > 0 Hz");
  Impl& m = *impl_;
  m.options = options;
  m.spec = spec;
  m.callbacks = std::move(callbacks);
  m.layout = FrameLayout::of(spec.channels);  // throws InvalidArgument for no channels
  m.row.resize(m.layout.size());

  grpc::ChannelArguments args;
  // Each link is a connection of its own: a fresh link after a failure does not inherit the
  // failed one's reconnect backoff (the daemon runs its own).
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  m.channel = grpc::CreateCustomChannel(options.server, rpc::channelCredentials(options.tls), args);
  m.stub = pb::Monitor::NewStub(m.channel);
  if (!options.token.empty()) rpc::addBearerToken(m.context, options.token);
  m.stream = m.stub->Stream(&m.context);

  pb::StreamRequest open_request;
  pb::OpenStream* o = open_request.mutable_open();
  o->set_robot_id(spec.robot_id);
  o->set_task(spec.task);
  for (const std::string& c : m.layout.columnNames()) o->mutable_channels()->add_columns(c);
  o->set_sample_rate_hz(spec.sample_rate_hz);
  o->set_model_version(spec.model_version);
  if (spec.start_stopped) {
    o->set_start_stopped(true);
    o->set_start_stopped_reason(spec.start_stopped_reason);
  }
  // The reader thread writes `open` first: against a server that accepts the connection but
  // never answers (a frozen process) the write may block, and this thread must still be able
  // to give up after open_timeout (TryCancel ends the write).
  m.reader = std::thread([&m, request = std::move(open_request)] {
    {
      const std::lock_guard lock(m.write_mu);
      m.stream->Write(request);  // a failure shows as the stream's end
    }
    m.readLoop();
  });
  std::unique_lock lock(m.mu);
  const bool answered = m.cv.wait_for(lock, options.open_timeout, [&] { return m.got_opened || m.finished; });
  if (m.got_opened) return;
  std::string why = answered ? m.end_text
                             : "server " + options.server + ": no answer to open within " +
                                   std::to_string(options.open_timeout.count()) + " ms";
  lock.unlock();
  m.context.TryCancel();
  m.reader.join();
  throw LinkError(why);
}

MonitorLink::~MonitorLink() {
  if (!impl_) return;
  impl_->context.TryCancel();
  if (impl_->reader.joinable()) impl_->reader.join();
}

const Opened& MonitorLink::opened() const noexcept { return impl_->opened; }
std::size_t MonitorLink::columns() const noexcept { return impl_->layout.size(); }

bool MonitorLink::send(std::span<const Frame> frames, std::uint64_t first_seq) {
  Impl& m = *impl_;
  const std::lock_guard lock(m.write_mu);
  if (m.broken.load() || m.writes_done) return false;
  pb::FrameBatch* batch = m.request.mutable_frames();
  auto* out = batch->mutable_frames();
  while (out->size() > static_cast<int>(frames.size())) out->RemoveLast();
  while (out->size() < static_cast<int>(frames.size())) out->Add();
  for (std::size_t i = 0; i < frames.size(); ++i) {
    pb::Frame& f = (*out)[static_cast<int>(i)];
    f.set_seq(first_seq + i);
    f.set_t(frames[i].t);
    m.layout.extract(frames[i], m.row);
    f.mutable_values()->Resize(static_cast<int>(m.row.size()), 0.0);
    for (std::size_t c = 0; c < m.row.size(); ++c) f.set_values(static_cast<int>(c), m.row[c]);
  }
  return m.stream->Write(m.request);
}

bool MonitorLink::resume(std::string_view reason) {
  Impl& m = *impl_;
  const std::lock_guard lock(m.write_mu);
  if (m.broken.load() || m.writes_done) return false;
  pb::StreamRequest r;
  r.mutable_resume()->set_reason(std::string(reason.substr(0, 200)));
  return m.stream->Write(r);
}

void MonitorLink::close(std::chrono::milliseconds wait) {
  Impl& m = *impl_;
  {
    const std::lock_guard lock(m.write_mu);
    if (!m.broken.load() && !m.writes_done) {
      pb::StreamRequest r;
      r.mutable_close();
      m.stream->Write(r);
      m.stream->WritesDone();
    }
    m.writes_done = true;
  }
  std::unique_lock lock(m.mu);
  if (!m.cv.wait_for(lock, wait, [&] { return m.finished; })) {
    lock.unlock();
    m.context.TryCancel();
  }
}

void MonitorLink::cancel() noexcept {
  impl_->broken.store(true);
  impl_->context.TryCancel();
}

bool MonitorLink::broken() const noexcept { return impl_->broken.load(); }

}  // namespace cep::robotd
